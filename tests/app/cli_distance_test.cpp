// `osteon distance` as a user runs it, on a simulated scan of the talus with known truth.
#include "osteon/core/io.h"
#include "run_command.h"
#include "test_paths.h"

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <Eigen/Geometry>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <numeric>

namespace osteon {
namespace {

using test::run_osteon;
using test::shell_quote;

std::size_t line_count(const std::string& text) {
  return static_cast<std::size_t>(std::count(text.begin(), text.end(), '\n'));
}

// One scan-sim pass of the talus, moved into the mesh frame with its recorded transform.
class CliDistance : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new test::TempDir();
    mesh_ = test::fixture_path("bones/talus_L_VHF.ply");
    const auto sim = run_osteon("scan-sim " + shell_quote(mesh_) + " --out " + shell_quote(dir_->file("sim")) +
                                " --passes 1 --spacing-mm 1.0 --seed 3");
    ASSERT_EQ(sim.exit_code, 0) << sim.err;
    std::ifstream truth_file(dir_->file("sim/truth.json"));
    const nlohmann::json truth = nlohmann::json::parse(truth_file);
    Eigen::Matrix4d mesh_from_pass;
    for (int r = 0; r < 4; ++r) {
      for (int c = 0; c < 4; ++c) mesh_from_pass(r, c) = truth["passes"][0]["mesh_from_pass"][r][c].get<double>();
    }
    PointCloud pass = read_point_cloud(dir_->file("sim/pass1.ply"));
    const Eigen::Matrix3d R = mesh_from_pass.topLeftCorner<3, 3>();
    const Eigen::Vector3d t = mesh_from_pass.topRightCorner<3, 1>();
    pass.P = ((pass.P * R.transpose()).rowwise() + t.transpose()).eval();
    if (pass.has_normals()) pass.N = (pass.N * R.transpose()).eval();
    scan_ = new PointCloud(pass);
    truth_ = new PointCloud(read_point_cloud(dir_->file("sim/pass1_truth.ply")));
    scan_path_ = dir_->file("scan_mesh_frame.ply");
    write_point_cloud(scan_path_, *scan_);
  }
  static void TearDownTestSuite() {
    delete scan_;
    delete truth_;
    delete dir_;
  }

  static test::TempDir* dir_;
  static std::string mesh_, scan_path_;
  static PointCloud* scan_;
  static PointCloud* truth_;
};
test::TempDir* CliDistance::dir_ = nullptr;
std::string CliDistance::mesh_, CliDistance::scan_path_;
PointCloud* CliDistance::scan_ = nullptr;
PointCloud* CliDistance::truth_ = nullptr;

TEST_F(CliDistance, JsonSummaryOfASimulatedScan) {
  const auto r = run_osteon("distance " + shell_quote(scan_path_) + " " + shell_quote(mesh_) +
                            " --json --max-distance-mm 1 --tolerance-mm 0.05 0.1");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_EQ(r.err, "");
  const nlohmann::json j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j["schema"], "osteon.distance/1");
  EXPECT_EQ(j["scan"]["points"], scan_->n_points());
  EXPECT_EQ(j["mesh"]["faces"], 11074);
  EXPECT_EQ(j["mesh"]["closed"], true);
  EXPECT_EQ(j["signed"], true);
  EXPECT_EQ(j["sign_undefined"], 0);
  // The slab and the plasticine blobs are millimetres away: the cut-off removes them, reported.
  const std::int64_t count = j["count"], excluded = j["n_excluded"];
  EXPECT_EQ(count + excluded, scan_->n_points());
  const ScalarField* label = find_scalar(truth_->scalars, "label");
  ASSERT_NE(label, nullptr);
  const auto n_bone = static_cast<std::int64_t>((label->values.array() == 0).count());
  EXPECT_GE(count, n_bone - n_bone / 50);
  EXPECT_EQ(j["cut_off_mm"], 1.0);
  // Noise is 0.035 mm along the beam, so its component along the normal is smaller.
  const double median = j["median_mm"], rms = j["rms_mm"], mean = j["mean_mm"], max = j["max_mm"];
  EXPECT_GT(median, 0.005);
  EXPECT_LT(median, 0.035);
  EXPECT_GE(rms, mean);
  EXPECT_LE(j["p95_mm"].get<double>(), j["p99_mm"].get<double>());
  EXPECT_LE(j["p99_mm"].get<double>(), max);
  EXPECT_LE(max, 1.0);
  ASSERT_TRUE(j["mean_signed_mm"].is_number());
  EXPECT_LT(std::abs(j["mean_signed_mm"].get<double>()), 0.05);
  ASSERT_EQ(j["share_within"].size(), 2u);
  EXPECT_EQ(j["share_within"][0]["tolerance_mm"], 0.05);
  EXPECT_LE(j["share_within"][0]["share"].get<double>(), j["share_within"][1]["share"].get<double>());
  EXPECT_GT(j["share_within"][1]["share"].get<double>(), 0.9);
  const std::vector<std::int64_t> counts = j["histogram"]["counts"];
  EXPECT_EQ(std::accumulate(counts.begin(), counts.end(), std::int64_t{0}), count);
  EXPECT_EQ(j["histogram"]["edges_mm"].size(), counts.size() + 1);
  for (const char* phase : {"load_scan", "load_mesh", "build_index", "query", "statistics", "total"}) {
    EXPECT_TRUE(j["timings_s"][phase].is_number()) << phase;
  }
}

TEST_F(CliDistance, PerPointPlyKeepsThePointsAndAddsTheFields) {
  const std::string out = dir_->file("per_point.ply"), coloured = dir_->file("coloured.ply");
  const auto r = run_osteon("distance " + shell_quote(scan_path_) + " " + shell_quote(mesh_) + " --out " +
                            shell_quote(out) + " --colored " + shell_quote(coloured));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("mean"), std::string::npos) << r.out;  // the human summary
  const PointCloud p = read_point_cloud(out);
  ASSERT_EQ(p.n_points(), scan_->n_points());
  EXPECT_TRUE(p.P == scan_->P);  // bit for bit
  EXPECT_TRUE(p.N == scan_->N);
  for (const char* name : {"distance", "signed_distance", "face", "bary0", "bary1", "bary2"}) {
    ASSERT_NE(find_scalar(p.scalars, name), nullptr) << name;
  }
  const Eigen::VectorXd& d = find_scalar(p.scalars, "distance")->values;
  const Eigen::VectorXd& s = find_scalar(p.scalars, "signed_distance")->values;
  const Eigen::VectorXd& face = find_scalar(p.scalars, "face")->values;
  const Eigen::VectorXd& label = find_scalar(truth_->scalars, "label")->values;
  const Eigen::VectorXd& offset = find_scalar(truth_->scalars, "beam_offset_mm")->values;
  int bone = 0;
  for (Eigen::Index i = 0; i < p.n_points(); ++i) {
    EXPECT_EQ(std::abs(s[i]), d[i]);
    EXPECT_GE(face[i], 0);
    EXPECT_LT(face[i], 11074);
    EXPECT_EQ(face[i], std::round(face[i]));
    const double bary_sum = find_scalar(p.scalars, "bary0")->values[i] + find_scalar(p.scalars, "bary1")->values[i] +
                            find_scalar(p.scalars, "bary2")->values[i];
    EXPECT_NEAR(bary_sum, 1, 1e-12);
    if (label[i] == 0) {
      // A bone point is its noise-free hit on the mesh moved |offset| along the beam: the mesh
      // is at most that far (plus the rounding of the pass transform).
      ++bone;
      EXPECT_LE(d[i], std::abs(offset[i]) + 1e-6) << i;
    }
  }
  EXPECT_GT(bone, 1000);
  const GeometryData c = read_geometry(coloured);
  EXPECT_EQ(c.mesh.n_vertices(), scan_->n_points());
  EXPECT_TRUE(c.mesh.has_colors());
  const bool documents_scale = std::any_of(c.info.comments.begin(), c.info.comments.end(), [](const std::string& text) {
    return text.find("colour map: cool-warm") != std::string::npos;
  });
  EXPECT_TRUE(documents_scale);
}

TEST_F(CliDistance, BadInputIsExitCode1WithOneLine) {
  // A mesh argument that holds points only.
  auto r = run_osteon("distance " + shell_quote(scan_path_) + " " + shell_quote(scan_path_));
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_EQ(line_count(r.err), 1u) << r.err;
  EXPECT_NE(r.err.find("osteon: error: "), std::string::npos) << r.err;
  // Writing over an input is refused, and the input is untouched.
  const std::string before = test::slurp(scan_path_);
  r = run_osteon("distance " + shell_quote(scan_path_) + " " + shell_quote(mesh_) + " --out " + shell_quote(scan_path_));
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_EQ(line_count(r.err), 1u) << r.err;
  EXPECT_NE(r.err.find("input file"), std::string::npos) << r.err;
  EXPECT_EQ(test::slurp(scan_path_), before);
  r = run_osteon("distance " + shell_quote(scan_path_) + " " + shell_quote(mesh_) + " --max-distance-mm -1");
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("--max-distance-mm"), std::string::npos) << r.err;
  r = run_osteon("distance /nonexistent.ply " + shell_quote(mesh_));
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_EQ(line_count(r.err), 1u) << r.err;
}

}  // namespace
}  // namespace osteon
