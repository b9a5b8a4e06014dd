#include "osteon/report/svg_plot.h"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <set>
#include <sstream>

#include "osteon/core/error.h"
#include "xml_check.h"

namespace osteon::report {
namespace {

using test::check_xml;

Axis axis(const std::string& label, const std::string& unit) {
  Axis a;
  a.label = label;
  a.unit = unit;
  return a;
}

double attr(const test::XmlElement& e, const std::string& name) { return std::stod(e.attributes.at(name)); }

std::vector<std::string> texts(const test::XmlCheck& x) {
  std::vector<std::string> out;
  for (const auto& e : x.named("text")) out.push_back(e.text);
  return out;
}

bool has_text(const test::XmlCheck& x, const std::string& t) {
  for (const auto& s : texts(x)) {
    if (s == t) return true;
  }
  return false;
}

std::vector<std::pair<double, double>> polyline_points(const test::XmlElement& e) {
  std::vector<std::pair<double, double>> out;
  std::istringstream in(e.attributes.at("points"));
  std::string pair;
  while (in >> pair) {
    const auto comma = pair.find(',');
    out.emplace_back(std::stod(pair.substr(0, comma)), std::stod(pair.substr(comma + 1)));
  }
  return out;
}

TEST(SvgTicks, FollowTheOneTwoFiveRule) {
  Ticks t = nice_ticks(0, 1, 5);
  EXPECT_DOUBLE_EQ(t.step, 0.2);
  EXPECT_EQ(t.values.size(), 6u);
  EXPECT_EQ(t.decimals, 1);
  EXPECT_EQ(tick_label(t, t.values[3]), "0.6");

  t = nice_ticks(0.13, 0.87, 5);  // raw step 0.148 -> 0.2, range widened to [0, 1]
  EXPECT_DOUBLE_EQ(t.step, 0.2);
  EXPECT_DOUBLE_EQ(t.lo, 0);
  EXPECT_DOUBLE_EQ(t.hi, 1);

  t = nice_ticks(-3.7, 12.2, 5);  // raw 3.18 -> 5
  EXPECT_DOUBLE_EQ(t.step, 5);
  EXPECT_DOUBLE_EQ(t.lo, -5);
  EXPECT_DOUBLE_EQ(t.hi, 15);
  EXPECT_EQ(tick_label(t, -5), "-5");
  EXPECT_EQ(tick_label(t, 0), "0");

  t = nice_ticks(0, 0.3, 3);  // 0.3 is a whole step of 0.1: no extra tick above it
  EXPECT_DOUBLE_EQ(t.step, 0.1);
  EXPECT_EQ(t.values.size(), 4u);
  EXPECT_EQ(tick_label(t, t.values[3]), "0.3");

  t = nice_ticks(0.012, 0.047, 4);  // raw 0.00875 -> 0.01
  EXPECT_DOUBLE_EQ(t.step, 0.01);
  EXPECT_EQ(t.decimals, 2);
  EXPECT_EQ(tick_label(t, t.values.front()), "0.01");
  EXPECT_EQ(tick_label(t, t.values.back()), "0.05");

  t = nice_ticks(7, 7, 5);  // constant data is widened around itself
  EXPECT_LT(t.lo, 7);
  EXPECT_GT(t.hi, 7);

  t = nice_ticks(1e6, 3e6, 4);
  EXPECT_EQ(tick_label(t, 2e6), "2e+06");

  t = nice_ticks(1e16, 1e16 + 4, 5);  // no whole steps representable: the bounds themselves
  EXPECT_EQ(t.values.size(), 2u);
  EXPECT_THROW(nice_ticks(-1.7e308, 1.7e308, 5), InvalidInput);
  EXPECT_THROW(nice_ticks(1, 0, 5), InvalidInput);
  EXPECT_THROW(nice_ticks(std::nan(""), 1, 5), InvalidInput);
  EXPECT_THROW(format_number(std::numeric_limits<double>::infinity()), InvalidInput);
  EXPECT_EQ(format_number(-0.0), "0");
  EXPECT_EQ(format_number(0.1 + 0.2, 6), "0.3");
}

TEST(SvgEscape, EscapesMarkupAndControlCharacters) {
  EXPECT_EQ(xml_escape("a<b & \"c\" 'd'>"), "a&lt;b &amp; &quot;c&quot; &#39;d&#39;&gt;");
  EXPECT_EQ(xml_escape(std::string("x\x01y")), "x\xEF\xBF\xBDy");
  EXPECT_EQ(xml_escape("tab\tok"), "tab\tok");
}

TEST(SvgHistogram, CloseMarkerLabelsNeverOverlap) {
  // ± tolerances around zero: eight markers within a few pixels of each other.
  HistogramData h;
  h.edges = {-0.5, -0.25, 0, 0.25, 0.5};
  h.counts = {1, 3, 3, 1};
  PlotOptions o;
  o.x = axis("signed distance", "mm");
  o.y = axis("count", "");
  for (double t : {0.005, 0.01, 0.02, 0.05}) {
    o.x_markers.push_back({-t, "-" + format_number(t, 3) + " mm"});
    o.x_markers.push_back({t, "+" + format_number(t, 3) + " mm"});
  }
  const SvgChart c = histogram_svg(h, o);
  const auto x = check_xml(c.svg);
  ASSERT_TRUE(x.ok) << x.error << "\n" << c.svg;
  ASSERT_EQ(x.with_class("marker").size(), o.x_markers.size());  // every line is drawn
  // Label extents (same width estimate as the canvas) never intersect within a row.
  struct Extent {
    double y, x0, x1;
  };
  std::vector<Extent> labels;
  std::set<std::string> shown;
  for (const auto& e : x.named("text")) {
    if (!e.attributes.count("fill") || e.attributes.at("fill") != "#00704f") continue;
    const double w = 6.8 * static_cast<double>(e.text.size());
    const double x0 = attr(e, "x");
    const bool end = e.attributes.count("text-anchor") && e.attributes.at("text-anchor") == "end";
    labels.push_back({attr(e, "y"), end ? x0 - w : x0, end ? x0 : x0 + w});
    shown.insert(e.text);
  }
  EXPECT_GE(labels.size(), 4u);
  for (std::size_t i = 0; i < labels.size(); ++i)
    for (std::size_t j = i + 1; j < labels.size(); ++j)
      if (labels[i].y == labels[j].y) {
        EXPECT_TRUE(labels[i].x1 <= labels[j].x0 || labels[j].x1 <= labels[i].x0) << i << " overlaps " << j;
      }
  // A label with no room is kept as its line's tooltip, never lost.
  std::set<std::string> tips;
  for (const auto& e : x.named("title")) tips.insert(e.text);
  for (const Marker& m : o.x_markers) EXPECT_TRUE(shown.count(m.label) || tips.count(m.label)) << m.label;
}

TEST(SvgHistogram, BarHeightsAreProportionalToCounts) {
  HistogramData h;
  h.edges = {0, 0.5, 1, 1.5, 2, 2.5};
  h.counts = {1, 2, 4, 0, 3};
  PlotOptions o;
  o.title = "Error <histogram> & more";
  o.x = axis("unsigned distance", "mm");
  o.y = axis("count", "");
  o.x_markers = {{0.5, "tolerance 0.5 mm"}};
  const SvgChart c = histogram_svg(h, o);
  const auto x = check_xml(c.svg);
  ASSERT_TRUE(x.ok) << x.error << "\n" << c.svg;
  EXPECT_EQ(x.elements.front().name, "svg");
  EXPECT_EQ(x.elements.front().attributes.at("role"), "img");
  ASSERT_EQ(x.named("title").size(), 6u);  // the chart's plus one tooltip per bar
  EXPECT_EQ(x.named("title").front().text, "Error &lt;histogram&gt; &amp; more");

  const auto bars = x.with_class("bar");
  ASSERT_EQ(bars.size(), 5u);
  const double per_count = attr(bars[2], "height") / 4;
  EXPECT_GT(per_count, 10);
  for (std::size_t i = 0; i < bars.size(); ++i) {
    EXPECT_NEAR(attr(bars[i], "height"), per_count * h.counts[i], 0.02) << "bar " << i;
    // Bars are equally wide and adjacent.
    EXPECT_NEAR(attr(bars[i], "width"), attr(bars[0], "width"), 0.02);
    if (i > 0) {
      EXPECT_NEAR(attr(bars[i], "x"), attr(bars[i - 1], "x") + attr(bars[i - 1], "width"), 0.02);
    }
  }
  // Axis titles with units, 1-2-5 ticks: x 0..2.5 in steps of 0.5, y 0..4 in steps of 1.
  EXPECT_TRUE(has_text(x, "unsigned distance [mm]"));
  EXPECT_TRUE(has_text(x, "count"));
  for (const char* t : {"0", "0.5", "1.0", "1.5", "2.0", "2.5"}) EXPECT_TRUE(has_text(x, t)) << t;
  for (const char* t : {"0", "1", "2", "3", "4"}) EXPECT_TRUE(has_text(x, t)) << t;
  EXPECT_TRUE(has_text(x, "tolerance 0.5 mm"));
  // Deterministic.
  EXPECT_EQ(histogram_svg(h, o).svg, c.svg);
}

TEST(SvgHistogram, RejectsBadInput) {
  PlotOptions o;
  EXPECT_THROW(histogram_svg({{0, 1}, {}}, o), InvalidInput);
  EXPECT_THROW(histogram_svg({{0, 1, 2}, {1}}, o), InvalidInput);
  EXPECT_THROW(histogram_svg({{0, 2, 1}, {1, 1}}, o), InvalidInput);
  EXPECT_THROW(histogram_svg({{0, 1}, {-1}}, o), InvalidInput);
  EXPECT_THROW(histogram_svg({{0, 1}, {std::nan("")}}, o), InvalidInput);
  o.width_px = 10;
  EXPECT_THROW(histogram_svg({{0, 1}, {1}}, o), InvalidInput);
  // All-zero counts: an empty chart with a note, not an error.
  PlotOptions ok;
  const SvgChart c = histogram_svg({{0, 1, 2}, {0, 0}}, ok);
  EXPECT_TRUE(check_xml(c.svg).ok);
  ASSERT_EQ(c.diagnostics.size(), 1u);
  EXPECT_EQ(c.diagnostics[0].code, "plot.empty");
}

TEST(SvgCumulative, StepsAtTheWeightedShares) {
  PlotOptions o;
  o.x = axis("unsigned distance", "mm");
  const double nan = std::nan("");
  SvgChart c = cumulative_svg({4, 2, nan, 1, 3}, {}, o);
  auto x = check_xml(c.svg);
  ASSERT_TRUE(x.ok) << x.error;
  EXPECT_EQ(c.n_points_drawn, 4);
  EXPECT_EQ(c.n_points_skipped, 1);
  ASSERT_EQ(c.diagnostics.size(), 1u);
  EXPECT_EQ(c.diagnostics[0].code, "plot.skipped_non_finite");
  EXPECT_TRUE(has_text(x, "1 value with NaN/inf not shown"));
  EXPECT_TRUE(has_text(x, "share of values ≤ x [%]"));
  ASSERT_EQ(x.named("polyline").size(), 1u);
  std::set<double> levels;
  for (const auto& p : polyline_points(x.named("polyline")[0])) levels.insert(p.second);
  // F = 0, 25, 50, 75, 100 %: five equally spaced pixel rows.
  ASSERT_EQ(levels.size(), 5u);
  const std::vector<double> y(levels.begin(), levels.end());
  for (std::size_t i = 1; i < y.size(); ++i) EXPECT_NEAR(y[i] - y[i - 1], (y[4] - y[0]) / 4, 0.02);

  // Weights: 3/4 of the weight at the smallest value.
  c = cumulative_svg({1, 2}, {3, 1}, o);
  x = check_xml(c.svg);
  levels.clear();
  for (const auto& p : polyline_points(x.named("polyline")[0])) levels.insert(p.second);
  ASSERT_EQ(levels.size(), 3u);
  const std::vector<double> w(levels.begin(), levels.end());  // pixel rows: 100 %, 75 %, 0 %
  EXPECT_NEAR((w[2] - w[1]) / (w[2] - w[0]), 0.75, 1e-3);

  EXPECT_THROW(cumulative_svg({1, 2}, {1}, o), InvalidInput);
  EXPECT_THROW(cumulative_svg({1, 2}, {1, -1}, o), InvalidInput);
}

TEST(SvgLinePlot, SeriesLegendLogAxisAndSkippedPoints) {
  PlotOptions o;
  o.title = "Error vs level of detail";
  o.x = axis("triangles", "");
  o.x.log_scale = true;
  o.y = axis("RMS error", "mm");
  std::vector<Series> s = {{"scan to surface", {1e3, 1e4, 1e5}, {0.3, 0.1, 0.05}},
                           {"surface to scan", {1e3, 1e4, 1e5}, {0.35, std::numeric_limits<double>::infinity(), 0.06}}};
  const SvgChart c = line_plot_svg(s, o);
  const auto x = check_xml(c.svg);
  ASSERT_TRUE(x.ok) << x.error;
  EXPECT_EQ(c.n_points_drawn, 5);
  EXPECT_EQ(c.n_points_skipped, 1);
  EXPECT_TRUE(has_text(x, "scan to surface"));
  EXPECT_TRUE(has_text(x, "surface to scan"));
  EXPECT_TRUE(has_text(x, "RMS error [mm]"));
  for (const char* t : {"1000", "10000", "100000"}) EXPECT_TRUE(has_text(x, t)) << t;
  // Decades are equally spaced on a log axis.
  const auto points = x.with_class("point");
  ASSERT_GE(points.size(), 3u);
  const double x0 = attr(points[0], "cx"), x1 = attr(points[1], "cx"), x2 = attr(points[2], "cx");
  EXPECT_NEAR(x1 - x0, x2 - x1, 0.02);
  // The infinite point breaks the second line into two single points: no polyline for them.
  EXPECT_EQ(x.named("polyline").size(), 1u);
  EXPECT_TRUE(has_text(x, "1 point with NaN/inf not shown"));

  EXPECT_THROW(line_plot_svg({}, o), InvalidInput);
  EXPECT_THROW(line_plot_svg({{"bad", {1, 2}, {1}}}, o), InvalidInput);
}

TEST(SvgScatter, IdentityLineIsTheDiagonalOfSquareAxes) {
  PlotOptions o;
  o.x = axis("caliper", "mm");
  o.y = axis("digital", "mm");
  const SvgChart c = scatter_identity_svg({10, 20, 30}, {11, 19, 31}, {"length", "width <a>", "depth"}, o);
  const auto x = check_xml(c.svg);
  ASSERT_TRUE(x.ok) << x.error;
  EXPECT_EQ(c.n_points_drawn, 3);
  const auto lines = x.named("polyline");
  ASSERT_EQ(lines.size(), 1u);
  const auto p = polyline_points(lines[0]);
  ASSERT_EQ(p.size(), 2u);
  EXPECT_NEAR(p[1].first - p[0].first, p[0].second - p[1].second, 0.02);  // 45 degrees
  const auto frame = x.with_class("frame");
  ASSERT_EQ(frame.size(), 1u);
  EXPECT_NEAR(attr(frame[0], "width"), attr(frame[0], "height"), 0.02);
  EXPECT_TRUE(has_text(x, "y = x"));
  EXPECT_NE(c.svg.find("width &lt;a&gt;: 20 mm vs 19 mm"), std::string::npos);
  EXPECT_THROW(scatter_identity_svg({1}, {1, 2}, {}, o), InvalidInput);
  EXPECT_THROW(scatter_identity_svg({1}, {1}, {"a", "b"}, o), InvalidInput);
}

TEST(SvgBlandAltman, StatisticsAndLabelledLines) {
  // Differences 1, 2, 3, 4: bias 2.5, SD sqrt(5/3) = 1.290994, limits 2.5 ± 2.530349.
  const std::vector<double> a = {10, 20, 30, 40, std::nan("")};
  const std::vector<double> b = {11, 22, 33, 44, 50};
  const BlandAltmanStats s = bland_altman_stats(a, b);
  EXPECT_EQ(s.n, 4);
  EXPECT_DOUBLE_EQ(s.bias, 2.5);
  ASSERT_TRUE(s.sd);
  EXPECT_NEAR(*s.sd, std::sqrt(5.0 / 3.0), 1e-12);
  EXPECT_NEAR(*s.upper_limit, 2.5 + 1.96 * std::sqrt(5.0 / 3.0), 1e-12);
  EXPECT_NEAR(*s.lower_limit, 2.5 - 1.96 * std::sqrt(5.0 / 3.0), 1e-12);

  PlotOptions o;
  o.title = "Bland–Altman";
  o.x = axis("mean of caliper and digital", "mm");
  o.y = axis("digital − caliper", "mm");
  BlandAltmanStats drawn;
  const SvgChart c = bland_altman_svg(a, b, {}, o, &drawn);
  const auto x = check_xml(c.svg);
  ASSERT_TRUE(x.ok) << x.error;
  EXPECT_EQ(drawn.n, 4);
  EXPECT_EQ(c.n_points_skipped, 1);
  EXPECT_TRUE(has_text(x, "bias 2.5 mm"));
  EXPECT_TRUE(has_text(x, "+1.96 SD 5.03 mm"));
  EXPECT_TRUE(has_text(x, "−1.96 SD -0.03035 mm"));
  EXPECT_TRUE(has_text(x, "1 pair with NaN/inf not shown"));
  // The limit lines lie inside the y range: every horizontal line is within the frame.
  const auto frame = x.with_class("frame")[0];
  for (const auto& line : x.named("polyline")) {
    for (const auto& p : polyline_points(line)) {
      EXPECT_GE(p.second, attr(frame, "y") - 0.01);
      EXPECT_LE(p.second, attr(frame, "y") + attr(frame, "height") + 0.01);
    }
  }

  // One pair: a bias but no limits, said in the chart.
  const SvgChart one = bland_altman_svg({1}, {2}, {}, o);
  EXPECT_TRUE(check_xml(one.svg).ok);
  ASSERT_EQ(one.diagnostics.size(), 1u);
  EXPECT_EQ(one.diagnostics[0].code, "plot.no_limits");
  EXPECT_THROW(bland_altman_stats({1, 2}, {1}), InvalidInput);
}

TEST(SvgChart, ExtremeValuesStayFiniteAndBadRangesThrow) {
  PlotOptions o;
  o.y = axis("error", "mm");
  o.y.max = 1.0;  // a fixed range: the 1e300 point lies far outside it
  const SvgChart c = line_plot_svg({{"s", {1, 2, 3}, {0.5, 1e300, -1e300}}}, o);
  const auto x = check_xml(c.svg);
  ASSERT_TRUE(x.ok) << x.error;
  EXPECT_EQ(c.n_points_drawn, 3);
  o.y.min = std::nan("");
  EXPECT_THROW(line_plot_svg({{"s", {1}, {1}}}, o), InvalidInput);
  o.y.min = 2.0;  // above max
  EXPECT_THROW(line_plot_svg({{"s", {1}, {1}}}, o), InvalidInput);
  PlotOptions lg;
  lg.x.log_scale = true;
  lg.x.min = -1;
  EXPECT_THROW(line_plot_svg({{"s", {1}, {1}}}, lg), InvalidInput);
}

TEST(SvgChart, IdsAreStableAndOverridable) {
  PlotOptions o;
  o.title = "A";
  const std::string s1 = histogram_svg({{0, 1}, {1}}, o).svg;
  o.title = "B";
  const std::string s2 = histogram_svg({{0, 1}, {1}}, o).svg;
  const auto id = [](const std::string& s) { return test::check_xml(s).named("title")[0].attributes.at("id"); };
  EXPECT_NE(id(s1), id(s2));
  o.id = "9 bad id";
  EXPECT_EQ(id(histogram_svg({{0, 1}, {1}}, o).svg), "c9-bad-id-title");
}

}  // namespace
}  // namespace osteon::report
