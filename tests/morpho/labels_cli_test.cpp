// osteon morpho labels make / transfer / check, run as a user runs them.
#include "osteon/core/atomic_file.h"
#include "osteon/core/io.h"
#include "osteon/sim/analytic_shapes.h"
#include "run_command.h"
#include "test_paths.h"

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <cmath>
#include <filesystem>
#include <string>

namespace osteon {
namespace {

using test::run_osteon;
using test::shell_quote;

// A Slicer markups file with one curve of `type` in RAS.
std::string curve_markup(const std::string& type, const std::string& name, const std::vector<Eigen::Vector3d>& points) {
  nlohmann::json cps = nlohmann::json::array();
  for (const auto& p : points) cps.push_back({{"position", {-p.x(), -p.y(), p.z()}}, {"positionStatus", "defined"}});
  nlohmann::json j{{"@schema",
                    "https://raw.githubusercontent.com/slicer/slicer/master/Modules/Loadable/Markups/Resources/Schema/"
                    "markups-schema-v1.0.3.json#"},
                   {"markups", {{{"type", type}, {"name", name}, {"coordinateSystem", "RAS"}, {"controlPoints", cps}}}}};
  return j.dump(1);
}

TEST(CliLabels, MakeTransferCheckOnASphere) {
  test::TempDir dir;
  const double R = 10, z0 = 6;
  write_mesh(dir.file("sphere.ply"), sim::make_icosphere(R, 4));
  std::vector<Eigen::Vector3d> loop, line;
  const double rho = std::sqrt(R * R - z0 * z0);
  for (int i = 0; i < 24; ++i) loop.emplace_back(rho * std::cos(0.26 * i + 0.1), rho * std::sin(0.26 * i + 0.1), z0);
  for (int i = 0; i < 5; ++i) line.emplace_back(R * std::sin(0.5 + 0.4 * i), 0, R * std::cos(0.5 + 0.4 * i));
  test::write_text(dir.file("cap.mrk.json"), curve_markup("ClosedCurve", "cap", loop));
  test::write_text(dir.file("line.mrk.json"), curve_markup("Curve", "meridian", line));
  test::write_text(dir.file("lm.csv"), "name,x,y,z\npole,0,0,10.5\nsouth,0,0,-10\n");
  const std::string labels = dir.file("labels.json");

  auto r = run_osteon("morpho labels make --surface " + shell_quote(dir.file("sphere.ply")) + " --landmarks " +
                      shell_quote(dir.file("lm.csv")) + " --region " + shell_quote("cap=" + dir.file("cap.mrk.json") + ":pole") +
                      " --line " + shell_quote("meridian=" + dir.file("line.mrk.json")) +
                      " --parent pole=cap --notes 'cap=test cap' --sample-id S1 --out " + shell_quote(labels));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("(2 landmarks, 1 regions, 1 lines"), std::string::npos) << r.out;

  r = run_osteon("morpho labels check " + shell_quote(labels));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("valid osteon.labels/1"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("landmark pole (in cap)"), std::string::npos) << r.out;

  r = run_osteon("morpho labels transfer " + shell_quote(labels) + " " + shell_quote(dir.file("sphere.ply")) +
                 " --json --out " + shell_quote(dir.file("mesh_labels.json")));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j["schema"], "osteon.mesh_labels/1");
  const double area = j["regions"][0]["area_mm2"].get<double>();
  const double total = j["surface_area_mm2"].get<double>();
  // The cap's share of the mesh is the sphere's h / 2R (the loop sits at z0 after the RAS flip).
  EXPECT_NEAR(area / total, (R - z0) / (2 * R), 2e-3) << r.out;
  EXPECT_TRUE(j["regions"][0]["seeded"].get<bool>());
  EXPECT_TRUE(j["lines"][0]["connected"].get<bool>());
  EXPECT_NEAR(j["landmarks"][0]["moved_mm"].get<double>(), 0, 1e-9);  // anchored on this very mesh
  const auto full = nlohmann::json::parse(read_file(dir.file("mesh_labels.json")));
  EXPECT_EQ(full["regions"][0]["faces"].size(), j["regions"][0]["n_faces"].get<std::size_t>());

  // Errors name the file or flag and the problem.
  r = run_osteon("morpho labels make --surface " + shell_quote(dir.file("sphere.ply")) + " --line " +
                 shell_quote("cap=" + dir.file("cap.mrk.json")) + " --out " + shell_quote(dir.file("x.json")));
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find(dir.file("cap.mrk.json") + ": curve 'cap' is a ClosedCurve"), std::string::npos) << r.err;
  r = run_osteon("morpho labels make --surface " + shell_quote(dir.file("sphere.ply")) + " --region " +
                 shell_quote("cap=" + dir.file("cap.mrk.json") + ":nowhere") + " --out " + shell_quote(dir.file("x.json")));
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("seed 'nowhere' is not a landmark"), std::string::npos) << r.err;
  EXPECT_FALSE(std::filesystem::exists(dir.file("x.json")));
  test::write_text(dir.file("bad.json"), R"({"schema": "osteon.labels/1", "world_from_bone": [[1,0,0,0],[0,1,0,0],[0,0,1,0],[0,0,0,1]],
    "labels": [{"name": "l", "kind": "line", "polyline_mm": [[0,0,0]]}]})");
  r = run_osteon("morpho labels check " + shell_quote(dir.file("bad.json")));
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find(dir.file("bad.json") + ": /labels/0/polyline_mm: a line needs at least 2 points"),
            std::string::npos)
      << r.err;
}

TEST(CliLabels, DemoLabelsAreValid) {
  const auto r = run_osteon("morpho labels check " + shell_quote(test::fixture_path("samples/tibia_demo/labels.json")));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  for (const char* name : {"region tibial_tuberosity", "region medial_malleolus", "region proximal_articular_surface",
                           "region damaged [damaged]", "line anterior_border"}) {
    EXPECT_NE(r.out.find(name), std::string::npos) << name << "\n" << r.out;
  }
}

}  // namespace
}  // namespace osteon
