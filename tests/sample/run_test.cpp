// run_sample (osteon/sample/run.h) on an analytic case: a triaxial ellipsoid (semi-axes 20, 13,
// 10 mm) scanned by the virtual scanner in three passes (slab, plasticine, outliers, 35 um noise,
// random pass frames) at 1.2 mm spacing, Poisson depth 7, one level of detail. Closed-form
// truth: volume 4/3 pi abc, the ellipsoid's area, maximum length 2a, the midshaft section an
// ellipse of semi-axes b, c (Ramanujan's perimeter). Also: every key of report.json declared in
// docs/report.schema.json, the CSV tables equal to report.json's numbers, determinism, and
// failures that keep what the stages before them wrote.
#include "osteon/sample/run.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <map>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <memory>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <vector>

#include "osteon/core/atomic_file.h"
#include "osteon/core/csv.h"
#include "osteon/core/error.h"
#include "osteon/core/io.h"
#include "osteon/metrics/coverage.h"
#include "osteon/metrics/distance.h"
#include "osteon/metrics/statistics.h"
#include "osteon/morpho/labels.h"
#include "osteon/report/sample_page.h"
#include "osteon/sample/manifest.h"
#include "osteon/sample/stats.h"
#include "osteon/sim/analytic_shapes.h"
#include "osteon/sim/virtual_scanner.h"
#include "test_paths.h"

namespace osteon::sample {
namespace {

using json = nlohmann::json;
namespace fs = std::filesystem;
constexpr double kPi = 3.14159265358979323846;
constexpr double kA = 20, kB = 13, kC = 10;

std::string g17(double v) {
  char t[40];
  std::snprintf(t, sizeof t, "%.17g", v);
  return t;
}

json read_json(const std::string& path) {
  return json::parse(read_file(path));
}

// The scene, its files and one run, shared by the tests of this program.
struct Scene {
  test::TempDir dir;
  json manifest;
  RunSummary run;
  json report;
};

json transform_json(const Eigen::Isometry3d& T) {
  json rows = json::array();
  for (int r = 0; r < 4; ++r) rows.push_back({T(r, 0), T(r, 1), T(r, 2), T(r, 3)});
  return rows;
}

Scene& scene() {
  static std::unique_ptr<Scene> s;
  if (!s) {
    s = std::make_unique<Scene>();
    const TriMesh bone = sim::make_ellipsoid(kA, kB, kC, 5);
    sim::ScanSimOptions o;
    o.seed = 11;
    o.spacing_mm = 1.2;
    o.n_passes = 3;  // 120 degrees apart: two opposite halves of an ellipsoid overlap too little for ICP
    const sim::ScanSimResult scan = sim::simulate_scan(bone, o);
    json poses = json::array();
    for (int k = 0; k < 3; ++k) {
      const sim::ScanPass& pass = scan.passes[static_cast<std::size_t>(k)];
      write_point_cloud(s->dir.file("pass" + std::to_string(k + 1) + ".ply"), pass.cloud);
      if (k > 0) poses.push_back(transform_json(scan.passes[0].pass_from_mesh * pass.mesh_from_pass));
    }
    // Simulated caliper readings: the closed-form values rounded to 0.5 mm.
    const double h = std::pow((kB - kC) / (kB + kC), 2);
    const double perimeter = kPi * (kB + kC) * (1 + 3 * h / (10 + std::sqrt(4 - 3 * h)));
    // Labels authored on the true ellipsoid in pass 1's frame (labels_placement "sample_frame"):
    // a cap x > 12 mm with a tip x > 17 mm inside it, a damaged cap x < -15 mm, a landmark at the
    // +x pole and a line along the y = 0 meridian (mesh-frame coordinates, then into pass 1).
    {
      const Eigen::Isometry3d T = scan.passes[0].pass_from_mesh;
      TriMesh in_pass1 = bone;
      for (Eigen::Index v = 0; v < bone.V.rows(); ++v) in_pass1.V.row(v) = (T * Eigen::Vector3d(bone.V.row(v))).transpose();
      const auto ring = [&](double x) {
        const double k = std::sqrt(1 - (x / kA) * (x / kA));
        Points3 loop(48, 3);
        for (int i = 0; i < 48; ++i) {
          const double t = 2 * kPi * i / 48;
          loop.row(i) = (T * Eigen::Vector3d(x, kB * k * std::cos(t), kC * k * std::sin(t))).transpose();
        }
        return loop;
      };
      std::vector<morpho::LabelSource> sources(5);
      sources[0].name = "cap";
      sources[0].kind = morpho::LabelKind::Region;
      sources[0].loops_mm = {ring(12)};
      sources[0].seed_mm = T * Eigen::Vector3d(kA, 0, 0);
      sources[1].name = "tip";
      sources[1].kind = morpho::LabelKind::Region;
      sources[1].parent = "cap";
      sources[1].loops_mm = {ring(17)};
      sources[1].seed_mm = T * Eigen::Vector3d(kA, 0, 0);
      sources[2].name = "damaged";
      sources[2].kind = morpho::LabelKind::Region;
      sources[2].damaged = true;
      sources[2].loops_mm = {ring(-15)};
      sources[2].seed_mm = T * Eigen::Vector3d(-kA, 0, 0);
      sources[3].name = "pole";
      sources[3].point_mm = T * Eigen::Vector3d(kA, 0, 0);
      sources[4].name = "meridian";
      sources[4].kind = morpho::LabelKind::Line;
      sources[4].polyline_mm.resize(20, 3);
      for (int i = 0; i < 20; ++i) {
        const double t = 0.3 + 0.9 * i / 19;
        sources[4].polyline_mm.row(i) = (T * Eigen::Vector3d(kA * std::cos(t), 0, kC * std::sin(t))).transpose();
      }
      morpho::MakeLabelsOptions mo;
      mo.sample_id = "ellipsoid-20-13-10";
      morpho::write_labels(s->dir.file("labels.json"), morpho::make_labels(sources, in_pass1, mo));
    }
    test::write_text(s->dir.file("caliper.csv"),
                     "measurement,value\nmaximum length," + g17(std::round(2 * kA * 2) / 2) +
                         "\nmidshaft circumference," + g17(std::round(perimeter * 2) / 2) +
                         "\nmidshaft maximum diameter,26.5\nmidshaft minimum diameter,20\nnot measured,3\n");
    s->manifest = {
        {"schema", "osteon.sample/1"},
        {"id", "ellipsoid-20-13-10"},
        // Every subject key, an origin that needs CSV quoting and an age that is not whole.
        {"subject", {{"id", "analytic"}, {"age_at_death", 63.5}, {"sex", "M"}, {"origin", "Cape Town, \"Western\" Cape"}}},
        {"bone", {{"name", "ellipsoid"}, {"side", "L"}}},
        {"scans", {"pass1.ply", "pass2.ply", "pass3.ply"}},
        {"initial_poses", poses},
        {"caliper", "caliper.csv"},
        {"labels", "labels.json"},
        {"labels_placement", "sample_frame"},
        // ICP at its default tolerances: the robust scale may only shrink (docs/recon.md), so it
        // no longer creeps on this smooth ellipsoid.
        {"parameters",
         {{"poisson", {{"depth", 7}}},
          {"clean", {{"min_foot_points", 3}}}}},
        {"levels_of_detail", {"2:0.2"}},
        {"tolerances", {{"mean_error_mm", 0.05}, {"p95_error_mm", 0.001}, {"max_lod_deviation_p95_mm", 0.5}}},
        {"metrics", {{"coverage_radii_mm", {1.0, 2.0}}, {"sample_spacing_mm", 0.5}, {"histogram_bins", 20}}}};
    test::write_text(s->dir.file("sample.json"), s->manifest.dump(2));
    RunOptions ro;
    ro.out_dir = s->dir.file("out");
    ro.write_html = false;
    ro.osteon_version = "test";
    s->run = run_sample(read_manifest(s->dir.file("sample.json")), ro);
    s->report = read_json(s->dir.file("out/report.json"));
  }
  return *s;
}

TEST(SampleRun, EllipsoidLevelsMatchTheClosedForm) {
  const Scene& s = scene();
  ASSERT_EQ(s.run.status, "ok") << s.run.error;
  const json& r = s.report;
  EXPECT_EQ(r["schema"], "osteon.report/1");
  EXPECT_EQ(r["status"], "ok");
  ASSERT_EQ(r["levels"].size(), 2u);
  const sim::Ellipsoid truth(kA, kB, kC);
  for (const json& l : r["levels"]) {
    const std::string name = l["name"];
    EXPECT_TRUE(l["closed"].get<bool>()) << name;
    EXPECT_NEAR(l["volume_mm3"].get<double>(), truth.volume_mm3(), 0.02 * truth.volume_mm3()) << name;
    EXPECT_NEAR(l["area_mm2"].get<double>(), truth.area_mm2(), 0.02 * truth.area_mm2()) << name;
    // Scan points lie within noise of the surface: mean |d| below the noise sigma plus a little
    // reconstruction error, bias near 0.
    const json& e = l["scan_to_surface_mm"];
    EXPECT_LT(e["mean"].get<double>(), 0.035 * 1.5) << name;
    // (A level of detail's chords cut inside the convex surface: its bias is positive, below
    // its distance bound.)
    EXPECT_LT(std::abs(e["mean_signed"].get<double>()), name == "poisson" ? 0.02 : 0.1) << name;
    EXPECT_LE(e["median"].get<double>(), e["p95"].get<double>());
    EXPECT_LE(e["p95"].get<double>(), e["max"].get<double>());
    EXPECT_GE(e["rms"].get<double>(), e["mean"].get<double>());
    ASSERT_EQ(e["quantiles"]["p"].size(), 101u);
    EXPECT_EQ(e["quantiles"]["value_mm"][50], e["median"]);
    EXPECT_EQ(e["quantiles"]["value_mm"][95], e["p95"]);
    EXPECT_EQ(e["histogram"]["edges_mm"].size(), 21u);
    std::int64_t binned = 0;
    for (const json& c : e["histogram"]["counts"]) binned += c.get<std::int64_t>();
    EXPECT_EQ(binned, e["count"].get<std::int64_t>());
    ASSERT_EQ(l["coverage"].size(), 2u);
    EXPECT_GT(l["coverage"][1]["share"].get<double>(), 0.9) << name;
    EXPECT_LE(l["coverage"][0]["share"].get<double>(), l["coverage"][1]["share"].get<double>());
  }
  // The level of detail against the full-resolution mesh: within its distance bound on average,
  // consistent with the volume change.
  const json& lod = r["levels"][1];
  EXPECT_EQ(lod["name"], "lod_2.000_0.200");
  const json& d = lod["deviation_from_full_mm"];
  EXPECT_GT(d["mean"].get<double>(), 0);
  EXPECT_LT(d["mean"].get<double>(), 0.2);
  EXPECT_LE(d["p95"].get<double>(), d["max"].get<double>());
  EXPECT_DOUBLE_EQ(lod["volume_change"].get<double>(),
                   lod["volume_mm3"].get<double>() / r["levels"][0]["volume_mm3"].get<double>() - 1);
  EXPECT_EQ(r["levels"][0]["volume_change"].get<double>(), 0);
  // |volume change| of a closed surface moved by at most d everywhere is at most area * d / V.
  EXPECT_LT(std::abs(lod["volume_change"].get<double>()), r["levels"][0]["area_mm2"].get<double>() *
                                                              d["max"].get<double>() /
                                                              r["levels"][0]["volume_mm3"].get<double>());

  // Morphometrics: the board length is 2a, the midshaft section the b x c ellipse.
  const json& m = r["morphometrics"];
  std::map<std::string, double> v;
  for (const json& e : m["measurements"]) v[e["name"]] = e["value"];
  const double h = std::pow((kB - kC) / (kB + kC), 2);
  const double perimeter = kPi * (kB + kC) * (1 + 3 * h / (10 + std::sqrt(4 - 3 * h)));
  EXPECT_NEAR(v["maximum length"], 2 * kA, 0.15);
  EXPECT_NEAR(v["midshaft circumference"], perimeter, 0.3);
  EXPECT_NEAR(v["midshaft maximum diameter"], 2 * kB, 0.15);
  EXPECT_NEAR(v["midshaft minimum diameter"], 2 * kC, 0.15);
  EXPECT_EQ(m["pose"]["method"], "volume moments");
  // Agreement of the 4 matched pairs (the fifth caliper row has no digital counterpart).
  const json& a = m["agreement"];
  ASSERT_EQ(a["pairs"].size(), 4u);
  double bias = 0;
  for (const json& p : a["pairs"]) bias += (p["digital"].get<double>() - p["caliper"].get<double>()) / 4;
  EXPECT_NEAR(a["bland_altman"]["bias"].get<double>(), bias, 1e-12);
  EXPECT_EQ(a["bland_altman"]["n"], 4);
  EXPECT_GT(a["ccc"].get<double>(), 0.99);

  // Checks: mean passes, the impossible P95 limit fails, one LOD check.
  ASSERT_EQ(r["checks"].size(), 3u);
  EXPECT_TRUE(r["checks"][0]["pass"].get<bool>());
  EXPECT_FALSE(r["checks"][1]["pass"].get<bool>());
  EXPECT_TRUE(r["checks"][2]["pass"].get<bool>());

  // Alignment from the given initial pose, refined by ICP.
  ASSERT_EQ(r["alignment"].size(), 3u);
  EXPECT_EQ(r["alignment"][0]["method"], "reference");
  EXPECT_EQ(r["alignment"][1]["method"], "initial+icp");
  EXPECT_TRUE(r["alignment"][1]["converged"].get<bool>());
  // Error map: one scalar per vertex of the finest level.
  const TriMesh map = read_mesh(s.dir.file("out/error_map.ply"));
  EXPECT_EQ(map.n_vertices(), r["levels"][0]["vertices"].get<std::int64_t>());
  ASSERT_NE(find_scalar(map.scalars, "signed_error_mm"), nullptr);
  EXPECT_EQ(map.C.rows(), map.n_vertices());
  for (const char* f :
       {"report.json", "provenance.json", "poisson.ply", "lod_2.000_0.200.ply", "cloud.ply", "error_map.ply",
        "levels.csv", "alignment.csv", "cleaning.csv", "measurements.csv", "agreement.csv", "regions.csv"})
    EXPECT_TRUE(fs::exists(s.dir.file(std::string("out/") + f))) << f;
}

// Every key the writer emits is declared in docs/report.schema.json (walking both), and every
// key the schema requires is there.
void check_declared(const json& value, const json& node, const json& schema, const std::string& where,
                    std::vector<std::string>& bad) {
  const json* n = &node;
  while (n->contains("$ref")) {
    const std::string ref = (*n)["$ref"];
    n = &schema[json::json_pointer(ref.substr(1))];
  }
  if (n->contains("additionalProperties") && (*n)["additionalProperties"] == true)
    return;  // free-form (parameters)
  if (value.is_object()) {
    if (n->contains("required"))
      for (const json& k : (*n)["required"])
        if (!value.contains(k.get<std::string>()))
          bad.push_back(where + "/" + k.get<std::string>() + " (required, missing)");
    for (const auto& [k, v] : value.items()) {
      if (n->contains("properties") && (*n)["properties"].contains(k)) {
        check_declared(v, (*n)["properties"][k], schema, where + "/" + k, bad);
      } else if (n->contains("additionalProperties") && (*n)["additionalProperties"].is_object()) {
        check_declared(v, (*n)["additionalProperties"], schema, where + "/" + k, bad);
      } else {
        bad.push_back(where + "/" + k);
      }
    }
  } else if (value.is_array() && n->contains("items")) {
    for (std::size_t i = 0; i < value.size(); ++i)
      check_declared(value[i], (*n)["items"], schema, where + "/" + std::to_string(i), bad);
  }
}

TEST(SampleRun, EveryReportKeyIsDeclaredInTheSchema) {
  const Scene& s = scene();
  const json schema = read_json(std::string(OSTEON_FIXTURES_DIR) + "/../docs/report.schema.json");
  std::vector<std::string> bad;
  check_declared(s.report, schema, schema, "", bad);
  for (const std::string& b : bad) ADD_FAILURE() << "not in docs/report.schema.json: " << b;
}

std::vector<std::vector<std::string>> read_csv(const std::string& path) {
  std::istringstream in(read_file(path));
  std::vector<std::vector<std::string>> rows;
  for (std::string line; std::getline(in, line);) {
    std::vector<std::string> f;
    EXPECT_TRUE(split_csv_line(line, f)) << path << ": " << line;
    rows.push_back(f);
  }
  return rows;
}

TEST(SampleRun, CsvTablesHoldTheNumbersOfReportJson) {
  const Scene& s = scene();
  const auto levels = read_csv(s.dir.file("out/levels.csv"));
  ASSERT_EQ(levels.size(), 3u);
  const auto col = [&](const std::string& name) {
    for (std::size_t i = 0; i < levels[0].size(); ++i)
      if (levels[0][i] == name) return i;
    ADD_FAILURE() << "no column " << name;
    return std::size_t{0};
  };
  for (std::size_t i = 0; i < 2; ++i) {
    const json& l = s.report["levels"][i];
    const auto& row = levels[i + 1];
    EXPECT_EQ(row[col("name")], l["name"].get<std::string>());
    EXPECT_EQ(std::stod(row[col("scan_to_surface_mean_mm")]), l["scan_to_surface_mm"]["mean"].get<double>());
    EXPECT_EQ(std::stod(row[col("scan_to_surface_p95_mm")]), l["scan_to_surface_mm"]["p95"].get<double>());
    EXPECT_EQ(std::stod(row[col("area_mm2")]), l["area_mm2"].get<double>());
    EXPECT_EQ(std::stod(row[col("volume_mm3")]), l["volume_mm3"].get<double>());
    EXPECT_EQ(std::stoll(row[col("triangles")]), l["triangles"].get<std::int64_t>());
    EXPECT_EQ(std::stod(row[col("coverage_share")]), l["coverage"][0]["share"].get<double>());
  }
  EXPECT_EQ(std::stod(levels[2][col("deviation_p95_mm")]),
            s.report["levels"][1]["deviation_from_full_mm"]["p95"].get<double>());
  const auto cleaning = read_csv(s.dir.file("out/cleaning.csv"));
  ASSERT_EQ(cleaning.size(), 4u);
  EXPECT_EQ(std::stoll(cleaning[2][3]), s.report["cleaning"][1]["points_kept"].get<std::int64_t>());
  EXPECT_EQ(std::stoll(cleaning[1][5]), s.report["cleaning"][0]["removed"]["slab"].get<std::int64_t>());
  const auto alignment = read_csv(s.dir.file("out/alignment.csv"));
  ASSERT_EQ(alignment.size(), 4u);
  EXPECT_EQ(std::stod(alignment[2][3]), s.report["alignment"][1]["rms_mm"].get<double>());
  const auto measures = read_csv(s.dir.file("out/measurements.csv"));
  ASSERT_EQ(measures.size(), s.report["morphometrics"]["measurements"].size() + 1);
  EXPECT_EQ(std::stod(measures[1][1]), s.report["morphometrics"]["measurements"][0]["value"].get<double>());
  const auto agree = read_csv(s.dir.file("out/agreement.csv"));
  ASSERT_EQ(agree.size(), 5u);
  EXPECT_EQ(std::stod(agree[1][1]),
            s.report["morphometrics"]["agreement"]["pairs"][0]["digital"].get<double>());
}

// Every table ends with the sample and its subject, on every row, so that the tables of many
// runs can be concatenated and grouped by subject.
TEST(SampleRun, EveryCsvRowCarriesTheSampleAndItsSubject) {
  const Scene& s = scene();
  ASSERT_EQ(s.run.status, "ok") << s.run.error;
  const std::vector<std::string> tail = {"sample_id", "subject_id", "age_at_death", "sex", "origin"};
  const std::vector<std::string> who = {"ellipsoid-20-13-10", "analytic", "63.5", "M", "Cape Town, \"Western\" Cape"};
  for (const char* file :
       {"levels.csv", "regions.csv", "cleaning.csv", "alignment.csv", "measurements.csv", "agreement.csv"}) {
    const auto rows = read_csv(s.dir.file(std::string("out/") + file));
    ASSERT_GE(rows.size(), 2u) << file;
    const std::size_t n = rows[0].size();
    ASSERT_GT(n, tail.size()) << file;
    EXPECT_EQ(std::vector<std::string>(rows[0].end() - 5, rows[0].end()), tail) << file;
    for (std::size_t r = 1; r < rows.size(); ++r) {
      ASSERT_EQ(rows[r].size(), n) << file << " row " << r;
      EXPECT_EQ(std::vector<std::string>(rows[r].end() - 5, rows[r].end()), who) << file << " row " << r;
    }
  }
  // The columns before them keep their places (the first of levels.csv and measurements.csv).
  EXPECT_EQ(read_csv(s.dir.file("out/levels.csv"))[0][0], "name");
  EXPECT_EQ(read_csv(s.dir.file("out/measurements.csv"))[0],
            (std::vector<std::string>{"name", "value", "unit", "method", "id", "sample_id", "subject_id",
                                      "age_at_death", "sex", "origin"}));
}

// Per-region numbers against a recomputation from the files the run wrote: the labels
// transferred again onto each level, the scan points whose closest face is in the region
// (metrics::point_to_surface with a face mask) and the region's samples (surface_to_scan with a
// face mask).
TEST(SampleRun, RegionsMatchABruteForceRecomputation) {
  const Scene& s = scene();
  ASSERT_EQ(s.run.status, "ok") << s.run.error;
  const json& r = s.report;
  const morpho::SampleLabels labels = morpho::read_labels(s.dir.file("labels.json"));
  const PointCloud cloud = read_point_cloud(s.dir.file("out/cloud.ply"));
  const auto n_points = static_cast<std::int64_t>(cloud.n_points());
  const auto regions_csv = read_csv(s.dir.file("out/regions.csv"));
  EXPECT_EQ(regions_csv.size(), 1 + r["levels"].size() * (3 + 2));
  for (const json& l : r["levels"]) {
    const std::string name = l["name"];
    const TriMesh mesh = read_mesh(s.dir.file("out/" + l["file"].get<std::string>()));
    const morpho::MeshLabels ml = morpho::transfer_labels(labels, mesh);  // SampleFrame, as the manifest says
    ASSERT_EQ(l["regions"].size(), 3u) << name;
    std::int64_t damaged_points = 0;
    for (std::size_t k = 0; k < 3; ++k) {
      const json& e = l["regions"][k];
      const morpho::MeshRegion& region = ml.regions[k];
      ASSERT_EQ(e["name"], region.name);
      metrics::PointToSurfaceOptions po;
      po.faces.restrict_to = region.faces;
      const metrics::PointToSurfaceResult ps = metrics::point_to_surface(cloud.P, mesh, po);
      const std::int64_t in_region = n_points - ps.n_deselected_by_face;
      EXPECT_EQ(e["scan_points"].get<std::int64_t>(), in_region) << name << " " << region.name;
      ASSERT_GT(in_region, 50) << name << " " << region.name;
      EXPECT_NEAR(e["scan_to_surface_mm"]["mean"].get<double>(), ps.statistics.summary.mean, 1e-12);
      EXPECT_NEAR(e["scan_to_surface_mm"]["max"].get<double>(), ps.statistics.summary.max, 1e-12);
      metrics::SurfaceToScanOptions so;
      so.sampling.sample_spacing_mm = 0.5;
      so.coverage_radii_mm = {1.0, 2.0};
      so.faces.restrict_to = region.faces;
      const metrics::SurfaceToScanResult sc = metrics::surface_to_scan(mesh, cloud.P, so);
      EXPECT_NEAR(e["surface_to_scan_mm"]["mean"].get<double>(), sc.statistics.summary.mean, 1e-12);
      EXPECT_NEAR(e["faces_area_mm2"].get<double>(), sc.area_mm2, 1e-9);
      EXPECT_NEAR(e["coverage"][1]["share"].get<double>(), sc.coverage[1].covered_fraction, 1e-12);
      EXPECT_EQ(e["faces"].get<std::int64_t>(), static_cast<std::int64_t>(region.faces.size()));
      // The exact (clipped) area and the area of the faces assigned to the region agree to the
      // faces straddling the boundary; the region keeps its area across levels.
      EXPECT_NEAR(e["area_mm2"].get<double>(), region.area_mm2, 1e-9);
      EXPECT_NEAR(e["faces_area_mm2"].get<double>(), e["area_mm2"].get<double>(), 0.1 * e["area_mm2"].get<double>());
      EXPECT_LT(std::abs(e["area_change"].get<double>()), 0.03) << name << " " << region.name;
      if (e["damaged"].get<bool>()) damaged_points += in_region;
    }
    EXPECT_EQ(l["regions"][1]["parent"], "cap");
    EXPECT_TRUE(l["regions"][2]["damaged"].get<bool>());
    // The tip lies inside the cap.
    EXPECT_LT(l["regions"][1]["scan_points"].get<std::int64_t>(), l["regions"][0]["scan_points"].get<std::int64_t>());
    const json& x = l["excluding_damaged"];
    EXPECT_EQ(x["damaged_regions"], json::array({"damaged"}));
    EXPECT_EQ(x["scan_points"].get<std::int64_t>(), n_points - damaged_points);
    EXPECT_EQ(x["faces"].get<std::int64_t>(), l["triangles"].get<std::int64_t>() - l["regions"][2]["faces"].get<std::int64_t>());
  }
  const json& lm = r["morphometrics"]["labels"];
  EXPECT_EQ(lm["placement"], "sample_frame");
  ASSERT_EQ(lm["levels"].size(), r["levels"].size());
  for (const json& level : lm["levels"]) {
    ASSERT_EQ(level["landmarks"].size(), 1u);
    EXPECT_LT(level["landmarks"][0]["moved_mm"].get<double>(), 0.5);  // the pole, within the LOD's error
    ASSERT_EQ(level["lines"].size(), 1u);
    EXPECT_TRUE(level["lines"][0]["connected"].get<bool>());
    // The meridian from t = 0.3 to 1.2 of the (20, 10) ellipse: about 12.5 mm long.
    EXPECT_GT(level["lines"][0]["length_mm"].get<double>(), 10.0);
  }
}

// The page draws the regions: the Regions section, the headline table without the damaged
// region, the landmarks and lines, and the note under the surface-to-scan statistics.
TEST(SampleRun, PageShowsTheRegions) {
  const Scene& s = scene();
  const std::string html = report::sample_page_html(read_file(s.dir.file("out/report.json")), nullptr);
  for (const char* text : {">Regions<", "Regions per level", "without damaged", "Headline statistics", ">tip<",
                           ">cap<", "Labelled landmarks", ">pole<", "Labelled lines", ">meridian<",
                           "are dominated by the scan"})
    EXPECT_NE(html.find(text), std::string::npos) << text;
}

json without_timings(json r) {
  r["provenance"].erase("timings_s");
  r["provenance"].erase("reused_reconstruction");
  r["poisson"].erase("seconds");
  return r;
}

TEST(SampleRun, TwoRunsGiveTheSameReport) {
  Scene& s = scene();
  RunOptions ro;
  ro.out_dir = s.dir.file("again");
  ro.write_html = false;
  ro.osteon_version = "test";
  const RunSummary again = run_sample(read_manifest(s.dir.file("sample.json")), ro);
  ASSERT_EQ(again.status, "ok") << again.error;
  EXPECT_EQ(without_timings(read_json(s.dir.file("again/report.json"))).dump(1),
            without_timings(s.report).dump(1));
  EXPECT_EQ(read_file(s.dir.file("again/levels.csv")), read_file(s.dir.file("out/levels.csv")));
  EXPECT_FALSE(again.reused_reconstruction);

  // A third run into the same folder: same manifest, inputs and parameters, so the
  // reconstruction is reused and only the metrics and reports are computed again, to the same
  // numbers (the meshes are written as doubles and read back exactly).
  const std::string poisson_before = read_file(s.dir.file("again/poisson.ply"));
  const RunSummary resumed = run_sample(read_manifest(s.dir.file("sample.json")), ro);
  ASSERT_EQ(resumed.status, "ok") << resumed.error;
  EXPECT_TRUE(resumed.reused_reconstruction);
  const json report = read_json(s.dir.file("again/report.json"));
  EXPECT_TRUE(report["provenance"]["reused_reconstruction"].get<bool>());
  EXPECT_EQ(without_timings(report).dump(1), without_timings(s.report).dump(1));
  EXPECT_EQ(read_file(s.dir.file("again/poisson.ply")), poisson_before);
}

TEST(SampleRun, StatsQuantilesAreTheMetricsDefinition) {
  Eigen::VectorXd d(7), w(7);
  d << 0.3, 0.1, 0.7, 0.2, 0.2, 1.5, 0.05;
  w << 1, 2, 0.5, 1, 3, 0.25, 1;
  StatsOptions o;
  o.histogram_bins = 4;
  for (const Eigen::VectorXd* weights : {static_cast<const Eigen::VectorXd*>(nullptr), static_cast<const Eigen::VectorXd*>(&w)}) {
    const Stats st = make_stats(d, nullptr, weights, o);
    ASSERT_EQ(st.quantile_p.size(), 101u);
    for (std::size_t k = 0; k <= 100; ++k)
      EXPECT_NEAR(st.quantile_value_mm[k], metrics::quantile(d, st.quantile_p[k], weights), 1e-12) << k;
    EXPECT_NEAR(st.median, metrics::quantile(d, 0.5, weights), 1e-12);
  }
  // Signed: a symmetric histogram of the signed values; the cut-off drops and counts.
  Eigen::VectorXd s = d;
  s[1] = -s[1];
  s[5] = -s[5];
  o.cut_off_mm = 1.0;
  const Stats st = make_stats(d, &s, nullptr, o);
  EXPECT_EQ(st.count, 6);
  EXPECT_EQ(st.cut_off_count, 1);
  EXPECT_EQ(st.histogram_edges_mm.front(), -0.7);
  EXPECT_EQ(st.histogram_edges_mm.back(), 0.7);
  EXPECT_EQ(st.histogram_counts, (std::vector<std::int64_t>{0, 1, 4, 1}));
}

TEST(SampleRun, AFailedStageKeepsTheOutputsBeforeIt) {
  Scene& s = scene();
  // A caliper file with a bad value fails the morphometrics, after every mesh was written.
  test::write_text(s.dir.file("bad_caliper.csv"), "measurement,value\nmaximum length,forty\n");
  json m = s.manifest;
  m["caliper"] = "bad_caliper.csv";
  test::write_text(s.dir.file("bad.json"), m.dump());
  RunOptions ro;
  ro.out_dir = s.dir.file("failed");
  ro.write_html = false;
  const RunSummary r = run_sample(read_manifest(s.dir.file("bad.json")), ro);
  EXPECT_EQ(r.status, "failed");
  EXPECT_EQ(r.failed_stage, "morphometrics");
  EXPECT_NE(r.error.find("ellipsoid-20-13-10"), std::string::npos) << r.error;
  EXPECT_NE(r.error.find("bad_caliper.csv"), std::string::npos) << r.error;
  EXPECT_NE(r.error.find("stage morphometrics"), std::string::npos) << r.error;
  const json report = read_json(s.dir.file("failed/report.json"));
  EXPECT_EQ(report["status"], "failed");
  EXPECT_EQ(report["failed_stage"], "morphometrics");
  EXPECT_EQ(report["error"], r.error);
  EXPECT_EQ(report["levels"].size(), 2u);
  for (const char* f :
       {"provenance.json", "poisson.ply", "lod_2.000_0.200.ply", "cloud.ply", "error_map.ply"})
    EXPECT_TRUE(fs::exists(s.dir.file(std::string("failed/") + f))) << f;
  EXPECT_FALSE(fs::exists(s.dir.file("failed/levels.csv")));
  EXPECT_EQ(read_json(s.dir.file("failed/provenance.json"))["status"], "failed");
  std::vector<std::string> bad;
  const json schema = read_json(std::string(OSTEON_FIXTURES_DIR) + "/../docs/report.schema.json");
  check_declared(report, schema, schema, "", bad);
  for (const std::string& b : bad) ADD_FAILURE() << "not in docs/report.schema.json: " << b;
}

// With a reference population, each catalog measurement that has a Goldman column is placed in
// it: here a hand-made Goldman-layout file whose left tibiae (LTML) are 30, 40 and 50 mm long
// (mean 40, SD 10), against which the ellipsoid (taken as a left tibia; maximum length 2a = 40 mm)
// must get z = (length - 40) / 10 and the mid-rank percentile of its length among the three.
TEST(SampleRun, CatalogMeasurementsArePlacedInTheReferencePopulation) {
  Scene& s = scene();
  test::write_text(s.dir.file("reference.csv"), "Sex,LTML,RTML\n1,30,31\n0,40,\n1,50,52\n");
  json m = s.manifest;
  m["bone"]["name"] = "tibia";
  m["reference_population"] = "reference.csv";
  m.erase("subject");  // no subject: the reference group is both sexes, the CSV subject fields empty
  test::write_text(s.dir.file("referenced.json"), m.dump());
  RunOptions ro;
  ro.out_dir = s.dir.file("referenced");
  ro.write_html = false;
  const RunSummary r = run_sample(read_manifest(s.dir.file("referenced.json")), ro);
  ASSERT_EQ(r.status, "ok") << r.error;
  const json report = read_json(s.dir.file("referenced/report.json"));
  const json* length = nullptr;
  for (const json& e : report["morphometrics"]["measurements"])
    if (e.value("id", "") == "tibia.maximum_length") length = &e;
  ASSERT_NE(length, nullptr) << report["morphometrics"]["measurements"].dump();
  const double value = (*length)["value"];
  EXPECT_NEAR(value, 2 * kA, 0.1);
  const json& ref = (*length)["reference"];
  EXPECT_EQ(ref["column"], "LTML");
  EXPECT_EQ(ref["sex"], "both");  // the subject's sex is not recorded
  EXPECT_EQ(ref["n"], 3);
  EXPECT_DOUBLE_EQ(ref["mean_mm"].get<double>(), 40.0);
  EXPECT_DOUBLE_EQ(ref["sd_mm"].get<double>(), 10.0);
  EXPECT_NEAR(ref["z"].get<double>(), (value - 40.0) / 10.0, 1e-12);
  const double below = (value > 30) + (value > 40) + (value > 50);
  const double equal = (value == 30) + (value == 40) + (value == 50);
  EXPECT_NEAR(ref["percentile"].get<double>(), 100 * (below + equal / 2) / 3, 1e-9);
  EXPECT_EQ(ref["implausible"], false);
  // Each measurement once: the catalog's "Maximum length" and "Midshaft circumference" replace
  // the board length and hull perimeter, and the caliper's "maximum length" and "midshaft
  // circumference" pair with them (names match ignoring case).
  std::map<std::string, int> seen;
  std::map<std::string, double> by_name;
  for (const json& e : report["morphometrics"]["measurements"]) {
    std::string lower = e["name"];
    for (char& c : lower) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
    ++seen[lower];
    by_name[e["name"]] = e["value"];
  }
  for (const auto& [name, n] : seen) EXPECT_EQ(n, 1) << name;
  EXPECT_EQ(seen.count("maximum length"), 1u);
  EXPECT_EQ(seen.count("midshaft circumference"), 1u);
  std::map<std::string, double> paired;
  for (const json& p : report["morphometrics"]["agreement"]["pairs"]) paired[p["measurement"]] = p["digital"];
  ASSERT_EQ(paired.count("maximum length"), 1u);
  EXPECT_EQ(paired["maximum length"], by_name["Maximum length"]);
  ASSERT_EQ(paired.count("midshaft circumference"), 1u);
  EXPECT_EQ(paired["midshaft circumference"], by_name["Midshaft circumference"]);
  // The reference file is an input: hashed in the report's provenance.
  bool listed = false;
  for (const json& in : report["provenance"]["inputs"]) listed = listed || in["path"] == "reference.csv";
  EXPECT_TRUE(listed);
  // Without a subject the CSV subject fields are empty: not "null", not 0.
  const std::string measurements = read_file(s.dir.file("referenced/measurements.csv"));
  EXPECT_EQ(measurements.find("null"), std::string::npos) << measurements;
  for (const auto& row : read_csv(s.dir.file("referenced/measurements.csv"))) {
    if (row[0] == "name") continue;
    EXPECT_EQ(std::vector<std::string>(row.end() - 5, row.end()),
              (std::vector<std::string>{"ellipsoid-20-13-10", "", "", "", ""}));
  }
  // The collection of the two runs: the subject's metadata, or nothing where none is recorded.
  const std::vector<std::string> texts = {read_file(s.dir.file("out/report.json")),
                                          read_file(s.dir.file("referenced/report.json"))};
  const report::CollectionTable t = report::collection_table(texts, {"out/report.json", "referenced/report.json"});
  const auto cell = [&t](std::size_t row, const std::string& column) {
    const auto at = std::find(t.header.begin(), t.header.end(), column);
    EXPECT_NE(at, t.header.end()) << column;
    return at == t.header.end() ? std::string("?") : t.rows[row][static_cast<std::size_t>(at - t.header.begin())];
  };
  EXPECT_EQ(cell(0, "subject"), "analytic");
  EXPECT_EQ(cell(0, "age at death [years]"), "63.5");
  EXPECT_EQ(cell(0, "sex"), "M");
  EXPECT_EQ(cell(0, "origin"), "Cape Town, \"Western\" Cape");
  for (const char* c : {"subject", "age at death [years]", "sex", "origin"}) EXPECT_EQ(cell(1, c), "") << c;
  const std::string csv = report::collection_csv(texts, {"out/report.json", "referenced/report.json"});
  EXPECT_NE(csv.find(",analytic,63.5,M,\"Cape Town, \"\"Western\"\" Cape\",ellipsoid,L,ok,"), std::string::npos) << csv;
  EXPECT_NE(csv.find("referenced/report.json,ellipsoid-20-13-10,,,,,tibia,L,ok,"), std::string::npos) << csv;
  const std::string page = report::collection_page_html(texts, {"out/report.json", "referenced/report.json"});
  EXPECT_NE(page.find("Cape Town"), std::string::npos);
  EXPECT_NE(page.find(">age at death [years]<"), std::string::npos);
  std::vector<std::string> bad;
  const json schema = read_json(std::string(OSTEON_FIXTURES_DIR) + "/../docs/report.schema.json");
  check_declared(report, schema, schema, "", bad);
  for (const std::string& b : bad) ADD_FAILURE() << "not in docs/report.schema.json: " << b;
}

TEST(SampleRun, APassThatIsAllSlabFailsTheCleanStage) {
  test::TempDir dir;
  // A flat grid with upward normals: the support plane and nothing on it.
  PointCloud slab;
  slab.P.resize(60 * 60, 3);
  slab.N.resize(60 * 60, 3);
  for (int i = 0; i < 60; ++i)
    for (int j = 0; j < 60; ++j) {
      slab.P.row(i * 60 + j) << i * 1.0, j * 1.0, 0.001 * ((i * 7 + j * 3) % 5);
      slab.N.row(i * 60 + j) << 0, 0, 1;
    }
  write_point_cloud(dir.file("slab.ply"), slab);
  test::write_text(
      dir.file("sample.json"),
      R"({"schema": "osteon.sample/1", "id": "flat", "bone": {"name": "none", "side": "R"}, "scans": ["slab.ply"]})");
  RunOptions ro;
  ro.out_dir = dir.file("out");
  ro.write_html = false;
  const RunSummary r = run_sample(read_manifest(dir.file("sample.json")), ro);
  EXPECT_EQ(r.status, "failed");
  EXPECT_EQ(r.failed_stage, "clean");
  EXPECT_NE(r.error.find("sample flat"), std::string::npos) << r.error;
  EXPECT_NE(r.error.find("slab.ply"), std::string::npos) << r.error;
  const json report = read_json(dir.file("out/report.json"));
  EXPECT_EQ(report["failed_stage"], "clean");
  EXPECT_FALSE(report.contains("levels"));
  EXPECT_TRUE(fs::exists(dir.file("out/provenance.json")));
}

}  // namespace
}  // namespace osteon::sample
