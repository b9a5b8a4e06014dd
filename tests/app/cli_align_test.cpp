// `osteon align` as a user runs it: two simulated passes of the talus, cleaned with `osteon
// clean`, aligned from noisy landmarks and ICP, scored against truth.json's poses.
#include <gtest/gtest.h>

#include <Eigen/Eigenvalues>
#include <Eigen/Geometry>
#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "osteon/core/io.h"
#include "run_command.h"
#include "pose_error.h"
#include "test_paths.h"

namespace osteon {
namespace {

using test::run_osteon;
using test::shell_quote;


std::size_t line_count(const std::string& text) {
  return static_cast<std::size_t>(std::count(text.begin(), text.end(), '\n'));
}

std::string g17(double x) {
  char text[40];
  std::snprintf(text, sizeof text, "%.17g", x);
  return text;
}

Eigen::Isometry3d transform_from_json(const nlohmann::json& rows) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 4; ++c) T.matrix()(r, c) = rows.at(static_cast<std::size_t>(r)).at(static_cast<std::size_t>(c)).get<double>();
  return T;
}

using test::rotation_error_deg;

// The deterministic landmark noise of pass 2 [mm]: a fixed pattern of about 0.1 mm per axis.
const std::array<Eigen::Vector3d, 4> kNoise = {Eigen::Vector3d(0.10, -0.05, 0.08), Eigen::Vector3d(-0.07, 0.12, -0.03),
                                               Eigen::Vector3d(0.04, 0.06, -0.11), Eigen::Vector3d(-0.09, -0.08, 0.05)};

// Two scan-sim passes of the talus at 0.5 mm spacing (about 98 000 points each, 0.6 s; at the
// coarse 1 mm spacing ICP's point-to-plane model error on this small bone leaves rotation errors
// of 0.005-0.016 deg over seeds, too close to the 0.01 deg bar), cleaned with the defaults.
class CliAlign : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new test::TempDir();
    // Four far-apart landmarks: the mesh's extreme vertices along its two principal directions.
    const PointCloud mesh = read_point_cloud(test::fixture_path("bones/talus_L_VHF.ply"));
    const Eigen::RowVector3d mean = mesh.P.colwise().mean();
    const Eigen::MatrixXd X = mesh.P.rowwise() - mean;
    const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(X.transpose() * X);
    std::string csv = "name,x,y,z\n";
    const char* names[4] = {"axis1_max", "axis1_min", "axis2_max", "axis2_min"};
    for (int k = 0; k < 4; ++k) {
      const Eigen::VectorXd along = X * eig.eigenvectors().col(2 - k / 2) * (k % 2 == 0 ? 1.0 : -1.0);
      Eigen::Index best = 0;
      along.maxCoeff(&best);
      csv += std::string(names[k]) + "," + g17(mesh.P(best, 0)) + "," + g17(mesh.P(best, 1)) + "," +
             g17(mesh.P(best, 2)) + "\n";
    }
    test::write_text(dir_->file("mesh_landmarks.csv"), csv);
    const auto sim = run_osteon("scan-sim " + shell_quote(test::fixture_path("bones/talus_L_VHF.ply")) +
                                " --out " + shell_quote(dir_->file("sim")) +
                                " --passes 2 --spacing-mm 0.5 --seed 3 --landmarks " +
                                shell_quote(dir_->file("mesh_landmarks.csv")));
    ASSERT_EQ(sim.exit_code, 0) << sim.err;
    std::ifstream truth_file(dir_->file("sim/truth.json"));
    truth_ = new nlohmann::json(nlohmann::json::parse(truth_file));
    // Per-pass landmark CSVs from truth.json: pass 1 exact, pass 2 with the noise pattern.
    for (int pass = 0; pass < 2; ++pass) {
      std::string marks = "name,x,y,z\n";
      const nlohmann::json& list = (*truth_)["passes"][static_cast<std::size_t>(pass)]["landmarks"];
      ASSERT_EQ(list.size(), 4u);
      for (std::size_t i = 0; i < list.size(); ++i) {
        const Eigen::Vector3d noise = pass == 1 ? kNoise[i] : Eigen::Vector3d::Zero();
        marks += list[i]["name"].get<std::string>();
        for (int a = 0; a < 3; ++a)
          marks += "," + g17(list[i]["position_mm"][static_cast<std::size_t>(a)].get<double>() + noise[a]);
        marks += "\n";
      }
      test::write_text(dir_->file("pass" + std::to_string(pass + 1) + "_landmarks.csv"), marks);
      const auto clean = run_osteon("clean " + shell_quote(dir_->file("sim/pass" + std::to_string(pass + 1) + ".ply")) +
                                    " --out " + shell_quote(dir_->file("pass" + std::to_string(pass + 1) + "_clean.ply")));
      ASSERT_EQ(clean.exit_code, 0) << clean.err;
    }
    truth_pose_ = new Eigen::Isometry3d(transform_from_json((*truth_)["passes"][1]["first_pass_from_pass"]));
    const PointCloud moving = read_point_cloud(dir_->file("pass2_clean.ply"));
    centroid_ = new Eigen::Vector3d(moving.P.colwise().mean().transpose());
  }
  static void TearDownTestSuite() {
    delete truth_;
    delete truth_pose_;
    delete centroid_;
    delete dir_;
  }

  static std::string pair_args() {
    return shell_quote(dir_->file("pass2_clean.ply")) + " " + shell_quote(dir_->file("pass1_clean.ply"));
  }
  static std::string landmark_args() {
    return " --landmarks " + shell_quote(dir_->file("pass2_landmarks.csv")) + " " +
           shell_quote(dir_->file("pass1_landmarks.csv"));
  }
  // Translation error at the bone (the cleaned pass 2's centroid) [mm].
  static double centroid_error_mm(const Eigen::Isometry3d& pose) {
    return (pose * *centroid_ - *truth_pose_ * *centroid_).norm();
  }

  static test::TempDir* dir_;
  static nlohmann::json* truth_;
  static Eigen::Isometry3d* truth_pose_;
  static Eigen::Vector3d* centroid_;
};
test::TempDir* CliAlign::dir_ = nullptr;
nlohmann::json* CliAlign::truth_ = nullptr;
Eigen::Isometry3d* CliAlign::truth_pose_ = nullptr;
Eigen::Vector3d* CliAlign::centroid_ = nullptr;

// The bar: rotation within 0.01 deg and translation at the bone within 0.01 mm; the pose
// file is read back by convert --transform and reproduces --out.
TEST_F(CliAlign, RecoversTheTruthPoseAndConvertReproducesOut) {
  const std::string pose_path = dir_->file("pose.json"), out = dir_->file("moved.ply");
  const auto r = run_osteon("align " + pair_args() + landmark_args() + " --pose-out " + shell_quote(pose_path) +
                            " --out " + shell_quote(out) + " --json");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_EQ(r.err, "");
  const nlohmann::json j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j["schema"], "osteon.align/1");
  EXPECT_EQ(j["initial"]["source"], "landmarks");
  EXPECT_EQ(j["landmarks"]["names"].size(), 4u);
  EXPECT_TRUE(j["icp"]["converged"].get<bool>());
  EXPECT_GT(j["icp"]["iterations"].get<int>(), 0);
  EXPECT_EQ(j["icp"]["history"].size(), j["icp"]["iterations"].get<std::size_t>());
  EXPECT_LT(j["icp"]["rms_mm"].get<double>(), 0.1);
  EXPECT_GT(j["icp"]["overlap_fraction"].get<double>(), 0.1);
  EXPECT_GT(j["icp"]["n_inliers"].get<int>(), 1000);
  for (const char* key : {"load", "landmarks", "icp", "write", "total"}) EXPECT_TRUE(j["timings_s"].contains(key)) << key;
  const Eigen::Isometry3d pose = transform_from_json(j["pose"]["fixed_from_moving"]);
  const double rotation_deg = rotation_error_deg(pose, *truth_pose_);
  const double centroid_mm = centroid_error_mm(pose);
  std::printf("align: rotation error %.3g deg, translation error at the bone centroid %.3g mm\n", rotation_deg,
              centroid_mm);
  EXPECT_LT(rotation_deg, 0.01);
  EXPECT_LT(centroid_mm, 0.01);

  std::ifstream pose_file(pose_path);
  const nlohmann::json p = nlohmann::json::parse(pose_file);
  EXPECT_EQ(p["schema"], "osteon.pose/1");
  EXPECT_EQ(p["fixed_from_moving"], j["pose"]["fixed_from_moving"]);
  EXPECT_EQ(p["moving"], dir_->file("pass2_clean.ply"));
  EXPECT_EQ(p["fixed"], dir_->file("pass1_clean.ply"));
  EXPECT_TRUE(p["landmarks"].is_object());
  EXPECT_TRUE(p["icp"].is_object());

  const std::string converted = dir_->file("converted.ply");
  const auto c = run_osteon("convert " + shell_quote(dir_->file("pass2_clean.ply")) + " " + shell_quote(converted) +
                            " --transform " + shell_quote(pose_path + "#/fixed_from_moving"));
  ASSERT_EQ(c.exit_code, 0) << c.err;
  const PointCloud moved = read_point_cloud(out), again = read_point_cloud(converted);
  ASSERT_EQ(moved.n_points(), again.n_points());
  ASSERT_TRUE(moved.has_normals());
  EXPECT_LT((moved.P - again.P).cwiseAbs().maxCoeff(), 1e-9);
  EXPECT_LT((moved.N - again.N).cwiseAbs().maxCoeff(), 1e-12);
}

// Neither --landmarks nor --initial: the automatic coarse alignment, then ICP, to the same bar.
TEST_F(CliAlign, WithoutLandmarksTheCoarseAlignmentFindsThePose) {
  const auto r = run_osteon("align " + pair_args() + " --json");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const nlohmann::json j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j["initial_method"], "coarse");
  EXPECT_EQ(j["initial"]["source"], "coarse");
  EXPECT_TRUE(j["landmarks"].is_null());
  ASSERT_TRUE(j["coarse"].is_object());
  EXPECT_TRUE(j["coarse"]["converged"].get<bool>());
  EXPECT_GT(j["coarse"]["voxel_mm"].get<double>(), 0.0);
  EXPECT_TRUE(j["icp"]["converged"].get<bool>());
  const Eigen::Isometry3d pose = transform_from_json(j["pose"]["fixed_from_moving"]);
  const double rotation_deg = rotation_error_deg(pose, *truth_pose_);
  const double centroid_mm = centroid_error_mm(pose);
  std::printf("align (coarse): rotation error %.3g deg, translation error at the bone centroid %.3g mm, coarse %.2f s\n",
              rotation_deg, centroid_mm, j["timings_s"]["coarse"].get<double>());
  EXPECT_LT(rotation_deg, 0.01);
  EXPECT_LT(centroid_mm, 0.01);
}

// --no-icp keeps the landmark pose; its residuals are of the order of the added noise.
TEST_F(CliAlign, NoIcpGivesTheLandmarkPose) {
  const auto r = run_osteon("align " + pair_args() + landmark_args() + " --no-icp --json");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const nlohmann::json j = nlohmann::json::parse(r.out);
  EXPECT_TRUE(j["icp"].is_null());
  EXPECT_EQ(j["pose"]["fixed_from_moving"], j["landmarks"]["fixed_from_moving"]);
  const double rms = j["landmarks"]["rms_mm"].get<double>();
  double noise_rms = 0;
  for (const Eigen::Vector3d& n : kNoise) noise_rms += n.squaredNorm() / 4;
  noise_rms = std::sqrt(noise_rms);
  EXPECT_GT(rms, 0.3 * noise_rms);
  EXPECT_LT(rms, noise_rms);
  for (const auto& [name, residual] : j["landmarks"]["residuals_mm"].items()) EXPECT_LT(residual.get<double>(), 0.25) << name;
  const Eigen::Isometry3d pose = transform_from_json(j["pose"]["fixed_from_moving"]);
  std::printf("landmarks only: RMS %.3g mm, rotation error %.3g deg, translation error at the centroid %.3g mm\n",
              rms, rotation_error_deg(pose, *truth_pose_), centroid_error_mm(pose));
  EXPECT_LT(rotation_error_deg(pose, *truth_pose_), 1.0);
  EXPECT_LT(centroid_error_mm(pose), 0.5);
}

// Clouds 1 m apart: exit 1, one line saying there is no overlap, nothing written.
TEST_F(CliAlign, FarApartExitsOneAndWritesNothing) {
  const std::string initial = dir_->file("far.txt");
  test::write_text(initial, "1 0 0 1000\n0 1 0 0\n0 0 1 0\n0 0 0 1\n");
  const std::string pose = dir_->file("far_pose.json"), out = dir_->file("far.ply");
  const auto r = run_osteon("align " + pair_args() + " --initial " + shell_quote(initial) + " --pose-out " +
                            shell_quote(pose) + " --out " + shell_quote(out));
  EXPECT_EQ(r.exit_code, 1) << r.err;
  EXPECT_EQ(line_count(r.err), 1u) << r.err;
  EXPECT_NE(r.err.find("overlap"), std::string::npos) << r.err;
  EXPECT_EQ(r.out, "");
  EXPECT_FALSE(std::ifstream(pose).good());
  EXPECT_FALSE(std::ifstream(out).good());
}

TEST_F(CliAlign, HumanSummary) {
  const auto r = run_osteon("align " + pair_args() + landmark_args());
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_EQ(r.err, "");
  for (const char* part : {"landmarks", "icp", "converged", "pose", "time"}) {
    EXPECT_NE(r.out.find(part), std::string::npos) << part << " in\n" << r.out;
  }
  EXPECT_LE(line_count(r.out), 10u) << r.out;
}

// Exit code 1, nothing on stdout, one line on stderr naming the file or the flag.
TEST_F(CliAlign, BadInputExitsOneWithOneLine) {
  const std::string two = dir_->file("two_landmarks.csv");
  test::write_text(two, "name,x,y,z\naxis1_max,0,0,0\naxis1_min,1,0,0\nelsewhere,0,1,0\n");
  const std::string out = " --out " + shell_quote(dir_->file("bad_out.ply"));
  const std::string moving = dir_->file("pass2_clean.ply");
  struct Case {
    std::string args, named;
  };
  const std::vector<Case> cases = {
      {"align /nonexistent/pass2.ply " + shell_quote(moving) + out, "/nonexistent/pass2.ply"},
      {"align " + pair_args() + " --landmarks " + shell_quote(two) + " " +
           shell_quote(dir_->file("pass1_landmarks.csv")) + out,
       two},
      {"align " + pair_args() + " --landmarks /nonexistent/a.csv " + shell_quote(two) + out, "/nonexistent/a.csv"},
      {"align " + pair_args() + " --initial /nonexistent/pose.json" + out, "/nonexistent/pose.json"},
      {"align " + pair_args() + " --trim-fraction 2" + out, "--trim-fraction"},
      {"align " + pair_args() + " --max-distance-mm 0" + out, "--max-distance-mm"},
      {"align " + pair_args() + " --max-normal-angle-deg 0" + out, "--max-normal-angle-deg"},
      {"align " + pair_args() + " --loss l1" + out, "--loss"},
      {"align " + pair_args() + " --moving-step 0" + out, "--moving-step"},
      {"align " + pair_args() + " --out " + shell_quote(moving), "--out"},
      {"align " + pair_args() + " --out " + shell_quote(dir_->file("x.xyz")), "--out"},
      {"align " + pair_args() + landmark_args() + " --pose-out " + shell_quote(dir_->file("pass1_landmarks.csv")),
       "--pose-out"},
  };
  for (const Case& c : cases) {
    const auto r = run_osteon(c.args);
    EXPECT_EQ(r.exit_code, 1) << c.args << ": " << r.err;
    EXPECT_EQ(line_count(r.err), 1u) << c.args << ": " << r.err;
    EXPECT_NE(r.err.find(c.named), std::string::npos) << c.args << ": " << r.err;
    EXPECT_EQ(r.out, "") << c.args;
  }
  EXPECT_FALSE(std::ifstream(dir_->file("bad_out.ply")).good());  // nothing written on failure
}


// Real range scans: Stanford's bun045 onto bun000 from the pose in bun.conf. ICP's iterates used
// to alternate forever between two poses 1.8e-7 rad apart (the robust scale flipping between two
// values), so the CLI refused a pose that was as good as it gets; the limit cycle is now
// recognised, and the result stays near Stanford's own registration.
TEST(CliAlignBunny, LimitCycleOnRealScansConvergesNearBunConf) {
  OSTEON_REQUIRE_SHARED_DATA(moving, "scans/stanford_bunny/bun045.ply");
  OSTEON_REQUIRE_SHARED_DATA(fixed, "scans/stanford_bunny/bun000.ply");
  test::TempDir dir;
  // bun.conf: "bmesh bun045.ply tx ty tz qx qy qz qw" [m]; p_bun000 = R(q)^T p + t (see
  // ../shared/data/scans/SOURCES.md: the conjugate quaternion).
  const Eigen::Quaterniond q(0.955586, 0.00548449, -0.294635, -0.0038555);
  Eigen::Isometry3d conf = Eigen::Isometry3d::Identity();
  conf.linear() = q.normalized().toRotationMatrix().transpose();
  conf.translation() = 1000.0 * Eigen::Vector3d(-0.0520211, -0.000383981, -0.0109223);
  std::string text;
  for (int r = 0; r < 4; ++r) {
    for (int c = 0; c < 4; ++c) {
      char number[40];
      std::snprintf(number, sizeof number, "%.17g ", conf.matrix()(r, c));
      text += number;
    }
    text += "\n";
  }
  test::write_text(dir.file("conf.txt"), text);
  const auto r = run_osteon("align " + shell_quote(moving) + " " + shell_quote(fixed) + " --unit m --json --initial " +
                            shell_quote(dir.file("conf.txt")));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j["icp"]["converged"], true);
  EXPECT_LT(j["icp"]["iterations"].get<int>(), 100);
  Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
  for (int row = 0; row < 4; ++row)
    for (int c = 0; c < 4; ++c) pose.matrix()(row, c) = j["pose"]["fixed_from_moving"][row][c].get<double>();
  const Eigen::Isometry3d change = pose * conf.inverse();
  EXPECT_LT(Eigen::AngleAxisd(change.linear()).angle() * 180 / 3.14159265358979323846, 0.1);
  // At the bunny's centre (about 0.1 m across, near bun000's origin shifted by the scan's mean).
  const PointCloud cloud = read_point_cloud(moving);
  const Eigen::Vector3d centre = 1000.0 * cloud.P.colwise().mean().transpose();
  EXPECT_LT((pose * centre - conf * centre).norm(), 0.5);
}

}  // namespace
}  // namespace osteon
