// `osteon distance` as a user runs it, on a simulated scan of the talus with known truth, and
// its reverse direction (--coverage-radius-mm) on scans whose coverage is known.
#include "osteon/core/io.h"
#include "osteon/sim/analytic_shapes.h"
#include "run_command.h"
#include "test_paths.h"

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <Eigen/Geometry>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <memory>
#include <numeric>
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

// The promise: the per-point PLY keeps x, y, z in the input's order and type.
TEST_F(CliDistance, PerPointPlyKeepsAFloatScanFloatAndADoubleScanDouble) {
  PointCloud floats;
  floats.P = scan_->P.cast<float>().cast<double>();
  floats.N = scan_->N.cast<float>().cast<double>();
  const std::string float_scan = dir_->file("scan_float.ply");
  WriteOptions as_float;
  as_float.float32_when_exact = true;
  write_point_cloud(float_scan, floats, as_float);
  ASSERT_EQ(read_geometry(float_scan).info.elements[0].properties[0].type, "float");
  for (const auto& [input, type] : {std::pair{float_scan, "float"}, std::pair{scan_path_, "double"}}) {
    SCOPED_TRACE(input);
    const std::string out = dir_->file("typed.ply");
    const auto r = run_osteon("distance " + shell_quote(input) + " " + shell_quote(mesh_) + " --out " + shell_quote(out));
    ASSERT_EQ(r.exit_code, 0) << r.err;
    const GeometryData written = read_geometry(out);
    const std::vector<PropertyInfo>& properties = written.info.elements[0].properties;
    ASSERT_GE(properties.size(), 3u);
    for (int k = 0; k < 3; ++k) {
      EXPECT_EQ(properties[static_cast<std::size_t>(k)].name, std::string(1, static_cast<char>('x' + k)));
      EXPECT_EQ(properties[static_cast<std::size_t>(k)].type, type);
    }
    EXPECT_TRUE(written.mesh.V == read_point_cloud(input).P);  // same values, bit for bit
  }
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

TEST_F(CliDistance, CoverageRadiusAddsTheReverseDirectionAndChangesNothingElse) {
  const std::string base =
      "distance " + shell_quote(scan_path_) + " " + shell_quote(mesh_) + " --json --max-distance-mm 1";
  const auto plain = run_osteon(base);
  const auto both = run_osteon(base + " --coverage-radius-mm 1.5 3");
  ASSERT_EQ(plain.exit_code, 0) << plain.err;
  ASSERT_EQ(both.exit_code, 0) << both.err;
  EXPECT_EQ(both.err, "");
  const auto p = nlohmann::ordered_json::parse(plain.out);
  const auto j = nlohmann::ordered_json::parse(both.out);
  // Without the option there is no reverse object and no reverse timing.
  EXPECT_FALSE(p.contains("reverse"));
  EXPECT_FALSE(p["timings_s"].contains("reverse"));
  std::vector<std::string> keys = keys_of(p);
  keys.insert(std::find(keys.begin(), keys.end(), "timings_s"), "reverse");
  EXPECT_EQ(keys_of(j), keys);
  for (const char* key :
       {"count", "mean_mm", "rms_mm", "median_mm", "p99_mm", "max_mm", "n_excluded", "share_within"}) {
    EXPECT_EQ(j[key], p[key]) << key;  // the forward direction is untouched
  }
  EXPECT_EQ(j["schema"], "osteon.distance/1");
  const auto& rev = j["reverse"];
  // Default spacing: min(0.25 mm, half the smallest radius).
  EXPECT_EQ(rev["spacing_mm"], 0.25);
  EXPECT_EQ(rev["spacing_source"].get<std::string>().rfind("default", 0), 0u);
  const double covering = rev["covering_radius_mm"];
  EXPECT_GT(covering, 0);
  EXPECT_LE(covering, 0.25 / std::sqrt(3.0) + 1e-12);
  EXPECT_GT(rev["samples"].get<std::int64_t>(), 100000);
  const double area = rev["area_mm2"];
  EXPECT_EQ(std::round(area), 6814);  // fixtures/README.md
  ASSERT_EQ(rev["coverage"].size(), 2u);
  EXPECT_EQ(rev["coverage"][0]["radius_mm"], 1.5);
  EXPECT_EQ(rev["coverage"][1]["radius_mm"], 3.0);
  const double share_small = rev["coverage"][0]["share"], share_large = rev["coverage"][1]["share"];
  // One pass sees the talus from above: the side on the slab and in the plasticine is unsupported.
  EXPECT_GT(share_small, 0.3);
  EXPECT_LE(share_small, share_large);
  EXPECT_LT(share_large, 0.95);
  for (const auto& c : rev["coverage"]) {
    EXPECT_NEAR(c["covered_area_mm2"].get<double>() + c["unsupported_area_mm2"].get<double>(), area, 1e-9 * area);
    EXPECT_NEAR(c["covered_area_mm2"].get<double>(), c["share"].get<double>() * area, 1e-9 * area);
  }
  const auto& d = rev["surface_to_scan"];
  EXPECT_LE(d["mean_mm"].get<double>(), d["rms_mm"].get<double>());
  EXPECT_LE(d["p95_mm"].get<double>(), d["max_mm"].get<double>());
  EXPECT_NEAR(d["max_upper_bound_mm"].get<double>() - d["max_mm"].get<double>(), covering, 1e-12);
  // Unsupported surface at 3 mm means samples farther than 3 mm from every scan point.
  EXPECT_GT(d["max_mm"].get<double>(), 3.0);
  ASSERT_EQ(d["farthest_sample_mm"].size(), 3u);
  const auto& h = rev["hausdorff"];
  const double scan_to_mesh = h["scan_to_mesh_mm"], mesh_to_scan = h["mesh_to_scan_mm"];
  EXPECT_EQ(mesh_to_scan, d["max_mm"].get<double>());
  EXPECT_EQ(h["mesh_to_scan_upper_bound_mm"], d["max_upper_bound_mm"]);
  // Every point counts in the Hausdorff distance, the slab beyond the 1 mm cut-off too.
  EXPECT_GT(scan_to_mesh, 1.0);
  EXPECT_GE(scan_to_mesh, j["max_mm"].get<double>());
  EXPECT_EQ(h["symmetric_mm"].get<double>(), std::max(scan_to_mesh, mesh_to_scan));
  EXPECT_EQ(h["upper_bound_mm"].get<double>(), std::max(scan_to_mesh, d["max_upper_bound_mm"].get<double>()));
  EXPECT_LE(h["symmetric_mm"].get<double>(), h["upper_bound_mm"].get<double>());
  ASSERT_TRUE(h["with_cut_off"].is_object());
  EXPECT_EQ(h["with_cut_off"]["scan_to_mesh_mm"], j["max_mm"]);
  EXPECT_EQ(h["with_cut_off"]["symmetric_mm"].get<double>(), std::max(j["max_mm"].get<double>(), mesh_to_scan));
  EXPECT_LE(h["with_cut_off"]["symmetric_mm"].get<double>(), h["with_cut_off"]["upper_bound_mm"].get<double>());
  EXPECT_TRUE(j["timings_s"]["reverse"].is_number());
  EXPECT_TRUE(j["cpu_s"]["reverse"].is_number());
}

// Reverse direction on analytic shapes written into a temporary folder.
class CliDistanceReverse : public ::testing::Test {
 protected:
  void SetUp() override { dir_ = std::make_unique<test::TempDir>(); }
  std::unique_ptr<test::TempDir> dir_;
};

// Largest circumradius over the faces: every point of a mesh of acute triangles is within it of
// a vertex (the circumcentre is the point of a face farthest from its corners), and the
// circumcentre of the face reaching it is exactly that far.
double max_circumradius_mm(const TriMesh& mesh) {
  double r = 0;
  for (Eigen::Index f = 0; f < mesh.n_faces(); ++f) {
    const Eigen::Vector3d a = mesh.V.row(mesh.F(f, 0)), b = mesh.V.row(mesh.F(f, 1)), c = mesh.V.row(mesh.F(f, 2));
    const double area = 0.5 * (b - a).cross(c - a).norm();
    r = std::max(r, (b - a).norm() * (c - b).norm() * (a - c).norm() / (4 * area));
  }
  return r;
}

TEST_F(CliDistanceReverse, TheMeshsOwnVerticesCoverItWithinTheLargestCircumradius) {
  const std::string mesh_path = dir_->file("sphere.ply");
  write_mesh(mesh_path, sim::make_icosphere(10, 2));
  const TriMesh mesh = read_mesh(mesh_path);
  const double reach = max_circumradius_mm(mesh);
  ASSERT_GT(reach, 0.5);
  // The mesh file is the scan: its vertices are the points.
  const auto r = run_osteon("distance " + shell_quote(mesh_path) + " " + shell_quote(mesh_path) + " --json" +
                            " --surface-spacing-mm 0.2 --coverage-radius-mm " + std::to_string(0.5 * reach) + " " +
                            std::to_string(reach * (1 + 1e-9)));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto j = nlohmann::ordered_json::parse(r.out);
  EXPECT_LE(j["max_mm"].get<double>(), 1e-12);
  const auto& rev = j["reverse"];
  EXPECT_EQ(rev["spacing_mm"], 0.2);
  EXPECT_EQ(rev["spacing_source"], "--surface-spacing-mm");
  EXPECT_LT(rev["coverage"][0]["share"].get<double>(), 0.9);
  EXPECT_EQ(rev["coverage"][1]["share"].get<double>(), 1.0);
  EXPECT_EQ(rev["coverage"][1]["unsupported_area_mm2"].get<double>(), 0.0);
  const auto& h = rev["hausdorff"];
  EXPECT_LE(h["scan_to_mesh_mm"].get<double>(), 1e-12);
  // The true mesh-to-scan Hausdorff distance is `reach`: the sampled one is below, its bound above.
  EXPECT_LE(h["mesh_to_scan_mm"].get<double>(), reach + 1e-12);
  EXPECT_GE(h["mesh_to_scan_upper_bound_mm"].get<double>(), reach - 1e-12);
  EXPECT_GT(h["mesh_to_scan_mm"].get<double>(), reach - rev["covering_radius_mm"].get<double>());
  EXPECT_EQ(h["symmetric_mm"], h["mesh_to_scan_mm"]);
  EXPECT_TRUE(h["with_cut_off"].is_null());  // no --max-distance-mm
  // The text summary gains two lines.
  ASSERT_LT(reach, 2.0);
  const auto text = run_osteon("distance " + shell_quote(mesh_path) + " " + shell_quote(mesh_path));
  const auto text_reverse = run_osteon("distance " + shell_quote(mesh_path) + " " + shell_quote(mesh_path) +
                                       " --coverage-radius-mm 2");
  ASSERT_EQ(text_reverse.exit_code, 0) << text_reverse.err;
  EXPECT_EQ(line_count(text_reverse.out), line_count(text.out) + 2) << text_reverse.out;
  EXPECT_NE(text_reverse.out.find("coverage    2.000 mm: 100.0%"), std::string::npos) << text_reverse.out;
  EXPECT_NE(text_reverse.out.find("Hausdorff"), std::string::npos) << text_reverse.out;
}

TEST_F(CliDistanceReverse, AScanOfTheUpperHalfCoversHalfTheSurface) {
  const double R = 10, rho = 0.5;
  const std::string mesh_path = dir_->file("sphere.ply");
  write_mesh(mesh_path, sim::make_icosphere(R, 3));
  // Points on the sphere (the vertices of a finer icosphere, about 0.33 mm apart) with z > 0.
  const TriMesh fine = sim::make_icosphere(R, 5);
  PointCloud half;
  half.P.resize((fine.V.col(2).array() > 0).count(), 3);
  for (Eigen::Index v = 0, k = 0; v < fine.n_vertices(); ++v) {
    if (fine.V(v, 2) > 0) half.P.row(k++) = fine.V.row(v);
  }
  const std::string scan_path = dir_->file("upper_half.ply");
  write_point_cloud(scan_path, half);
  const auto r = run_osteon("distance " + shell_quote(scan_path) + " " + shell_quote(mesh_path) +
                            " --json --coverage-radius-mm " + std::to_string(rho) + " 30");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto j = nlohmann::ordered_json::parse(r.out);
  const auto& rev = j["reverse"];
  EXPECT_EQ(rev["spacing_mm"], 0.25);
  // On the sphere, the points within rho of the upper hemisphere make up
  // 1/2 + sin(2 asin(rho / 2R)) / 2 = 0.525 of it. The scan's lowest points are up to ~0.3 mm
  // above the equator (less supported band), and the lattice is exact except within one
  // sub-triangle of the band's edge (h / 2R = 0.0125 of the area).
  const double share = rev["coverage"][0]["share"];
  EXPECT_GT(share, 0.49);
  EXPECT_LT(share, 0.5 + std::sin(2 * std::asin(rho / (2 * R))) / 2 + 0.0125);
  EXPECT_EQ(rev["coverage"][1]["share"].get<double>(), 1.0);  // 30 mm reaches everything
  const auto& h = rev["hausdorff"];
  // The bottom of the sphere is about R sqrt(2) from the nearest point near the equator.
  EXPECT_NEAR(h["mesh_to_scan_mm"].get<double>(), R * std::sqrt(2.0), 0.3);
  EXPECT_LE(h["mesh_to_scan_mm"].get<double>(), h["mesh_to_scan_upper_bound_mm"].get<double>());
  // Points on the sphere are within the chord sagitta of the inscribed mesh (< 0.05 mm here).
  EXPECT_LT(h["scan_to_mesh_mm"].get<double>(), 0.05);
  EXPECT_EQ(h["symmetric_mm"], h["mesh_to_scan_mm"]);
  EXPECT_GE(h["upper_bound_mm"].get<double>(), h["symmetric_mm"].get<double>());
}

TEST_F(CliDistanceReverse, BadReverseOptionsAreExitCode1WithOneLine) {
  const std::string mesh_path = dir_->file("sphere.ply");
  write_mesh(mesh_path, sim::make_icosphere(10, 1));
  const std::string base = "distance " + shell_quote(mesh_path) + " " + shell_quote(mesh_path);
  struct Case {
    std::string args, expected;
  };
  const std::vector<Case> cases = {
      {" --coverage-radius-mm 0", "--coverage-radius-mm"},
      {" --coverage-radius-mm 1 -2", "--coverage-radius-mm"},
      {" --coverage-radius-mm 1 --surface-spacing-mm 0", "--surface-spacing-mm"},
      {" --surface-spacing-mm 0.1", "--coverage-radius-mm"},  // needs a radius
      // 2e11 samples on this sphere: refused before anything is allocated, naming the flag.
      {" --coverage-radius-mm 1 --surface-spacing-mm 0.0001", "--surface-spacing-mm"},
  };
  for (const Case& c : cases) {
    const auto r = run_osteon(base + c.args);
    EXPECT_EQ(r.exit_code, 1) << c.args << "\n" << r.err;
    EXPECT_EQ(line_count(r.err), 1u) << c.args << "\n" << r.err;
    EXPECT_NE(r.err.find(c.expected), std::string::npos) << c.args << "\n" << r.err;
  }
  const auto missing =
      run_osteon("distance /nonexistent/scan.ply " + shell_quote(mesh_path) + " --coverage-radius-mm 1");
  EXPECT_EQ(missing.exit_code, 1);
  EXPECT_EQ(line_count(missing.err), 1u) << missing.err;
  EXPECT_NE(missing.err.find("/nonexistent/scan.ply"), std::string::npos) << missing.err;
}

}  // namespace
}  // namespace osteon
