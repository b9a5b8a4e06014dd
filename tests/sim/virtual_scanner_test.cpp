#include "osteon/sim/virtual_scanner.h"

#include <gtest/gtest.h>
#include <tbb/global_control.h>

#include <cmath>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <functional>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "brute_force.h"
#include "osteon/core/atomic_file.h"
#include "osteon/core/error.h"
#include "osteon/core/io.h"
#include "osteon/sim/analytic_shapes.h"
#include "osteon/sim/scan_files.h"
#include "test_paths.h"

namespace osteon::sim {
namespace {

constexpr double kPi = 3.14159265358979323846;

// Small, fast scenes: about 10^5 rays per pass.
ScanSimOptions quick_options() {
  ScanSimOptions o;
  o.seed = 7;
  o.spacing_mm = 1.0;
  return o;
}

Eigen::Vector3d row(const Points3& P, Eigen::Index i) {
  return P.row(i).transpose();
}

// Indices 0, step, 2 step, ... of the points with one label (a deterministic subsample).
std::vector<Eigen::Index> with_label(const ScanPass& pass, ScanLabel label, std::size_t max_count) {
  std::vector<Eigen::Index> all;
  for (std::size_t i = 0; i < pass.truth.label.size(); ++i) {
    if (pass.truth.label[i] == static_cast<std::uint8_t>(label)) all.push_back(static_cast<Eigen::Index>(i));
  }
  if (all.size() <= max_count) return all;
  std::vector<Eigen::Index> some;
  const double step = static_cast<double>(all.size()) / static_cast<double>(max_count);
  for (std::size_t k = 0; k < max_count; ++k) some.push_back(all[static_cast<std::size_t>(k * step)]);
  return some;
}

TriMesh transformed(const TriMesh& mesh, const Eigen::Isometry3d& T) {
  TriMesh out;
  out.F = mesh.F;
  out.V.resize(mesh.V.rows(), 3);
  for (Eigen::Index i = 0; i < mesh.V.rows(); ++i) out.V.row(i) = (T * row(mesh.V, i)).transpose();
  return out;
}

// Every triangle of a pass's scene in the pass frame, as one soup.
TriMesh scene_in_pass_frame(const TriMesh& bone, const ScanPass& pass) {
  std::vector<TriMesh> parts = {transformed(bone, pass.pass_from_mesh), pass.slab_pass};
  for (const Blob& blob : pass.blobs) parts.push_back(blob.mesh_pass);
  TriMesh all;
  Eigen::Index n_v = 0, n_f = 0;
  for (const TriMesh& m : parts) {
    n_v += m.V.rows();
    n_f += m.F.rows();
  }
  all.V.resize(n_v, 3);
  all.F.resize(n_f, 3);
  Eigen::Index v0 = 0, f0 = 0;
  for (const TriMesh& m : parts) {
    all.V.middleRows(v0, m.V.rows()) = m.V;
    all.F.middleRows(f0, m.F.rows()) = m.F.array() + static_cast<std::int32_t>(v0);
    v0 += m.V.rows();
    f0 += m.F.rows();
  }
  return all;
}

// The beam of point i: unit direction from its viewpoint to its noise-free hit.
Eigen::Vector3d beam(const ScanPass& pass, Eigen::Index i) {
  const Eigen::Vector3d eye = row(pass.viewpoints_pass_mm, pass.truth.view[static_cast<std::size_t>(i)]);
  return (row(pass.truth.P_true, i) - eye).normalized();
}

// Checks shared by every scene: geometry of bone, slab and plasticine points, beam offsets,
// and line of sight, each against brute force.
void check_pass_against_brute_force(const TriMesh& bone, const ScanPass& pass, const ScanSimOptions& o,
                                    std::size_t n_occlusion_samples) {
  const double bound_mm = o.noise_truncation_sigmas * o.noise_sigma_mm;
  const auto n = static_cast<std::size_t>(pass.cloud.n_points());
  ASSERT_EQ(pass.truth.label.size(), n);
  ASSERT_EQ(pass.truth.view.size(), n);
  ASSERT_EQ(pass.truth.source_face.size(), n);
  ASSERT_EQ(pass.truth.P_true.rows(), pass.cloud.P.rows());
  ASSERT_EQ(pass.cloud.N.rows(), pass.cloud.P.rows());
  EXPECT_TRUE(pass.cloud.scalars.empty()) << "a scan carries no labels";
  std::int64_t by_label[kScanLabelCount] = {};
  for (std::size_t s = 0; s < n; ++s) {
    const auto i = static_cast<Eigen::Index>(s);
    ++by_label[pass.truth.label[s]];
    // The reported point is the noise-free hit moved along the beam by the recorded offset.
    const Eigen::Vector3d d = beam(pass, i);
    const Eigen::Vector3d expected = row(pass.truth.P_true, i) + pass.truth.beam_offset_mm[i] * d;
    ASSERT_LT((row(pass.cloud.P, i) - expected).norm(), 1e-9) << "point " << s;
    ASSERT_NEAR(pass.cloud.N.row(i).norm(), 1.0, 1e-12);
    // Normals are on the scanner's side: interpolated vertex normals can lean a few degrees
    // past the silhouette, never more (80 degree incidence limit plus the interpolation).
    ASSERT_LT(pass.cloud.N.row(i).dot(d), 0.25) << "point " << s;
    const bool outlier = pass.truth.label[s] == static_cast<std::uint8_t>(ScanLabel::Outlier);
    if (outlier) {
      ASSERT_GE(std::abs(pass.truth.beam_offset_mm[i]), o.outlier_min_offset_mm - bound_mm);
      ASSERT_LE(std::abs(pass.truth.beam_offset_mm[i]), o.outlier_max_offset_mm + bound_mm);
    } else {
      ASSERT_EQ(pass.truth.label[s], pass.truth.surface[s]);
      ASSERT_LE(std::abs(pass.truth.beam_offset_mm[i]), bound_mm);
    }
    ASSERT_EQ(pass.truth.source_face[s] >= 0, pass.truth.surface[s] == 0) << "point " << s;
  }
  for (int l = 0; l < kScanLabelCount; ++l)
    EXPECT_EQ(by_label[l], pass.n_points_by_label[static_cast<std::size_t>(l)]);
  EXPECT_GT(by_label[0], 100) << "bone points";
  EXPECT_GT(by_label[1], 100) << "slab points";
  if (o.n_blobs > 0) {
    EXPECT_GT(by_label[2], 10) << "plasticine points";
  }

  // Bone: in the mesh frame the noise-free hit lies on its source triangle, and the point is
  // within the noise bound (< 5 sigma) of the source mesh (brute force over all triangles).
  for (Eigen::Index i : with_label(pass, ScanLabel::Bone, 400)) {
    const Eigen::Vector3d p_mesh = pass.mesh_from_pass * row(pass.cloud.P, i);
    const Eigen::Vector3d true_mesh = pass.mesh_from_pass * row(pass.truth.P_true, i);
    const int face = pass.truth.source_face[static_cast<std::size_t>(i)];
    ASSERT_LT(test::distance_to_triangle(true_mesh, bone, face), 1e-6) << "point " << i;
    // The reported normal is the outward one (the scan of a closed surface sees its outside).
    const Eigen::Vector3d n_mesh = pass.mesh_from_pass.linear() * pass.cloud.N.row(i).transpose();
    const Eigen::Vector3d a = test::vertex(bone, face, 0), b = test::vertex(bone, face, 1),
                          c = test::vertex(bone, face, 2);
    ASSERT_GT(n_mesh.dot((b - a).cross(c - a).normalized()), 0.5) << "point " << i;
    const double d = test::distance_to_mesh(p_mesh, bone);
    ASSERT_LE(d, bound_mm + 1e-9) << "point " << i;
    ASSERT_LT(d, 5 * o.noise_sigma_mm + 1e-9) << "point " << i;
  }
  // Slab: on the slab plane within the noise (and exactly, for the noise-free hit), normal up.
  for (Eigen::Index i : with_label(pass, ScanLabel::Slab, 1u << 30)) {
    ASSERT_GT(pass.cloud.N.row(i).dot(pass.slab_normal_pass.transpose()), 1 - 1e-12);
    ASSERT_LT(std::abs(pass.slab_normal_pass.dot(row(pass.truth.P_true, i)) - pass.slab_offset_mm), 1e-9);
    ASSERT_LE(std::abs(pass.slab_normal_pass.dot(row(pass.cloud.P, i)) - pass.slab_offset_mm),
              bound_mm + 1e-9);
  }
  // Plasticine: on a blob within the noise.
  for (Eigen::Index i : with_label(pass, ScanLabel::Plasticine, 200)) {
    double d = std::numeric_limits<double>::infinity();
    for (const Blob& blob : pass.blobs)
      d = std::min(d, test::distance_to_mesh(row(pass.cloud.P, i), blob.mesh_pass));
    ASSERT_LE(d, bound_mm + 1e-9) << "point " << i;
  }
  // Line of sight: the segment from the viewpoint to the noise-free hit crosses no triangle of
  // the scene (bone, slab, blobs), for points of every label.
  const TriMesh scene = scene_in_pass_frame(bone, pass);
  const std::size_t step = std::max<std::size_t>(1, n / n_occlusion_samples);
  int checked = 0;
  for (std::size_t s = 0; s < n; s += step) {
    const auto i = static_cast<Eigen::Index>(s);
    const Eigen::Vector3d eye = row(pass.viewpoints_pass_mm, pass.truth.view[s]);
    const Eigen::Vector3d hit = row(pass.truth.P_true, i);
    const double end_margin = 1e-6 / (hit - eye).norm();  // ignore crossings within 1 nm of the hit
    for (Eigen::Index f = 0; f < scene.F.rows(); ++f) {
      ASSERT_FALSE(test::segment_crosses_triangle(eye, hit, test::vertex(scene, f, 0),
                                                  test::vertex(scene, f, 1), test::vertex(scene, f, 2),
                                                  end_margin))
          << "point " << s << " (label " << int(pass.truth.label[s]) << ") is hidden behind scene triangle "
          << f;
    }
    ++checked;
  }
  EXPECT_GT(checked, 10);
}

TEST(VirtualScanner, CapsuleScanMatchesBruteForceTruth) {
  const TriMesh bone = make_capsule(8, 40, 48);
  const ScanSimOptions o = quick_options();
  const ScanSimResult result = simulate_scan(bone, o);
  ASSERT_EQ(result.passes.size(), 2u);
  EXPECT_TRUE(result.diagnostics.empty());
  EXPECT_EQ(result.n_boundary_edges, 0);
  // The long axis of a capsule along z is z (either sign).
  EXPECT_NEAR(std::abs(result.principal_axes_mesh.col(0).z()), 1.0, 1e-9);
  const Capsule capsule(8, 40);
  for (const ScanPass& pass : result.passes) {
    check_pass_against_brute_force(bone, pass, o, 150);
    // Against the analytic surface too: mesh sagitta r (1 - cos(pi/48)) = 0.017 mm plus noise.
    for (Eigen::Index i : with_label(pass, ScanLabel::Bone, 1u << 30)) {
      ASSERT_LT(std::abs(capsule.signed_distance_mm(pass.mesh_from_pass * row(pass.cloud.P, i))),
                0.018 + 4 * o.noise_sigma_mm);
    }
  }
}

TEST(VirtualScanner, TorusIsSeenThroughItsHoleAndOcclusionHolds) {
  const TriMesh bone = make_torus(20, 6, 64, 24);
  ScanSimOptions o = quick_options();
  o.n_passes = 1;
  const ScanSimResult result = simulate_scan(bone, o);
  const ScanPass& pass = result.passes[0];
  check_pass_against_brute_force(bone, pass, o, 200);
  // Slab points seen through the hole: inside the core circle's footprint (in table axes).
  int through_hole = 0;
  const Eigen::Isometry3d table_from_pass = pass.table_from_mesh * pass.mesh_from_pass;
  const Eigen::Vector3d centre_table = pass.table_from_mesh * Eigen::Vector3d::Zero();
  for (Eigen::Index i : with_label(pass, ScanLabel::Slab, 1u << 30)) {
    const Eigen::Vector3d p = table_from_pass * row(pass.cloud.P, i);
    // The torus axis is the third PCA axis here, vertical in the table frame.
    through_hole += std::hypot(p.x() - centre_table.x(), p.y() - centre_table.y()) < 20 - 6 - 1;
  }
  EXPECT_GT(through_hole, 20);
}

TEST(VirtualScanner, SecondPassSeesTheUndersideTheFirstCannot) {
  const TriMesh bone = make_capsule(8, 40, 48);
  const ScanSimResult result = simulate_scan(bone, quick_options());
  ASSERT_EQ(result.passes.size(), 2u);
  const Eigen::Matrix3d R0 = result.passes[0].table_from_mesh.linear();
  // Faces that point at the table in pass 1 (normal within 18 degrees of straight down).
  std::vector<bool> underside(static_cast<std::size_t>(bone.n_faces()));
  for (Eigen::Index f = 0; f < bone.n_faces(); ++f) {
    const Eigen::Vector3d a = test::vertex(bone, f, 0), b = test::vertex(bone, f, 1),
                          c = test::vertex(bone, f, 2);
    underside[static_cast<std::size_t>(f)] = (R0 * (b - a).cross(c - a).normalized()).z() < -0.95;
  }
  auto underside_points = [&](const ScanPass& pass) {
    int count = 0;
    for (std::size_t i = 0; i < pass.truth.source_face.size(); ++i) {
      const int face = pass.truth.source_face[i];
      count += face >= 0 && underside[static_cast<std::size_t>(face)];
    }
    return count;
  };
  EXPECT_EQ(underside_points(result.passes[0]), 0);
  EXPECT_GT(underside_points(result.passes[1]), 200);
  EXPECT_NEAR(result.passes[1].rotation_about_long_axis_rad, kPi, 1e-15);

  // Positive control of the brute-force line-of-sight check used by the other tests: those
  // underside hits, put into pass 1's frame, are hidden from pass 1's zenith viewpoint.
  const ScanPass& first = result.passes[0];
  const ScanPass& second = result.passes[1];
  const TriMesh scene = scene_in_pass_frame(bone, first);
  const Eigen::Vector3d zenith = row(first.viewpoints_pass_mm, first.viewpoints_pass_mm.rows() - 1);
  int tested = 0, hidden = 0;
  for (std::size_t i = 0; i < second.truth.source_face.size() && tested < 50; ++i) {
    const int face = second.truth.source_face[i];
    if (face < 0 || !underside[static_cast<std::size_t>(face)]) continue;
    const Eigen::Vector3d hit =
        first.pass_from_mesh *
        (second.mesh_from_pass * row(second.truth.P_true, static_cast<Eigen::Index>(i)));
    bool crossed = false;
    for (Eigen::Index f = 0; f < scene.F.rows() && !crossed; ++f) {
      crossed =
          test::segment_crosses_triangle(zenith, hit, test::vertex(scene, f, 0), test::vertex(scene, f, 1),
                                         test::vertex(scene, f, 2), 1e-6 / (hit - zenith).norm());
    }
    ++tested;
    hidden += crossed;
  }
  EXPECT_EQ(tested, 50);
  EXPECT_EQ(hidden, tested);
}

TEST(VirtualScanner, OutlierFractionAndNoiseMatchTheModel) {
  const TriMesh bone = make_icosphere(15, 4);
  ScanSimOptions o = quick_options();
  o.outlier_fraction = 0.02;
  o.n_passes = 1;
  const ScanSimResult result = simulate_scan(bone, o);
  const ScanPass& pass = result.passes[0];
  const auto n = static_cast<double>(pass.cloud.n_points());
  ASSERT_GT(n, 20000);
  const double outliers = static_cast<double>(pass.n_points_by_label[3]);
  // Binomial(n, f): 4.5 standard deviations.
  EXPECT_NEAR(outliers, n * o.outlier_fraction,
              4.5 * std::sqrt(n * o.outlier_fraction * (1 - o.outlier_fraction)));
  // Noise of the other points: mean 0, standard deviation sigma * 0.99946 (normal truncated at
  // 4 sigma), each within a few standard errors.
  double sum = 0, sum_sq = 0, toward = 0;
  int m = 0;
  for (std::size_t i = 0; i < pass.truth.label.size(); ++i) {
    const double offset = pass.truth.beam_offset_mm[static_cast<Eigen::Index>(i)];
    if (pass.truth.label[i] == 3) {
      toward += offset < 0;
      continue;
    }
    sum += offset;
    sum_sq += offset * offset;
    ++m;
  }
  const double sigma = o.noise_sigma_mm * 0.99946;
  EXPECT_NEAR(sum / m, 0.0, 4 * sigma / std::sqrt(m));
  EXPECT_NEAR(std::sqrt(sum_sq / m) / sigma, 1.0, 4 / std::sqrt(2.0 * m));
  EXPECT_NEAR(toward / outliers, 0.5, 4.5 * 0.5 / std::sqrt(outliers));

  // The default fraction too.
  o.outlier_fraction = 0.001;
  const ScanSimResult defaults = simulate_scan(bone, o);
  const double n2 = static_cast<double>(defaults.passes[0].cloud.n_points());
  EXPECT_NEAR(static_cast<double>(defaults.passes[0].n_points_by_label[3]), n2 * 0.001,
              4.5 * std::sqrt(n2 * 0.001) + 1);
  // No outliers and no noise: every point is its noise-free hit.
  o.outlier_fraction = 0;
  o.noise_sigma_mm = 0;
  const ScanSimResult exact = simulate_scan(bone, o);
  EXPECT_EQ(exact.passes[0].n_points_by_label[3], 0);
  EXPECT_EQ((exact.passes[0].cloud.P - exact.passes[0].truth.P_true).cwiseAbs().maxCoeff(), 0.0);
}

bool same_bits(const ScanSimResult& a, const ScanSimResult& b) {
  if (a.passes.size() != b.passes.size()) return false;
  auto bytes_equal = [](const auto& x, const auto& y) {
    return x.size() == y.size() &&
           std::memcmp(x.data(), y.data(), sizeof(*x.data()) * static_cast<std::size_t>(x.size())) == 0;
  };
  for (std::size_t k = 0; k < a.passes.size(); ++k) {
    const ScanPass& p = a.passes[k];
    const ScanPass& q = b.passes[k];
    if (!bytes_equal(p.cloud.P, q.cloud.P) || !bytes_equal(p.cloud.N, q.cloud.N) ||
        !bytes_equal(p.truth.P_true, q.truth.P_true) || !bytes_equal(p.truth.label, q.truth.label) ||
        !bytes_equal(p.truth.view, q.truth.view) || !bytes_equal(p.truth.source_face, q.truth.source_face) ||
        !bytes_equal(p.truth.beam_offset_mm, q.truth.beam_offset_mm) ||
        !(p.pass_from_mesh.matrix() == q.pass_from_mesh.matrix())) {
      return false;
    }
  }
  return true;
}

std::vector<std::string> file_bytes(const ScanFiles& files) {
  std::vector<std::string> out;
  for (const std::string& path : files.scan_paths) out.push_back(read_file(path));
  for (const std::string& path : files.truth_paths) out.push_back(read_file(path));
  out.push_back(read_file(files.truth_json_path));
  return out;
}

TEST(VirtualScanner, SameSeedSameBytesDifferentSeedDifferent) {
  const TriMesh bone = make_capsule(8, 30, 32);
  ScanSimOptions o = quick_options();
  o.spacing_mm = 1.5;
  const ScanSimResult a = simulate_scan(bone, o);
  const ScanSimResult b = simulate_scan(bone, o);
  EXPECT_TRUE(same_bits(a, b));
  test::TempDir dir;
  const ScanFiles fa = write_scan_files(dir.file("a"), a, o, {}, {});
  const ScanFiles fb = write_scan_files(dir.file("b"), b, o, {}, {});
  EXPECT_EQ(file_bytes(fa), file_bytes(fb));

  ScanSimOptions other = o;
  other.seed = 8;
  const ScanSimResult c = simulate_scan(bone, other);
  EXPECT_FALSE(same_bits(a, c));
  // Both the noise and the pass frames change with the seed.
  EXPECT_FALSE(a.passes[0].pass_from_mesh.matrix().isApprox(c.passes[0].pass_from_mesh.matrix()));
  EXPECT_NE(a.passes[0].truth.beam_offset_mm[0], c.passes[0].truth.beam_offset_mm[0]);
  const ScanFiles fc = write_scan_files(dir.file("c"), c, other, {}, {});
  EXPECT_NE(file_bytes(fa), file_bytes(fc));
}

TEST(VirtualScanner, ThreadCountDoesNotChangeOneBit) {
  const TriMesh bone = make_icosphere(20, 4);
  ScanSimOptions o = quick_options();
  o.spacing_mm = 0.6;  // many blocks of rays, so that both threads get work
  ScanSimResult one, two;
  {
    tbb::global_control limit(tbb::global_control::max_allowed_parallelism, 1);
    one = simulate_scan(bone, o);
  }
  {
    tbb::global_control limit(tbb::global_control::max_allowed_parallelism, 2);
    two = simulate_scan(bone, o);
  }
  ASSERT_GT(one.passes[0].n_rays, 20 * 4096);
  EXPECT_TRUE(same_bits(one, two));
  EXPECT_EQ(scan_truth_json(one, o, {}, {}), scan_truth_json(two, o, {}, {}));
}

TEST(VirtualScanner, PassFramesAreRigidAndConsistent) {
  const TriMesh bone = make_capsule(8, 40, 32);
  ScanSimOptions o = quick_options();
  o.spacing_mm = 2;
  o.n_passes = 3;
  LandmarkSet marks;
  marks.names = {"top", "side"};
  marks.P.resize(2, 3);
  marks.P << 0, 0, 28, 8, 0, 0;
  const ScanSimResult result = simulate_scan(bone, o, marks);
  ASSERT_EQ(result.passes.size(), 3u);
  for (const ScanPass& pass : result.passes) {
    const Eigen::Matrix3d R = pass.pass_from_mesh.linear();
    EXPECT_LT((R * R.transpose() - Eigen::Matrix3d::Identity()).norm(), 1e-12);
    EXPECT_NEAR(R.determinant(), 1.0, 1e-12);
    EXPECT_TRUE((pass.mesh_from_pass * pass.pass_from_mesh).matrix().isIdentity(1e-12));
    EXPECT_NEAR(pass.rotation_about_long_axis_rad, 2 * kPi * pass.index / 3, 1e-15);
    EXPECT_LE(pass.pass_from_table.translation().cwiseAbs().maxCoeff(), o.max_pass_translation_mm);
    for (Eigen::Index i = 0; i < 2; ++i) {
      EXPECT_LT((row(pass.landmarks_pass_mm, i) - pass.pass_from_mesh * row(marks.P, i)).norm(), 1e-12);
    }
    // In the table frame the bone's lowest point is gap_mm above the slab, and the long axis is x.
    const Eigen::Isometry3d& T = pass.table_from_mesh;
    double z_low = 1e300;
    for (Eigen::Index v = 0; v < bone.V.rows(); ++v) z_low = std::min(z_low, (T * row(bone.V, v)).z());
    EXPECT_NEAR(z_low, o.gap_mm, 1e-12);
    EXPECT_NEAR(std::abs((T.linear() * Eigen::Vector3d::UnitZ()).x()), 1.0, 1e-9);
    // Blobs touch both the slab (bottom below z = 0) and the bone (top inside it).
    const Capsule capsule(8, 40);
    for (const Blob& blob : pass.blobs) {
      EXPECT_LT(blob.centre_table_mm.z() - blob.semi_axes_mm.z(), 0);
      const Eigen::Vector3d top = blob.centre_table_mm + Eigen::Vector3d(0, 0, blob.semi_axes_mm.z());
      EXPECT_LT(capsule.signed_distance_mm(T.inverse() * top), 0);
    }
  }
  // Passes have different random frames.
  EXPECT_GT((result.passes[0].pass_from_table.translation() - result.passes[1].pass_from_table.translation())
                .norm(),
            1);

  ScanSimOptions fixed = o;
  fixed.randomize_pass_frames = false;
  const ScanSimResult table = simulate_scan(bone, fixed);
  EXPECT_TRUE(table.passes[0].pass_from_table.matrix().isIdentity(0));
  EXPECT_TRUE(table.passes[0].slab_normal_pass.isApprox(Eigen::Vector3d::UnitZ()));
  EXPECT_EQ(table.passes[0].slab_offset_mm, 0.0);
}

TEST(VirtualScanner, OpenMeshIsScannedWithADiagnostic) {
  TriMesh bone = make_icosphere(15, 3);
  bone.F.conservativeResize(bone.F.rows() - 3, 3);  // a hole of 3 faces
  ScanSimOptions o = quick_options();
  o.n_passes = 1;
  o.spacing_mm = 1.5;
  const ScanSimResult result = simulate_scan(bone, o);
  EXPECT_GT(result.n_boundary_edges, 0);
  ASSERT_FALSE(result.diagnostics.empty());
  EXPECT_EQ(result.diagnostics[0].code, "sim.open_mesh");
  EXPECT_NE(result.diagnostics[0].message.find(std::to_string(result.n_boundary_edges) + " boundary edges"),
            std::string::npos);
  EXPECT_GT(result.passes[0].n_points_by_label[0], 100);
}

std::string thrown_message(const std::function<void()>& f) {
  try {
    f();
  } catch (const InvalidInput& e) {
    return e.what();
  }
  return "(no InvalidInput thrown)";
}

TEST(VirtualScanner, InvalidOptionsAreRefusedByName) {
  const TriMesh bone = make_icosphere(10, 1);
  struct Case {
    const char* name;
    std::function<void(ScanSimOptions&)> spoil;
  };
  const std::vector<Case> cases = {
      {"spacing_mm", [](ScanSimOptions& o) { o.spacing_mm = -1; }},
      {"spacing_mm", [](ScanSimOptions& o) { o.spacing_mm = std::nan(""); }},
      {"n_passes", [](ScanSimOptions& o) { o.n_passes = 0; }},
      {"noise_sigma_mm", [](ScanSimOptions& o) { o.noise_sigma_mm = -0.1; }},
      {"noise_truncation_sigmas", [](ScanSimOptions& o) { o.noise_truncation_sigmas = 0.5; }},
      {"noise_truncation_sigmas", [](ScanSimOptions& o) { o.noise_truncation_sigmas = std::nan(""); }},
      {"outlier_fraction", [](ScanSimOptions& o) { o.outlier_fraction = 1.5; }},
      {"outlier_min_offset_mm", [](ScanSimOptions& o) { o.outlier_min_offset_mm = 0; }},
      {"outlier_max_offset_mm", [](ScanSimOptions& o) { o.outlier_max_offset_mm = 0.5; }},
      {"max_incidence_rad", [](ScanSimOptions& o) { o.max_incidence_rad = 2; }},
      {"standoff_mm", [](ScanSimOptions& o) { o.standoff_mm = 0; }},
      {"view_elevations_rad", [](ScanSimOptions& o) { o.view_elevations_rad.clear(); }},
      {"view_elevations_rad[1]",
       [](ScanSimOptions& o) {
         o.view_elevations_rad = {0.5, -0.1};
       }},
      {"azimuths_per_elevation", [](ScanSimOptions& o) { o.azimuths_per_elevation = 0; }},
      {"gap_mm", [](ScanSimOptions& o) { o.gap_mm = 0; }},
      {"n_blobs", [](ScanSimOptions& o) { o.n_blobs = 17; }},
      {"blob_radius_mm", [](ScanSimOptions& o) { o.blob_radius_mm = 0; }},
      {"blob_embed_mm", [](ScanSimOptions& o) { o.blob_embed_mm = 4; }},
      {"slab_margin_mm", [](ScanSimOptions& o) { o.slab_margin_mm = -1; }},
      {"max_pass_translation_mm", [](ScanSimOptions& o) { o.max_pass_translation_mm = -1; }},
      {"max_rays_per_pass", [](ScanSimOptions& o) { o.max_rays_per_pass = 0; }},
      {"max_rays_per_pass", [](ScanSimOptions& o) { o.spacing_mm = 1e-4; }},
  };
  for (const Case& c : cases) {
    ScanSimOptions o = quick_options();
    c.spoil(o);
    const std::string message = thrown_message([&] { simulate_scan(bone, o); });
    EXPECT_NE(message.find(std::string("ScanSimOptions::") + c.name), std::string::npos) << message;
  }
  EXPECT_EQ(thrown_message([] { check_options(ScanSimOptions{}); }), "(no InvalidInput thrown)");
  TriMesh empty;
  EXPECT_NE(thrown_message([&] { simulate_scan(empty, quick_options()); }).find("no faces"),
            std::string::npos);
  TriMesh bad = bone;
  bad.V(0, 0) = std::nan("");
  EXPECT_NE(thrown_message([&] { simulate_scan(bad, quick_options()); }).find("not finite"),
            std::string::npos);
  LandmarkSet marks;
  marks.names = {"a", "b"};
  marks.P = Points3::Zero(1, 3);
  EXPECT_NE(thrown_message([&] { simulate_scan(bone, quick_options(), marks); }).find("landmarks"),
            std::string::npos);
}

TEST(ScanFiles, LandmarkCsvParsesAndRejectsBadLines) {
  const LandmarkSet ok = parse_landmarks_csv(
      "name,x,y,z\n# a comment\n\nnasion, 1.5, -2, 3e1\n\"tip, distal\",0,0,+4\n\"say \"\"hi\"\"\",1,2,3\n",
      "m.csv", 10);
  ASSERT_EQ(ok.names.size(), 3u);
  EXPECT_EQ(ok.names[0], "nasion");
  EXPECT_EQ(ok.names[1], "tip, distal");
  EXPECT_EQ(ok.names[2], "say \"hi\"");
  EXPECT_TRUE(ok.P.row(0).isApprox(Eigen::RowVector3d(15, -20, 300)));
  EXPECT_TRUE(ok.P.row(1).isApprox(Eigen::RowVector3d(0, 0, 40)));
  auto error_of = [](const std::string& text) -> std::string {
    try {
      parse_landmarks_csv(text, "m.csv");
    } catch (const FileError& e) {
      return e.what();
    }
    return "(no FileError thrown)";
  };
  EXPECT_NE(error_of("name,x,y,z\na,1,2\n").find("line 2"), std::string::npos);
  EXPECT_NE(error_of("name,x,y,z\na,1,2,3\nb,1,nan,3\n").find("line 3"), std::string::npos);
  EXPECT_NE(error_of("name,x,y,z\na,1,2,3\na,1,2,3\n").find("twice"), std::string::npos);
  EXPECT_NE(error_of("name,x,y,z\n,1,2,3\n").find("empty"), std::string::npos);
  EXPECT_NE(error_of("name,x,y,z\na,1,2,3x\n").find("'3x'"), std::string::npos);
  EXPECT_NE(error_of("name,x,y,z\n").find("no landmark"), std::string::npos);
  EXPECT_NE(error_of("name,x,y\n").find("header"), std::string::npos);
  EXPECT_NE(error_of("name,x,y,z\n\"a,1,2,3\n").find("quoted"), std::string::npos);
}

TEST(ScanFiles, TruthJsonRecordsPosesLabelsAndLandmarks) {
  const TriMesh bone = make_capsule(8, 30, 32);
  ScanSimOptions o = quick_options();
  o.spacing_mm = 2;
  LandmarkSet marks;
  marks.names = {"apex"};
  marks.P = Points3(1, 3);
  marks.P << 0, 0, 23;
  const ScanSimResult result = simulate_scan(bone, o, marks);
  ScanFilesOptions files;
  files.input_mesh_path = "capsule.ply";
  const std::string text = scan_truth_json(result, o, marks, files);
  const nlohmann::json j = nlohmann::json::parse(text);
  EXPECT_EQ(text.rfind("{\n  \"schema\": \"osteon.scan_sim.truth/1\"", 0), 0u);
  EXPECT_EQ(j["seed"], 7);
  EXPECT_EQ(j["options"]["spacing_mm"], 2.0);
  ASSERT_EQ(j["passes"].size(), 2u);
  for (std::size_t k = 0; k < 2; ++k) {
    const auto& p = j["passes"][k];
    const ScanPass& pass = result.passes[k];
    EXPECT_EQ(p["scan_file"], "pass" + std::to_string(k + 1) + ".ply");
    EXPECT_EQ(p["points"], pass.cloud.n_points());
    EXPECT_EQ(p["points_by_label"]["bone"], pass.n_points_by_label[0]);
    EXPECT_EQ(p["points_by_label"]["outlier"], pass.n_points_by_label[3]);
    for (int r = 0; r < 4; ++r) {
      for (int c = 0; c < 4; ++c) {
        EXPECT_EQ(p["mesh_from_pass"][r][c].get<double>(), pass.mesh_from_pass.matrix()(r, c));
        EXPECT_EQ(p["pass_from_mesh"][r][c].get<double>(), pass.pass_from_mesh.matrix()(r, c));
      }
    }
    EXPECT_EQ(p["slab_plane"]["offset_mm"].get<double>(), pass.slab_offset_mm);
    EXPECT_EQ(p["landmarks"][0]["name"], "apex");
    EXPECT_EQ(p["landmarks"][0]["position_mm"][2].get<double>(), pass.landmarks_pass_mm(0, 2));
    // first_pass_from_pass maps this pass's points onto pass 1's frame.
    Eigen::Matrix4d M;
    for (int r = 0; r < 4; ++r)
      for (int c = 0; c < 4; ++c) M(r, c) = p["first_pass_from_pass"][r][c].get<double>();
    const Eigen::Matrix4d expected = (result.passes[0].pass_from_mesh * pass.mesh_from_pass).matrix();
    EXPECT_LT((M - expected).norm(), 1e-12);
  }
}

TEST(ScanFiles, WrittenScansReadBackAndInputsAreProtected) {
  const TriMesh bone = make_capsule(8, 30, 32);
  ScanSimOptions o = quick_options();
  o.spacing_mm = 2;
  const ScanSimResult result = simulate_scan(bone, o);
  test::TempDir dir;
  const ScanFiles files = write_scan_files(dir.file("out"), result, o, {}, {});
  ASSERT_EQ(files.scan_paths.size(), 2u);
  const PointCloud back = read_point_cloud(files.scan_paths[1]);
  EXPECT_EQ(back.n_points(), result.passes[1].cloud.n_points());
  EXPECT_TRUE(back.has_normals());
  EXPECT_TRUE(back.scalars.empty()) << "labels must stay out of the scan file";
  EXPECT_EQ((back.P - result.passes[1].cloud.P).cwiseAbs().maxCoeff(), 0.0);
  const PointCloud truth = read_point_cloud(files.truth_paths[1]);
  ASSERT_NE(find_scalar(truth.scalars, "label"), nullptr);
  ASSERT_NE(find_scalar(truth.scalars, "source_face"), nullptr);
  EXPECT_EQ(find_scalar(truth.scalars, "label")->values[0], result.passes[1].truth.label[0]);
  EXPECT_EQ((truth.P - result.passes[1].truth.P_true).cwiseAbs().maxCoeff(), 0.0);

  // An output that would replace the input is refused before anything is written.
  const std::string input = dir.file("out2/pass1.ply");
  std::filesystem::create_directories(dir.file("out2"));
  test::write_text(input, "not really a mesh");
  ScanFilesOptions protect;
  protect.input_mesh_path = input;
  EXPECT_THROW(write_scan_files(dir.file("out2"), result, o, {}, protect), InvalidInput);
  EXPECT_EQ(read_file(input), "not really a mesh");
  EXPECT_FALSE(std::filesystem::exists(dir.file("out2/truth.json")));
}

// The real bone of the fixtures: a closed VHF talus (11074 triangles, mm).
std::string talus_path() {
  for (const std::string& path : {test::fixture_path("bones/talus_L_VHF.ply"),
                                  std::string(OSTEON_SHARED_DATA_DIR) + "/bones/talus_L_VHF.ply"}) {
    if (std::filesystem::exists(path)) return path;
  }
  return {};
}

TEST(VirtualScanner, RealTalusScanMatchesBruteForceTruth) {
  const std::string path = talus_path();
  if (path.empty())
    GTEST_SKIP() << "talus_L_VHF.ply is in neither fixtures/bones/ nor ../shared/data/bones/: skipped";
  const TriMesh bone = read_mesh(path);
  ScanSimOptions o = quick_options();
  o.spacing_mm = 1.2;
  const ScanSimResult result = simulate_scan(bone, o);
  EXPECT_EQ(result.n_boundary_edges, 0);
  ASSERT_EQ(result.passes.size(), 2u);
  for (const ScanPass& pass : result.passes) check_pass_against_brute_force(bone, pass, o, 40);
  // Each pass misses surface the other sees: together they cover more triangles than either.
  std::vector<int> seen(static_cast<std::size_t>(bone.n_faces()), 0);
  for (int k = 0; k < 2; ++k) {
    for (int face : result.passes[static_cast<std::size_t>(k)].truth.source_face) {
      if (face >= 0) seen[static_cast<std::size_t>(face)] |= 1 << k;
    }
  }
  int only_second = 0, only_first = 0;
  for (int s : seen) {
    only_first += s == 1;
    only_second += s == 2;
  }
  EXPECT_GT(only_second, bone.n_faces() / 20);
  EXPECT_GT(only_first, bone.n_faces() / 20);
}

TEST(ScanSimCli, WritesPassesAndTruthAndRefusesToOverwriteTheInput) {
  test::TempDir dir;
  const std::string mesh = dir.file("capsule.ply");
  write_mesh(mesh, make_capsule(8, 30, 32));
  test::write_text(dir.file("marks.csv"), "name,x,y,z\napex,0,0,23\n");
  const std::string cli = OSTEON_CLI_PATH;
  const std::string out = dir.file("scan");
  const std::string command = "'" + cli + "' scan-sim '" + mesh + "' --out '" + out +
                              "' --seed 3 --spacing-mm 2 --landmarks '" + dir.file("marks.csv") + "' > '" +
                              dir.file("stdout.txt") + "' 2>&1";
  ASSERT_EQ(std::system(command.c_str()), 0) << read_file(dir.file("stdout.txt"));
  const nlohmann::json j = nlohmann::json::parse(read_file(out + "/truth.json"));
  EXPECT_EQ(j["schema"], "osteon.scan_sim.truth/1");
  EXPECT_EQ(j["seed"], 3);
  EXPECT_EQ(j["passes"][1]["landmarks"][0]["name"], "apex");
  EXPECT_EQ(read_point_cloud(out + "/pass2.ply").n_points(), j["passes"][1]["points"].get<std::int64_t>());
  EXPECT_TRUE(std::filesystem::exists(out + "/pass1_truth.ply"));
  const std::string summary = read_file(dir.file("stdout.txt"));
  EXPECT_NE(summary.find("pass1.ply"), std::string::npos) << summary;
  EXPECT_NE(summary.find("bone"), std::string::npos) << summary;

  // The input named like an output, in the output folder: refused, input unchanged.
  const std::string victim = out + "/pass1.ply";
  const std::string before = read_file(victim);
  const std::string again = "'" + cli + "' scan-sim '" + victim + "' --out '" + out + "' --spacing-mm 2 > '" +
                            dir.file("stdout2.txt") + "' 2>&1";
  const int status = std::system(again.c_str());
  EXPECT_NE(status, 0);
  EXPECT_NE(read_file(dir.file("stdout2.txt")).find("overwrite"), std::string::npos)
      << read_file(dir.file("stdout2.txt"));
  EXPECT_EQ(read_file(victim), before);
}

}  // namespace
}  // namespace osteon::sim
