#include "osteon/metrics/mass_properties.h"

#include "measure_support.h"
#include "test_paths.h"

#include "osteon/core/error.h"
#include "osteon/core/io.h"
#include "osteon/sim/analytic_shapes.h"

#include <gtest/gtest.h>

#include <cmath>
#include <numeric>
#include <limits>
#include <string>
#include <vector>

namespace osteon::metrics {
namespace {

using test::relative_error;
constexpr double kPi = 3.14159265358979323846;

bool has_code(const Diagnostics& diagnostics, const std::string& code) {
  for (const Diagnostic& d : diagnostics) {
    if (d.code == code) return true;
  }
  return false;
}

const VolumeProperties& defined(const MassProperties& m) {
  EXPECT_EQ(m.status, VolumeStatus::Defined) << m.reason;
  if (!m.volume) throw std::runtime_error("volume undefined: " + m.reason);
  return *m.volume;
}

// A box has no discretisation error: area, volume, centroid and inertia are exact to rounding,
// also 500 mm from the origin.
TEST(MassProperties, BoxIsExact) {
  const double a = 4, b = 3, c = 2;
  const Eigen::Vector3d centre(500, -400, 300);
  const MassProperties m = mass_properties(test::make_box(a, b, c, centre));
  EXPECT_NEAR(m.area_mm2, 2 * (a * b + b * c + c * a), 1e-12);
  const VolumeProperties& v = defined(m);
  const double volume = a * b * c;
  EXPECT_NEAR(v.volume_mm3, volume, 1e-12);
  EXPECT_NEAR(*m.signed_volume_mm3, volume, 1e-12);
  EXPECT_LT((v.centroid_mm - centre).norm(), 1e-12);
  const Eigen::Vector3d diagonal(volume * (b * b + c * c) / 12, volume * (a * a + c * c) / 12,
                                 volume * (a * a + b * b) / 12);
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) EXPECT_NEAR(v.inertia_mm5(i, j), i == j ? diagonal[i] : 0.0, 1e-11) << i << j;
  }
  // Ascending moments: the long x axis first; symmetric box, so the fallback sign rule gives +x, +y, +z.
  EXPECT_NEAR(v.principal_moments_mm5[0], diagonal[0], 1e-11);
  EXPECT_NEAR(v.principal_moments_mm5[1], diagonal[1], 1e-11);
  EXPECT_NEAR(v.principal_moments_mm5[2], diagonal[2], 1e-11);
  EXPECT_LT((v.principal_axes - Eigen::Matrix3d::Identity()).norm(), 1e-12);
  for (int k = 0; k < 3; ++k) EXPECT_FALSE(v.axis_sign_from_skewness[static_cast<std::size_t>(k)]) << k;
  EXPECT_TRUE(m.diagnostics.empty());
}

// Inscribed polyhedra (vertices on a convex surface) under-estimate area and volume by O(h^2):
// the error keeps its sign and shrinks by about 4 per halving of h (STYLE.md B9).
void expect_quadratic_convergence_from_below(const std::string& what, const std::vector<double>& error) {
  for (std::size_t i = 0; i < error.size(); ++i) EXPECT_GT(error[i], 0) << what << " step " << i;
  for (std::size_t i = 0; i + 1 < error.size(); ++i) {
    const double ratio = error[i] / error[i + 1];
    EXPECT_GE(ratio, 3.5) << what << " step " << i;
    EXPECT_LE(ratio, 4.5) << what << " step " << i;
  }
}

TEST(MassProperties, IcosphereConvergesQuadraticallyIncludingInertia) {
  const double r = 10;
  const sim::Sphere sphere(r);
  const double inertia = 8.0 / 15.0 * kPi * std::pow(r, 5);  // (2/5) m r^2 with m = 4/3 pi r^3
  std::vector<double> area, volume, moment;
  for (int level = 2; level <= 6; ++level) {
    const MassProperties m = mass_properties(sim::make_icosphere(r, level));
    const VolumeProperties& v = defined(m);
    area.push_back(sphere.area_mm2() - m.area_mm2);
    volume.push_back(sphere.volume_mm3() - v.volume_mm3);
    moment.push_back(inertia - v.principal_moments_mm5.mean());
    EXPECT_LT(v.centroid_mm.norm(), 1e-12 * r) << level;
    // Isotropic to O(h^2): the spread of the moments is far below their error.
    EXPECT_LT(v.principal_moments_mm5[2] - v.principal_moments_mm5[0], 0.05 * moment.back()) << level;
  }
  expect_quadratic_convergence_from_below("area", area);
  expect_quadratic_convergence_from_below("volume", volume);
  expect_quadratic_convergence_from_below("inertia", moment);
}

TEST(MassProperties, EllipsoidVolumeAndInertiaConverge) {
  const double a = 30, b = 12, c = 5;
  const double mass = 4.0 / 3.0 * kPi * a * b * c;
  const Eigen::Vector3d truth(mass * (b * b + c * c) / 5, mass * (a * a + c * c) / 5, mass * (a * a + b * b) / 5);
  std::vector<double> volume, moment[3];
  for (int level = 2; level <= 6; ++level) {
    const VolumeProperties v = defined(mass_properties(sim::make_ellipsoid(a, b, c, level)));
    volume.push_back(mass - v.volume_mm3);
    for (int k = 0; k < 3; ++k) moment[k].push_back(truth[k] - v.principal_moments_mm5[k]);
    // Ascending moments: the principal axes are x, y, z (the signs are the fallback rule's).
    EXPECT_LT((v.principal_axes.cwiseAbs() - Eigen::Matrix3d::Identity()).norm(), 1e-9) << level;
  }
  expect_quadratic_convergence_from_below("volume", volume);
  for (int k = 0; k < 3; ++k) expect_quadratic_convergence_from_below("moment " + std::to_string(k), moment[k]);
}

TEST(MassProperties, CapsuleAndTorusConvergeQuadratically) {
  {
    const sim::Capsule capsule(6, 25);
    std::vector<double> area, volume;
    for (int n = 16; n <= 256; n *= 2) {
      const MassProperties m = mass_properties(sim::make_capsule(6, 25, n));
      area.push_back(capsule.area_mm2() - m.area_mm2);
      volume.push_back(capsule.volume_mm3() - defined(m).volume_mm3);
    }
    expect_quadratic_convergence_from_below("capsule area", area);
    expect_quadratic_convergence_from_below("capsule volume", volume);
  }
  {
    // The grid torus is a polyhedron of revolution of an inscribed polygon, swept over n
    // inscribed sectors: both its area and volume fall short of the torus's.
    const sim::Torus torus(20, 7);
    std::vector<double> area, volume;
    for (int n = 12; n <= 192; n *= 2) {
      const MassProperties m = mass_properties(sim::make_torus(20, 7, 2 * n, n));
      area.push_back(torus.area_mm2() - m.area_mm2);
      volume.push_back(torus.volume_mm3() - defined(m).volume_mm3);
      EXPECT_EQ(m.topology.genus, 1);
    }
    expect_quadratic_convergence_from_below("torus area", area);
    expect_quadratic_convergence_from_below("torus volume", volume);
  }
}

// The recentring makes the result independent of where the bone sits: a rigid motion with a
// 1000 mm translation leaves area, volume and moments unchanged to 1e-9 (relative) and moves
// centroid and axes with the body, signs included.
TEST(MassProperties, InvariantUnderRigidMotionFarFromTheOrigin) {
  const TriMesh tibia = read_mesh(test::fixture_path("bones/tibia_L_VHF.ply"));
  const Eigen::Matrix3d R = test::generic_rotation();
  const Eigen::Vector3d t(1000, -700, 1200);
  const MassProperties m0 = mass_properties(tibia);
  const MassProperties m1 = mass_properties(test::transformed(tibia, R, t));
  const VolumeProperties& v0 = defined(m0);
  const VolumeProperties& v1 = defined(m1);
  EXPECT_LT(relative_error(m1.area_mm2, m0.area_mm2), 1e-9);
  EXPECT_LT(relative_error(v1.volume_mm3, v0.volume_mm3), 1e-9);
  EXPECT_LT((v1.centroid_mm - (R * v0.centroid_mm + t)).norm(), 1e-9 * 335);
  const Eigen::Matrix3d rotated_inertia = R * v0.inertia_mm5 * R.transpose();
  EXPECT_LT((v1.inertia_mm5 - rotated_inertia).norm(), 1e-9 * v0.inertia_mm5.norm());
  for (int k = 0; k < 3; ++k) {
    EXPECT_LT(relative_error(v1.principal_moments_mm5[k], v0.principal_moments_mm5[k]), 1e-9) << k;
    // A bone is skewed along each axis, so every sign comes from the third moment, not the fallback.
    EXPECT_TRUE(v0.axis_sign_from_skewness[static_cast<std::size_t>(k)]) << k;
    EXPECT_LT((v1.principal_axes.col(k) - R * v0.principal_axes.col(k)).norm(), 1e-7) << k;
  }
  EXPECT_NEAR(v0.principal_axes.determinant(), 1.0, 1e-12);
  EXPECT_GT(v0.axis_skewness[0], 0);
  EXPECT_GT(v0.axis_skewness[1], 0);
  // The long axis of a tibia is its first principal axis: the body-frame z (superior-inferior).
  EXPECT_GT(std::abs(v0.principal_axes(2, 0)), 0.95);

  // A sphere moved 1000 mm away keeps its volume to 1e-9 too (the origin-based sum would lose
  // about six digits here).
  const TriMesh sphere = sim::make_icosphere(10, 5);
  const double far = defined(mass_properties(test::transformed(sphere, R, Eigen::Vector3d(1000, 1000, -1000)))).volume_mm3;
  EXPECT_LT(relative_error(far, defined(mass_properties(sphere)).volume_mm3), 1e-9);
}

TEST(MassProperties, ScalingLaws) {
  const TriMesh mesh = sim::make_ellipsoid(9, 7, 4, 3);
  const double s = 2.5;
  const MassProperties m0 = mass_properties(mesh);
  const MassProperties m1 = mass_properties(test::scaled(mesh, s));
  EXPECT_LT(relative_error(m1.area_mm2, s * s * m0.area_mm2), 1e-12);
  EXPECT_LT(relative_error(defined(m1).volume_mm3, std::pow(s, 3) * defined(m0).volume_mm3), 1e-12);
  EXPECT_LT((defined(m1).inertia_mm5 - std::pow(s, 5) * defined(m0).inertia_mm5).norm(),
            1e-12 * std::pow(s, 5) * defined(m0).inertia_mm5.norm());
}

TEST(MassProperties, PermutingFacesAndVerticesChangesNothing) {
  const TriMesh mesh = sim::make_capsule(5, 12, 24);
  TriMesh permuted = mesh;
  const Eigen::Index n_v = mesh.V.rows(), n_f = mesh.F.rows();
  std::vector<std::int32_t> new_index(static_cast<std::size_t>(n_v));
  for (Eigen::Index i = 0; i < n_v; ++i) new_index[static_cast<std::size_t>(i)] = static_cast<std::int32_t>((i * 7919) % n_v);
  ASSERT_EQ(std::gcd(static_cast<long>(7919), static_cast<long>(n_v)), 1);
  for (Eigen::Index i = 0; i < n_v; ++i) permuted.V.row(new_index[static_cast<std::size_t>(i)]) = mesh.V.row(i);
  for (Eigen::Index f = 0; f < n_f; ++f) {
    const Eigen::Index g = n_f - 1 - f;  // reversed face order, each face rotated by one corner
    for (int k = 0; k < 3; ++k) permuted.F(g, k) = new_index[static_cast<std::size_t>(mesh.F(f, (k + 1) % 3))];
  }
  const VolumeProperties a = defined(mass_properties(mesh)), b = defined(mass_properties(permuted));
  EXPECT_LT(relative_error(b.volume_mm3, a.volume_mm3), 1e-13);
  EXPECT_LT((b.inertia_mm5 - a.inertia_mm5).norm(), 1e-12 * a.inertia_mm5.norm());
  EXPECT_LT((b.principal_axes - a.principal_axes).norm(), 1e-9);
}

// Flipping every face negates the signed volume; an inward mesh is reported, not silently
// measured as its mirror: the volume is refused with a reason saying how to fix the file.
TEST(MassProperties, FlippedFacesNegateSignedVolumeAndAreRefused) {
  const TriMesh mesh = sim::make_icosphere(10, 3);
  const MassProperties outward = mass_properties(mesh);
  const MassProperties inward = mass_properties(test::flipped(mesh));
  ASSERT_TRUE(inward.signed_volume_mm3.has_value());
  EXPECT_NEAR(*inward.signed_volume_mm3, -*outward.signed_volume_mm3, 1e-12 * *outward.signed_volume_mm3);
  EXPECT_EQ(inward.status, VolumeStatus::InwardOrientation);
  EXPECT_FALSE(inward.volume.has_value());
  EXPECT_NE(inward.reason.find("volume undefined: faces are oriented inward (signed volume -"), std::string::npos)
      << inward.reason;
  EXPECT_TRUE(has_code(inward.diagnostics, "volume.inward"));
  EXPECT_DOUBLE_EQ(inward.area_mm2, outward.area_mm2);
}

TEST(MassProperties, OpenMeshIsRefusedNamingLoopsAndEdges) {
  const TriMesh sphere = sim::make_icosphere(10, 3);
  // Three faces far apart: three triangular holes, 9 boundary edges.
  const MassProperties m = mass_properties(test::without_faces(sphere, {0, 400, 1000}));
  EXPECT_EQ(m.status, VolumeStatus::Open);
  EXPECT_FALSE(m.volume.has_value());
  EXPECT_FALSE(m.signed_volume_mm3.has_value());
  EXPECT_EQ(m.reason, "volume undefined: mesh is not closed (3 boundary loops, 9 boundary edges)");
  EXPECT_TRUE(has_code(m.diagnostics, "volume.open"));
  EXPECT_GT(m.area_mm2, 0);  // area is defined for any mesh
  const MassProperties one = mass_properties(test::without_faces(sphere, {5}));
  EXPECT_EQ(one.reason, "volume undefined: mesh is not closed (1 boundary loop, 3 boundary edges)");
}

TEST(MassProperties, InconsistentOrientationAndEmptyAreRefused) {
  TriMesh mesh = sim::make_icosphere(10, 2);
  std::swap(mesh.F(17, 1), mesh.F(17, 2));
  const MassProperties m = mass_properties(mesh);
  EXPECT_EQ(m.status, VolumeStatus::InconsistentOrientation);
  EXPECT_EQ(m.reason,
            "volume undefined: faces are not consistently oriented (3 edges are walked in the same direction by "
            "both adjacent faces)");
  EXPECT_FALSE(m.signed_volume_mm3.has_value());

  const MassProperties empty = mass_properties(TriMesh{});
  EXPECT_EQ(empty.status, VolumeStatus::Empty);
  EXPECT_EQ(empty.area_mm2, 0);
  EXPECT_TRUE(has_code(empty.diagnostics, "volume.empty"));
}

TEST(MassProperties, NestedInwardShellIsACavityAndIsDiagnosed) {
  const TriMesh outer = sim::make_icosphere(10, 4), inner = test::flipped(sim::make_icosphere(4, 4));
  const MassProperties shell = mass_properties(test::merged(outer, inner));
  const double expected = defined(mass_properties(outer)).volume_mm3 - defined(mass_properties(sim::make_icosphere(4, 4))).volume_mm3;
  EXPECT_LT(relative_error(defined(shell).volume_mm3, expected), 1e-12);
  EXPECT_TRUE(has_code(shell.diagnostics, "volume.negative_component"));
}

TEST(MassProperties, DegenerateFacesAddNothingAndAreReported) {
  TriMesh mesh = sim::make_icosphere(10, 2);
  const double reference = defined(mass_properties(mesh)).volume_mm3;
  mesh.F.conservativeResize(mesh.F.rows() + 1, 3);
  mesh.F.row(mesh.F.rows() - 1) << 3, 3, 7;
  const MassProperties m = mass_properties(mesh);
  EXPECT_NEAR(defined(m).volume_mm3, reference, 1e-12 * reference);
  EXPECT_TRUE(has_code(m.diagnostics, "mesh.degenerate_faces"));
}

TEST(MassProperties, BadInputThrowsNamingTheMesh) {
  TriMesh mesh = test::make_box(1, 1, 1);
  mesh.V(2, 1) = std::numeric_limits<double>::quiet_NaN();
  MassPropertiesOptions options;
  options.name = "box.ply";
  try {
    mass_properties(mesh, options);
    FAIL() << "no exception";
  } catch (const InvalidInput& e) {
    EXPECT_NE(std::string(e.what()).find("metrics::mass_properties: mesh 'box.ply'"), std::string::npos) << e.what();
  }
  mesh = test::make_box(1, 1, 1);
  mesh.F(0, 0) = 8;
  EXPECT_THROW(mass_properties(mesh), InvalidInput);
  EXPECT_THROW(surface_area_mm2(mesh), InvalidInput);
}

// Area and volume of the bundled bones equal the independent values in fixtures/README.md
// (computed by the team's own script from the same files) to the printed precision.
TEST(MassProperties, BundledBonesMatchTheirRecordedAreaAndVolume) {
  struct Bone {
    const char* file;
    double area_mm2, volume_mm3;
  };
  for (const Bone& bone : {Bone{"tibia_L_VHF.ply", 36801, 258674}, Bone{"fibula_L_VHF.ply", 11710, 31695},
                           Bone{"talus_L_VHF.ply", 6814, 37585}, Bone{"patella_L_VHF.ply", 4049, 19595}}) {
    const MassProperties m = mass_properties(read_mesh(test::fixture_path(std::string("bones/") + bone.file)));
    EXPECT_EQ(std::round(m.area_mm2), bone.area_mm2) << bone.file << " " << m.area_mm2;
    EXPECT_EQ(std::round(defined(m).volume_mm3), bone.volume_mm3) << bone.file << " " << defined(m).volume_mm3;
    EXPECT_TRUE(m.diagnostics.empty()) << bone.file << ": " << m.diagnostics.front().message;
  }
}

TEST(MassProperties, SharedBonesMatchSourcesMd) {
  struct Bone {
    const char* file;
    double area_mm2, volume_mm3;
  };
  int checked = 0;
  for (const Bone& bone : {Bone{"humerus_L_athens.ply", 30686, 176080}, Bone{"tibia_L_athens.ply", 45519, 324042},
                           Bone{"ulna_L_athens.ply", 14343, 48670}, Bone{"sacrum_VHF.ply", 31505, 213372},
                           Bone{"femur_R_opensim.ply", 52399, 348625},
                           Bone{"phalanges_foot_L_VHF.ply", 21582, 74032}}) {
    const std::string path = test::shared_data_path(std::string("bones/") + bone.file);
    if (path.empty()) continue;
    const MassProperties m = mass_properties(read_mesh(path));
    EXPECT_EQ(std::round(m.area_mm2), bone.area_mm2) << bone.file << " " << m.area_mm2;
    EXPECT_EQ(std::round(defined(m).volume_mm3), bone.volume_mm3) << bone.file << " " << defined(m).volume_mm3;
    ++checked;
    if (std::string(bone.file) == "phalanges_foot_L_VHF.ply") {
      // Four 2-face components made of back-to-back copies of one triangle (SOURCES.md).
      EXPECT_TRUE(has_code(m.diagnostics, "volume.empty_component"));
      EXPECT_TRUE(has_code(m.diagnostics, "mesh.duplicate_faces"));
    }
  }
  if (checked == 0) GTEST_SKIP() << "../shared/data/bones not found beside the project: skipped";
}

// SOURCES.md: the Athens femur is closed except for two back-to-back duplicated triangles
// hanging on the surface, which make 2 non-manifold edges: refused, with the area still given.
TEST(MassProperties, AthensFemurWithNonManifoldEdgesIsRefused) {
  OSTEON_REQUIRE_SHARED_DATA(path, "bones/femur_L_athens.ply");
  const MassProperties m = mass_properties(read_mesh(path));
  EXPECT_EQ(m.status, VolumeStatus::NonManifold);
  EXPECT_FALSE(m.volume.has_value());
  EXPECT_EQ(m.reason,
            "volume undefined: mesh has 2 non-manifold edges (shared by 3 or more faces); it also has 2 duplicate "
            "faces");
  EXPECT_TRUE(has_code(m.diagnostics, "volume.non_manifold"));
  EXPECT_EQ(std::round(m.area_mm2), 64188);
}

}  // namespace
}  // namespace osteon::metrics
