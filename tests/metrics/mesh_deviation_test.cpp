// Mesh-to-mesh deviation (Metro): concentric spheres, identical and translated meshes, a
// displaced vertex, signs, determinism.
#include "osteon/metrics/mesh_deviation.h"

#include <Eigen/Geometry>
#include <gtest/gtest.h>

#include <algorithm>
#include <tbb/global_control.h>

#include <cmath>

#include "osteon/core/error.h"
#include "osteon/core/io.h"
#include "osteon/sim/analytic_shapes.h"
#include "sampled_meshes.h"
#include "test_paths.h"

namespace osteon::metrics {
namespace {

TEST(MeshDeviation, ConcentricIcospheresDeviateByTheRadiusDifferenceWithinTheChordBound) {
  // a inscribed in the sphere of radius r (a coarse level of detail), b in the sphere of radius
  // r + d (finer). Every point of a mesh inscribed in radius R lies between R (1 - eps) and R
  // (eps its relative chord error), so from any point of a to b, and from any point of b to a,
  // the distance lies in [d - (r + d) eps_b, d + r eps_a]: the ray from the centre through the
  // point crosses the other mesh inside that shell (upper bound), and the other mesh lies
  // entirely inside (or outside) the nearer of the shell's spheres (lower bound).
  const double r = 10, d = 0.5;
  const TriMesh a = sim::make_icosphere(r, 3), b = sim::make_icosphere(r + d, 5);
  const double eps_a = test::inscribed_relative_sagitta(a, r), eps_b = test::inscribed_relative_sagitta(b, r + d);
  const double lo = d - (r + d) * eps_b, hi = d + r * eps_a;
  MeshDeviationOptions o;
  o.sampling.sample_spacing_mm = 0.3;
  o.signed_distance = true;
  const MeshDeviationResult res = mesh_deviation(a, b, o);
  for (const SurfaceDeviation* side : {&res.a_to_b, &res.b_to_a}) {
    ASSERT_GT(side->distance_mm.size(), 1000);
    EXPECT_GE(side->distance_mm.minCoeff(), lo);
    EXPECT_LE(side->distance_mm.maxCoeff(), hi);
    EXPECT_GE(side->statistics.summary.mean, lo);
    EXPECT_LE(side->statistics.summary.mean, hi);
    EXPECT_EQ(side->n_sign_undefined, 0);
  }
  // a lies inside b: its samples are at negative signed distance from b, b's are outside a.
  EXPECT_LE(res.a_to_b.signed_distance_mm.maxCoeff(), -lo);
  EXPECT_GE(res.b_to_a.signed_distance_mm.minCoeff(), lo);
  EXPECT_NEAR(*res.a_to_b.statistics.mean_signed_mm, -res.a_to_b.statistics.summary.mean, 1e-12);
  EXPECT_NEAR(*res.b_to_a.statistics.mean_signed_mm, res.b_to_a.statistics.summary.mean, 1e-12);
  EXPECT_TRUE(res.diagnostics.empty());
  EXPECT_GE(res.hausdorff_mm, lo);
  EXPECT_LE(res.hausdorff_mm, hi);
  EXPECT_GE(res.mean_mm, lo);
  EXPECT_LE(res.mean_mm, hi);
  EXPECT_EQ(res.hausdorff_mm, std::max(res.a_to_b.max_mm, res.b_to_a.max_mm));
  // The coarse mesh's faces sag 16 times deeper inside its sphere than the fine mesh's: that
  // sag adds to d both ways, so both means exceed d.
  EXPECT_GT(res.a_to_b.statistics.summary.mean, d);
  EXPECT_GT(res.b_to_a.statistics.summary.mean, d);
}

TEST(MeshDeviation, InwardOrientedMeshKeepsPositiveOutside) {
  // b with every face flipped encloses the same volume: signs must not change (they are taken
  // relative to the volume), and the flip is reported.
  const TriMesh a = sim::make_icosphere(10, 3);
  const TriMesh b = sim::make_icosphere(10.5, 4);
  TriMesh b_inward = b;
  b_inward.F.col(1).swap(b_inward.F.col(2));
  MeshDeviationOptions o;
  o.sampling.sample_spacing_mm = 0.5;
  o.signed_distance = true;
  const MeshDeviationResult outward = mesh_deviation(a, b, o);
  const MeshDeviationResult inward = mesh_deviation(a, b_inward, o);
  EXPECT_FALSE(outward.a_to_b.target_inward);
  EXPECT_TRUE(inward.a_to_b.target_inward);
  EXPECT_FALSE(inward.b_to_a.target_inward);  // a itself is outward
  ASSERT_EQ(inward.a_to_b.signed_distance_mm.size(), outward.a_to_b.signed_distance_mm.size());
  EXPECT_LT(inward.a_to_b.signed_distance_mm.maxCoeff(), 0);  // a lies inside b
  for (Eigen::Index s = 0; s < outward.a_to_b.signed_distance_mm.size(); ++s) {
    EXPECT_NEAR(inward.a_to_b.signed_distance_mm[s], outward.a_to_b.signed_distance_mm[s], 1e-12) << s;
  }
  const bool reported = std::any_of(inward.diagnostics.begin(), inward.diagnostics.end(),
                                    [](const Diagnostic& d) { return d.code == "deviation.inward_orientation"; });
  EXPECT_TRUE(reported);
  EXPECT_TRUE(outward.diagnostics.empty());
}

TEST(MeshDeviation, IdenticalMeshesGiveZero) {
  const TriMesh bone = read_mesh(test::fixture_path("bones/talus_L_VHF.ply"));
  MeshDeviationOptions o;
  o.sampling.sample_spacing_mm = 1.0;
  const MeshDeviationResult res = mesh_deviation(bone, bone, o);
  // Samples are barycentric combinations of float-born coordinates about 1000 mm from the
  // origin: their distance to their own face is rounding, about 1e-13 mm.
  EXPECT_LE(res.hausdorff_mm, 1e-10);
  EXPECT_LE(res.mean_mm, 1e-10);
  EXPECT_EQ(res.a_to_b.area_mm2, res.b_to_a.area_mm2);
  EXPECT_NEAR(res.a_to_b.area_mm2, 6814, 1);  // fixtures/README.md
}

TEST(MeshDeviation, FlatGridAgainstItsOffsetCopyIsTheOffsetExactly) {
  const TriMesh a = test::make_grid(-20, 30, 100, 140, 25, 20);
  TriMesh b = a;
  const double offset = 0.7;
  b.V.col(2).array() += offset;
  MeshDeviationOptions o;
  o.sampling.sample_spacing_mm = 0.6;
  o.signed_distance = true;  // an open mesh: the sign is undefined, and said so
  const MeshDeviationResult res = mesh_deviation(a, b, o);
  for (const SurfaceDeviation* side : {&res.a_to_b, &res.b_to_a}) {
    EXPECT_NEAR(side->distance_mm.minCoeff(), offset, 1e-12);
    EXPECT_NEAR(side->distance_mm.maxCoeff(), offset, 1e-12);
    EXPECT_NEAR(side->statistics.summary.mean, offset, 1e-12);
    EXPECT_NEAR(side->statistics.summary.p99, offset, 1e-12);
    EXPECT_NEAR(side->statistics.summary.total_weight, 50.0 * 40.0, 1e-9);
    EXPECT_GT(side->n_sign_undefined, 0);
  }
  EXPECT_NEAR(res.hausdorff_mm, offset, 1e-12);
  EXPECT_NEAR(res.mean_mm, offset, 1e-12);
  EXPECT_NEAR(res.rms_mm, offset, 1e-12);
  ASSERT_FALSE(res.diagnostics.empty());
  EXPECT_EQ(res.diagnostics[0].code, "deviation.sign_undefined");
}

TEST(MeshDeviation, HausdorffFindsTheDisplacedVertex) {
  const TriMesh a = test::make_grid(0, 10, 0, 10, 10, 10);
  TriMesh b = a;
  const int k = 5 * 11 + 4;  // an interior vertex
  const double lift = 0.8;
  b.V(k, 2) += lift;
  for (double spacing : {0.3, 5.0}) {  // 5 mm: vertex samples only (one division per face)
    MeshDeviationOptions o;
    o.sampling.sample_spacing_mm = spacing;
    const MeshDeviationResult res = mesh_deviation(a, b, o);
    // The lifted vertex is 0.8 mm from its old place, the closest point of the flat grid.
    EXPECT_NEAR(res.hausdorff_mm, lift, 1e-12) << spacing;
    EXPECT_NEAR(res.b_to_a.max_mm, lift, 1e-12);
    EXPECT_EQ(res.b_to_a.farthest_sample, res.b_to_a.samples.vertex_sample[k]);
    EXPECT_NEAR(res.b_to_a.vertex_distance_mm[k], lift, 1e-12);
    EXPECT_LT(res.a_to_b.max_mm, lift);
    // Only the faces around the vertex deviate.
    for (Eigen::Index f = 0; f < b.n_faces(); ++f) {
      const bool around = b.F(f, 0) == k || b.F(f, 1) == k || b.F(f, 2) == k;
      if (!around) {
        EXPECT_LE(res.b_to_a.face_max_distance_mm[f], 1e-15) << f;
      }
      if (around) {
        EXPECT_GT(res.b_to_a.face_mean_distance_mm[f], 0.1) << f;
      }
    }
  }
}

TEST(MeshDeviation, RigidMotionInvarianceAndThreadCountIndependence) {
  const TriMesh a = sim::make_torus(20, 6, 24, 12), b = sim::make_torus(20, 6, 60, 24);
  MeshDeviationOptions o;
  o.sampling.sample_spacing_mm = 0.5;
  MeshDeviationResult one, two;
  {
    tbb::global_control c(tbb::global_control::max_allowed_parallelism, 1);
    one = mesh_deviation(a, b, o);
  }
  {
    tbb::global_control c(tbb::global_control::max_allowed_parallelism, 2);
    two = mesh_deviation(a, b, o);
  }
  EXPECT_TRUE((one.a_to_b.distance_mm.array() == two.a_to_b.distance_mm.array()).all());
  EXPECT_TRUE((one.b_to_a.distance_mm.array() == two.b_to_a.distance_mm.array()).all());
  EXPECT_EQ(one.hausdorff_mm, two.hausdorff_mm);
  EXPECT_EQ(one.mean_mm, two.mean_mm);
  // Moving both meshes 1000 mm away and turning them changes nothing but rounding.
  const Eigen::Isometry3d T = Eigen::Translation3d(1000, -400, 700) * Eigen::AngleAxisd(0.7, Eigen::Vector3d(1, 2, 3).normalized());
  TriMesh ta = a, tb = b;
  for (TriMesh* m : {&ta, &tb}) {
    for (Eigen::Index v = 0; v < m->n_vertices(); ++v) m->V.row(v) = (T * m->V.row(v).transpose()).transpose();
  }
  const MeshDeviationResult moved = mesh_deviation(ta, tb, o);
  EXPECT_NEAR(moved.hausdorff_mm, one.hausdorff_mm, 1e-9);
  EXPECT_NEAR(moved.mean_mm, one.mean_mm, 1e-9);
  EXPECT_NEAR(moved.a_to_b.statistics.summary.p95, one.a_to_b.statistics.summary.p95, 1e-9);
}

TEST(MeshDeviation, BadInputIsRefused) {
  const TriMesh a = sim::make_icosphere(5, 1);
  TriMesh empty;
  EXPECT_THROW(mesh_deviation(a, empty), InvalidInput);
  EXPECT_THROW(mesh_deviation(empty, a), InvalidInput);
  MeshDeviationOptions o;
  o.sampling.sample_spacing_mm = -2;
  try {
    mesh_deviation(a, a, o);
    ADD_FAILURE() << "accepted a negative spacing";
  } catch (const InvalidInput& e) {
    EXPECT_NE(std::string(e.what()).find("sample_spacing_mm"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace osteon::metrics
