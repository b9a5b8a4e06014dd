// The sample page and the collection report drawn from hand-built report.json fixtures
// (fixtures/report/, schema osteon.report/1) and an icosphere error map with a known field.
#include "osteon/agreement/statistics.h"
#include "osteon/core/atomic_file.h"
#include "osteon/core/error.h"
#include "osteon/core/io.h"
#include "osteon/report/sample_page.h"
#include "osteon/report/svg_plot.h"
#include "osteon/sim/analytic_shapes.h"
#include "test_paths.h"
#include "xml_check.h"

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <algorithm>
#include <cmath>
#include <regex>
#include <sstream>
#include <string>
#include <vector>

namespace osteon::report {
namespace {

using test::fixture_path;

std::string ok_text() { return read_file(fixture_path("report/report_ok.json")); }
std::string failed_text() { return read_file(fixture_path("report/report_failed.json")); }
nlohmann::json ok_json() { return nlohmann::json::parse(ok_text()); }

// Icosphere r = 20 mm; signed_error_mm = 0.004 · z (±0.08 mm at the poles), NaN on the cap x > 15 mm.
TriMesh error_map(std::int64_t* n_nan = nullptr) {
  TriMesh m = sim::make_icosphere(20.0, 3);
  Eigen::VectorXd e(m.n_vertices());
  std::int64_t nan = 0;
  for (Eigen::Index i = 0; i < m.n_vertices(); ++i) {
    e[i] = m.V(i, 0) > 15.0 ? std::nan("") : 0.004 * m.V(i, 2);
    nan += std::isnan(e[i]) ? 1 : 0;
  }
  m.scalars.push_back({"signed_error_mm", e});
  if (n_nan) *n_nan = nan;
  return m;
}

std::size_t occurrences(const std::string& s, const std::string& what) {
  std::size_t n = 0;
  for (auto p = s.find(what); p != std::string::npos; p = s.find(what, p + 1)) ++n;
  return n;
}

std::vector<std::string> svgs_of(const std::string& html) {
  std::vector<std::string> out;
  for (auto p = html.find("<svg"); p != std::string::npos; p = html.find("<svg", p + 1)) {
    const auto end = html.find("</svg>", p);
    if (end == std::string::npos) break;
    out.push_back(html.substr(p, end + 6 - p));
  }
  return out;
}

// Groups of three digits as the page writes counts ("930 412" with U+202F).
std::string grouped(const std::string& digits) {
  std::string out;
  for (std::size_t i = 0; i < digits.size(); ++i) {
    if (i > 0 && (digits.size() - i) % 3 == 0) out += "\u202F";
    out += digits[i];
  }
  return out;
}

void expect_self_contained(const std::string& html) {
  // The only URL is the SVG namespace name (an identifier, never fetched).
  std::string rest = html;
  for (auto p = rest.find("xmlns=\"http://www.w3.org/2000/svg\""); p != std::string::npos;
       p = rest.find("xmlns=\"http://www.w3.org/2000/svg\"")) {
    rest.erase(p, 34);
  }
  EXPECT_EQ(rest.find("http:"), std::string::npos);
  EXPECT_EQ(rest.find("https:"), std::string::npos);
  EXPECT_EQ(rest.find("<script"), std::string::npos);
  EXPECT_EQ(rest.find("<link"), std::string::npos);
  for (auto p = html.find("src=\""); p != std::string::npos; p = html.find("src=\"", p + 1)) {
    EXPECT_EQ(html.compare(p + 5, 5, "data:"), 0) << html.substr(p, 40);
  }
  for (auto p = html.find("href=\""); p != std::string::npos; p = html.find("href=\"", p + 1)) {
    EXPECT_EQ(html[p + 6], '#') << "only in-page links: " << html.substr(p, 40);
  }
}

TEST(SamplePage, ShowsEverySectionWithTheNumbersOfReportJson) {
  std::int64_t n_nan = 0;
  const TriMesh mesh = error_map(&n_nan);
  SamplePageOptions o;
  o.image_width_px = 160;  // small images keep the test fast; the layout is the same
  o.image_height_px = 120;
  const std::string html = sample_page_html(ok_text(), &mesh, o);
  for (const char* section : {"Summary", "Reconstruction quality", "Levels of detail", "Cleaning and alignment",
                              "Morphometrics", "Images of the bone", "Provenance"}) {
    EXPECT_NE(html.find("<h2>" + std::string(section) + "</h2>"), std::string::npos) << section;
  }
  const nlohmann::json j = ok_json();
  const nlohmann::json& finest = j["levels"][1]["scan_to_surface_mm"];  // lod_0.500: the smallest target edge
  EXPECT_NE(html.find("VHF-tibia-L-demo"), std::string::npos);
  EXPECT_NE(html.find("age at death 59"), std::string::npos);
  EXPECT_NE(html.find("finest level</dt><dd>lod_0.500_0.020: scan → surface mean " +
                      format_number(finest["mean"].get<double>(), 4) + " mm"),
            std::string::npos);
  // Every level's scan → surface mean and P95 appear in the statistics table.
  for (const auto& l : j["levels"]) {
    EXPECT_NE(html.find("<td class=\"num\">" + format_number(l["scan_to_surface_mm"]["mean"].get<double>(), 4) + "</td>"),
              std::string::npos);
    EXPECT_NE(html.find("<td class=\"num\">" + format_number(l["scan_to_surface_mm"]["p95"].get<double>(), 4) + "</td>"),
              std::string::npos);
  }
  // Pass/Fail per check: the coverage check fails in the fixture, the others pass.
  EXPECT_EQ(occurrences(html, "<strong>Fail:</strong> coverage within 0.1 mm"), 1u);
  EXPECT_EQ(occurrences(html, "<strong>Pass:</strong> mean scan-to-surface error, finest level"), 1u);
  EXPECT_NE(html.find("3 of 4 checks passed."), std::string::npos);
  // Coverage in percent, unsupported share, cleaning counts, LOD table cells.
  EXPECT_NE(html.find(format_number(100 * j["levels"][1]["coverage"][0]["share"].get<double>(), 4)), std::string::npos);
  EXPECT_NE(html.find("3.1 % of the area has no scan support"), std::string::npos);
  EXPECT_NE(html.find("<td class=\"num\">" + grouped("248901") + "</td>"), std::string::npos);
  EXPECT_NE(html.find("<td class=\"num\">" + grouped("160018") + "</td>"), std::string::npos);
  EXPECT_NE(html.find("<td class=\"num\">−0.11</td>"), std::string::npos);  // area change of lod_1.000 in %
  EXPECT_NE(html.find("5.49 MiB"), std::string::npos);                        // 5761300 bytes
  // Alignment: the 180° turn about z of pass 2, compactly.
  EXPECT_NE(html.find("-0.9999 0.01745 -0.00012 | 12.31"), std::string::npos);
  // Morphometrics, agreement numbers from report.json (not recomputed).
  const auto& ba = j["morphometrics"]["agreement"]["bland_altman"];
  EXPECT_NE(html.find("bias " + format_number(ba["bias"].get<double>(), 4) + " mm"), std::string::npos);
  EXPECT_NE(html.find("+1.96 SD " + format_number(ba["loa_high"].get<double>(), 4) + " mm"), std::string::npos);
  EXPECT_NE(html.find("maximum length"), std::string::npos);
  EXPECT_NE(html.find("<td class=\"num\">335.21</td>"), std::string::npos);
  // Images: 6 grey + 6 colour views, a colour bar with its unit, the no-data count.
  EXPECT_EQ(occurrences(html, "src=\"data:image/png;base64,"), 12u);
  EXPECT_NE(html.find("signed error (+ scan outside the surface) [mm]"), std::string::npos);
  EXPECT_NE(html.find(grouped(std::to_string(n_nan)) + " of " + grouped(std::to_string(mesh.n_vertices())) +
                      " vertices have no scan point nearby"),
            std::string::npos);
  EXPECT_NE(html.find(xml_escape("± P95 of the finest level's |error| (") + format_number(finest["p95"].get<double>(), 4)),
            std::string::npos);
  EXPECT_NE(html.find(xml_escape("views along the axes of the bone's pose")), std::string::npos);
  // Provenance.
  EXPECT_NE(html.find("osteon run fixtures/samples/tibia_demo/sample.json --out out/tibia_demo"), std::string::npos);
  EXPECT_NE(html.find(j["provenance"]["inputs"][0]["sha256"].get<std::string>()), std::string::npos);
  EXPECT_NE(html.find("poisson.point_weight"), std::string::npos);
  EXPECT_NE(html.find("<dt>Embree</dt><dd>3.13.5</dd>"), std::string::npos);

  expect_self_contained(html);
  const std::vector<std::string> svgs = svgs_of(html);
  EXPECT_EQ(svgs.size(), 6u);  // histogram, cumulative, error vs LOD, scatter, Bland–Altman, colour bar
  for (const std::string& svg : svgs) {
    const test::XmlCheck x = test::check_xml(svg);
    EXPECT_TRUE(x.ok) << x.error;
  }
}

TEST(SamplePage, FailedRunShowsTheStageAndErrorAndWhatExists) {
  const std::string html = sample_page_html(failed_text(), nullptr);
  const nlohmann::json j = nlohmann::json::parse(failed_text());
  EXPECT_NE(html.find("<p class=\"status fail\"><strong>Fail:</strong> The run failed at stage &quot;poisson&quot;: " +
                      xml_escape(j["error"].get<std::string>())),
            std::string::npos);
  EXPECT_NE(html.find("RUN FAILED"), std::string::npos);
  // The failure comes before any other section's content.
  EXPECT_LT(html.find("The run failed at stage"), html.find("<h2>Reconstruction quality</h2>"));
  EXPECT_NE(html.find("Levels of detail: not available; the run failed at stage &quot;poisson&quot;"),
            std::string::npos);
  // The stages before the failure are drawn.
  EXPECT_NE(html.find("<td class=\"num\">" + grouped("930412") + "</td>"), std::string::npos);
  EXPECT_NE(html.find("landmarks+icp"), std::string::npos);
  EXPECT_NE(html.find("No images"), std::string::npos);
  expect_self_contained(html);
}

TEST(SamplePage, BadInputNamesTheFileAndTheField) {
  SamplePageOptions o;
  o.source_name = "out/x/report.json";
  auto message = [&](const std::string& text) {
    try {
      sample_page_html(text, nullptr, o);
    } catch (const FileError& e) {
      return std::string(e.what());
    }
    return std::string("no FileError");
  };
  EXPECT_EQ(message("{\"schema\": \"osteon.report/1\", "), "out/x/report.json: byte 31: not valid JSON");
  EXPECT_EQ(message("[1, 2]"), "out/x/report.json: expected a JSON object (an osteon report.json)");
  EXPECT_EQ(message("{\"status\": \"ok\"}"), "out/x/report.json: /schema: missing; expected \"osteon.report/1\"");
  EXPECT_EQ(message("{\"schema\": \"osteon.report/2\"}"),
            "out/x/report.json: /schema: is \"osteon.report/2\"; this osteon reads \"osteon.report/1\"");
  nlohmann::json j = ok_json();
  j["levels"][0]["vertices"] = "many";
  EXPECT_EQ(message(j.dump()), "out/x/report.json: /levels/0/vertices: expected a number, got string");
  j = ok_json();
  j["alignment"][1]["transform"][0] = {1, 2};
  EXPECT_EQ(message(j.dump()), "out/x/report.json: /alignment/1/transform: expected a 4×4 matrix");

  test::TempDir dir;
  try {
    write_sample_page(dir.file("missing/report.json"), "", dir.file("report.html"));
    ADD_FAILURE() << "no error";
  } catch (const FileError& e) {
    EXPECT_EQ(e.path(), dir.file("missing/report.json"));
  }
  test::write_text(dir.file("report.json"), "{\"schema\": 3}");
  try {
    write_sample_page(dir.file("report.json"), "", dir.file("report.html"));
    ADD_FAILURE() << "no error";
  } catch (const FileError& e) {
    EXPECT_EQ(std::string(e.what()), dir.file("report.json") + ": /schema: expected a string, got number");
  }
  EXPECT_FALSE(std::filesystem::exists(dir.file("report.html")));
}

TEST(SamplePage, WritesThePageFromFilesWithTheErrorMapPly) {
  test::TempDir dir;
  write_file_atomically(dir.file("report.json"), ok_text());
  write_mesh(dir.file("error_map.ply"), error_map());
  SamplePageOptions o;
  o.image_width_px = 96;
  o.image_height_px = 72;
  o.samples_per_axis = 1;
  write_sample_page(dir.file("report.json"), dir.file("error_map.ply"), dir.file("report.html"), o);
  const std::string html = read_file(dir.file("report.html"));
  EXPECT_EQ(occurrences(html, "src=\"data:image/png;base64,"), 12u);
  EXPECT_NE(html.find("Mesh: error_map.ply, "), std::string::npos);
  // A mesh without the field: grey views and a warning instead of the error map.
  write_mesh(dir.file("plain.ply"), sim::make_icosphere(10.0, 2));
  write_sample_page(dir.file("report.json"), dir.file("plain.ply"), dir.file("report2.html"), o);
  const std::string plain = read_file(dir.file("report2.html"));
  EXPECT_EQ(occurrences(plain, "src=\"data:image/png;base64,"), 6u);
  EXPECT_NE(plain.find("has no per-vertex field signed_error_mm"), std::string::npos);
}

TEST(SamplePage, PageWithoutPoseUsesAxisViews) {
  nlohmann::json j = ok_json();
  j["morphometrics"].erase("pose");
  const TriMesh mesh = error_map();
  SamplePageOptions o;
  o.image_width_px = 64;
  o.image_height_px = 48;
  o.samples_per_axis = 1;
  const std::string html = sample_page_html(j.dump(), &mesh, o);
  EXPECT_NE(html.find(xml_escape("views along the mesh's coordinate axes")), std::string::npos);
  EXPECT_NE(html.find("from +x"), std::string::npos);
}

TEST(SamplePage, FollowsTheFinestLevelAndColourRangeThatReportJsonNames) {
  nlohmann::json j = ok_json();
  j["finest_level"] = "poisson";
  j["error_map"] = {{"file", "error_map.ply"}, {"level", "poisson"}, {"color_range_mm", {-0.2, 0.2}}};
  j["diagnostics"] = {{{"code", "recon.few_points"}, {"message", "pass 2 has few points"}}};
  const TriMesh mesh = error_map();
  SamplePageOptions o;
  o.image_width_px = 64;
  o.image_height_px = 48;
  o.samples_per_axis = 1;
  const std::string html = sample_page_html(j.dump(), &mesh, o);
  const double mean = j["levels"][0]["scan_to_surface_mm"]["mean"].get<double>();
  EXPECT_NE(html.find("finest level</dt><dd>poisson: scan → surface mean " + format_number(mean, 4) + " mm"),
            std::string::npos);
  EXPECT_NE(html.find("Signed error, scan → surface, poisson"), std::string::npos);
  EXPECT_NE(html.find("± 0.2 mm (error_map.color_range_mm"), std::string::npos);
  EXPECT_NE(html.find("Mesh: error_map.ply (level poisson)"), std::string::npos);
  EXPECT_NE(html.find("<strong>Warning:</strong> pass 2 has few points [recon.few_points]"), std::string::npos);
  const auto rows = collection_table({j.dump()}, {"x/report.json"});
  const auto at = [&rows](const std::string& name) {
    return static_cast<std::size_t>(std::find(rows.header.begin(), rows.header.end(), name) - rows.header.begin());
  };
  ASSERT_LT(at("mean error [mm]"), rows.header.size());
  EXPECT_EQ(rows.rows[0][at("finest level")], "poisson");
  EXPECT_EQ(std::stod(rows.rows[0][at("mean error [mm]")]), mean);
}

TEST(BlandAltman, ReportStatsAgreeWithTheAgreementModule) {
  const nlohmann::json j = ok_json();
  std::vector<double> caliper, digital;
  for (const auto& p : j["morphometrics"]["agreement"]["pairs"]) {
    caliper.push_back(p["caliper"].get<double>());
    digital.push_back(p["digital"].get<double>());
  }
  const BlandAltmanStats mine = bland_altman_stats(caliper, digital);
  const agreement::PairResult theirs = agreement::compare_pair(
      Eigen::Map<const Eigen::VectorXd>(caliper.data(), static_cast<Eigen::Index>(caliper.size())),
      Eigen::Map<const Eigen::VectorXd>(digital.data(), static_cast<Eigen::Index>(digital.size())));
  EXPECT_EQ(mine.n, theirs.n);
  EXPECT_NEAR(mine.bias, theirs.bias.value, 1e-12);
  EXPECT_NEAR(*mine.sd, theirs.sd_difference, 1e-12);
  EXPECT_NEAR(*mine.lower_limit, theirs.loa_lower.value, 1e-12);
  EXPECT_NEAR(*mine.upper_limit, theirs.loa_upper.value, 1e-12);
  // And with the fixture's numbers (written by the same formulas, 6 decimals).
  const auto& ba = j["morphometrics"]["agreement"]["bland_altman"];
  EXPECT_NEAR(mine.bias, ba["bias"].get<double>(), 1e-6);
  EXPECT_NEAR(*mine.upper_limit, ba["loa_high"].get<double>(), 1e-6);
}

TEST(BlandAltman, GivenStatsAreDrawnAsGiven) {
  const std::vector<double> a = {10, 20, 30}, b = {10.5, 19.0, 30.2};
  BlandAltmanStats given;
  given.n = 3;
  given.bias = 0.25;  // deliberately not the data's mean difference (−0.1)
  given.sd = 0.5;
  given.lower_limit = 0.25 - 2 * 0.5;
  given.upper_limit = 0.25 + 2 * 0.5;
  PlotOptions o;
  o.y.unit = "mm";
  const SvgChart c = bland_altman_svg(a, b, {}, given, o, 2.0);
  EXPECT_NE(c.svg.find("bias 0.25 mm"), std::string::npos);
  EXPECT_NE(c.svg.find("+2 SD 1.25 mm"), std::string::npos);
  EXPECT_NE(c.svg.find("−2 SD -0.75 mm"), std::string::npos);
  EXPECT_EQ(c.n_points_drawn, 3);
  EXPECT_TRUE(test::check_xml(c.svg).ok);
  given.upper_limit.reset();
  EXPECT_THROW(bland_altman_svg(a, b, {}, given, o), InvalidInput);
  given.upper_limit = std::nan("");
  EXPECT_THROW(bland_altman_svg(a, b, {}, given, o), InvalidInput);
}

// ---- collection -----------------------------------------------------------------------------

std::vector<std::vector<std::string>> parse_csv(const std::string& text) {
  std::vector<std::vector<std::string>> rows;
  std::istringstream in(text);
  std::string line;
  while (std::getline(in, line)) {
    std::vector<std::string> cells;
    std::string cell;
    bool quoted = false;
    for (std::size_t i = 0; i < line.size(); ++i) {
      const char c = line[i];
      if (quoted) {
        if (c == '"' && i + 1 < line.size() && line[i + 1] == '"') {
          cell += '"';
          ++i;
        } else if (c == '"') {
          quoted = false;
        } else {
          cell += c;
        }
      } else if (c == '"') {
        quoted = true;
      } else if (c == ',') {
        cells.push_back(cell);
        cell.clear();
      } else {
        cell += c;
      }
    }
    cells.push_back(cell);
    rows.push_back(cells);
  }
  return rows;
}

std::size_t column(const std::vector<std::string>& header, const std::string& name) {
  for (std::size_t i = 0; i < header.size(); ++i) {
    if (header[i] == name) return i;
  }
  ADD_FAILURE() << "no column " << name;
  return 0;
}

TEST(Collection, CsvRowsAndSummaryMatchAHandComputation) {
  // Three samples: the fixture, a copy with other numbers, and the failed run.
  nlohmann::json b = ok_json();
  b["sample"]["id"] = "VHM-tibia-R";
  b["sample"].erase("subject");  // not recorded: empty cells, never "null" or 0
  b["levels"][1]["scan_to_surface_mm"]["mean"] = 0.041;
  b["levels"][1]["volume_mm3"] = 300000.5;
  b["morphometrics"]["measurements"][0]["value"] = 390.5;
  b["morphometrics"]["measurements"].push_back({{"name", "torsion"}, {"value", 21.0}, {"unit", "deg"}});
  const std::vector<std::string> texts = {ok_text(), b.dump(), failed_text()};
  const std::vector<std::string> names = {"a/report.json", "b/report.json", "c/report.json"};
  const auto rows = parse_csv(collection_csv(texts, names));
  ASSERT_EQ(rows.size(), 1u + 3u + 5u);
  const auto& h = rows[0];
  for (const auto& r : rows) ASSERT_EQ(r.size(), h.size());
  const nlohmann::json a = ok_json();
  const double m1 = a["levels"][1]["scan_to_surface_mm"]["mean"].get<double>(), m2 = 0.041;
  const std::size_t mean_col = column(h, "mean error [mm]");
  EXPECT_EQ(std::stod(rows[1][mean_col]), m1);
  EXPECT_EQ(rows[3][mean_col], "");  // the failed run has no levels
  EXPECT_EQ(rows[3][column(h, "status")], "failed (poisson)");
  EXPECT_EQ(rows[2][column(h, "sample")], "VHM-tibia-R");
  // The subject's metadata, right after its id, in a stable order.
  const std::vector<std::string> first = {"name", "sample", "subject", "age at death [years]", "sex", "origin",
                                          "bone", "side", "status"};
  EXPECT_EQ(std::vector<std::string>(h.begin(), h.begin() + 9), first);
  for (const std::size_t r : {1, 3}) {
    EXPECT_EQ(rows[r][column(h, "subject")], "VHF");
    EXPECT_EQ(rows[r][column(h, "age at death [years]")], "59");
    EXPECT_EQ(rows[r][column(h, "sex")], "F");
    EXPECT_EQ(rows[r][column(h, "origin")], "USA");
  }
  for (const char* c : {"subject", "age at death [years]", "sex", "origin"}) EXPECT_EQ(rows[2][column(h, c)], "") << c;
  // Age is numeric and summarised per subject: the two samples that record it are one subject.
  EXPECT_EQ(rows[4][column(h, "age at death [years]")], "1");
  EXPECT_EQ(rows[5][column(h, "age at death [years]")], "59");
  EXPECT_EQ(rows[4][column(h, "sex")], "");
  // Summary rows: n, mean, SD (n − 1), min, max over the samples with a value.
  EXPECT_EQ(rows[4][0], "n");
  EXPECT_EQ(rows[4][mean_col], "2");
  EXPECT_DOUBLE_EQ(std::stod(rows[5][mean_col]), (m1 + m2) / 2);
  EXPECT_DOUBLE_EQ(std::stod(rows[6][mean_col]), std::abs(m1 - m2) / std::sqrt(2.0));
  EXPECT_DOUBLE_EQ(std::stod(rows[7][mean_col]), std::min(m1, m2));
  EXPECT_DOUBLE_EQ(std::stod(rows[8][mean_col]), std::max(m1, m2));
  const std::size_t vol = column(h, "volume [mm³]");
  EXPECT_DOUBLE_EQ(std::stod(rows[5][vol]), (a["levels"][1]["volume_mm3"].get<double>() + 300000.5) / 2);
  const std::size_t len = column(h, "maximum length [mm]");
  EXPECT_DOUBLE_EQ(std::stod(rows[5][len]), (335.21 + 390.5) / 2);
  // A measurement only one sample has: n = 1, no SD.
  const std::size_t tor = column(h, "torsion [deg]");
  EXPECT_EQ(rows[4][tor], "1");
  EXPECT_EQ(rows[6][tor], "");
  EXPECT_EQ(rows[5][tor], "21");
  // Coverage columns for each radius, the unsupported share.
  EXPECT_EQ(rows[1][column(h, "coverage 0.1 mm")], "0.96");
  EXPECT_EQ(rows[1][column(h, "unsupported share")], "0.031");
  EXPECT_EQ(rows[4][column(h, "unsupported share")], "2");

  const std::string html = collection_page_html(texts, names);
  EXPECT_NE(html.find("osteon collection report: 3 samples"), std::string::npos);
  EXPECT_NE(html.find("1 of 3 runs failed"), std::string::npos);
  EXPECT_NE(html.find(R"(<th scope="col" class="num">age at death [years]</th><th scope="col">sex</th>)"
                      R"(<th scope="col">origin</th>)"),
            std::string::npos);
  EXPECT_NE(html.find("<td>F</td><td>USA</td>"), std::string::npos);
  EXPECT_NE(html.find("<td class=\"num\">" + format_number((m1 + m2) / 2, 4) + "</td>"), std::string::npos);
  expect_self_contained(html);
  for (const std::string& svg : svgs_of(html)) EXPECT_TRUE(test::check_xml(svg).ok);
}

TEST(Collection, AgeAtDeathIsSummarisedPerSubjectNotPerBone) {
  // Subject VHF (59) gives two bones, subject B (38) one, and a sample without a subject id
  // records 70: three ages, not four. A second id with a conflicting age stays a separate value.
  nlohmann::json vhf_tibia = ok_json(), vhf_femur = ok_json(), other = ok_json(), anonymous = ok_json();
  vhf_femur["sample"]["id"] = "VHF-femur-L";
  other["sample"]["id"] = "B-tibia-L";
  other["sample"]["subject"]["id"] = "B";
  other["sample"]["subject"]["age_at_death"] = 38;
  anonymous["sample"]["id"] = "anon-tibia";
  anonymous["sample"]["subject"].erase("id");
  anonymous["sample"]["subject"]["age_at_death"] = 70;
  const auto summary = [](const std::vector<nlohmann::json>& reports) {
    std::vector<std::string> texts, names;
    for (std::size_t i = 0; i < reports.size(); ++i) {
      texts.push_back(reports[i].dump());
      names.push_back("s" + std::to_string(i) + "/report.json");
    }
    const auto rows = parse_csv(collection_csv(texts, names));
    const std::size_t age = column(rows[0], "age at death [years]");
    std::vector<std::string> out;
    for (std::size_t r = rows.size() - 5; r < rows.size(); ++r) out.push_back(rows[r][age]);
    return out;  // n, mean, sd, min, max
  };
  const auto s = summary({vhf_tibia, vhf_femur, other, anonymous});
  EXPECT_EQ(s[0], "3");
  EXPECT_DOUBLE_EQ(std::stod(s[1]), (59.0 + 38.0 + 70.0) / 3);
  EXPECT_EQ(s[3], "38");
  EXPECT_EQ(s[4], "70");
  nlohmann::json conflicting = vhf_femur;
  conflicting["sample"]["subject"]["age_at_death"] = 60;
  EXPECT_EQ(summary({vhf_tibia, conflicting})[0], "2");
}

TEST(Collection, BadInputNamesTheFile) {
  try {
    collection_csv({ok_text(), "{\"schema\": \"other\"}"}, {"a/report.json", "b/report.json"});
    ADD_FAILURE() << "no error";
  } catch (const FileError& e) {
    EXPECT_EQ(e.path(), "b/report.json");
  }
  EXPECT_THROW(collection_csv({ok_text()}, {}), InvalidInput);
  test::TempDir dir;
  try {
    write_collection({fixture_path("report/report_ok.json"), dir.file("nope/report.json")}, dir.file("out"));
    ADD_FAILURE() << "no error";
  } catch (const FileError& e) {
    EXPECT_EQ(e.path(), dir.file("nope/report.json"));
  }
  write_collection({fixture_path("report/report_ok.json"), fixture_path("report/report_failed.json")}, dir.file("out"));
  EXPECT_TRUE(std::filesystem::exists(dir.file("out/collection.html")));
  EXPECT_EQ(parse_csv(read_file(dir.file("out/collection.csv"))).size(), 1u + 2u + 5u);
}

}  // namespace
}  // namespace osteon::report
