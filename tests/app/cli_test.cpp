// The osteon executable as a user runs it: exit codes, messages, JSON output.
#include "osteon/core/hash.h"
#include "osteon/core/io.h"
#include "run_command.h"
#include "test_paths.h"

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <string>
#include <utility>
#include <vector>

namespace osteon {
namespace {

using test::run_osteon;
using test::shell_quote;

std::size_t line_count(const std::string& text) { return static_cast<std::size_t>(std::count(text.begin(), text.end(), '\n')); }

TEST(Cli, VersionNamesTheLibraries) {
  const auto r = run_osteon("--version");
  EXPECT_EQ(r.exit_code, 0);
  EXPECT_NE(r.out.find("osteon 0."), std::string::npos) << r.out;
  for (const char* lib : {"Embree 3.13", "CGAL 5.5", "PCL 1.13", "Eigen 3.4", "OpenMesh 9", "Ceres 2.1"}) {
    EXPECT_NE(r.out.find(lib), std::string::npos) << lib << " missing from:\n" << r.out;
  }
}

TEST(Cli, HelpListsSubcommands) {
  const auto r = run_osteon("--help");
  EXPECT_EQ(r.exit_code, 0);
  for (const char* command : {"info", "convert"}) EXPECT_NE(r.out.find(command), std::string::npos) << command;
  EXPECT_EQ(run_osteon("info --help").exit_code, 0);
}

TEST(Cli, UsageErrorIsExitCode1WithOneLine) {
  for (const char* args : {"", "info", "no-such-command", "info a.ply --no-such-flag"}) {
    const auto r = run_osteon(args);
    EXPECT_EQ(r.exit_code, 1) << args;
    EXPECT_EQ(line_count(r.err), 1u) << args << ": " << r.err;
    EXPECT_EQ(r.err.rfind("osteon: usage error: ", 0), 0u) << r.err;
  }
}

TEST(CliInfo, MissingFileIsOneClearLine) {
  const auto r = run_osteon("info /nonexistent/scan.ply");
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_EQ(r.out, "");
  EXPECT_EQ(r.err, "osteon: error: /nonexistent/scan.ply: no such file\n");
}

TEST(CliInfo, EveryBadFixtureGivesExitCode1AndOneLineNamingTheFile) {
  const auto bad_dir = std::filesystem::path(test::fixture_path("bad"));
  int checked = 0;
  for (const auto& entry : std::filesystem::directory_iterator(bad_dir)) {
    const std::string path = entry.path().string();
    if (entry.path().extension() == ".md") continue;
    const auto r = run_osteon("info " + shell_quote(path));
    EXPECT_EQ(r.exit_code, 1) << path << "\nstdout: " << r.out << "\nstderr: " << r.err;
    EXPECT_EQ(line_count(r.err), 1u) << path << ": " << r.err;
    EXPECT_NE(r.err.find(path), std::string::npos) << r.err;
    ++checked;
  }
  if (checked == 0) GTEST_SKIP() << "fixtures/bad is empty";
}

TEST(CliInfo, JsonDescribesARealBone) {
  const std::string bone = test::fixture_path("bones/talus_L_VHF.ply");
  const auto r = run_osteon("info --json " + shell_quote(bone));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j["schema"], "osteon.info/1");
  EXPECT_EQ(j["format"], "ply");
  EXPECT_EQ(j["encoding"], "binary_little_endian");
  EXPECT_EQ(j["kind"], "mesh");
  EXPECT_EQ(j["vertices"], 5539);
  EXPECT_EQ(j["faces"], 11074);
  EXPECT_EQ(j["unit_guess"]["unit"], "mm");
  EXPECT_NEAR(j["extent_mm"][0].get<double>(), 43.3, 0.05);  // SOURCES.md: 43.3, 59.5, 46.3
  EXPECT_NEAR(j["extent_mm"][1].get<double>(), 59.5, 0.05);
  EXPECT_EQ(j["topology"]["closed"], true);
  EXPECT_EQ(j["topology"]["genus"], 0);
  EXPECT_EQ(j["topology"]["euler_characteristic"], 2);
}

TEST(CliInfo, HumanSummaryShowsTopology) {
  const auto r = run_osteon("info " + shell_quote(test::fixture_path("bones/patella_L_VHF.ply")));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("3264 vertices, 6524 triangles"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("closed, manifold, consistently oriented"), std::string::npos) << r.out;
}

TEST(CliInfo, RangeScanInMetresIsFlaggedAndScaledByUnit) {
  OSTEON_REQUIRE_SHARED_DATA(scan, "scans/stanford_bunny/bun000.ply");
  auto r = run_osteon("info --json " + shell_quote(scan));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  auto j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j["kind"], "points");
  EXPECT_EQ(j["vertices"], 40256);
  EXPECT_EQ(j["unit_guess"]["unit"], "m");
  EXPECT_EQ(j["range_grid"]["cols"], 512);
  r = run_osteon("info --json --unit m " + shell_quote(scan));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  j = nlohmann::json::parse(r.out);
  EXPECT_NEAR(j["extent_mm"][0].get<double>(), 155.7, 0.1);  // SOURCES.md: 0.1557 m
}

TEST(CliConvert, RoundTripThroughEveryFormatKeepsTheMeshAndNeverTouchesTheInput) {
  test::TempDir dir;
  const std::string bone = test::fixture_path("bones/patella_L_VHF.ply");
  const std::string sha_before = sha256_file_hex(bone);
  for (const char* ext : {"obj", "off", "stl", "ply"}) {
    const std::string converted = dir.file(std::string("patella.") + ext);
    auto r = run_osteon("convert " + shell_quote(bone) + " " + shell_quote(converted));
    ASSERT_EQ(r.exit_code, 0) << ext << ": " << r.err;
    r = run_osteon("info --json " + shell_quote(converted));
    ASSERT_EQ(r.exit_code, 0) << ext << ": " << r.err;
    const auto j = nlohmann::json::parse(r.out);
    EXPECT_EQ(j["format"], ext);
    EXPECT_EQ(j["vertices"], 3264) << ext;
    EXPECT_EQ(j["faces"], 6524) << ext;
    EXPECT_EQ(j["topology"]["closed"], true) << ext;
  }
  EXPECT_EQ(sha256_file_hex(bone), sha_before);
}

TEST(CliConvert, BadUnitIsAClearError) {
  test::TempDir dir;
  const auto r = run_osteon("convert --unit parsec " + shell_quote(test::fixture_path("bones/patella_L_VHF.ply")) +
                            " " + shell_quote(dir.file("x.ply")));
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("--unit must be one of"), std::string::npos) << r.err;
  EXPECT_FALSE(std::filesystem::exists(dir.file("x.ply")));
}

TEST(CliConvert, TransformMovesPointsAndNormalsRigidlyFromTextOrAJsonPointer) {
  test::TempDir dir;
  const std::string bone = test::fixture_path("bones/patella_L_VHF.ply");
  const GeometryData original = read_geometry(bone);
  // 90 degrees about z, then 10 mm along x: (x, y, z) -> (10 - y, x, z).
  const std::string matrix = "0 -1 0 10\n1 0 0 0\n0 0 1 0\n0 0 0 1\n";
  std::ofstream(dir.file("m.txt")) << matrix;
  std::ofstream(dir.file("poses.json")) << R"({"passes": [{"mesh_from_pass": [[0,-1,0,10],[1,0,0,0],[0,0,1,0],[0,0,0,1]]}]})";
  for (const std::string& spec : {dir.file("m.txt"), dir.file("poses.json") + "#/passes/0/mesh_from_pass"}) {
    SCOPED_TRACE(spec);
    const std::string out = dir.file("moved.ply");
    const auto r = run_osteon("convert " + shell_quote(bone) + " " + shell_quote(out) + " --transform " + shell_quote(spec));
    ASSERT_EQ(r.exit_code, 0) << r.err;
    const GeometryData moved = read_geometry(out);
    ASSERT_EQ(moved.mesh.n_vertices(), original.mesh.n_vertices());
    EXPECT_EQ(moved.mesh.F, original.mesh.F);
    for (Eigen::Index v = 0; v < original.mesh.n_vertices(); ++v) {
      EXPECT_EQ(moved.mesh.V(v, 0), 10 - original.mesh.V(v, 1));  // exact: entries are 0 and ±1
      EXPECT_EQ(moved.mesh.V(v, 1), original.mesh.V(v, 0));
      EXPECT_EQ(moved.mesh.V(v, 2), original.mesh.V(v, 2));
    }
  }
  // Not rigid, too few numbers, a pointer to nothing, a missing file: one line each, no output.
  std::ofstream(dir.file("scale.txt")) << "2 0 0 0 0 2 0 0 0 0 2 0 0 0 0 1";
  std::ofstream(dir.file("short.txt")) << "1 0 0 0 0 1 0 0 0 0 1 0 0 0 0";
  const std::vector<std::pair<std::string, std::string>> bad = {
      {dir.file("scale.txt"), "is not a rigid transform"},
      {dir.file("short.txt"), "must hold exactly 16 numbers"},
      {dir.file("poses.json") + "#/passes/3/mesh_from_pass", "has no JSON value at"},
      {dir.file("nothing.txt"), "cannot open the --transform file"}};
  for (const auto& [spec, message] : bad) {
    SCOPED_TRACE(spec);
    const auto r = run_osteon("convert " + shell_quote(bone) + " " + shell_quote(dir.file("bad.ply")) + " --transform " +
                              shell_quote(spec));
    EXPECT_EQ(r.exit_code, 1);
    EXPECT_NE(r.err.find(message), std::string::npos) << r.err;
    EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
    EXPECT_FALSE(std::filesystem::exists(dir.file("bad.ply")));
  }
}

}  // namespace
}  // namespace osteon
