// The sample page and the collection report, drawn from report.json (docs/report.md, "Sample
// page"). Every number shown is read from report.json; the only values derived here are display
// choices (which level is the finest, the colour range) and the collection's summary rows.
#include "osteon/report/sample_page.h"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <filesystem>
#include <map>
#include <optional>
#include <set>
#include <tuple>
#include <utility>

#include <nlohmann/json.hpp>

#include "osteon/core/atomic_file.h"
#include "osteon/core/error.h"
#include "osteon/core/io.h"
#include "osteon/report/html.h"
#include "osteon/report/render.h"
#include "osteon/report/svg_plot.h"

namespace osteon::report {
namespace {

// ordered: timings, versions and parameters are shown in the order report.json gives them.
using json = nlohmann::ordered_json;

const char* const kDash = "—";

// A node of report.json with its JSON pointer, so that a field of the wrong type is reported as
// "<file>: /levels/2/vertices: expected a number, got string". Absent keys and null are "absent".
class Node {
 public:
  Node(const json* j, std::string pointer, const std::string* file) : j_(j), ptr_(std::move(pointer)), file_(file) {}

  bool present() const { return j_ != nullptr && !j_->is_null(); }
  const std::string& pointer() const { return ptr_; }

  Node operator[](const std::string& key) const {
    const std::string p = ptr_ + "/" + key;
    if (!present()) return {nullptr, p, file_};
    if (!j_->is_object()) fail("expected an object, got " + std::string(j_->type_name()));
    const auto it = j_->find(key);
    return {it == j_->end() ? nullptr : &*it, p, file_};
  }
  bool is_object() const { return present() && j_->is_object(); }
  bool is_array_of_objects() const {
    if (!present() || !j_->is_array() || j_->empty()) return false;
    for (const auto& e : *j_) {
      if (!e.is_object()) return false;
    }
    return true;
  }
  std::vector<Node> items() const {
    std::vector<Node> out;
    if (!present()) return out;
    if (!j_->is_array()) fail("expected an array, got " + std::string(j_->type_name()));
    for (std::size_t i = 0; i < j_->size(); ++i) out.emplace_back(&(*j_)[i], ptr_ + "/" + std::to_string(i), file_);
    return out;
  }
  /// Object members in document order.
  std::vector<std::pair<std::string, Node>> members() const {
    std::vector<std::pair<std::string, Node>> out;
    if (!present()) return out;
    if (!j_->is_object()) fail("expected an object, got " + std::string(j_->type_name()));
    for (auto it = j_->begin(); it != j_->end(); ++it) out.emplace_back(it.key(), Node(&it.value(), ptr_ + "/" + it.key(), file_));
    return out;
  }
  std::optional<double> num() const {
    if (!present()) return std::nullopt;
    if (!j_->is_number()) fail("expected a number, got " + std::string(j_->type_name()));
    return j_->get<double>();
  }
  std::optional<std::string> str() const {
    if (!present()) return std::nullopt;
    if (!j_->is_string()) fail("expected a string, got " + std::string(j_->type_name()));
    return j_->get<std::string>();
  }
  std::optional<bool> boolean() const {
    if (!present()) return std::nullopt;
    if (!j_->is_boolean()) fail("expected true or false, got " + std::string(j_->type_name()));
    return j_->get<bool>();
  }
  std::vector<double> numbers() const {
    std::vector<double> out;
    for (const Node& n : items()) out.push_back(*n.num_required());
    return out;
  }
  std::optional<double> num_required() const {
    if (!present()) fail("expected a number");
    return num();
  }
  /// Any scalar as display text (parameters, versions): strings as they are, the rest as JSON.
  std::string text() const {
    if (!present()) return kDash;
    if (j_->is_string()) return j_->get<std::string>();
    if (j_->is_number_float()) return format_number(j_->get<double>(), 10);
    return j_->dump();
  }
  [[noreturn]] void fail(const std::string& problem) const { throw FileError(*file_, ptr_.empty() ? "/" : ptr_, problem); }

 private:
  const json* j_;
  std::string ptr_;
  const std::string* file_;
};

struct Parsed {
  json doc;
  std::string file;
  Node root() const { return {&doc, "", &file}; }
};

Parsed parse_report(std::string_view text, const std::string& file) {
  Parsed p;
  p.file = file;
  try {
    p.doc = json::parse(text.begin(), text.end());
  } catch (const json::parse_error& e) {
    throw FileError(file, "byte " + std::to_string(e.byte), "not valid JSON");
  }
  if (!p.doc.is_object()) throw FileError(file, "", "expected a JSON object (an osteon report.json)");
  const Node schema = p.root()["schema"];
  const std::optional<std::string> s = schema.str();
  if (!s) throw FileError(file, "/schema", "missing; expected \"" + std::string(kReportSchema) + "\"");
  if (*s != kReportSchema) {
    throw FileError(file, "/schema", "is \"" + *s + "\"; this osteon reads \"" + std::string(kReportSchema) + "\"");
  }
  return p;
}

// ---- number text ------------------------------------------------------------------------------

// `significant` digits, but never fewer than the integer part has (258600, not 2.586e+05).
std::string fmt(std::optional<double> x, int significant = 4) {
  if (!x || !std::isfinite(*x)) return kDash;
  if (*x != 0) {
    const int digits = static_cast<int>(std::floor(std::log10(std::abs(*x)))) + 1;
    if (digits > significant && digits <= 15) significant = digits;
  }
  return format_number(*x, significant);
}
// Integers with thin-space thousands groups (U+202F), which read well and never wrap.
std::string count(std::optional<double> x) {
  if (!x || !std::isfinite(*x)) return kDash;
  if (std::abs(*x) >= 1e15 || *x != std::floor(*x)) return format_number(*x, 6);
  const long long v = static_cast<long long>(*x);
  std::string digits = std::to_string(v < 0 ? -v : v), out;
  for (std::size_t i = 0; i < digits.size(); ++i) {
    if (i > 0 && (digits.size() - i) % 3 == 0) out += "\u202F";
    out += digits[i];
  }
  return (v < 0 ? "−" : "") + out;
}
std::string pct(std::optional<double> share, int significant = 4) {
  if (!share || !std::isfinite(*share)) return kDash;
  return format_number(100.0 * *share, significant);
}
// Signed percent change: "+0.12", "−0.05".
std::string pct_change(std::optional<double> share) {
  if (!share || !std::isfinite(*share)) return kDash;
  const std::string s = format_number(100.0 * *share, 3);
  if (s == "0") return s;
  return s[0] == '-' ? "−" + s.substr(1) : "+" + s;
}
std::string with_unit(std::optional<double> x, const std::string& unit, int significant = 4) {
  if (!x || !std::isfinite(*x)) return kDash;
  return format_number(*x, significant) + (unit.empty() ? "" : " " + unit);
}
std::string bytes_text(std::optional<double> b) {
  if (!b) return kDash;
  if (*b < 1024) return count(b) + " B";
  if (*b < 1024.0 * 1024) return format_number(*b / 1024, 3) + " KiB";
  return format_number(*b / (1024.0 * 1024), 3) + " MiB";
}
std::string yes_no(std::optional<bool> b) { return !b ? kDash : (*b ? "yes" : "no"); }
std::string vec3(const Node& n, int significant = 5) {
  const std::vector<double> v = n.numbers();
  if (v.empty()) return kDash;
  std::string s = "(";
  for (std::size_t i = 0; i < v.size(); ++i) s += (i ? ", " : "") + format_number(v[i], significant);
  return s + ")";
}
// Shortest text that reads back as the same double (CSV).
std::string exact(double x) {
  char text[64];
  const auto end = std::to_chars(text, text + sizeof text, x).ptr;
  std::string s(text, end);
  return s == "-0" ? "0" : s;
}

Axis axis(const std::string& label, const std::string& unit) {
  Axis a;
  a.label = label;
  a.unit = unit;
  return a;
}

// ---- report.json pieces ---------------------------------------------------------------------

// The finest level: the one report.json names in `finest_level` (the level its finest-level
// checks and error map use); without that key, the LOD with the smallest target edge (ties:
// more triangles), and the Poisson mesh ("full resolution") only when there is no LOD.
std::optional<std::size_t> finest_level(const Node& root, const std::vector<Node>& levels) {
  if (const std::optional<std::string> named = root["finest_level"].str()) {
    for (std::size_t i = 0; i < levels.size(); ++i) {
      if (levels[i]["name"].str() == named) return i;
    }
  }
  std::optional<std::size_t> best;
  double best_edge = 0, best_tris = 0;
  for (std::size_t i = 0; i < levels.size(); ++i) {
    const std::optional<double> edge = levels[i]["target_edge_mm"].num();
    if (!edge) continue;
    const double tris = levels[i]["triangles"].num().value_or(0);
    if (!best || *edge < best_edge || (*edge == best_edge && tris > best_tris)) {
      best = i;
      best_edge = *edge;
      best_tris = tris;
    }
  }
  if (!best && !levels.empty()) best = 0;
  return best;
}

std::string level_name(const Node& level, std::size_t index) {
  return level["name"].str().value_or("level " + std::to_string(index + 1));
}

std::string cut_off_text(const Node& stats) {
  const std::optional<double> c = stats["cut_off_mm"].num();
  if (!c) return kDash;
  return count(stats["cut_off_count"].num().value_or(0)) + " (> " + fmt(c) + " mm)";
}

// A Stats table: one row per (name, second column, Stats), one "≤ t mm [%]" column per
// tolerance found in any of them.
Table stats_table(const std::string& caption, const std::string& second,
                  const std::vector<std::tuple<std::string, std::string, Node>>& rows) {
  std::set<double> tolerances;
  for (const auto& r : rows) {
    for (const Node& w : std::get<2>(r)["within"].items()) tolerances.insert(*w["tolerance_mm"].num_required());
  }
  Table t;
  t.caption = caption;
  t.header = {"level", second, "n", "mean", "bias", "RMS", "SD", "median", "P95", "P99", "max"};
  t.numeric = {false, false, true, true, true, true, true, true, true, true, true};
  for (double tol : tolerances) {
    t.header.push_back("≤ " + fmt(tol) + " mm [%]");
    t.numeric.push_back(true);
  }
  t.header.push_back("beyond cut-off");
  t.numeric.push_back(true);
  for (const auto& [level, name, s] : rows) {
    std::vector<std::string> row = {level,
                                    name,
                                    count(s["count"].num()),
                                    fmt(s["mean"].num()),
                                    fmt(s["mean_signed"].num()),
                                    fmt(s["rms"].num()),
                                    fmt(s["sd"].num()),
                                    fmt(s["median"].num()),
                                    fmt(s["p95"].num()),
                                    fmt(s["p99"].num()),
                                    fmt(s["max"].num())};
    std::map<double, double> share;
    for (const Node& w : s["within"].items()) share[*w["tolerance_mm"].num_required()] = *w["share"].num_required();
    for (double tol : tolerances) row.push_back(share.count(tol) ? pct(share[tol]) : kDash);
    row.push_back(cut_off_text(s));
    t.rows.push_back(std::move(row));
  }
  return t;
}

// "Stage X failed" text for sections a failed run did not reach.
std::string missing_text(const Node& root, const std::string& what) {
  if (root["status"].str().value_or("") == "failed") {
    return what + ": not available; the run failed at stage \"" + root["failed_stage"].str().value_or("?") +
           "\" before producing it.";
  }
  return what + ": not in report.json.";
}

// A 4×4 rigid transform as three compact rows "r00 r01 r02 | t0".
std::string transform_text(const Node& t) {
  const std::vector<Node> rows = t.items();
  if (rows.empty()) return kDash;
  std::string s;
  for (std::size_t r = 0; r < rows.size() && r < 3; ++r) {
    const std::vector<double> v = rows[r].numbers();
    if (v.size() != 4) t.fail("expected a 4×4 matrix");
    if (r) s += "  ";
    s += "[" + fmt(v[0], 4) + " " + fmt(v[1], 4) + " " + fmt(v[2], 4) + " | " + fmt(v[3], 5) + "]";
  }
  return s;
}
// Rotation angle [deg] and translation length [mm] of the transform, for reading at a glance.
std::pair<std::optional<double>, std::optional<double>> transform_summary(const Node& t) {
  const std::vector<Node> rows = t.items();
  if (rows.size() < 3) return {};
  double trace = 0, tt = 0;
  for (int r = 0; r < 3; ++r) {
    const std::vector<double> v = rows[static_cast<std::size_t>(r)].numbers();
    if (v.size() != 4) t.fail("expected a 4×4 matrix");
    trace += v[static_cast<std::size_t>(r)];
    tt += v[3] * v[3];
  }
  const double c = std::clamp((trace - 1) / 2, -1.0, 1.0);
  return {std::acos(c) * 180.0 / 3.14159265358979323846, std::sqrt(tt)};
}

// Parameters flattened to dotted keys ("poisson.depth" = "10"); arrays of scalars compact.
void flatten(const Node& n, const std::string& prefix, std::vector<std::pair<std::string, std::string>>& out) {
  if (n.is_object()) {
    for (const auto& [k, v] : n.members()) flatten(v, prefix.empty() ? k : prefix + "." + k, out);
    return;
  }
  if (n.is_array_of_objects()) {
    const std::vector<Node> items = n.items();
    for (std::size_t i = 0; i < items.size(); ++i) flatten(items[i], prefix + "[" + std::to_string(i) + "]", out);
    return;
  }
  out.emplace_back(prefix, n.text());
}

// ---- sections -----------------------------------------------------------------------------

void summary_section(HtmlPage& page, const Node& root, const std::vector<Node>& levels,
                     std::optional<std::size_t> finest) {
  page.section("Summary");
  const bool failed = root["status"].str().value_or("") == "failed";
  if (failed) {
    page.status(Status::Fail, "The run failed at stage \"" + root["failed_stage"].str().value_or("unknown") +
                                  "\": " + root["error"].str().value_or("(no error message in report.json)"));
    page.paragraph("The sections below show what the stages before the failure produced.");
  } else if (root["status"].str()) {
    page.status(Status::Pass, "The run completed (status \"" + *root["status"].str() + "\").");
  }
  const Node sample = root["sample"], subject = sample["subject"], bone = sample["bone"];
  std::vector<std::pair<std::string, std::string>> kv = {{"sample", sample["id"].str().value_or(kDash)}};
  std::string subj = subject["id"].str().value_or(kDash);
  std::vector<std::string> parts;
  if (auto age = subject["age_at_death"].num()) parts.push_back("age at death " + fmt(*age, 3));
  if (auto sex = subject["sex"].str()) parts.push_back("sex " + *sex);
  if (auto origin = subject["origin"].str()) parts.push_back("origin " + *origin);
  for (std::size_t i = 0; i < parts.size(); ++i) subj += (i ? ", " : " (") + parts[i] + (i + 1 == parts.size() ? ")" : "");
  kv.emplace_back("subject", subj);
  std::string b = bone["name"].str().value_or(kDash);
  if (auto side = bone["side"].str()) b += ", side " + *side;
  kv.emplace_back("bone", b);
  kv.emplace_back("status", root["status"].str().value_or(kDash) +
                                (failed ? " (stage " + root["failed_stage"].str().value_or("?") + ")" : ""));
  if (auto m = sample["manifest"].str()) kv.emplace_back("manifest", *m);
  if (auto h = sample["manifest_sha256"].str()) kv.emplace_back("manifest SHA-256", *h);
  if (auto v = root["osteon_version"].str()) kv.emplace_back("osteon", *v);
  if (finest) {
    const Node& f = levels[*finest];
    const Node s = f["scan_to_surface_mm"];
    kv.emplace_back("finest level", level_name(f, *finest) + ": scan → surface mean " + with_unit(s["mean"].num(), "mm") +
                                        ", P95 " + with_unit(s["p95"].num(), "mm") + ", max " +
                                        with_unit(s["max"].num(), "mm"));
  }
  page.key_values(kv);

  const std::vector<Node> diagnostics = root["diagnostics"].items();
  for (const Node& d : diagnostics) {
    page.status(Status::Warn, d["message"].str().value_or("") + " [" + d["code"].str().value_or("") + "]");
  }
  const std::vector<Node> checks = root["checks"].items();
  page.subheading("Checks");
  if (checks.empty()) {
    page.paragraph(missing_text(root, "Checks"));
    return;
  }
  int n_pass = 0;
  for (const Node& c : checks) {
    const std::string unit = c["unit"].str().value_or("");
    const bool pass = c["pass"].boolean().value_or(false);
    n_pass += pass ? 1 : 0;
    page.status(pass ? Status::Pass : Status::Fail, c["name"].str().value_or("check") + ": " +
                                                         with_unit(c["value"].num(), unit, 4) + " (limit " +
                                                         with_unit(c["limit"].num(), unit, 4) + ")");
  }
  page.paragraph(std::to_string(n_pass) + " of " + std::to_string(checks.size()) + " checks passed.");
}

void quality_section(HtmlPage& page, const Node& root, const std::vector<Node>& levels,
                     std::optional<std::size_t> finest) {
  page.section("Reconstruction quality");
  if (levels.empty()) {
    page.paragraph(missing_text(root, "Reconstruction quality"));
    return;
  }
  page.paragraph("Scan → surface: every kept, aligned scan point to the level's mesh (signed: + outside; the "
                 "statistics are of |distance|, bias is the signed mean). Surface → scan: area-uniform samples "
                 "of the mesh to the nearest scan point (unsigned). All values in mm.");
  std::vector<std::tuple<std::string, std::string, Node>> stat_rows;
  for (std::size_t i = 0; i < levels.size(); ++i) {
    const std::string name = level_name(levels[i], i);
    if (levels[i]["scan_to_surface_mm"].present()) stat_rows.emplace_back(name, "scan → surface", levels[i]["scan_to_surface_mm"]);
    if (levels[i]["surface_to_scan_mm"].present()) stat_rows.emplace_back(name, "surface → scan", levels[i]["surface_to_scan_mm"]);
  }
  if (!stat_rows.empty()) {
    page.table(stats_table("Error statistics per level of detail [mm]", "direction", stat_rows));
    page.paragraph("Surface → scan distances are dominated by the scan's ray spacing: a surface point between two "
                   "scan lines is up to about half the spacing from the nearest scan point however exact the "
                   "surface is (the demo sample's passes are simulated at 1.6 mm spacing), so they measure the "
                   "scan's density more than the reconstruction's error.");
  }

  // Coverage: one column per radius found in any level.
  std::set<double> radii;
  for (const Node& l : levels) {
    for (const Node& c : l["coverage"].items()) radii.insert(*c["radius_mm"].num_required());
  }
  const Node poisson = root["poisson"];
  if (!radii.empty()) {
    Table c;
    c.caption = "Coverage: share of the surface within r of a scan point [%]";
    c.header = {"level"};
    c.numeric = {false};
    for (double r : radii) {
      c.header.push_back("r = " + fmt(r) + " mm");
      c.numeric.push_back(true);
    }
    for (std::size_t i = 0; i < levels.size(); ++i) {
      std::map<double, double> share;
      for (const Node& cv : levels[i]["coverage"].items()) share[*cv["radius_mm"].num_required()] = *cv["share"].num_required();
      if (share.empty()) continue;
      std::vector<std::string> row = {level_name(levels[i], i)};
      for (double r : radii) row.push_back(share.count(r) ? pct(share[r]) : kDash);
      c.rows.push_back(row);
    }
    page.table(c);
  }
  if (poisson.present()) {
    page.key_values({{"unsupported surface (Poisson)", pct(poisson["unsupported_area_share"].num()) +
                                                           " % of the area has no scan support"},
                     {"Poisson depth", fmt(poisson["depth"].num())},
                     {"Poisson mesh", count(poisson["vertices"].num()) + " vertices, " +
                                          count(poisson["triangles"].num()) + " triangles, " +
                                          with_unit(poisson["seconds"].num(), "s", 3)}});
  }

  if (!finest) return;
  const Node& fl = levels[*finest];
  const std::string fname = level_name(fl, *finest);
  const Node s2s = fl["scan_to_surface_mm"];
  std::vector<Marker> tolerances;
  for (const Node& w : s2s["within"].items()) {
    if (auto tol = w["tolerance_mm"].num()) tolerances.push_back({*tol, fmt(*tol) + " mm"});
  }
  const Node hist = s2s["histogram"];
  if (hist.present()) {
    HistogramData h;
    h.edges = hist["edges_mm"].numbers();
    h.counts = hist["counts"].numbers();
    PlotOptions o;
    o.title = "Signed error, scan → surface, " + fname;
    o.x = axis("signed distance (+ outside)", "mm");
    o.y = axis("scan points", "");
    o.id = "osteon-hist-finest";
    for (const Marker& m : tolerances) {
      o.x_markers.push_back({-m.value, "−" + m.label});
      o.x_markers.push_back(m);
    }
    try {
      page.svg(histogram_svg(h, o).svg, "Histogram of the signed scan-to-surface distance of the finest level (" +
                                             fname + "); dashed lines at ± each tolerance. From levels[" +
                                             std::to_string(*finest) + "].scan_to_surface_mm.histogram.");
    } catch (const InvalidInput& e) {
      hist.fail(std::string("cannot be drawn: ") + e.what());
    }
  }

  std::vector<Series> cdf;
  for (std::size_t i = 0; i < levels.size(); ++i) {
    const Node q = levels[i]["scan_to_surface_mm"]["quantiles"];
    if (!q.present()) continue;
    Series s;
    s.name = level_name(levels[i], i);
    s.x = q["value_mm"].numbers();
    for (double p : q["p"].numbers()) s.y.push_back(100.0 * p);
    if (s.x.size() != s.y.size()) q.fail("p and value_mm differ in length");
    s.markers = false;
    cdf.push_back(std::move(s));
  }
  if (!cdf.empty()) {
    PlotOptions o;
    o.title = "Cumulative |error|, scan → surface, every level";
    o.x = axis("|distance|", "mm");
    o.y = axis("share of scan points ≤ x", "%");
    o.y.min = 0.0;
    o.y.max = 100.0;
    o.x_markers = tolerances;
    o.id = "osteon-cdf-levels";
    page.svg(line_plot_svg(cdf, o).svg,
             "Share of the scan points whose distance to each level's mesh is at most x (101 quantiles, "
             "levels[].scan_to_surface_mm.quantiles); vertical lines at the tolerances.");
  }

  Series mean{"mean", {}, {}}, p95{"P95", {}, {}}, mx{"max", {}, {}};
  for (const Node& l : levels) {
    const std::optional<double> edge = l["target_edge_mm"].num();
    if (!edge) continue;
    const Node s = l["scan_to_surface_mm"];
    for (const auto& [series, key] : {std::pair<Series*, const char*>{&mean, "mean"}, {&p95, "p95"}, {&mx, "max"}}) {
      series->x.push_back(*edge);
      series->y.push_back(s[key].num().value_or(std::nan("")));
    }
  }
  if (mean.x.size() >= 1) {
    PlotOptions o;
    o.title = "Error vs level of detail, scan → surface";
    o.x = axis("target edge length", "mm");
    o.y = axis("|distance|", "mm");
    o.id = "osteon-error-vs-lod";
    page.svg(line_plot_svg({mean, p95, mx}, o).svg,
             "Mean, P95 and max of the scan-to-surface distance of each level of detail against its target "
             "edge length (levels[].target_edge_mm, levels[].scan_to_surface_mm).");
  }
}

// Per region of the labels (levels[].regions, levels[].excluding_damaged, morphometrics.labels).
void regions_section(HtmlPage& page, const Node& root, const std::vector<Node>& levels) {
  bool any = false;
  for (const Node& l : levels) any = any || l["regions"].present();
  const Node labels = root["morphometrics"]["labels"];
  if (!any && !labels.present()) return;
  page.section("Regions");
  page.paragraph("The regions of the labels file (" + labels["file"].str().value_or("labels") +
                 ") transferred onto every level, placement " + labels["placement"].str().value_or(kDash) +
                 ". Scan → surface: the scan points whose closest face lies in the region (signed: + outside; "
                 "bias = signed mean). Surface → scan: samples of the region's faces to the nearest scan point. Area: "
                 "the exact area inside the region's boundary on that level; Δ area relative to the Poisson mesh. "
                 "All lengths in mm.");
  // The first coverage radius of any level.
  std::optional<double> radius;
  for (const Node& l : levels) {
    for (const Node& c : l["coverage"].items()) {
      if (!radius) radius = c["radius_mm"].num();
    }
  }
  const auto coverage_at = [&](const Node& part) -> std::string {
    if (!radius) return kDash;
    for (const Node& c : part["coverage"].items()) {
      if (c["radius_mm"].num() == radius) return pct(c["share"].num());
    }
    return kDash;
  };
  Table t;
  t.caption = "Regions per level";
  t.header = {"level", "region", "parent", "damaged", "area [mm²]", "Δ area [%]", "scan points", "scan → surface mean",
              "P95", "max", "bias", "surface → scan mean", "P95",
              radius ? "coverage r = " + fmt(*radius) + " mm [%]" : std::string("coverage [%]")};
  t.numeric = {false, false, false, false, true, true, true, true, true, true, true, true, true, true};
  Table h;
  h.caption = "Headline statistics: the whole surface and the surface without its damaged regions";
  h.header = {"level", "surface", "scan points", "scan → surface mean", "P95", "max", "bias", "surface → scan mean",
              "P95", t.header.back()};
  h.numeric = {false, false, true, true, true, true, true, true, true, true};
  std::vector<std::tuple<std::string, std::string, Node>> stat_rows;
  for (std::size_t i = 0; i < levels.size(); ++i) {
    const Node& l = levels[i];
    const std::string name = level_name(l, i);
    for (const Node& r : l["regions"].items()) {
      const Node a = r["scan_to_surface_mm"], b = r["surface_to_scan_mm"];
      t.rows.push_back({name, r["name"].str().value_or(kDash), r["parent"].str().value_or(""),
                        yes_no(r["damaged"].boolean()), fmt(r["area_mm2"].num(), 6), pct_change(r["area_change"].num()),
                        count(r["scan_points"].num()), fmt(a["mean"].num()), fmt(a["p95"].num()), fmt(a["max"].num()),
                        fmt(a["mean_signed"].num()), fmt(b["mean"].num()), fmt(b["p95"].num()), coverage_at(r)});
      if (a.present()) stat_rows.emplace_back(name, r["name"].str().value_or(kDash), a);
    }
    const Node x = l["excluding_damaged"];
    if (!x.present()) continue;
    const Node all_a = l["scan_to_surface_mm"], all_b = l["surface_to_scan_mm"];
    const std::optional<double> n_all = all_a["count"].num();
    h.rows.push_back({name, "all", count(n_all ? std::optional<double>(*n_all + all_a["cut_off_count"].num().value_or(0))
                                              : std::nullopt),
                      fmt(all_a["mean"].num()), fmt(all_a["p95"].num()), fmt(all_a["max"].num()),
                      fmt(all_a["mean_signed"].num()), fmt(all_b["mean"].num()), fmt(all_b["p95"].num()), coverage_at(l)});
    std::string left_out;
    for (const Node& d : x["damaged_regions"].items()) left_out += (left_out.empty() ? "" : ", ") + d.str().value_or("");
    const Node a = x["scan_to_surface_mm"], b = x["surface_to_scan_mm"];
    h.rows.push_back({name, left_out.empty() ? "all (no damaged region)" : "without " + left_out,
                      count(x["scan_points"].num()), fmt(a["mean"].num()), fmt(a["p95"].num()), fmt(a["max"].num()),
                      fmt(a["mean_signed"].num()), fmt(b["mean"].num()), fmt(b["p95"].num()), coverage_at(x)});
  }
  if (!t.rows.empty()) page.table(t);
  if (!h.rows.empty()) page.table(h);
  if (!stat_rows.empty()) page.table(stats_table("Scan → surface error per region [mm]", "region", stat_rows));

  // Landmarks and lines of the labels on every level.
  const std::vector<Node> label_levels = labels["levels"].items();
  if (label_levels.empty()) return;
  Table lm;
  lm.caption = "Labelled landmarks on the surface: position on " + label_levels[0]["level"].str().value_or("the first level") +
               " (pass 1's frame) and distance moved onto each level's surface [mm]";
  lm.header = {"landmark", "x", "y", "z"};
  lm.numeric = {false, true, true, true};
  Table ln;
  ln.caption = "Labelled lines: length on each level's surface [mm] (— when not a connected curve)";
  ln.header = {"line"};
  ln.numeric = {false};
  for (const Node& ll : label_levels) {
    lm.header.push_back("moved, " + ll["level"].str().value_or(kDash));
    lm.numeric.push_back(true);
    ln.header.push_back(ll["level"].str().value_or(kDash));
    ln.numeric.push_back(true);
  }
  for (const Node& mark : label_levels[0]["landmarks"].items()) {
    const std::string mark_name = mark["name"].str().value_or(kDash);
    std::vector<double> p = mark["position_mm"].numbers();
    p.resize(3, std::nan(""));
    std::vector<std::string> row = {mark_name, fmt(p[0], 6), fmt(p[1], 6), fmt(p[2], 6)};
    for (const Node& ll : label_levels) {
      std::string moved = kDash;
      for (const Node& m : ll["landmarks"].items()) {
        if (m["name"].str() == mark_name) moved = fmt(m["moved_mm"].num(), 3);
      }
      row.push_back(moved);
    }
    lm.rows.push_back(row);
  }
  for (const Node& line : label_levels[0]["lines"].items()) {
    const std::string line_name = line["name"].str().value_or(kDash);
    std::vector<std::string> row = {line_name};
    for (const Node& ll : label_levels) {
      std::string length = kDash;
      for (const Node& m : ll["lines"].items()) {
        if (m["name"].str() == line_name && m["connected"].boolean().value_or(false)) length = fmt(m["length_mm"].num(), 5);
      }
      row.push_back(length);
    }
    ln.rows.push_back(row);
  }
  if (!lm.rows.empty()) page.table(lm);
  if (!ln.rows.empty()) page.table(ln);
}

void lod_section(HtmlPage& page, const Node& root, const std::vector<Node>& levels) {
  page.section("Levels of detail");
  if (levels.empty()) {
    page.paragraph(missing_text(root, "Levels of detail"));
    return;
  }
  Table t;
  t.caption = "Size and mesh quality (the first row is the Poisson mesh, \"full resolution\")";
  t.header = {"level", "target edge [mm]", "distance error [mm]", "vertices", "triangles", "edge mean [mm]",
              "edge min–max [mm]", "min angle [°]", "slivers", "closed", "manifold", "file", "size"};
  t.numeric = {false, true, true, true, true, true, true, true, true, false, false, false, true};
  Table g;
  g.caption = "Geometry against full resolution";
  g.header = {"level", "deviation mean [mm]", "deviation P95 [mm]", "deviation max [mm]", "volume [mm³]",
              "Δ volume [%]", "area [mm²]", "Δ area [%]"};
  g.numeric = {false, true, true, true, true, true, true, true};
  for (std::size_t i = 0; i < levels.size(); ++i) {
    const Node& l = levels[i];
    const Node e = l["edge_length_mm"], d = l["deviation_from_full_mm"];
    t.rows.push_back({level_name(l, i), fmt(l["target_edge_mm"].num()), fmt(l["distance_error_mm"].num()),
                      count(l["vertices"].num()), count(l["triangles"].num()), fmt(e["mean"].num()),
                      fmt(e["min"].num()) + "–" + fmt(e["max"].num()), fmt(l["min_angle_deg"].num(), 3),
                      count(l["slivers"].num()), yes_no(l["closed"].boolean()), yes_no(l["manifold"].boolean()),
                      l["file"].str().value_or(kDash), bytes_text(l["file_bytes"].num())});
    g.rows.push_back({level_name(l, i), fmt(d["mean"].num()), fmt(d["p95"].num()), fmt(d["max"].num()),
                      fmt(l["volume_mm3"].num(), 7), pct_change(l["volume_change"].num()), fmt(l["area_mm2"].num(), 7),
                      pct_change(l["area_change"].num())});
  }
  page.table(t);
  page.table(g);
  page.paragraph("Δ volume and Δ area are relative to the Poisson mesh (levels[].volume_change, area_change); the "
                 "deviation from full resolution is the symmetric, area-weighted distance to it "
                 "(levels[].deviation_from_full_mm).");
}

void cleaning_alignment_section(HtmlPage& page, const Node& root) {
  page.section("Cleaning and alignment");
  const std::vector<Node> cleaning = root["cleaning"].items();
  if (cleaning.empty()) {
    page.paragraph(missing_text(root, "Cleaning"));
  } else {
    // One column per removal rule, in order of first appearance.
    std::vector<std::string> rules;
    for (const Node& c : cleaning) {
      for (const auto& [k, v] : c["removed"].members()) {
        if (std::find(rules.begin(), rules.end(), k) == rules.end()) rules.push_back(k);
      }
    }
    Table t;
    t.caption = "Cleaning per scan pass: points removed by each rule";
    t.header = {"pass", "file", "points in", "kept", "kept [%]"};
    t.numeric = {true, false, true, true, true};
    for (const std::string& r : rules) {
      t.header.push_back("removed: " + r);
      t.numeric.push_back(true);
    }
    for (const Node& c : cleaning) {
      const std::optional<double> in = c["points_in"].num(), kept = c["points_kept"].num();
      std::vector<std::string> row = {count(c["pass"].num()), c["file"].str().value_or(kDash), count(in), count(kept),
                                      in && kept && *in > 0 ? pct(*kept / *in, 4) : std::string(kDash)};
      for (const std::string& r : rules) row.push_back(count(c["removed"][r].num()));
      t.rows.push_back(row);
    }
    page.table(t);
  }
  const Node outliers = root["outliers"];
  if (outliers.present()) {
    page.key_values({{"outlier removal (merged passes)",
                      count(outliers["points_removed"].num()) + " of " + count(outliers["points_in"].num()) +
                          " points removed (k = " + fmt(outliers["k"].num()) + " neighbours, α = " +
                          fmt(outliers["alpha"].num()) + ")"}});
  }
  const std::vector<Node> alignment = root["alignment"].items();
  if (alignment.empty()) {
    page.paragraph(missing_text(root, "Alignment"));
    return;
  }
  Table t;
  t.caption = "Alignment of each pass to pass 1 (the reference)";
  t.header = {"pass", "file", "method", "RMS [mm]", "overlap [%]", "landmark RMS [mm]", "iterations", "converged",
              "rotation [°]", "translation [mm]"};
  t.numeric = {true, false, false, true, true, true, true, false, true, true};
  std::vector<std::pair<std::string, std::string>> transforms;
  for (const Node& a : alignment) {
    const auto [angle, shift] = transform_summary(a["transform"]);
    t.rows.push_back({count(a["pass"].num()), a["file"].str().value_or(kDash), a["method"].str().value_or(kDash),
                      fmt(a["rms_mm"].num()), pct(a["overlap"].num(), 3), fmt(a["landmark_rms_mm"].num()),
                      count(a["iterations"].num()), yes_no(a["converged"].boolean()), fmt(angle, 3), fmt(shift, 4)});
    transforms.emplace_back("pass " + count(a["pass"].num()) + " → pass 1", transform_text(a["transform"]));
  }
  page.table(t);
  page.paragraph("Transforms (rows of R | t; rotation angle = arccos((tr R − 1)/2), translation = |t|):");
  page.key_values(transforms);
}

void morphometrics_section(HtmlPage& page, const Node& root) {
  page.section("Morphometrics");
  const Node m = root["morphometrics"];
  if (!m.present()) {
    page.paragraph(missing_text(root, "Morphometrics"));
    return;
  }
  const std::vector<Node> landmarks = m["landmarks"].items();
  if (!landmarks.empty()) {
    Table t;
    t.caption = "Landmarks (in the frame of pass 1) [mm]";
    t.header = {"landmark", "x", "y", "z", "source"};
    t.numeric = {false, true, true, true, false};
    for (const Node& l : landmarks) {
      std::vector<double> p = l["position_mm"].numbers();
      p.resize(3, std::nan(""));
      t.rows.push_back({l["name"].str().value_or(kDash), fmt(p[0], 6), fmt(p[1], 6), fmt(p[2], 6),
                        l["source"].str().value_or(kDash)});
    }
    page.table(t);
  }
  const Node pose = m["pose"];
  if (pose.present()) {
    std::vector<std::pair<std::string, std::string>> kv = {{"pose method", pose["method"].str().value_or(kDash)},
                                                           {"origin [mm]", vec3(pose["origin_mm"], 6)}};
    const std::vector<Node> axes = pose["axes"].items();
    for (std::size_t i = 0; i < axes.size(); ++i) kv.emplace_back("axis e" + std::to_string(i + 1), vec3(axes[i], 4));
    if (pose["principal_moments"].present()) kv.emplace_back("principal moments", vec3(pose["principal_moments"], 4));
    page.subheading("Pose");
    page.key_values(kv);
  }
  const std::vector<Node> measurements = m["measurements"].items();
  if (!measurements.empty()) {
    // With a reference population: each value's z-score and percentile in it (|z| > 3 flagged).
    bool referenced = false;
    std::string population;
    for (const Node& x : measurements) {
      if (x["reference"].present()) {
        referenced = true;
        population = x["reference"]["population"].str().value_or("");
      }
    }
    Table t;
    t.caption = "Measurements";
    t.header = {"measurement", "value", "unit", "method"};
    t.numeric = {false, true, false, false};
    if (referenced) {
      t.caption += "; z-score and percentile in " + population + " (same side; subject's sex, or both)";
      t.header.insert(t.header.begin() + 3, {"z", "percentile", "reference n"});
      t.numeric.insert(t.numeric.begin() + 3, {true, true, true});
    }
    for (const Node& x : measurements) {
      std::vector<std::string> row = {x["name"].str().value_or(kDash), fmt(x["value"].num(), 5),
                                      x["unit"].str().value_or(""), x["method"].str().value_or(kDash)};
      if (referenced) {
        const Node r = x["reference"];
        std::vector<std::string> extra = {kDash, kDash, kDash};
        if (r.present()) {
          const bool implausible = r["implausible"].present() && r["implausible"].boolean().value_or(false);
          extra = {fmt(r["z"].num(), 3) + (implausible ? " (implausible)" : ""), fmt(r["percentile"].num(), 3),
                   fmt(r["n"].num(), 6)};
        }
        row.insert(row.begin() + 3, extra.begin(), extra.end());
      }
      t.rows.push_back(row);
    }
    page.table(t);
  }
  const Node ag = m["agreement"];
  if (!ag.present()) return;
  page.subheading("Agreement with caliper measurements");
  const Node ba = ag["bland_altman"];
  const std::string unit = ba["unit"].str().value_or("mm");
  std::vector<double> caliper, digital;
  std::vector<std::string> names;
  Table t;
  t.caption = "Caliper and digital values";
  t.header = {"measurement", "caliper", "digital", "digital − caliper"};
  t.numeric = {false, true, true, true};
  for (const Node& p : ag["pairs"].items()) {
    const double c = *p["caliper"].num_required(), d = *p["digital"].num_required();
    names.push_back(p["measurement"].str().value_or(kDash));
    caliper.push_back(c);
    digital.push_back(d);
    t.rows.push_back({names.back(), fmt(c, 5), fmt(d, 5), fmt(d - c, 3)});
  }
  if (!t.rows.empty()) page.table(t);
  page.key_values({{"pairs (n)", fmt(ba["n"].num())},
                   {"bias (digital − caliper)", with_unit(ba["bias"].num(), unit)},
                   {"SD of the differences", with_unit(ba["sd"].num(), unit)},
                   {"95 % limits of agreement", with_unit(ba["loa_low"].num(), unit) + " to " +
                                                    with_unit(ba["loa_high"].num(), unit)},
                   {"Lin's CCC", fmt(ag["ccc"].num(), 6)},
                   {"Pearson r", fmt(ag["pearson_r"].num(), 6)},
                   {"TEM", with_unit(ag["tem"].num(), unit)},
                   {"relative TEM", with_unit(ag["rtem_percent"].num(), "%")}});
  if (caliper.empty()) return;
  PlotOptions so;
  so.title = "Digital vs caliper";
  so.x = axis("caliper", unit);
  so.y = axis("digital", unit);
  so.id = "osteon-agree-scatter";
  page.svg(scatter_identity_svg(caliper, digital, names, so).svg,
           "Each point is one measurement (morphometrics.agreement.pairs); dashed: identity y = x.");
  if (ba["bias"].present()) {
    BlandAltmanStats st;
    st.n = static_cast<std::int64_t>(ba["n"].num().value_or(static_cast<double>(caliper.size())));
    st.bias = *ba["bias"].num();
    st.sd = ba["sd"].num();
    st.lower_limit = ba["loa_low"].num();
    st.upper_limit = ba["loa_high"].num();
    if (st.lower_limit.has_value() != st.upper_limit.has_value()) ba.fail("has only one of loa_low and loa_high");
    // The multiplier the limits were drawn with, for the labels: (loa_high − bias) / sd.
    double k = 1.96;
    if (st.sd && *st.sd > 0 && st.upper_limit) k = (*st.upper_limit - st.bias) / *st.sd;
    PlotOptions bo;
    bo.title = "Bland–Altman: digital − caliper";
    bo.x = axis("mean of caliper and digital", unit);
    bo.y = axis("digital − caliper", unit);
    bo.id = "osteon-agree-ba";
    page.svg(bland_altman_svg(caliper, digital, names, st, bo, k).svg,
             "Bland & Altman (1986): bias and 95 % limits of agreement as computed by the agreement analysis "
             "(morphometrics.agreement.bland_altman), not recomputed here.");
  }
}

// The smallest rectangle holding every covered pixel of these images (all of one size), plus a
// few pixels of border: cropping a group of views to one rectangle keeps their common scale.
struct Crop {
  int x0 = 0, y0 = 0, x1 = 0, y1 = 0;  // [x0, x1) × [y0, y1)
};
Crop covered_box(const std::vector<const Image*>& images) {
  const Image& first = *images.front();
  int x0 = first.width, y0 = first.height, x1 = -1, y1 = -1;
  for (const Image* im : images) {
    for (int y = 0; y < im->height; ++y) {
      for (int x = 0; x < im->width; ++x) {
        if (im->pixel(x, y)[3] == 0) continue;
        x0 = std::min(x0, x);
        x1 = std::max(x1, x);
        y0 = std::min(y0, y);
        y1 = std::max(y1, y);
      }
    }
  }
  if (x1 < 0) return {0, 0, first.width, first.height};
  const int pad = 4;
  return {std::max(0, x0 - pad), std::max(0, y0 - pad), std::min(first.width, x1 + 1 + pad),
          std::min(first.height, y1 + 1 + pad)};
}
Image cropped(const Image& im, const Crop& c) {
  Image out(c.x1 - c.x0, c.y1 - c.y0);
  for (int y = c.y0; y < c.y1; ++y) {
    std::copy(im.pixel(c.x0, y), im.pixel(c.x0, y) + 4 * static_cast<std::size_t>(out.width), out.pixel(0, y - c.y0));
  }
  return out;
}
// Views 0-3 (the side views of frame_views and axis_views) share one crop, views 4-5 (the end
// views) another: a long bone is tall from the side and small from its ends.
std::vector<Crop> view_crops(const std::vector<Image>& images) {
  std::vector<Crop> crops(images.size());
  for (std::size_t begin = 0; begin < images.size(); begin += 4) {
    const std::size_t end = std::min(images.size(), begin + 4);
    std::vector<const Image*> group;
    for (std::size_t i = begin; i < end; ++i) group.push_back(&images[i]);
    const Crop c = covered_box(group);
    for (std::size_t i = begin; i < end; ++i) crops[i] = c;
  }
  return crops;
}

// Orthonormal columns from the pose's axis rows (Gram–Schmidt: the JSON keeps ~15 digits, and
// frame_views wants orthonormality within 1e-6); nullopt when they are degenerate.
std::optional<Eigen::Matrix3d> pose_frame(const Node& pose) {
  const std::vector<Node> rows = pose["axes"].items();
  if (rows.size() != 3) return std::nullopt;
  Eigen::Matrix3d w;
  for (int r = 0; r < 3; ++r) {
    const std::vector<double> v = rows[static_cast<std::size_t>(r)].numbers();
    if (v.size() != 3) return std::nullopt;
    w.col(r) = Eigen::Vector3d(v[0], v[1], v[2]);
  }
  for (int c = 0; c < 3; ++c) {
    for (int k = 0; k < c; ++k) w.col(c) -= w.col(k).dot(w.col(c)) * w.col(k);
    const double n = w.col(c).norm();
    if (!(n > 1e-3)) return std::nullopt;
    w.col(c) /= n;
  }
  return w;
}

void images_section(HtmlPage& page, const Node& root, const std::vector<Node>& levels, std::optional<std::size_t> finest,
                    const TriMesh* mesh, const SamplePageOptions& options) {
  page.section("Images of the bone");
  if (mesh == nullptr) {
    page.paragraph("No images: the page was built without the error-map mesh (" + options.error_map_name + ").");
    return;
  }
  if (mesh->n_faces() == 0) {
    page.status(Status::Warn, options.error_map_name + " has no triangles; nothing to draw.");
    return;
  }
  // Which level the mesh is: the one with its vertex and triangle counts, else the finest.
  std::string which = root["error_map"]["level"].str().value_or("");
  for (std::size_t i = 0; i < levels.size() && which.empty(); ++i) {
    if (levels[i]["vertices"].num() == static_cast<double>(mesh->n_vertices()) &&
        levels[i]["triangles"].num() == static_cast<double>(mesh->n_faces())) {
      which = level_name(levels[i], i);
    }
  }
  std::vector<View> views;
  std::string frame_note;
  if (auto w = pose_frame(root["morphometrics"]["pose"])) {
    views = frame_views(*w);
    frame_note = "views along the axes of the bone's pose (morphometrics.pose.axes; e1 up in the side views)";
  } else {
    views = axis_views();
    frame_note = "views along the mesh's coordinate axes (report.json has no pose)";
  }
  RenderOptions ro;
  ro.width_px = options.image_width_px;
  ro.height_px = options.image_height_px;
  ro.samples_per_axis = options.samples_per_axis;
  const MeshRenderer renderer(*mesh);
  const std::string mesh_text = options.error_map_name + (which.empty() ? "" : " (level " + which + ")") + ", " +
                                count(static_cast<double>(mesh->n_vertices())) + " vertices, " +
                                count(static_cast<double>(mesh->n_faces())) + " triangles";
  page.paragraph("Orthographic " + frame_note + ", one scale for every view (" +
                 format_number(renderer.pixel_size_mm(ro), 3) + " mm per pixel). Mesh: " + mesh_text + ".");
  std::vector<Image> grey_images;
  for (const View& v : views) grey_images.push_back(renderer.render(v, ro).image);
  const std::vector<Crop> crops = view_crops(grey_images);
  std::vector<GalleryImage> grey;
  for (std::size_t i = 0; i < views.size(); ++i) grey.push_back({cropped(grey_images[i], crops[i]), "from " + views[i].name});
  page.subheading("Lambertian grey");
  page.gallery(grey, "", true);

  const ScalarField* field = find_scalar(mesh->scalars, "signed_error_mm");
  page.subheading("Signed scan-to-surface error");
  if (field == nullptr || field->values.size() != mesh->n_vertices()) {
    page.status(Status::Warn, options.error_map_name + " has no per-vertex field signed_error_mm; no error map.");
    return;
  }
  std::int64_t no_data = 0;
  for (Eigen::Index i = 0; i < field->values.size(); ++i) no_data += std::isfinite(field->values[i]) ? 0 : 1;
  // Symmetric colour range ±P95 of the finest level's |error|: the bulk of the surface spans
  // the map, the worst 5 % saturate. Falls back to the first tolerance, then to the data.
  ColorScale scale;
  scale.kind = ColorMapKind::Diverging;
  scale.label = "signed error (+ scan outside the surface)";
  scale.unit = "mm";
  std::string range_note = "the largest |value| of the map";
  const std::vector<double> given_range = root["error_map"]["color_range_mm"].numbers();
  if (given_range.size() == 2 && std::max(std::abs(given_range[0]), std::abs(given_range[1])) > 0) {
    // The range the run used for the PLY's vertex colours, so both show the same colours.
    scale.max = std::max(std::abs(given_range[0]), std::abs(given_range[1]));
    range_note = "± " + fmt(*scale.max) + " mm (error_map.color_range_mm, as in the PLY's vertex colours)";
  } else if (finest) {
    const Node s = levels[*finest]["scan_to_surface_mm"];
    const std::vector<Node> within = s["within"].items();
    if (auto p = s["p95"].num(); p && *p > 0) {
      scale.max = *p;
      range_note = "± P95 of the finest level's |error| (" + fmt(*p) + " mm)";
    } else if (!within.empty() && within[0]["tolerance_mm"].num().value_or(0) > 0) {
      scale.max = *within[0]["tolerance_mm"].num();
      range_note = "± the tolerance (" + fmt(*scale.max) + " mm)";
    }
  }
  std::vector<GalleryImage> heat;
  ColorRange range;
  for (std::size_t i = 0; i < views.size(); ++i) {
    RenderResult r = renderer.render_scalar(views[i], field->values, scale, ro);
    range = r.range;
    heat.push_back({cropped(r.image, crops[i]), "from " + views[i].name});
  }
  page.paragraph("Mean signed error of the scan points near each vertex (blue: scan inside the surface, red: "
                 "outside). Colour range " + range_note + "; values beyond it take the end colours. " +
                 count(static_cast<double>(no_data)) + " of " + count(static_cast<double>(mesh->n_vertices())) +
                 " vertices have no scan point nearby (grey, no data).");
  page.gallery(heat, color_bar_svg(scale, range, true), true);
}

void provenance_section(HtmlPage& page, const Node& root) {
  page.section("Provenance");
  const Node p = root["provenance"];
  if (!p.present()) {
    page.paragraph(missing_text(root, "Provenance"));
    return;
  }
  std::vector<std::pair<std::string, std::string>> kv;
  if (auto c = p["command"].str()) kv.emplace_back("command", *c);
  if (auto f = p["file"].str()) kv.emplace_back("provenance file", *f);
  if (auto v = root["osteon_version"].str()) kv.emplace_back("osteon version", *v);
  if (!kv.empty()) page.key_values(kv);
  const std::vector<Node> inputs = p["inputs"].items();
  if (!inputs.empty()) {
    Table t;
    t.caption = "Inputs";
    t.header = {"path", "bytes", "SHA-256"};
    t.numeric = {false, true, false};
    for (const Node& in : inputs) {
      t.rows.push_back({in["path"].str().value_or(kDash), count(in["bytes"].num()), in["sha256"].str().value_or(kDash)});
    }
    page.table(t);
  }
  const Node timings = p["timings_s"];
  if (timings.present()) {
    Table t;
    t.caption = "Timings (wall) [s]";
    t.header = {"stage", "seconds"};
    t.numeric = {false, true};
    for (const auto& [k, v] : timings.members()) t.rows.push_back({k, fmt(v.num(), 4)});
    page.table(t);
  }
  if (p["versions"].present()) {
    page.subheading("Versions");
    std::vector<std::pair<std::string, std::string>> versions;
    for (const auto& [k, v] : p["versions"].members()) versions.emplace_back(k, v.text());
    page.key_values(versions);
  }
  if (p["parameters"].present()) {
    page.subheading("Parameters");
    std::vector<std::pair<std::string, std::string>> params;
    flatten(p["parameters"], "", params);
    page.key_values(params);
  }
}

std::string page_title(const Node& root) {
  return "osteon report: " + root["sample"]["id"].str().value_or("(unnamed sample)");
}

// ---- collection -------------------------------------------------------------------------

struct Column {
  std::string name;
  bool numeric = false;
};

constexpr const char* kAgeColumn = "age at death [years]";

struct SampleValues {
  std::map<std::string, std::string> text;
  std::map<std::string, double> number;
};

}  // namespace

std::string sample_page_html(std::string_view report_json_text, const TriMesh* error_map,
                             const SamplePageOptions& options) {
  if (options.image_width_px < 1 || options.image_width_px > 2048 || options.image_height_px < 1 ||
      options.image_height_px > 2048) {
    throw InvalidInput("SamplePageOptions: image size must be 1..2048 px");
  }
  const Parsed parsed = parse_report(report_json_text, options.source_name);
  const Node root = parsed.root();
  const std::vector<Node> levels = root["levels"].items();
  const std::optional<std::size_t> finest = finest_level(root, levels);
  const bool failed = root["status"].str().value_or("") == "failed";
  const Node bone = root["sample"]["bone"];
  std::string subtitle = bone["name"].str().value_or("");
  if (auto side = bone["side"].str()) subtitle += (subtitle.empty() ? "" : ", ") + std::string("side ") + *side;
  if (auto subject = root["sample"]["subject"]["id"].str()) subtitle += (subtitle.empty() ? "" : " · ") + std::string("subject ") + *subject;
  subtitle += std::string(subtitle.empty() ? "" : " · ") + (failed ? "RUN FAILED" : "status " + root["status"].str().value_or("?"));
  HtmlPage page(page_title(root), subtitle);
  summary_section(page, root, levels, finest);
  quality_section(page, root, levels, finest);
  regions_section(page, root, levels);
  lod_section(page, root, levels);
  cleaning_alignment_section(page, root);
  morphometrics_section(page, root);
  images_section(page, root, levels, finest, error_map, options);
  provenance_section(page, root);
  return page.str();
}

void write_sample_page(const std::string& report_json_path, const std::string& error_map_ply_path,
                       const std::string& out_html_path, const SamplePageOptions& page_options) {
  const std::string text = read_file(report_json_path);
  SamplePageOptions options = page_options;
  options.source_name = report_json_path;
  std::optional<TriMesh> mesh;
  if (!error_map_ply_path.empty()) {
    mesh = read_mesh(error_map_ply_path);
    options.error_map_name = std::filesystem::path(error_map_ply_path).filename().string();
  }
  const std::string html = sample_page_html(text, mesh ? &*mesh : nullptr, options);
  write_file_atomically(out_html_path, html);
}

CollectionTable collection_table(const std::vector<std::string>& texts, const std::vector<std::string>& names) {
  if (texts.size() != names.size()) {
    throw InvalidInput("report::collection_table: " + std::to_string(texts.size()) + " reports and " +
                       std::to_string(names.size()) + " names");
  }
  if (texts.empty()) throw InvalidInput("report::collection_table: no reports");
  std::vector<Column> columns = {{"name", false},          {"sample", false},
                                 {"subject", false},       {kAgeColumn, true},
                                 {"sex", false},           {"origin", false},
                                 {"bone", false},          {"side", false},
                                 {"status", false},        {"finest level", false},
                                 {"mean error [mm]", true}, {"P95 error [mm]", true},
                                 {"max error [mm]", true}};
  std::vector<SampleValues> samples;
  std::set<double> radii;
  std::vector<std::string> measurement_columns;
  for (std::size_t i = 0; i < texts.size(); ++i) {
    const Parsed parsed = parse_report(texts[i], names[i]);
    const Node root = parsed.root();
    SampleValues v;
    const Node sample = root["sample"];
    v.text["name"] = names[i];
    v.text["sample"] = sample["id"].str().value_or("");
    v.text["subject"] = sample["subject"]["id"].str().value_or("");
    if (auto age = sample["subject"]["age_at_death"].num()) v.number[kAgeColumn] = *age;
    v.text["sex"] = sample["subject"]["sex"].str().value_or("");
    v.text["origin"] = sample["subject"]["origin"].str().value_or("");
    v.text["bone"] = sample["bone"]["name"].str().value_or("");
    v.text["side"] = sample["bone"]["side"].str().value_or("");
    const std::string status = root["status"].str().value_or("");
    v.text["status"] = status == "failed" ? "failed (" + root["failed_stage"].str().value_or("?") + ")" : status;
    const std::vector<Node> levels = root["levels"].items();
    if (const auto f = finest_level(root, levels)) {
      const Node& l = levels[*f];
      v.text["finest level"] = level_name(l, *f);
      const Node s = l["scan_to_surface_mm"];
      if (auto x = s["mean"].num()) v.number["mean error [mm]"] = *x;
      if (auto x = s["p95"].num()) v.number["P95 error [mm]"] = *x;
      if (auto x = s["max"].num()) v.number["max error [mm]"] = *x;
      for (const Node& c : l["coverage"].items()) {
        const double r = *c["radius_mm"].num_required();
        radii.insert(r);
        v.number["coverage " + exact(r) + " mm"] = *c["share"].num_required();
      }
      if (auto x = l["volume_mm3"].num()) v.number["volume [mm³]"] = *x;
      if (auto x = l["area_mm2"].num()) v.number["area [mm²]"] = *x;
    }
    if (auto u = root["poisson"]["unsupported_area_share"].num()) v.number["unsupported share"] = *u;
    for (const Node& m : root["morphometrics"]["measurements"].items()) {
      const std::optional<double> x = m["value"].num();
      const std::string unit = m["unit"].str().value_or("");
      const std::string col = m["name"].str().value_or("measurement") + (unit.empty() ? "" : " [" + unit + "]");
      if (std::find(measurement_columns.begin(), measurement_columns.end(), col) == measurement_columns.end()) {
        measurement_columns.push_back(col);
      }
      if (x) v.number[col] = *x;
    }
    samples.push_back(std::move(v));
  }
  for (double r : radii) columns.push_back({"coverage " + exact(r) + " mm", true});
  columns.push_back({"unsupported share", true});
  columns.push_back({"volume [mm³]", true});
  columns.push_back({"area [mm²]", true});
  for (const std::string& m : measurement_columns) columns.push_back({m, true});

  CollectionTable t;
  for (const Column& c : columns) {
    t.header.push_back(c.name);
    t.numeric.push_back(c.numeric);
  }
  for (const SampleValues& v : samples) {
    std::vector<std::string> row;
    for (const Column& c : columns) {
      if (c.numeric) {
        const auto it = v.number.find(c.name);
        row.push_back(it == v.number.end() ? "" : exact(it->second));
      } else {
        const auto it = v.text.find(c.name);
        row.push_back(it == v.text.end() ? "" : it->second);
      }
    }
    t.rows.push_back(std::move(row));
  }
  // Summary rows over the samples that have a value; SD with n − 1 (two passes, no cancellation).
  for (const char* stat : {"n", "mean", "sd", "min", "max"}) {
    std::vector<std::string> row;
    for (std::size_t c = 0; c < columns.size(); ++c) {
      if (c == 0) {
        row.push_back(stat);
        continue;
      }
      if (!columns[c].numeric) {
        row.push_back("");
        continue;
      }
      // Age at death is a fact about the subject, not the bone: two bones of one subject give
      // one value (same subject id and age; samples without an id each count, and conflicting
      // ages of one id stay separate values, visible in the rows above).
      const bool per_subject = columns[c].name == kAgeColumn;
      std::set<std::pair<std::string, double>> subjects_seen;
      std::vector<double> x;
      for (const SampleValues& v : samples) {
        const auto it = v.number.find(columns[c].name);
        if (it == v.number.end()) continue;
        const std::string& subject = v.text.at("subject");
        if (per_subject && !subject.empty() && !subjects_seen.insert({subject, it->second}).second) continue;
        x.push_back(it->second);
      }
      const std::string s = stat;
      if (s == "n") {
        row.push_back(std::to_string(x.size()));
        continue;
      }
      if (x.empty() || (s == "sd" && x.size() < 2)) {
        row.push_back("");
        continue;
      }
      double sum = 0;
      for (double e : x) sum += e;
      const double mean = sum / static_cast<double>(x.size());
      if (s == "mean") {
        row.push_back(exact(mean));
      } else if (s == "sd") {
        double ss = 0;
        for (double e : x) ss += (e - mean) * (e - mean);
        row.push_back(exact(std::sqrt(ss / static_cast<double>(x.size() - 1))));
      } else if (s == "min") {
        row.push_back(exact(*std::min_element(x.begin(), x.end())));
      } else {
        row.push_back(exact(*std::max_element(x.begin(), x.end())));
      }
    }
    t.summary.push_back(std::move(row));
  }
  return t;
}

namespace {

std::string csv_field(const std::string& s) {
  if (s.find_first_of(",\"\n\r") == std::string::npos) return s;
  std::string q = "\"";
  for (char c : s) q += c == '"' ? std::string("\"\"") : std::string(1, c);
  return q + "\"";
}

std::string csv_line(const std::vector<std::string>& cells) {
  std::string s;
  for (std::size_t i = 0; i < cells.size(); ++i) s += (i ? "," : "") + csv_field(cells[i]);
  return s + "\n";
}

// A CSV cell (shortest round-trip number) shown with 4 significant digits on the page.
std::string display(const std::string& cell, bool numeric) {
  if (!numeric || cell.empty()) return cell.empty() ? std::string(kDash) : cell;
  return fmt(std::stod(cell), 4);
}

}  // namespace

std::string collection_csv(const std::vector<std::string>& texts, const std::vector<std::string>& names) {
  const CollectionTable t = collection_table(texts, names);
  std::string s = csv_line(t.header);
  for (const auto& r : t.rows) s += csv_line(r);
  for (const auto& r : t.summary) s += csv_line(r);
  return s;
}

std::string collection_page_html(const std::vector<std::string>& texts, const std::vector<std::string>& names) {
  const CollectionTable t = collection_table(texts, names);
  const auto column = [&t](const char* name) {
    return static_cast<std::size_t>(std::find(t.header.begin(), t.header.end(), name) - t.header.begin());
  };
  const std::size_t status = column("status"), mean_error = column("mean error [mm]");
  std::size_t n_failed = 0;
  for (const auto& r : t.rows) n_failed += r[status].rfind("failed", 0) == 0 ? 1 : 0;
  HtmlPage page("osteon collection report: " + std::to_string(t.rows.size()) + " sample" + (t.rows.size() == 1 ? "" : "s"),
                n_failed == 0 ? "every run completed" : std::to_string(n_failed) + " failed run(s)");
  page.section("Samples");
  if (n_failed > 0) page.status(Status::Fail, std::to_string(n_failed) + " of " + std::to_string(t.rows.size()) +
                                                  " runs failed; their missing values are left out of the summary.");
  page.paragraph("One row per report.json. Subject, age at death, sex and origin are the manifest's subject "
                 "(sample.subject; empty when not recorded). Errors are the finest level's scan-to-surface |distance| "
                 "(levels[].scan_to_surface_mm), coverage the share of that level's surface within the radius of a "
                 "scan point, the unsupported share that of the Poisson mesh; volume and area of the finest level.");
  Table rows;
  rows.caption = "Per-sample values";
  rows.header = t.header;
  rows.numeric = t.numeric;
  for (const auto& r : t.rows) {
    std::vector<std::string> cells;
    for (std::size_t c = 0; c < r.size(); ++c) cells.push_back(display(r[c], t.numeric[c]));
    rows.rows.push_back(cells);
  }
  page.table(rows);

  page.section("Summary across the set");
  Table sum;
  sum.caption = "Per numeric column: n samples with a value (for age at death: n subjects), mean, SD (n − 1), min, max";
  sum.header = {"column", "n", "mean", "SD", "min", "max"};
  sum.numeric = {false, true, true, true, true, true};
  for (std::size_t c = 0; c < t.header.size(); ++c) {
    if (!t.numeric[c]) continue;
    std::vector<std::string> cells = {t.header[c], t.summary[0][c]};
    for (std::size_t k = 1; k < t.summary.size(); ++k) cells.push_back(display(t.summary[k][c], true));
    sum.rows.push_back(cells);
  }
  page.table(sum);

  std::vector<Series> series = {{"mean", {}, {}}, {"P95", {}, {}}, {"max", {}, {}}};
  for (std::size_t i = 0; i < t.rows.size(); ++i) {
    for (std::size_t k = 0; k < 3; ++k) {
      const std::string& cell = t.rows[i][mean_error + k];
      series[k].x.push_back(static_cast<double>(i + 1));
      series[k].y.push_back(cell.empty() ? std::nan("") : std::stod(cell));
      series[k].lines = false;
    }
  }
  PlotOptions o;
  o.title = "Finest-level error per sample";
  o.x = axis("sample (row of the table)", "");
  o.y = axis("|distance|, scan → surface", "mm");
  o.id = "osteon-collection-error";
  page.svg(line_plot_svg(series, o).svg, "Mean, P95 and max scan-to-surface error of each sample's finest level.");
  return page.str();
}

void write_collection(const std::vector<std::string>& paths, const std::string& out_dir) {
  std::vector<std::string> texts;
  for (const std::string& p : paths) texts.push_back(read_file(p));
  std::error_code ec;
  std::filesystem::create_directories(out_dir, ec);
  if (ec) throw FileError(out_dir, "", "cannot create the folder: " + ec.message());
  const std::string html = collection_page_html(texts, paths);
  const std::string csv = collection_csv(texts, paths);
  write_file_atomically((std::filesystem::path(out_dir) / "collection.csv").string(), csv);
  write_file_atomically((std::filesystem::path(out_dir) / "collection.html").string(), html);
}

}  // namespace osteon::report
