// `osteon deviation` as a user runs it: mesh files written from analytic shapes whose deviation
// is known (zero, the chord sagitta of an icosphere, a constant offset), signs, the text summary
// and bad input (exit code 1, one line on stderr).
#include "osteon/core/io.h"
#include "osteon/sim/analytic_shapes.h"
#include "run_command.h"
#include "test_paths.h"

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <Eigen/Geometry>

#include <algorithm>
#include <cmath>
#include <map>
#include <memory>
#include <string>
#include <utility>
#include <vector>

namespace osteon {
namespace {

using test::run_osteon;
using test::shell_quote;

constexpr double kPi = 3.14159265358979323846;

std::size_t line_count(const std::string& text) {
  return static_cast<std::size_t>(std::count(text.begin(), text.end(), '\n'));
}

std::vector<std::string> keys_of(const nlohmann::ordered_json& j) {
  std::vector<std::string> keys;
  for (auto it = j.begin(); it != j.end(); ++it) keys.push_back(it.key());
  return keys;
}

// Each face split into four at its edge midpoints, nothing moved: the same surface, 4x the faces.
TriMesh flat_midpoint_subdivision(const TriMesh& mesh) {
  std::map<std::pair<int, int>, int> midpoint;
  std::vector<Eigen::RowVector3d> V;
  for (Eigen::Index v = 0; v < mesh.n_vertices(); ++v) V.emplace_back(mesh.V.row(v));
  auto mid = [&](int a, int b) {
    const std::pair<int, int> key(std::min(a, b), std::max(a, b));
    auto it = midpoint.find(key);
    if (it != midpoint.end()) return it->second;
    V.emplace_back(0.5 * (mesh.V.row(a) + mesh.V.row(b)));
    const int index = static_cast<int>(V.size()) - 1;
    midpoint.emplace(key, index);
    return index;
  };
  TriMesh out;
  out.F.resize(4 * mesh.n_faces(), 3);
  for (Eigen::Index f = 0; f < mesh.n_faces(); ++f) {
    const int a = mesh.F(f, 0), b = mesh.F(f, 1), c = mesh.F(f, 2);
    const int ab = mid(a, b), bc = mid(b, c), ca = mid(c, a);
    out.F.row(4 * f) << a, ab, ca;
    out.F.row(4 * f + 1) << ab, b, bc;
    out.F.row(4 * f + 2) << ca, bc, c;
    out.F.row(4 * f + 3) << ab, bc, ca;
  }
  out.V.resize(static_cast<Eigen::Index>(V.size()), 3);
  for (std::size_t v = 0; v < V.size(); ++v) out.V.row(static_cast<Eigen::Index>(v)) = V[v];
  return out;
}

// For a mesh inscribed in the sphere of radius r about the origin: r minus the smallest distance
// from the origin to a face plane. That foot is the face's circumcentre (all corners are on the
// sphere), inside the face when it is acute, as on an icosphere: the mesh's deepest point, its
// chord sagitta.
double chord_sagitta_mm(const TriMesh& mesh, double r) {
  double nearest_plane = r;
  for (Eigen::Index f = 0; f < mesh.n_faces(); ++f) {
    const Eigen::Vector3d a = mesh.V.row(mesh.F(f, 0)), b = mesh.V.row(mesh.F(f, 1)), c = mesh.V.row(mesh.F(f, 2));
    const Eigen::Vector3d n = (b - a).cross(c - a).normalized();
    nearest_plane = std::min(nearest_plane, std::abs(n.dot(a)));
  }
  return r - nearest_plane;
}

class CliDeviation : public ::testing::Test {
 protected:
  void SetUp() override { dir_ = std::make_unique<test::TempDir>(); }
  std::string write(const std::string& name, const TriMesh& mesh) const {
    const std::string path = dir_->file(name);
    write_mesh(path, mesh);
    return path;
  }
  static nlohmann::ordered_json run_json(const std::string& args) {
    const auto r = run_osteon("deviation " + args + " --json");
    EXPECT_EQ(r.exit_code, 0) << r.err;
    EXPECT_EQ(r.err, "");
    return r.exit_code == 0 ? nlohmann::ordered_json::parse(r.out) : nlohmann::ordered_json();
  }
  std::unique_ptr<test::TempDir> dir_;
};

TEST_F(CliDeviation, MeshAgainstItselfIsZeroBothWaysWithTheSchemaInFixedOrder) {
  const std::string a = write("sphere.ply", sim::make_icosphere(10, 2));
  const auto j = run_json(shell_quote(a) + " " + shell_quote(a));
  ASSERT_FALSE(j.is_null());
  const std::vector<std::string> expected = {"schema",       "mesh",      "reference",  "unit",      "spacing_mm",
                                             "signed",       "mesh_to_reference",       "reference_to_mesh",
                                             "hausdorff",    "both_ways", "timings_s",  "cpu_s",     "threads",
                                             "diagnostics"};
  EXPECT_EQ(keys_of(j), expected);
  EXPECT_EQ(j["schema"], "osteon.deviation/1");
  EXPECT_EQ(j["unit"], "mm");
  EXPECT_EQ(j["spacing_mm"], 0.25);
  EXPECT_EQ(j["mesh"]["faces"], 320);
  EXPECT_EQ(j["reference"]["vertices"], 162);
  EXPECT_EQ(j["mesh"]["area_mm2"], j["reference"]["area_mm2"]);
  const double area = j["mesh"]["area_mm2"];
  EXPECT_GT(area, 0.97 * 4 * kPi * 100);  // inscribed: a little below the sphere's
  EXPECT_LT(area, 4 * kPi * 100);
  for (const char* side : {"mesh_to_reference", "reference_to_mesh"}) {
    const auto& s = j[side];
    EXPECT_GT(s["samples"].get<std::int64_t>(), 162) << side;  // vertices, edge and face nodes
    for (const char* key : {"mean_mm", "rms_mm", "sd_mm", "min_mm", "median_mm", "p90_mm", "p95_mm", "p99_mm",
                            "max_mm"}) {
      EXPECT_LE(s[key].get<double>(), 1e-12) << side << " " << key;
      EXPECT_GE(s[key].get<double>(), 0) << side << " " << key;
    }
    // Sampled max 0: the bound is the covering radius alone, at most spacing / sqrt(3).
    EXPECT_NEAR(s["max_upper_bound_mm"].get<double>(), s["covering_radius_mm"].get<double>(), 1e-12);
    EXPECT_LE(s["covering_radius_mm"].get<double>(), 0.25 / std::sqrt(3.0) + 1e-12);
    EXPECT_LE(s["max_subedge_mm"].get<double>(), 0.25);
    ASSERT_EQ(s["share_within"].size(), 7u);
    for (const auto& w : s["share_within"]) EXPECT_EQ(w["share"], 1.0);
    EXPECT_TRUE(s["mean_signed_mm"].is_null());
    EXPECT_TRUE(s["sign_undefined"].is_null());
    ASSERT_EQ(s["farthest_sample_mm"].size(), 3u);
  }
  EXPECT_LE(j["hausdorff"]["symmetric_mm"].get<double>(), 1e-12);
  EXPECT_LE(j["both_ways"]["rms_mm"].get<double>(), 1e-12);
  EXPECT_TRUE(j["diagnostics"].empty());
}

TEST_F(CliDeviation, RemeshingWithoutMovingTheSurfaceIsZero) {
  const TriMesh coarse = sim::make_icosphere(10, 1);
  const std::string a = write("coarse.ply", coarse);
  const std::string b = write("split.ply", flat_midpoint_subdivision(coarse));
  const auto j = run_json(shell_quote(a) + " " + shell_quote(b));
  ASSERT_FALSE(j.is_null());
  EXPECT_EQ(j["mesh"]["faces"], 80);
  EXPECT_EQ(j["reference"]["faces"], 320);
  EXPECT_NEAR(j["mesh"]["area_mm2"].get<double>(), j["reference"]["area_mm2"].get<double>(),
              1e-12 * j["mesh"]["area_mm2"].get<double>());
  // Different lattices on the same planes: every sample lies on the other mesh.
  EXPECT_LE(j["mesh_to_reference"]["max_mm"].get<double>(), 1e-12);
  EXPECT_LE(j["reference_to_mesh"]["max_mm"].get<double>(), 1e-12);
  EXPECT_LE(j["hausdorff"]["symmetric_mm"].get<double>(), 1e-12);
}

TEST_F(CliDeviation, CoarseIcosphereAgainstAFinerOneDeviatesByItsChordSagitta) {
  const double r = 10;
  const std::string coarse_path = write("level1.ply", sim::make_icosphere(r, 1));
  const std::string fine_path = write("level3.ply", sim::make_icosphere(r, 3));
  // From the files as written, so that the bounds use the coordinates the tool read.
  const double sag_coarse = chord_sagitta_mm(read_mesh(coarse_path), r);
  const double sag_fine = chord_sagitta_mm(read_mesh(fine_path), r);
  ASSERT_GT(sag_coarse, 0.4);
  ASSERT_LT(sag_fine, 0.05);
  const auto j = run_json(shell_quote(coarse_path) + " " + shell_quote(fine_path) + " --spacing-mm 0.1");
  ASSERT_FALSE(j.is_null());
  const auto& ab = j["mesh_to_reference"];
  const auto& ba = j["reference_to_mesh"];
  // The coarse mesh lies inside the fine one, which lies inside the sphere: a coarse point at
  // radius rho is within r - rho of the fine mesh (along its ray) and at least
  // r - sag_fine - rho from it. The deepest coarse point is sag_coarse below the sphere, so the
  // true one-sided Hausdorff distance is in [sag_coarse - sag_fine, sag_coarse].
  const double ab_max = ab["max_mm"], ab_bound = ab["max_upper_bound_mm"];
  EXPECT_LE(ab_max, sag_coarse + 1e-9);
  EXPECT_GE(ab_bound, sag_coarse - sag_fine);
  EXPECT_GE(ab_max, sag_coarse - sag_fine - ab["covering_radius_mm"].get<double>());
  EXPECT_NEAR(ab_bound - ab_max, ab["covering_radius_mm"].get<double>(), 1e-12);
  EXPECT_LE(ab["covering_radius_mm"].get<double>(), 0.1 / std::sqrt(3.0) + 1e-12);
  // Every fine point is within sag_coarse of the coarse mesh too (same ray argument).
  EXPECT_LE(ba["max_mm"].get<double>(), sag_coarse + 1e-9);
  EXPECT_GT(ba["max_mm"].get<double>(), 0.5 * sag_coarse);
  for (const auto* side : {&ab, &ba}) {
    const auto& s = *side;
    EXPECT_LE(s["mean_mm"].get<double>(), s["rms_mm"].get<double>());
    EXPECT_LE(s["median_mm"].get<double>(), s["p95_mm"].get<double>());
    EXPECT_LE(s["p95_mm"].get<double>(), s["max_mm"].get<double>());
    EXPECT_GT(s["mean_mm"].get<double>(), 0.1 * sag_coarse);
  }
  const double h = j["hausdorff"]["symmetric_mm"], h_bound = j["hausdorff"]["upper_bound_mm"];
  EXPECT_EQ(h, std::max(ab_max, ba["max_mm"].get<double>()));
  EXPECT_EQ(h_bound, std::max(ab_bound, ba["max_upper_bound_mm"].get<double>()));
  EXPECT_LE(h, h_bound);
  // Both ways: between the two one-sided means, weighted by the areas.
  const double mean = j["both_ways"]["mean_mm"];
  EXPECT_GE(mean, std::min(ab["mean_mm"].get<double>(), ba["mean_mm"].get<double>()));
  EXPECT_LE(mean, std::max(ab["mean_mm"].get<double>(), ba["mean_mm"].get<double>()));
}

TEST_F(CliDeviation, OffsetCopyDeviatesByTheOffsetEverywhere) {
  // A 10 mm square (4x4 cells) and its copy 0.7 mm above: every sample of either is 0.7 mm from
  // the other, edges included.
  TriMesh grid;
  const int n = 4;
  grid.V.resize((n + 1) * (n + 1), 3);
  for (int i = 0; i <= n; ++i) {
    for (int k = 0; k <= n; ++k) grid.V.row(i * (n + 1) + k) << 2.5 * k, 2.5 * i, 0;
  }
  grid.F.resize(2 * n * n, 3);
  for (int i = 0; i < n; ++i) {
    for (int k = 0; k < n; ++k) {
      const int v = i * (n + 1) + k;
      grid.F.row(2 * (i * n + k)) << v, v + 1, v + n + 2;
      grid.F.row(2 * (i * n + k) + 1) << v, v + n + 2, v + n + 1;
    }
  }
  TriMesh lifted = grid;
  lifted.V.col(2).array() += 0.7;
  const std::string a = write("grid.ply", grid), b = write("lifted.ply", lifted);
  const auto j = run_json(shell_quote(a) + " " + shell_quote(b) + " --tolerance-mm 0.5 0.7 1");
  ASSERT_FALSE(j.is_null());
  EXPECT_NEAR(j["mesh"]["area_mm2"].get<double>(), 100, 1e-12);
  for (const char* side : {"mesh_to_reference", "reference_to_mesh"}) {
    const auto& s = j[side];
    for (const char* key : {"mean_mm", "rms_mm", "min_mm", "median_mm", "max_mm"}) {
      EXPECT_NEAR(s[key].get<double>(), 0.7, 1e-12) << side << " " << key;
    }
    EXPECT_LE(s["sd_mm"].get<double>(), 1e-12);
    ASSERT_EQ(s["share_within"].size(), 3u);
    EXPECT_EQ(s["share_within"][0]["tolerance_mm"], 0.5);
    EXPECT_EQ(s["share_within"][0]["share"], 0.0);
    EXPECT_EQ(s["share_within"][2]["share"], 1.0);
  }
  EXPECT_NEAR(j["hausdorff"]["symmetric_mm"].get<double>(), 0.7, 1e-12);
}

TEST_F(CliDeviation, SignedDistancesSayWhichSideEachMeshIsOn) {
  const std::string inner = write("r10.ply", sim::make_icosphere(10, 3));
  const std::string outer = write("r10_5.ply", sim::make_icosphere(10.5, 3));
  const auto j = run_json(shell_quote(inner) + " " + shell_quote(outer) + " --signed");
  ASSERT_FALSE(j.is_null());
  EXPECT_EQ(j["signed"], true);
  const auto& ab = j["mesh_to_reference"];
  const auto& ba = j["reference_to_mesh"];
  EXPECT_EQ(ab["sign_undefined"], 0);
  EXPECT_EQ(ba["sign_undefined"], 0);
  // The inner sphere is inside the outer one (negative), the outer outside the inner (positive),
  // each everywhere: the bias is the mean distance with its sign.
  EXPECT_NEAR(ab["mean_signed_mm"].get<double>(), -ab["mean_mm"].get<double>(), 1e-12);
  EXPECT_NEAR(ba["mean_signed_mm"].get<double>(), ba["mean_mm"].get<double>(), 1e-12);
  EXPECT_NEAR(ab["mean_mm"].get<double>(), 0.5, 0.05);
  EXPECT_NEAR(ba["mean_mm"].get<double>(), 0.5, 0.05);
}

TEST_F(CliDeviation, TextSummaryHasBothDirectionsAndTheBound) {
  const std::string a = write("a.ply", sim::make_icosphere(10, 1));
  const std::string b = write("b.ply", sim::make_icosphere(10, 2));
  const auto r = run_osteon("deviation " + shell_quote(a) + " " + shell_quote(b));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_EQ(r.err, "");
  EXPECT_EQ(line_count(r.out), 6u) << r.out;
  for (const char* text : {"mesh to reference", "reference to mesh", "Hausdorff", "within", "time"}) {
    EXPECT_NE(r.out.find(text), std::string::npos) << text << "\n" << r.out;
  }
}

TEST_F(CliDeviation, BadInputIsExitCode1WithOneLineNamingTheProblem) {
  const std::string mesh = write("mesh.ply", sim::make_icosphere(10, 1));
  PointCloud points;
  points.P = sim::make_icosphere(10, 1).V;
  const std::string points_path = dir_->file("points.ply");
  write_point_cloud(points_path, points);
  const std::string garbage = dir_->file("garbage.ply");
  test::write_text(garbage, "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nend_header\n1\n");
  struct Case {
    std::string args, expected;
  };
  const std::vector<Case> cases = {
      {"/nonexistent/mesh.ply " + shell_quote(mesh), "/nonexistent/mesh.ply"},
      {shell_quote(mesh) + " /nonexistent/reference.ply", "/nonexistent/reference.ply"},
      {shell_quote(mesh) + " " + shell_quote(points_path), "points only"},
      {shell_quote(points_path) + " " + shell_quote(mesh), points_path},
      {shell_quote(garbage) + " " + shell_quote(mesh), garbage},
      {shell_quote(mesh) + " " + shell_quote(mesh) + " --spacing-mm 0", "--spacing-mm"},
      {shell_quote(mesh) + " " + shell_quote(mesh) + " --spacing-mm -0.5", "--spacing-mm"},
      // Far too many samples (2e11 on this sphere) is refused before anything is allocated.
      {shell_quote(mesh) + " " + shell_quote(mesh) + " --spacing-mm 0.0001", "--spacing-mm"},
      {shell_quote(mesh) + " " + shell_quote(mesh) + " --tolerance-mm 0", "--tolerance-mm"},
      {shell_quote(mesh) + " " + shell_quote(mesh) + " --unit furlong", "--unit"},
      {shell_quote(mesh), "reference"},
  };
  for (const Case& c : cases) {
    const auto r = run_osteon("deviation " + c.args);
    EXPECT_EQ(r.exit_code, 1) << c.args << "\n" << r.err;
    EXPECT_EQ(line_count(r.err), 1u) << c.args << "\n" << r.err;
    EXPECT_NE(r.err.find(c.expected), std::string::npos) << c.args << "\n" << r.err;
    EXPECT_EQ(r.out, "") << c.args;
  }
}

}  // namespace
}  // namespace osteon
