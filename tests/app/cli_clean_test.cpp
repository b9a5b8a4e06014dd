// `osteon clean` as a user runs it, on a simulated pass of the talus scored against its truth.
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <array>
#include <cmath>
#include <fstream>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "osteon/core/io.h"
#include "run_command.h"
#include "test_paths.h"

namespace osteon {
namespace {

using test::run_osteon;
using test::shell_quote;

std::size_t line_count(const std::string& text) {
  return static_cast<std::size_t>(std::count(text.begin(), text.end(), '\n'));
}

// The options scaled to the coarse 1 mm spacing; the defaults suit 0.5 mm. Neighbourhoods of
// about 2.5 point spacings (as in tests/recon/clean_test.cpp), and a blob foot of a quarter as
// many points (10 at 0.5 mm, 10 / 4 -> 3 at 1 mm): with the default 10, no foot of this pass
// qualifies, no plasticine is grown, and the 512 blob points connected to the bone are kept
// (only the 236 of the blobs hidden under it go, as small clusters).
const std::string kCoarseRadii = " --growth-radius-mm 2.5 --cluster-tolerance-mm 2.5 --min-foot-points 3";

// One scan-sim pass of the talus at 1 mm spacing (about 49 000 points, 0.2 s) with its truth.
class CliClean : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new test::TempDir();
    const auto sim =
        run_osteon("scan-sim " + shell_quote(test::fixture_path("bones/talus_L_VHF.ply")) + " --out " +
                   shell_quote(dir_->file("sim")) + " --passes 1 --spacing-mm 1.0 --seed 3");
    ASSERT_EQ(sim.exit_code, 0) << sim.err;
    scan_path_ = dir_->file("sim/pass1.ply");
    scan_ = new PointCloud(read_point_cloud(scan_path_));
    const PointCloud truth = read_point_cloud(dir_->file("sim/pass1_truth.ply"));
    const ScalarField* label = find_scalar(truth.scalars, "label");
    ASSERT_NE(label, nullptr);
    label_ = new Eigen::VectorXd(label->values);
    std::ifstream truth_file(dir_->file("sim/truth.json"));
    truth_json_ = new nlohmann::json(nlohmann::json::parse(truth_file));
  }
  static void TearDownTestSuite() {
    delete scan_;
    delete label_;
    delete truth_json_;
    delete dir_;
  }

  // Runs clean --json with --out and --removed in `name`_kept.ply / `name`_removed.ply.
  static nlohmann::json clean(const std::string& name, const std::string& extra = kCoarseRadii) {
    const auto r = run_osteon("clean " + shell_quote(scan_path_) + " --out " +
                              shell_quote(dir_->file(name + "_kept.ply")) + " --removed " +
                              shell_quote(dir_->file(name + "_removed.ply")) + " --json" + extra);
    EXPECT_EQ(r.exit_code, 0) << r.err;
    EXPECT_EQ(r.err, "");
    return nlohmann::json::parse(r.out);
  }

  // Per input point, the rule code that removed it (0 kept), rebuilt from the two outputs: each
  // input point must be, bit for bit, the next point of --out or the next point of --removed.
  static std::vector<int> verdicts(const std::string& name) {
    const PointCloud kept = read_point_cloud(dir_->file(name + "_kept.ply"));
    const PointCloud removed = read_point_cloud(dir_->file(name + "_removed.ply"));
    const ScalarField* code = find_scalar(removed.scalars, "removed_by");
    EXPECT_NE(code, nullptr);
    if (code == nullptr) return {};
    EXPECT_EQ(kept.n_points() + removed.n_points(), scan_->n_points());
    EXPECT_TRUE(kept.has_normals());
    EXPECT_TRUE(removed.has_normals());
    std::vector<int> out;
    Eigen::Index k = 0, m = 0;
    for (Eigen::Index i = 0; i < scan_->n_points(); ++i) {
      const bool is_kept =
          k < kept.n_points() && kept.P.row(k) == scan_->P.row(i) && kept.N.row(k) == scan_->N.row(i);
      if (is_kept) {
        ++k;
        out.push_back(0);
        continue;
      }
      const bool is_removed = m < removed.n_points() && removed.P.row(m) == scan_->P.row(i) &&
                              removed.N.row(m) == scan_->N.row(i);
      EXPECT_TRUE(is_removed) << "input point " << i
                              << " is neither the next kept nor the next removed point";
      if (!is_removed) return {};
      out.push_back(static_cast<int>(code->values[m]));
      ++m;
    }
    EXPECT_EQ(k, kept.n_points());
    EXPECT_EQ(m, removed.n_points());
    return out;
  }

  static test::TempDir* dir_;
  static std::string scan_path_;
  static PointCloud* scan_;
  static Eigen::VectorXd* label_;  // per pass point: 0 bone, 1 slab, 2 plasticine, 3 outlier
  static nlohmann::json* truth_json_;
};
test::TempDir* CliClean::dir_ = nullptr;
std::string CliClean::scan_path_;
PointCloud* CliClean::scan_ = nullptr;
Eigen::VectorXd* CliClean::label_ = nullptr;
nlohmann::json* CliClean::truth_json_ = nullptr;

// The bar on the truth labels: >= 99.9 % of the slab and plasticine removed, < 0.1 % of
// the bone lost; and the plane is the simulated slab's.
TEST_F(CliClean, RemovesSlabAndPlasticineAndKeepsTheBone) {
  const nlohmann::json j = clean("truth");
  const std::vector<int> verdict = verdicts("truth");
  ASSERT_EQ(verdict.size(), static_cast<std::size_t>(scan_->n_points()));
  std::array<std::int64_t, 4> total{}, removed{};
  for (std::size_t i = 0; i < verdict.size(); ++i) {
    const int l = static_cast<int>((*label_)[static_cast<Eigen::Index>(i)]);
    ++total[l];
    removed[l] += verdict[i] != 0;
  }
  const std::string what = "bone " + std::to_string(removed[0]) + "/" + std::to_string(total[0]) + ", slab " +
                           std::to_string(removed[1]) + "/" + std::to_string(total[1]) + ", plasticine " +
                           std::to_string(removed[2]) + "/" + std::to_string(total[2]) + " removed";
  ASSERT_GT(total[1], 10000) << what;
  ASSERT_GT(total[2], 200) << what;
  EXPECT_GE(static_cast<double>(removed[1] + removed[2]), 0.999 * static_cast<double>(total[1] + total[2]))
      << what;
  // 0.1 % of the ~22 700 bone points is 22 points: the bound itself, as the tests of the
  // library state it (it loses 13-40 points of 91 000-147 000 at the same neighbourhood sizes).
  EXPECT_LT(static_cast<double>(removed[0]), 0.001 * static_cast<double>(total[0])) << what;

  const nlohmann::json& plane = (*truth_json_)["passes"][0]["slab_plane"];
  ASSERT_TRUE(j["slab"]["found"].get<bool>());
  const Eigen::Vector3d n(j["slab"]["normal"][0].get<double>(), j["slab"]["normal"][1].get<double>(),
                          j["slab"]["normal"][2].get<double>());
  const Eigen::Vector3d n_true(plane["normal"][0].get<double>(), plane["normal"][1].get<double>(),
                               plane["normal"][2].get<double>());
  EXPECT_LT(std::atan2(n.cross(n_true).norm(), n.dot(n_true)) * 180 / 3.14159265358979323846, 0.01);
  EXPECT_NEAR(j["slab"]["offset_mm"].get<double>(), plane["offset_mm"].get<double>(), 0.005);
  EXPECT_LT(j["slab"]["inlier_rms_mm"].get<double>(), 0.1);
  EXPECT_GT(j["slab"]["inliers"].get<std::int64_t>(), 0);
}

TEST_F(CliClean, JsonCountsAddUpToTheInputAndMatchTheFiles) {
  const nlohmann::json j = clean("counts");
  EXPECT_EQ(j["schema"], "osteon.clean/1");
  EXPECT_EQ(j["unit"], "mm");
  EXPECT_EQ(j["scan"]["points"], scan_->n_points());
  EXPECT_EQ(j["options"]["growth_radius_mm"], 2.5);
  EXPECT_EQ(j["options"]["slab_margin_mm"], 0.5);
  const std::int64_t input = j["points"]["input"], kept = j["points"]["kept"],
                     removed = j["points"]["removed"];
  EXPECT_EQ(input, scan_->n_points());
  EXPECT_EQ(kept + removed, input);
  std::int64_t sum = 0;
  std::array<std::int64_t, 6> by_code{};
  const std::vector<int> verdict = verdicts("counts");
  ASSERT_EQ(verdict.size(), static_cast<std::size_t>(input));
  for (int v : verdict) ++by_code[static_cast<std::size_t>(v)];
  EXPECT_EQ(by_code[0], kept);
  for (const auto& [rule, code] : j["rule_codes"].items()) {
    if (rule == "kept") continue;
    ASSERT_TRUE(j["removed_by"].contains(rule)) << rule;
    const std::int64_t n = j["removed_by"][rule];
    sum += n;
    EXPECT_EQ(n, by_code[code.get<std::size_t>()]) << rule;
  }
  EXPECT_EQ(sum, removed);
  EXPECT_EQ(j["rule_codes"]["crop"], 1);
  EXPECT_EQ(j["rule_codes"]["small_cluster"], 5);
  EXPECT_GT(j["removed_by"]["slab_band"].get<std::int64_t>(), 10000);
  EXPECT_EQ(j["removed_by"]["crop"], 0);  // no --crop-box
  EXPECT_EQ(j["clusters"]["bone_points"], kept);
  EXPECT_GE(j["clusters"]["count"].get<int>(), 1);
  ASSERT_TRUE(j["blobs"].is_array());
  for (const char* phase : {"load", "crop", "slab", "plasticine", "clusters", "clean", "write", "total"}) {
    EXPECT_TRUE(j["timings_s"][phase].is_number()) << phase;
  }
  EXPECT_EQ(j["outputs"]["kept"], dir_->file("counts_kept.ply"));
}

TEST_F(CliClean, SameOutputTwice) {
  const nlohmann::json a = clean("first", kCoarseRadii + " --seed 7");
  const nlohmann::json b = clean("second", kCoarseRadii + " --seed 7");
  for (const char* suffix : {"_kept.ply", "_removed.ply"}) {
    const std::string x = test::slurp(dir_->file(std::string("first") + suffix));
    EXPECT_FALSE(x.empty());
    EXPECT_TRUE(x == test::slurp(dir_->file(std::string("second") + suffix))) << suffix;
  }
  nlohmann::json ja = a, jb = b;
  for (nlohmann::json* j : {&ja, &jb}) {
    for (const char* key : {"timings_s", "cpu_s", "outputs"}) j->erase(key);
  }
  EXPECT_EQ(ja, jb);
}

TEST_F(CliClean, CropBoxAndFloatOutput) {
  // A float32 copy of the scan: --out keeps float32 (WriteOptions::float32_when_exact).
  PointCloud f = *scan_;
  f.P = f.P.cast<float>().cast<double>();
  f.N = f.N.cast<float>().cast<double>();
  const std::string float_path = dir_->file("float_scan.ply");
  WriteOptions write;
  write.float32_when_exact = true;
  write_point_cloud(float_path, f, write);
  // Crop away the points with the largest x (a slab edge, and maybe some bone).
  const double cut = f.P.col(0).maxCoeff() - 5;
  const std::string box = " --crop-box -1e9 -1e9 -1e9 " + std::to_string(cut) + " 1e9 1e9";
  const std::string out = dir_->file("float_kept.ply");
  const auto r = run_osteon("clean " + shell_quote(float_path) + " --out " + shell_quote(out) + " --json" +
                            kCoarseRadii + box);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const nlohmann::json j = nlohmann::json::parse(r.out);
  const auto expected_crop =
      static_cast<std::int64_t>((f.P.col(0).array() > std::stod(std::to_string(cut))).count());
  EXPECT_GT(expected_crop, 0);
  EXPECT_EQ(j["removed_by"]["crop"], expected_crop);
  ASSERT_TRUE(j["options"]["crop_box_mm"].is_object());
  const std::string header = test::slurp(out).substr(0, 600);
  EXPECT_NE(header.find("property float x"), std::string::npos) << header;
  EXPECT_NE(header.find("property float nx"), std::string::npos) << header;
  EXPECT_EQ(read_point_cloud(out).n_points(), j["points"]["kept"].get<std::int64_t>());
}

// The sparse pass with the default foot size grows no plasticine: that must be said, not silent.
TEST_F(CliClean, NoQualifyingFootIsReported) {
  const nlohmann::json j = clean("default_foot", " --growth-radius-mm 2.5 --cluster-tolerance-mm 2.5");
  EXPECT_EQ(j["blobs"].size(), 0u);
  bool reported = false;
  for (const auto& d : j["diagnostics"]) reported = reported || d["code"] == "recon.clean.no_plasticine_foot";
  EXPECT_TRUE(reported) << j["diagnostics"].dump();
  // With the foot size scaled to the spacing, blobs grow and nothing is reported.
  const nlohmann::json scaled = clean("scaled_foot");
  EXPECT_GT(scaled["blobs"].size(), 0u);
  for (const auto& d : scaled["diagnostics"]) EXPECT_NE(d["code"], "recon.clean.no_plasticine_foot");
}

TEST_F(CliClean, HumanSummary) {
  const auto r = run_osteon("clean " + shell_quote(scan_path_) + " --out " +
                            shell_quote(dir_->file("human.ply")) + kCoarseRadii);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_EQ(r.err, "");
  for (const char* part : {"points,", "kept", "slab_band", "slab plane", "clusters", "time"}) {
    EXPECT_NE(r.out.find(part), std::string::npos) << part << " in\n" << r.out;
  }
  EXPECT_LE(line_count(r.out), 10u) << r.out;
}

// Exit code 1, nothing on stdout, one line on stderr naming the file or the flag.
TEST_F(CliClean, BadInputExitsOneWithOneLine) {
  const std::string empty = dir_->file("empty.ply");
  test::write_text(empty, "");
  const std::string no_points = dir_->file("no_points.ply");
  test::write_text(no_points,
                   "ply\nformat ascii 1.0\nelement vertex 0\nproperty float x\nproperty float y\n"
                   "property float z\nend_header\n");
  const std::string no_normals = dir_->file("no_normals.ply");
  PointCloud bare = *scan_;
  bare.N.resize(0, 3);
  write_point_cloud(no_normals, bare);
  const std::string out = " --out " + shell_quote(dir_->file("bad_out.ply"));
  const std::string scan = shell_quote(scan_path_);
  struct Case {
    std::string args, named;
  };
  const std::vector<Case> cases = {
      {"clean /nonexistent/pass1.ply" + out, "/nonexistent/pass1.ply"},
      {"clean " + shell_quote(empty) + out, empty},
      {"clean " + shell_quote(no_points) + out, no_points},
      {"clean " + shell_quote(no_normals) + out, no_normals},
      {"clean " + scan + out + " --slab-margin-mm -1", "--slab-margin-mm"},
      {"clean " + scan + out + " --foot-height-mm 0.2", "--foot-height-mm"},
      {"clean " + scan + out + " --smooth-angle-deg 200", "--smooth-angle-deg"},
      {"clean " + scan + out + " --seed -1", "--seed"},
      {"clean " + scan + out + " --crop-box 0 0 0 -1 1 1", "--crop-box"},
      {"clean " + scan + out + " --crop-box 0 0 0 1 1", "--crop-box"},
      {"clean " + scan + out + " --min-bone-points 1000000" + kCoarseRadii, "--min-bone-points"},
      {"clean " + scan + " --out " + scan, "--out"},
      {"clean " + scan + " --out " + shell_quote(dir_->file("x.xyz")), "--out"},
      {"clean " + scan + out + " --removed " + shell_quote(dir_->file("bad_out.ply")), "--removed"},
      {"clean " + scan + out + " --unit furlong", "--unit"},
      {"clean " + scan, "--out"},
  };
  for (const Case& c : cases) {
    const auto r = run_osteon(c.args);
    EXPECT_EQ(r.exit_code, 1) << c.args << ": " << r.err;
    EXPECT_EQ(line_count(r.err), 1u) << c.args << ": " << r.err;
    EXPECT_NE(r.err.find(c.named), std::string::npos) << c.args << ": " << r.err;
    EXPECT_EQ(r.out, "") << c.args;
  }
  EXPECT_FALSE(std::ifstream(dir_->file("bad_out.ply")).good());  // nothing written on failure
  // The same cloud without normals goes through with plasticine removal off.
  const auto r =
      run_osteon("clean " + shell_quote(no_normals) + out + " --no-plasticine --json" + kCoarseRadii);
  EXPECT_EQ(r.exit_code, 0) << r.err;
}

}  // namespace
}  // namespace osteon
