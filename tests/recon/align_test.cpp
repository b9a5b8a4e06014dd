#include "osteon/recon/align.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <functional>
#include <string>

#include "osteon/core/error.h"
#include "osteon/core/io.h"
#include "osteon/core/rng.h"
#include "osteon/sim/virtual_scanner.h"
#include "pose_error.h"
#include "test_paths.h"

namespace osteon::recon {
namespace {

using test::rotation_error_deg;

double translation_error_mm(const Eigen::Isometry3d& a, const Eigen::Isometry3d& b) {
  return (a.translation() - b.translation()).norm();
}

// A uniform random rotation (unit quaternion from 4 normals) and a translation in [-300, 300]^3.
Eigen::Isometry3d random_pose(Rng& rng) {
  Eigen::Quaterniond q(rng.normal(), rng.normal(), rng.normal(), rng.normal());
  q.normalize();
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = q.toRotationMatrix();
  T.translation() = Eigen::Vector3d(rng.uniform(-300, 300), rng.uniform(-300, 300), rng.uniform(-300, 300));
  return T;
}

// Landmark CSV text as a user (or truth.json) would give it, in full double precision.
std::string csv_of(const std::vector<std::string>& names, const Points3& P) {
  std::string text = "name,x,y,z\n";
  char line[256];
  for (std::size_t i = 0; i < names.size(); ++i) {
    const Eigen::Index r = static_cast<Eigen::Index>(i);
    std::snprintf(line, sizeof line, "%s,%.17g,%.17g,%.17g\n", names[i].c_str(), P(r, 0), P(r, 1), P(r, 2));
    text += line;
  }
  return text;
}

// Four landmarks on the tibia (extreme vertices along the axes: far apart, not collinear),
// carried by the virtual scanner into each pass frame as truth.json records them.
TEST(LandmarkAlign, RecoversTheTruePassPoseFromTruthLandmarkFiles) {
  const TriMesh mesh = read_mesh(test::fixture_path("bones/tibia_L_VHF.ply"));
  LandmarkSet marks;
  Eigen::Index i_min_z, i_max_z, i_min_x, i_max_y;
  mesh.V.col(2).minCoeff(&i_min_z);
  mesh.V.col(2).maxCoeff(&i_max_z);
  mesh.V.col(0).minCoeff(&i_min_x);
  mesh.V.col(1).maxCoeff(&i_max_y);
  marks.names = {"distal", "proximal", "medial", "anterior"};
  marks.P.resize(4, 3);
  marks.P << mesh.V.row(i_min_z), mesh.V.row(i_max_z), mesh.V.row(i_min_x), mesh.V.row(i_max_y);
  sim::ScanSimOptions o;
  o.seed = 5;
  o.spacing_mm = 4.0;  // the landmarks are all this test needs from the scan
  const sim::ScanSimResult scan = sim::simulate_scan(mesh, o, marks);
  ASSERT_EQ(scan.passes.size(), 2u);

  test::TempDir dir;
  const std::string pass1 = dir.file("pass1_landmarks.csv"), pass2 = dir.file("pass2_landmarks.csv");
  // The second file lists them in another order: matching is by name.
  test::write_text(pass1, csv_of(marks.names, scan.passes[0].landmarks_pass_mm));
  const Points3& P2 = scan.passes[1].landmarks_pass_mm;
  Points3 shuffled(4, 3);
  shuffled << P2.row(3), P2.row(1), P2.row(0), P2.row(2);
  test::write_text(pass2, csv_of({"anterior", "proximal", "distal", "medial"}, shuffled));

  const LandmarkAlignResult r = align_landmark_files(pass2, pass1);
  const Eigen::Isometry3d truth = scan.passes[0].pass_from_mesh * scan.passes[1].mesh_from_pass;
  const double rot = rotation_error_deg(r.fixed_from_moving, truth);
  const double trans = translation_error_mm(r.fixed_from_moving, truth);
  std::printf("[ align    ] pass 2 -> pass 1 from 4 landmarks: rotation error %.3g deg, translation error %.3g mm, "
              "RMS residual %.3g mm\n",
              rot, trans, r.rms_mm);
  EXPECT_LT(rot, 0.01);
  EXPECT_LT(trans, 0.01);
  // Noise-free landmarks (printed to 17 digits): the pose is exact to rounding.
  EXPECT_LT(rot, 1e-9);
  EXPECT_LT(trans, 1e-9);
  EXPECT_LT(r.rms_mm, 1e-9);
  ASSERT_EQ(r.names.size(), 4u);
  EXPECT_EQ(r.names[0], "anterior");
  ASSERT_EQ(r.residuals_mm.size(), 4);
  EXPECT_TRUE(r.diagnostics.empty());
  EXPECT_NEAR(r.fixed_from_moving.linear().determinant(), 1.0, 1e-12);

  // Each pass onto the mesh frame: mesh_from_pass.
  for (const sim::ScanPass& pass : scan.passes) {
    LandmarkSet in_pass{marks.names, pass.landmarks_pass_mm};
    const LandmarkAlignResult to_mesh = align_landmarks(in_pass, marks);
    EXPECT_LT(rotation_error_deg(to_mesh.fixed_from_moving, pass.mesh_from_pass), 1e-9);
    EXPECT_LT(translation_error_mm(to_mesh.fixed_from_moving, pass.mesh_from_pass), 1e-9);
  }
}

TEST(LandmarkAlign, NoisyLandmarksGiveResidualsOfTheNoise) {
  Rng rng(21);
  const Eigen::Isometry3d truth = random_pose(rng);
  LandmarkSet fixed, moving;
  const int n = 8;
  fixed.P.resize(n, 3);
  moving.P.resize(n, 3);
  const double sigma_mm = 0.3;
  for (int i = 0; i < n; ++i) {
    const Eigen::Vector3d p(rng.uniform(-150, 150), rng.uniform(-30, 30), rng.uniform(-20, 20));
    fixed.names.push_back("L" + std::to_string(i));
    moving.names.push_back("L" + std::to_string(i));
    fixed.P.row(i) = (truth * p).transpose();
    moving.P.row(i) = p.transpose() + sigma_mm * Eigen::RowVector3d(rng.normal(), rng.normal(), rng.normal());
  }
  const LandmarkAlignResult r = align_landmarks(moving, fixed);
  // Residual RMS: sigma * sqrt(3 (n - 2) / n) in expectation (6 pose parameters fitted).
  EXPECT_GT(r.rms_mm, 0.4 * sigma_mm);
  EXPECT_LT(r.rms_mm, 2.5 * sigma_mm);
  EXPECT_LE(r.rms_mm, r.max_mm);
  // About sigma / (spread across the long axis * sqrt(n)) rad: ~0.5 deg here.
  EXPECT_LT(rotation_error_deg(r.fixed_from_moving, truth), 2.0);
  // The least-squares optimum: no rigid motion fits better (a perturbed one is worse).
  double sum_sq = 0, perturbed_sq = 0;
  Eigen::Isometry3d nudged = r.fixed_from_moving;
  nudged.translation() += Eigen::Vector3d(0.01, 0, 0);
  for (int i = 0; i < n; ++i) {
    const Eigen::Vector3d m = moving.P.row(i).transpose(), f = fixed.P.row(i).transpose();
    sum_sq += (r.fixed_from_moving * m - f).squaredNorm();
    perturbed_sq += (nudged * m - f).squaredNorm();
  }
  EXPECT_NEAR(std::sqrt(sum_sq / n), r.rms_mm, 1e-12);
  EXPECT_GT(perturbed_sq, sum_sq);
}

TEST(RigidFromCorrespondences, RecoversRandomPosesAndNeverReflects) {
  Rng rng(8);
  for (int trial = 0; trial < 20; ++trial) {
    const Eigen::Isometry3d truth = random_pose(rng);
    Points3 M(3 + trial, 3), F(3 + trial, 3);
    for (Eigen::Index i = 0; i < M.rows(); ++i) {
      const Eigen::Vector3d p(rng.uniform(-100, 100), rng.uniform(-100, 100), rng.uniform(-100, 100));
      M.row(i) = p.transpose();
      F.row(i) = (truth * p).transpose();
    }
    const Eigen::Isometry3d T = rigid_from_correspondences(M, F);
    EXPECT_LT(rotation_error_deg(T, truth), 1e-10);
    EXPECT_LT(translation_error_mm(T, truth), 1e-9);
  }
  // A mirrored copy has no rigid fit; the answer is still a rotation (det +1), not a reflection.
  Points3 M(4, 3);
  M << 0, 0, 0, 10, 0, 0, 0, 10, 0, 0, 0, 10;
  Points3 F = M;
  F.col(0) *= -1;
  const Eigen::Isometry3d T = rigid_from_correspondences(M, F);
  EXPECT_NEAR(T.linear().determinant(), 1.0, 1e-12);
}

std::string error_of(const std::function<void()>& f) {
  try {
    f();
  } catch (const Error& e) {
    return e.what();
  }
  return "(no error thrown)";
}

TEST(LandmarkAlign, BadLandmarkFilesGetClearMessages) {
  test::TempDir dir;
  const std::string good = dir.file("good.csv");
  test::write_text(good, "name,x,y,z\na,0,0,0\nb,50,0,0\nc,0,40,0\nd,0,0,30\n");

  const std::string two = dir.file("two_common.csv");
  test::write_text(two, "name,x,y,z\na,0,0,0\nb,50,0,0\nx,0,40,0\n");
  std::string message = error_of([&] { align_landmark_files(two, good); });
  EXPECT_NE(message.find("2 landmark names in common"), std::string::npos) << message;
  EXPECT_NE(message.find(two), std::string::npos) << message;
  EXPECT_NE(message.find(good), std::string::npos) << message;
  EXPECT_NE(message.find("'x'"), std::string::npos) << message;  // lists the unmatched names
  EXPECT_THROW(align_landmark_files(two, good), InvalidInput);

  const std::string repeated = dir.file("repeated.csv");
  test::write_text(repeated, "name,x,y,z\na,0,0,0\nb,50,0,0\na,1,1,1\nc,0,40,0\n");
  message = error_of([&] { align_landmark_files(repeated, good); });
  EXPECT_NE(message.find(repeated + ": line 4"), std::string::npos) << message;
  EXPECT_NE(message.find("twice"), std::string::npos) << message;

  const std::string bad_row = dir.file("bad_row.csv");
  test::write_text(bad_row, "name,x,y,z\na,0,0,0\nb,50,zero,0\n");
  message = error_of([&] { align_landmark_files(good, bad_row); });
  EXPECT_NE(message.find(bad_row + ": line 3"), std::string::npos) << message;
  EXPECT_NE(message.find("'zero'"), std::string::npos) << message;

  const std::string short_row = dir.file("short_row.csv");
  test::write_text(short_row, "name,x,y,z\na,0,0\n");
  message = error_of([&] { align_landmark_files(good, short_row); });
  EXPECT_NE(message.find(short_row + ": line 2"), std::string::npos) << message;

  const std::string collinear = dir.file("collinear.csv");
  test::write_text(collinear, "name,x,y,z\na,0,0,0\nb,50,0,0\nc,100,0.1,0\n");
  message = error_of([&] { align_landmark_files(collinear, good); });
  EXPECT_NE(message.find("collinear"), std::string::npos) << message;
  EXPECT_NE(message.find(collinear), std::string::npos) << message;
  EXPECT_THROW(align_landmark_files(collinear, good), InvalidInput);

  EXPECT_THROW(align_landmark_files(dir.file("missing.csv"), good), FileError);

  // Extra names are reported, not fatal.
  const std::string extra = dir.file("extra.csv");
  test::write_text(extra, "name,x,y,z\na,0,0,0\nb,50,0,0\nc,0,40,0\ne,9,9,9\n");
  const LandmarkAlignResult r = align_landmark_files(extra, good);
  EXPECT_EQ(r.names.size(), 3u);
  ASSERT_EQ(r.diagnostics.size(), 1u);
  EXPECT_EQ(r.diagnostics[0].code, "recon.align.unmatched_landmarks");
  EXPECT_EQ(r.only_in_moving, std::vector<std::string>{"e"});
  EXPECT_EQ(r.only_in_fixed, std::vector<std::string>{"d"});

  LandmarkSet nan_set{{"a", "b", "c"}, Points3::Zero(3, 3)};
  nan_set.P(1, 1) = std::nan("");
  EXPECT_NE(error_of([&] { align_landmarks(nan_set, nan_set); }).find("non-finite"), std::string::npos);
}

}  // namespace
}  // namespace osteon::recon
