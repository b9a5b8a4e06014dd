// `osteon recon` as a user runs it: two simulated passes of the tibia with landmark files,
// through the whole pipeline; poses.json against truth.json, provenance.json's hashes against
// the files, --from reproducing the outputs byte for byte, --config, and bad input.
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "osteon/core/hash.h"
#include "osteon/core/io.h"
#include "run_command.h"
#include "test_paths.h"

namespace osteon {
namespace {

using test::run_osteon;
using test::shell_quote;

constexpr double kPi = 3.14159265358979323846;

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

nlohmann::json read_json(const std::string& path) {
  std::ifstream in(path);
  return nlohmann::json::parse(in);
}

// Fixed landmark picking noise of pass 2 [mm].
const double kNoise[4][3] = {{0.10, -0.05, 0.08}, {-0.07, 0.12, -0.03}, {0.04, 0.06, -0.11}, {-0.09, -0.08, 0.05}};

// Two scan-sim passes of the tibia at 1 mm spacing (about 40 000 points each), four landmarks
// (extreme vertices) per pass from truth.json, and one full run of `osteon recon` shared by the
// tests (Poisson at depth 7 and one coarse level keep it to seconds).
class CliRecon : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new test::TempDir();
    const std::string bone = test::fixture_path("bones/tibia_L_VHF.ply");
    const TriMesh mesh = read_mesh(bone);
    Eigen::Index i[4];
    mesh.V.col(2).minCoeff(&i[0]);
    mesh.V.col(2).maxCoeff(&i[1]);
    mesh.V.col(0).minCoeff(&i[2]);
    mesh.V.col(1).maxCoeff(&i[3]);
    const char* names[4] = {"distal", "proximal", "medial", "anterior"};
    std::string csv = "name,x,y,z\n";
    for (int k = 0; k < 4; ++k)
      csv += std::string(names[k]) + "," + g17(mesh.V(i[k], 0)) + "," + g17(mesh.V(i[k], 1)) + "," + g17(mesh.V(i[k], 2)) + "\n";
    test::write_text(dir_->file("mesh_landmarks.csv"), csv);
    const auto sim = run_osteon("scan-sim " + shell_quote(bone) + " --out " + shell_quote(dir_->file("sim")) +
                                " --passes 2 --spacing-mm 1 --seed 17 --landmarks " + shell_quote(dir_->file("mesh_landmarks.csv")));
    ASSERT_EQ(sim.exit_code, 0) << sim.err;
    const nlohmann::json truth = read_json(dir_->file("sim/truth.json"));
    for (int pass = 0; pass < 2; ++pass) {
      std::string marks = "name,x,y,z\n";
      const nlohmann::json& list = truth["passes"][static_cast<std::size_t>(pass)]["landmarks"];
      ASSERT_EQ(list.size(), 4u);
      for (std::size_t k = 0; k < list.size(); ++k) {
        marks += list[k]["name"].get<std::string>();
        for (std::size_t a = 0; a < 3; ++a)
          marks += "," + g17(list[k]["position_mm"][a].get<double>() + (pass == 1 ? kNoise[k][a] : 0.0));
        marks += "\n";
      }
      test::write_text(landmarks(pass + 1), marks);
    }
    truth_pose_ = new Eigen::Isometry3d(transform_from_json(truth["passes"][1]["first_pass_from_pass"]));
    first_ = new test::CommandResult(run_osteon("recon" + inputs() + " --out " + shell_quote(dir_->file("run1")) + kSurface));
  }
  static void TearDownTestSuite() {
    delete first_;
    delete truth_pose_;
    delete dir_;
  }
  static std::string scan(int k) { return dir_->file("sim/pass" + std::to_string(k) + ".ply"); }
  static std::string landmarks(int k) { return dir_->file("pass" + std::to_string(k) + "_landmarks.csv"); }
  static std::string inputs() {
    return " --scan " + shell_quote(scan(1)) + " --scan " + shell_quote(scan(2)) + " --landmarks " +
           shell_quote(landmarks(1)) + " --landmarks " + shell_quote(landmarks(2));
  }
  static constexpr const char* kSurface = " --depth 7 --lod 3:0.3";

  static test::TempDir* dir_;
  static Eigen::Isometry3d* truth_pose_;
  static test::CommandResult* first_;
};
test::TempDir* CliRecon::dir_ = nullptr;
Eigen::Isometry3d* CliRecon::truth_pose_ = nullptr;
test::CommandResult* CliRecon::first_ = nullptr;

TEST_F(CliRecon, PosesMatchTheTruthAndProvenanceHashesTheInputs) {
  ASSERT_EQ(first_->exit_code, 0) << first_->err;
  const std::string run = dir_->file("run1");
  for (const char* name : {"cloud.ply", "poisson.ply", "lod_3.000_0.300.ply", "poses.json", "provenance.json", "recon.json"})
    EXPECT_TRUE(std::filesystem::exists(run + "/" + name)) << name;

  const nlohmann::json poses = read_json(run + "/poses.json");
  EXPECT_EQ(poses["schema"], "osteon.poses/1");
  ASSERT_EQ(poses["passes"].size(), 2u);
  EXPECT_EQ(poses["passes"][0]["source"], "reference");
  EXPECT_EQ(transform_from_json(poses["passes"][0]["first_from_pass"]).matrix(), Eigen::Matrix4d::Identity());
  const nlohmann::json& p2 = poses["passes"][1];
  EXPECT_EQ(p2["source"], "landmarks");
  EXPECT_EQ(p2["converged"], true);
  const Eigen::Isometry3d pose = transform_from_json(p2["first_from_pass"]);
  const double rot = Eigen::AngleAxisd(pose.linear() * truth_pose_->linear().transpose()).angle() * 180 / kPi;
  // Translation error at the bone: pass 2's (cleaned, merged) points' centroid.
  const PointCloud pass2 = read_point_cloud(scan(2));
  const Eigen::Vector3d c2 = pass2.P.colwise().mean().transpose();
  const double at_bone = (pose * c2 - *truth_pose_ * c2).norm();
  std::printf("[ recon    ] pass 2: rotation error %.3g deg, %.3g mm at the bone; ICP RMS %.4f mm, overlap %.3f\n", rot,
              at_bone, p2["icp"]["rms_mm"].get<double>(), p2["icp"]["overlap_fraction"].get<double>());
  EXPECT_LT(rot, 0.01);
  EXPECT_LT(at_bone, 0.01);
  EXPECT_EQ(p2["landmarks"]["names"].size(), 4u);
  EXPECT_LT(p2["landmarks"]["rms_mm"].get<double>(), 0.25);

  const nlohmann::json prov = read_json(run + "/provenance.json");
  EXPECT_EQ(prov["schema"], "osteon.provenance/1");
  ASSERT_EQ(prov["inputs"]["scans"].size(), 2u);
  ASSERT_EQ(prov["inputs"]["landmarks"].size(), 2u);
  for (int k = 0; k < 2; ++k) {
    EXPECT_EQ(prov["inputs"]["scans"][k]["sha256"], sha256_file_hex(scan(k + 1)));
    EXPECT_EQ(prov["inputs"]["landmarks"][k]["sha256"], sha256_file_hex(landmarks(k + 1)));
  }
  for (const auto& [key, out] : prov["outputs"].items())
    EXPECT_EQ(out["sha256"], sha256_file_hex(out["path"].get<std::string>())) << key;
  EXPECT_EQ(prov["parameters"]["poisson"]["depth"], 7);
  EXPECT_EQ(prov["parameters"]["remesh"]["levels"][0]["edge_length_mm"], 3.0);
  EXPECT_TRUE(prov["libraries"].contains("Eigen"));
  EXPECT_FALSE(prov["osteon"]["version"].get<std::string>().empty());
  EXPECT_NE(prov["command"].get<std::string>().find("recon"), std::string::npos);
  EXPECT_EQ(prov["status"], "ok");

  // The surfaces are closed.
  const nlohmann::json summary = read_json(run + "/recon.json");
  EXPECT_EQ(summary["status"], "ok");
  EXPECT_EQ(summary["stages"]["poisson"]["closed"], true);
  EXPECT_EQ(summary["stages"]["levels"][0]["closed"], true);
  // Progress went to stderr as log lines (not a terminal here), the summary to stdout.
  EXPECT_NE(first_->err.find("osteon recon: [  0%] clean pass 1"), std::string::npos) << first_->err;
  EXPECT_NE(first_->err.find("[100%] done"), std::string::npos) << first_->err;
  for (const char* part : {"clean    pass 1", "align    pass 2", "merge", "filter", "poisson", "lod1", "lod_3.000_0.300.ply", "time"})
    EXPECT_NE(first_->out.find(part), std::string::npos) << part << "\n" << first_->out;
}

TEST_F(CliRecon, FromReproducesTheOutputsByteForByte) {
  ASSERT_EQ(first_->exit_code, 0) << first_->err;
  const std::string again = dir_->file("run2");
  const auto r = run_osteon("recon --from " + shell_quote(dir_->file("run1/provenance.json")) + " --out " +
                            shell_quote(again) + " --quiet --threads 1");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  // --quiet silences the progress; warnings (here: sparse-scan plasticine feet) still show.
  EXPECT_EQ(r.err.find("%]"), std::string::npos) << r.err;
  for (const char* name : {"poses.json", "cloud.ply", "poisson.ply", "lod_3.000_0.300.ply"})
    EXPECT_EQ(test::slurp(dir_->file("run1/") + name), test::slurp(again + "/" + name)) << name;
  const nlohmann::json prov = read_json(again + "/provenance.json");
  EXPECT_EQ(prov["parameters"]["threads"], 1);  // the flag overrides the recorded value
  EXPECT_EQ(prov["inputs"], read_json(dir_->file("run1/provenance.json"))["inputs"]);
}

TEST_F(CliRecon, FromRefusesAChangedInput) {
  ASSERT_EQ(first_->exit_code, 0) << first_->err;
  // A copy of the run whose landmark file then changes.
  const std::string marks = dir_->file("edited_landmarks.csv");
  std::filesystem::copy_file(landmarks(2), marks);
  const std::string run = dir_->file("run_edit");
  auto r = run_osteon("recon --scan " + shell_quote(scan(1)) + " --scan " + shell_quote(scan(2)) + " --landmarks " +
                      shell_quote(landmarks(1)) + " --landmarks " + shell_quote(marks) +
                      " --no-poisson --quiet --out " + shell_quote(run));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  test::write_text(marks, test::slurp(marks) + "# edited\n");
  r = run_osteon("recon --from " + shell_quote(run + "/provenance.json") + " --out " + shell_quote(dir_->file("run_edit2")));
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("edited_landmarks.csv: has changed since"), std::string::npos) << r.err;
  EXPECT_FALSE(std::filesystem::exists(dir_->file("run_edit2/poses.json")));
}

TEST_F(CliRecon, ConfigSetsParametersAndFlagsOverrideIt) {
  const std::string config = dir_->file("config.json");
  test::write_text(config, R"({"outliers": {"k": 8, "alpha": 2.5}, "icp": {"max_iterations": 60}, "poisson": {"enabled": false}})");
  const std::string run = dir_->file("run_config");
  const auto r = run_osteon("recon" + inputs() + " --config " + shell_quote(config) + " --outlier-k 12 --quiet --json --out " +
                            shell_quote(run));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const nlohmann::json prov = read_json(run + "/provenance.json");
  EXPECT_EQ(prov["parameters"]["outliers"]["k"], 12);  // the flag wins
  EXPECT_EQ(prov["parameters"]["outliers"]["alpha"], 2.5);
  EXPECT_EQ(prov["parameters"]["icp"]["max_iterations"], 60);
  EXPECT_EQ(prov["parameters"]["poisson"]["enabled"], false);
  EXPECT_FALSE(std::filesystem::exists(run + "/poisson.ply"));
  EXPECT_EQ(nlohmann::json::parse(r.out)["schema"], "osteon.recon/1");

  // Unknown or mistyped parameters name the file and the parameter.
  test::write_text(config, R"({"icp": {"max_iteration": 60}})");
  auto bad = run_osteon("recon" + inputs() + " --config " + shell_quote(config) + " --out " + shell_quote(run));
  EXPECT_EQ(bad.exit_code, 1);
  EXPECT_NE(bad.err.find("unknown parameter 'icp.max_iteration'"), std::string::npos) << bad.err;
  test::write_text(config, R"({"outliers": {"k": "eight"}})");
  bad = run_osteon("recon" + inputs() + " --config " + shell_quote(config) + " --out " + shell_quote(run));
  EXPECT_EQ(bad.exit_code, 1);
  EXPECT_NE(bad.err.find("parameter outliers.k must be an integer"), std::string::npos) << bad.err;
}

TEST_F(CliRecon, BadInputExitsOneNamingThePass) {
  const std::string out = " --quiet --out " + shell_quote(dir_->file("bad"));
  // A pass without normals.
  PointCloud bare = read_point_cloud(scan(2));
  bare.N.resize(0, 3);
  write_point_cloud(dir_->file("bare.ply"), bare);
  auto r = run_osteon("recon --scan " + shell_quote(scan(1)) + " --scan " + shell_quote(dir_->file("bare.ply")) + out);
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("bare.ply: has no normals"), std::string::npos) << r.err;

  // A pass that is all slab: pass 1's points lower than 0.3 mm above its support (clean --removed
  // gives them: slab_band).
  const auto clean = run_osteon("clean " + shell_quote(scan(1)) + " --out " + shell_quote(dir_->file("kept.ply")) +
                                " --removed " + shell_quote(dir_->file("removed.ply")));
  ASSERT_EQ(clean.exit_code, 0) << clean.err;
  PointCloud removed = read_point_cloud(dir_->file("removed.ply"));
  std::vector<std::int64_t> slab;
  for (const ScalarField& f : removed.scalars)
    if (f.name == "removed_by")
      for (Eigen::Index i = 0; i < f.values.size(); ++i)
        if (f.values[i] == 2) slab.push_back(i);
  PointCloud slab_only = select_points(removed, slab);
  slab_only.scalars.clear();
  write_point_cloud(dir_->file("slab.ply"), slab_only);
  r = run_osteon("recon --scan " + shell_quote(dir_->file("slab.ply")) + " --scan " + shell_quote(scan(2)) + out);
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("pass 1 ('" + dir_->file("slab.ply") + "'): no bone found"), std::string::npos) << r.err;
  EXPECT_FALSE(std::filesystem::exists(dir_->file("bad/poses.json")));

  // Landmark names that do not match.
  test::write_text(dir_->file("other.csv"), "name,x,y,z\na,0,0,0\nb,1,0,0\nc,0,1,0\n");
  r = run_osteon("recon --scan " + shell_quote(scan(1)) + " --scan " + shell_quote(scan(2)) + " --landmarks " +
                 shell_quote(landmarks(1)) + " --landmarks " + shell_quote(dir_->file("other.csv")) + out);
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("other.csv' and '" + landmarks(1) + "' have 0 landmark names in common"), std::string::npos) << r.err;

  // No overlap: an initial pose 1 m away; ICP fails, no poses.json, the clean stage's report kept.
  test::write_text(dir_->file("far.txt"), "1 0 0 1000\n0 1 0 0\n0 0 1 0\n0 0 0 1\n");
  r = run_osteon("recon --scan " + shell_quote(scan(1)) + " --scan " + shell_quote(scan(2)) + " --initial " +
                 shell_quote(dir_->file("far.txt")) + out + " --json");
  EXPECT_EQ(r.exit_code, 1);
  // --json: recon.json on stdout also after a failure, so a script can read what failed.
  const nlohmann::json printed = nlohmann::json::parse(r.out, nullptr, false);
  ASSERT_FALSE(printed.is_discarded()) << r.out;
  EXPECT_EQ(printed["status"], "failed");
  EXPECT_EQ(printed["failed_stage"], "align");
  EXPECT_NE(r.err.find("pass 2 ('" + scan(2) + "'): ICP onto pass 1"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("recon.icp.no_overlap"), std::string::npos) << r.err;
  EXPECT_FALSE(std::filesystem::exists(dir_->file("bad/poses.json")));
  const nlohmann::json summary = read_json(dir_->file("bad/recon.json"));
  EXPECT_EQ(summary["status"], "failed");
  EXPECT_EQ(summary["failed_stage"], "align");
  EXPECT_EQ(summary["stages"]["clean"].size(), 2u);

  // Counts and flags.
  r = run_osteon("recon --scan " + shell_quote(scan(1)) + " --scan " + shell_quote(scan(2)) + " --landmarks " +
                 shell_quote(landmarks(1)) + out);
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("--landmarks must be given once per --scan"), std::string::npos) << r.err;
  r = run_osteon("recon" + inputs() + " --trim-fraction 2" + out);
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("--trim-fraction must be"), std::string::npos) << r.err;
  r = run_osteon("recon" + inputs() + " --lod 1" + out);
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("--lod"), std::string::npos) << r.err;
}

}  // namespace
}  // namespace osteon
