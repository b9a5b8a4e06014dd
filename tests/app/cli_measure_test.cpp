// `osteon measure` as a user runs it: JSON schema and key order, the human summary, refusals
// for open meshes (exit code 0: the file is valid), the curvature PLY, and bad input (exit 1).
#include "osteon/core/io.h"
#include "run_command.h"
#include "test_paths.h"

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <algorithm>
#include <cmath>
#include <string>
#include <vector>

namespace osteon {
namespace {

using test::run_osteon;
using test::shell_quote;

std::size_t line_count(const std::string& text) {
  return static_cast<std::size_t>(std::count(text.begin(), text.end(), '\n'));
}

std::vector<std::string> keys_of(const nlohmann::ordered_json& j) {
  std::vector<std::string> keys;
  for (auto it = j.begin(); it != j.end(); ++it) keys.push_back(it.key());
  return keys;
}

// A unit box without its top (two triangles): one boundary loop of 4 edges.
const char* kOpenBoxObj =
    "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 1 0\nv 0 0 1\nv 1 0 1\nv 0 1 1\nv 1 1 1\n"
    "f 1 3 4\nf 1 4 2\n"          // bottom (z = 0), normal -z
    "f 1 2 6\nf 1 6 5\n"          // y = 0
    "f 3 7 8\nf 3 8 4\n"          // y = 1
    "f 1 5 7\nf 1 7 3\n"          // x = 0
    "f 2 4 8\nf 2 8 6\n";         // x = 1

TEST(CliMeasure, JsonOfABundledBoneHasTheSchemaInFixedOrder) {
  const std::string bone = test::fixture_path("bones/talus_L_VHF.ply");
  const auto r = run_osteon("measure --json " + shell_quote(bone));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_EQ(r.err, "");
  const auto j = nlohmann::ordered_json::parse(r.out);
  const std::vector<std::string> expected_keys = {
      "schema", "input", "area_mm2", "volume_mm3", "volume_status", "volume_reason", "signed_volume_mm3",
      "centroid_mm", "inertia_mm5", "principal_moments_mm5", "principal_axes", "principal_axis_skewness",
      "reference_point_mm", "curvature", "quality", "diagnostics"};
  EXPECT_EQ(keys_of(j), expected_keys);
  EXPECT_EQ(j["schema"], "osteon.measure/1");
  EXPECT_EQ(j["input"]["vertices"], 5539);
  EXPECT_EQ(j["input"]["faces"], 11074);
  // fixtures/README.md: area 6814 mm^2, volume 37585 mm^3.
  EXPECT_EQ(std::round(j["area_mm2"].get<double>()), 6814);
  EXPECT_EQ(std::round(j["volume_mm3"].get<double>()), 37585);
  EXPECT_EQ(j["volume_status"], "defined");
  EXPECT_TRUE(j["volume_reason"].is_null());
  ASSERT_EQ(j["inertia_mm5"].size(), 3u);
  for (int k = 0; k < 3; ++k) {
    ASSERT_EQ(j["inertia_mm5"][k].size(), 3u);
    const auto& axis = j["principal_axes"][k];
    const double norm = std::hypot(axis[0].get<double>(), axis[1].get<double>(), axis[2].get<double>());
    EXPECT_NEAR(norm, 1, 1e-12);
  }
  EXPECT_LE(j["principal_moments_mm5"][0].get<double>(), j["principal_moments_mm5"][1].get<double>());
  const auto& c = j["curvature"];
  EXPECT_EQ(c["vertices_defined"], 5539);
  EXPECT_NEAR(c["gauss_bonnet_characteristic"].get<double>(), 2.0, 1e-9);
  for (const char* key : {"mean_curvature_per_mm", "gaussian_curvature_per_mm2", "k1_per_mm", "k2_per_mm"}) {
    ASSERT_TRUE(c[key].is_object()) << key;
    EXPECT_EQ(keys_of(c[key]).front(), "count");
    EXPECT_GT(c[key]["total_weight"].get<double>(), 6800) << key;  // mixed areas cover the surface
  }
  const auto& q = j["quality"];
  EXPECT_EQ(q["angles_deg"]["histogram"]["edges_deg"].size(), 19u);
  EXPECT_EQ(q["angles_deg"]["summary"]["count"], 3 * 11074);
  EXPECT_TRUE(q["n_slivers"].is_number_integer());
  EXPECT_EQ(q["slivers"]["min_angle_threshold_deg"], 10.0);
  EXPECT_EQ(q["topology"]["closed"], true);
  EXPECT_EQ(q["topology"]["genus"], 0);
  EXPECT_EQ(q["self_intersections"]["checked"], true);
  EXPECT_EQ(q["self_intersections"]["n_intersecting_pairs"], 0);
  EXPECT_TRUE(j["diagnostics"].is_array());

  // --unit scales on read: the same file read as centimetres has 100x the area, 1000x the volume.
  const auto cm = run_osteon("measure --json --no-self-intersections --unit cm " + shell_quote(bone));
  ASSERT_EQ(cm.exit_code, 0) << cm.err;
  const auto jc = nlohmann::ordered_json::parse(cm.out);
  EXPECT_EQ(jc["input"]["scale_to_mm"], 10.0);
  EXPECT_NEAR(jc["area_mm2"].get<double>(), 100 * j["area_mm2"].get<double>(), 1e-9 * jc["area_mm2"].get<double>());
  EXPECT_NEAR(jc["volume_mm3"].get<double>(), 1000 * j["volume_mm3"].get<double>(),
              1e-9 * jc["volume_mm3"].get<double>());
  EXPECT_EQ(jc["quality"]["self_intersections"]["checked"], false);
  EXPECT_TRUE(jc["quality"]["self_intersections"]["n_intersecting_pairs"].is_null());
}

TEST(CliMeasure, HumanSummaryOfABone) {
  const auto r = run_osteon("measure " + shell_quote(test::fixture_path("bones/patella_L_VHF.ply")));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  for (const char* text : {"area                4048.61 mm^2", "volume              19595.2 mm^3", "centroid", "principal moments",
                           "median H", "min ", "slivers", "topology            closed, manifold, oriented, 1 component, genus 0",
                           "self-intersections  none"}) {
    EXPECT_NE(r.out.find(text), std::string::npos) << text << " missing from:\n" << r.out;
  }
}

TEST(CliMeasure, OpenMeshIsMeasuredWithTheVolumeRefusedAndExitCode0) {
  test::TempDir dir;
  const std::string path = dir.file("open_box.obj");
  test::write_text(path, kOpenBoxObj);
  const auto r = run_osteon("measure --json " + shell_quote(path));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto j = nlohmann::ordered_json::parse(r.out);
  EXPECT_NEAR(j["area_mm2"].get<double>(), 5.0, 1e-12);
  EXPECT_TRUE(j["volume_mm3"].is_null());
  EXPECT_TRUE(j["centroid_mm"].is_null());
  EXPECT_TRUE(j["principal_axes"].is_null());
  EXPECT_EQ(j["volume_status"], "open");
  EXPECT_EQ(j["volume_reason"], "volume undefined: mesh is not closed (1 boundary loop, 4 boundary edges)");
  EXPECT_EQ(j["curvature"]["vertices_undefined"]["boundary"], 4);
  EXPECT_EQ(j["quality"]["topology"]["boundary_loops"], 1);
  bool has_open = false;
  for (const auto& d : j["diagnostics"]) has_open = has_open || d["code"] == "volume.open";
  EXPECT_TRUE(has_open);

  const auto human = run_osteon("measure " + shell_quote(path));
  ASSERT_EQ(human.exit_code, 0) << human.err;
  EXPECT_NE(human.out.find("volume              n/a: mesh is not closed (1 boundary loop, 4 boundary edges)"),
            std::string::npos)
      << human.out;
  EXPECT_NE(human.out.find("open (1 boundary loop, 4 boundary edges)"), std::string::npos) << human.out;
}

TEST(CliMeasure, CurvatureOutIsAPlyWithScalarFieldsPerVertex) {
  test::TempDir dir;
  const std::string out = dir.file("talus_curvature.ply");
  const auto r = run_osteon("measure " + shell_quote(test::fixture_path("bones/talus_L_VHF.ply")) +
                            " --no-self-intersections --curvature-out " + shell_quote(out));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("self-intersections  not checked"), std::string::npos);
  const GeometryData data = read_geometry(out);
  EXPECT_EQ(data.mesh.n_vertices(), 5539);
  EXPECT_EQ(data.mesh.n_faces(), 11074);
  for (const char* name : {"mean_curvature_per_mm", "gaussian_curvature_per_mm2", "k1_per_mm", "k2_per_mm",
                           "mixed_area_mm2", "curvature_status", "k1_direction_x", "k2_direction_z"}) {
    const ScalarField* field = find_scalar(data.mesh.scalars, name);
    ASSERT_NE(field, nullptr) << name;
    EXPECT_TRUE(field->values.allFinite()) << name;  // closed bone: defined everywhere
  }
  const ScalarField* k1 = find_scalar(data.mesh.scalars, "k1_per_mm");
  const ScalarField* k2 = find_scalar(data.mesh.scalars, "k2_per_mm");
  EXPECT_TRUE((k1->values.array() >= k2->values.array()).all());

  // Measuring the written file again replaces the fields rather than failing on their names.
  const auto again = run_osteon("measure --no-self-intersections " + shell_quote(out) + " --curvature-out " +
                                shell_quote(dir.file("again.ply")));
  EXPECT_EQ(again.exit_code, 0) << again.err;
}

TEST(CliMeasure, BadInputIsExitCode1WithOneLine) {
  test::TempDir dir;
  const std::string points = dir.file("points.xyz");
  test::write_text(points, "0 0 0\n1 0 0\n0 1 0\n");
  for (const std::string& args : {std::string("measure /nonexistent/bone.ply"), "measure " + shell_quote(points),
                                  "measure " + shell_quote(points) + " --unit furlong", std::string("measure")}) {
    const auto r = run_osteon(args);
    EXPECT_EQ(r.exit_code, 1) << args;
    EXPECT_EQ(line_count(r.err), 1u) << args << ": " << r.err;
    EXPECT_EQ(r.out, "") << args;
  }
  const auto r = run_osteon("measure " + shell_quote(points));
  EXPECT_NE(r.err.find("holds points only"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find(points), std::string::npos) << r.err;
}

TEST(CliMeasure, AthensFemurVolumeRefusedForNonManifoldEdges) {
  OSTEON_REQUIRE_SHARED_DATA(path, "bones/femur_L_athens.ply");
  const auto r = run_osteon("measure --json " + shell_quote(path));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto j = nlohmann::ordered_json::parse(r.out);
  EXPECT_TRUE(j["volume_mm3"].is_null());
  EXPECT_EQ(j["volume_status"], "non_manifold");
  EXPECT_NE(j["volume_reason"].get<std::string>().find("2 non-manifold edges"), std::string::npos);
  EXPECT_GE(j["quality"]["self_intersections"]["n_intersecting_pairs"].get<int>(), 2);
}

}  // namespace
}  // namespace osteon
