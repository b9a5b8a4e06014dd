#include "osteon/report/svg_plot.h"

#include <algorithm>
#include <array>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <numeric>
#include <utility>

#include "detail/svg_canvas.h"
#include "osteon/core/error.h"

namespace osteon::report {

std::string xml_escape(std::string_view text) {
  std::string out;
  out.reserve(text.size() + text.size() / 8);
  for (const char c : text) {
    switch (c) {
      case '&': out += "&amp;"; break;
      case '<': out += "&lt;"; break;
      case '>': out += "&gt;"; break;
      case '"': out += "&quot;"; break;
      case '\'': out += "&#39;"; break;
      default: {
        const auto u = static_cast<unsigned char>(c);
        // XML 1.0 forbids C0 controls except tab, LF, CR: a stray one makes the page unparsable.
        if (u < 0x20 && c != '\t' && c != '\n' && c != '\r') {
          out += "\xEF\xBF\xBD";
        } else {
          out += c;
        }
      }
    }
  }
  return out;
}

std::string format_number(double x, int significant) {
  if (!std::isfinite(x)) throw InvalidInput("report::format_number: NaN or inf cannot be written to a report");
  if (x == 0) return "0";
  char text[64];
  const auto end =
      std::to_chars(text, text + sizeof text, x, std::chars_format::general, std::clamp(significant, 1, 17)).ptr;
  std::string s(text, end);
  if (s == "-0") s = "0";
  return s;
}

Ticks nice_ticks(double lo, double hi, int target_count) {
  if (!std::isfinite(lo) || !std::isfinite(hi)) throw InvalidInput("report::nice_ticks: axis bounds must be finite");
  if (lo > hi) throw InvalidInput("report::nice_ticks: lower bound " + format_number(lo) + " > upper bound " + format_number(hi));
  if (target_count < 1) throw InvalidInput("report::nice_ticks: target_count must be >= 1");
  if (!std::isfinite(hi - lo)) throw InvalidInput("report::nice_ticks: the axis range overflows a double");
  if (lo == hi) {
    // A constant sample: centre it in an interval a tenth of its magnitude wide (or unit wide at 0).
    const double d = lo != 0 ? 0.1 * std::abs(lo) : 1.0;
    lo -= d;
    hi += d;
  }
  const double raw = (hi - lo) / target_count;
  const double exponent = std::floor(std::log10(raw));
  const double magnitude = std::pow(10.0, exponent);
  const double r = raw / magnitude;
  const double m = r <= 1.0 + 1e-9 ? 1 : r <= 2.0 + 1e-9 ? 2 : r <= 5.0 + 1e-9 ? 5 : 10;
  Ticks t;
  t.step = m * magnitude;
  const int k = static_cast<int>(exponent) + (m == 10 ? 1 : 0);
  t.decimals = std::max(0, -k);
  // The small slack keeps a bound that is already a whole step (0.3 as 3 × 0.1) from gaining a tick.
  const double n0 = std::floor(lo / t.step + 1e-9);
  const double n1 = std::ceil(hi / t.step - 1e-9);
  if (!(n1 - n0 >= 1 && n1 - n0 <= 1000) || std::abs(n0) > 1e15) {
    // A span tiny against its magnitude (1e16 ± 2): whole steps are not representable.
    t.lo = lo;
    t.hi = hi;
    t.step = hi - lo;
    t.values = {lo, hi};
    t.decimals = 0;
    return t;
  }
  for (int i = 0; i <= static_cast<int>(n1 - n0); ++i) t.values.push_back((n0 + i) * t.step);
  t.lo = t.values.front();
  t.hi = t.values.back();
  return t;
}

std::string tick_label(const Ticks& ticks, double value) {
  if (!std::isfinite(value)) throw InvalidInput("report::tick_label: NaN or inf tick");
  const double magnitude = std::max(std::abs(ticks.lo), std::abs(ticks.hi));
  if (std::abs(value) < 0.5 * ticks.step) return "0";
  // Fixed notation reads best; it gets too long for very large or very fine axes.
  if (magnitude >= 1e6 || ticks.decimals > 6) return format_number(value, 4);
  char text[64];
  const auto end = std::to_chars(text, text + sizeof text, value, std::chars_format::fixed, ticks.decimals).ptr;
  return std::string(text, end);
}

namespace {

using detail::Canvas;
using detail::Frame;
using detail::kPalette;
using detail::Range;

void check_axis(const Axis& axis, const char* which) {
  for (const auto& bound : {axis.min, axis.max}) {
    if (bound && !std::isfinite(*bound)) {
      throw InvalidInput(std::string("report: the ") + which + " axis range must be finite");
    }
  }
  if (axis.min && axis.max && *axis.min >= *axis.max) {
    throw InvalidInput(std::string("report: the ") + which + " axis minimum must be below its maximum");
  }
}

void check_options(const PlotOptions& options) {
  if (options.width_px < 200 || options.height_px < 150) {
    throw InvalidInput("report: a chart must be at least 200 × 150 px");
  }
  check_axis(options.x, "x");
  check_axis(options.y, "y");
  for (const Marker& m : options.x_markers) {
    if (!std::isfinite(m.value)) throw InvalidInput("report: marker '" + m.label + "' has a NaN or inf position");
  }
}


// The data range, overridden by the axis' fixed bounds, then widened to whole 1-2-5 ticks
// (a fixed bound is kept exactly: the ticks are only those inside it).
Ticks axis_ticks(Range data, const Axis& axis, int target) {
  if (data.empty()) {
    data.lo = 0;
    data.hi = 1;
  }
  const double lo = axis.min.value_or(data.lo);
  const double hi = axis.max.value_or(data.hi);
  Ticks t = nice_ticks(std::min(lo, hi), std::max(lo, hi), target);
  if (axis.min || axis.max) {
    if (axis.min) t.lo = *axis.min;
    if (axis.max) t.hi = *axis.max;
    std::vector<double> inside;
    for (double v : t.values) {
      if (v >= t.lo - 1e-9 * t.step && v <= t.hi + 1e-9 * t.step) inside.push_back(v);
    }
    t.values = inside;
  }
  return t;
}

std::string skipped_note(std::int64_t n, const char* what) {
  return std::to_string(n) + " " + what + (n == 1 ? "" : "s") + " with NaN/inf not shown";
}

void note_skipped(SvgChart& chart, Canvas& canvas, const char* what) {
  if (chart.n_points_skipped == 0) return;
  const std::string text = skipped_note(chart.n_points_skipped, what);
  chart.diagnostics.push_back({"plot.skipped_non_finite", text});
  canvas.note(text);
}

std::string axis_title(const Axis& axis) {
  return axis.unit.empty() ? axis.label : axis.label + " [" + axis.unit + "]";
}

std::string with_unit(double v, const std::string& unit, int significant = 4) {
  return unit.empty() ? format_number(v, significant) : format_number(v, significant) + " " + unit;
}

void draw_markers(Canvas& canvas, const std::vector<Marker>& markers) {
  canvas.vertical_markers(markers);
}

}  // namespace

SvgChart histogram_svg(const HistogramData& data, const PlotOptions& options) {
  check_options(options);
  const std::size_t n_bins = data.counts.size();
  if (n_bins < 1) throw InvalidInput("report::histogram_svg: a histogram needs at least one bin");
  if (data.edges.size() != n_bins + 1) {
    throw InvalidInput("report::histogram_svg: " + std::to_string(data.edges.size()) + " bin edges for " +
                       std::to_string(n_bins) + " counts (need counts + 1)");
  }
  for (std::size_t i = 0; i < data.edges.size(); ++i) {
    if (!std::isfinite(data.edges[i])) throw InvalidInput("report::histogram_svg: bin edge " + std::to_string(i) + " is NaN or inf");
    if (i > 0 && !(data.edges[i] > data.edges[i - 1])) {
      throw InvalidInput("report::histogram_svg: bin edges must increase strictly (edge " + std::to_string(i) + ")");
    }
  }
  double max_count = 0, total = 0;
  for (std::size_t i = 0; i < n_bins; ++i) {
    const double c = data.counts[i];
    if (!std::isfinite(c) || c < 0) {
      throw InvalidInput("report::histogram_svg: count of bin " + std::to_string(i) + " must be finite and >= 0");
    }
    max_count = std::max(max_count, c);
    total += c;
  }

  Range xr, yr;
  xr.add(data.edges.front());
  xr.add(data.edges.back());
  for (const Marker& m : options.x_markers) xr.add(m.value);
  yr.add(0);
  yr.add(max_count > 0 ? max_count : 1);
  Axis y_axis = options.y;
  if (!y_axis.min) y_axis.min = 0.0;  // bars grow from zero: a cut y axis exaggerates differences
  // Bars span the bins exactly; nice ticks would widen the x axis beyond the data only as far
  // as the next whole tick, which keeps the first and last bin off the frame.
  const Ticks xt = axis_ticks(xr, options.x, 6);
  const Ticks yt = axis_ticks(yr, y_axis, 5);

  std::string desc = options.description;
  if (desc.empty()) {
    desc = "Histogram of " + std::to_string(n_bins) + " bins from " + with_unit(data.edges.front(), options.x.unit) +
           " to " + with_unit(data.edges.back(), options.x.unit) + ", total " + format_number(total) + ".";
  }
  Canvas canvas(options, "histogram", desc, Frame::fit(options, 0));
  canvas.axes(xt, yt, axis_title(options.x), axis_title(y_axis));
  canvas.begin_clip();
  for (std::size_t i = 0; i < n_bins; ++i) {
    std::string tip = "[" + with_unit(data.edges[i], "") + ", " + with_unit(data.edges[i + 1], options.x.unit) +
                      (i + 1 == n_bins ? "]" : ")") + ": " + format_number(data.counts[i]);
    canvas.bar(data.edges[i], data.edges[i + 1], data.counts[i], tip);
  }
  canvas.end_clip();
  draw_markers(canvas, options.x_markers);
  SvgChart chart;
  chart.n_points_drawn = static_cast<std::int64_t>(n_bins);
  if (total == 0) {
    chart.diagnostics.push_back({"plot.empty", "every bin count is zero"});
    canvas.note("every bin count is zero");
  }
  chart.svg = canvas.finish();
  return chart;
}

SvgChart cumulative_svg(const std::vector<double>& values, const std::vector<double>& weights,
                        const PlotOptions& options) {
  check_options(options);
  if (!weights.empty() && weights.size() != values.size()) {
    throw InvalidInput("report::cumulative_svg: " + std::to_string(weights.size()) + " weights for " +
                       std::to_string(values.size()) + " values");
  }
  SvgChart chart;
  std::vector<std::pair<double, double>> vw;
  vw.reserve(values.size());
  for (std::size_t i = 0; i < values.size(); ++i) {
    const double w = weights.empty() ? 1.0 : weights[i];
    if (!std::isfinite(w) || w < 0) {
      throw InvalidInput("report::cumulative_svg: weight " + std::to_string(i) + " must be finite and >= 0");
    }
    if (!std::isfinite(values[i])) {
      ++chart.n_points_skipped;
      continue;
    }
    vw.emplace_back(values[i], w);
  }
  std::sort(vw.begin(), vw.end());  // ties by weight: deterministic whatever the input order
  const double total = std::accumulate(vw.begin(), vw.end(), 0.0,
                                       [](double s, const std::pair<double, double>& p) { return s + p.second; });

  Range xr;
  if (!vw.empty()) {
    xr.add(vw.front().first);
    xr.add(vw.back().first);
  }
  for (const Marker& m : options.x_markers) xr.add(m.value);
  Axis y_axis = options.y;
  if (y_axis.label.empty()) y_axis.label = "share of values ≤ x";
  if (y_axis.unit.empty()) y_axis.unit = "%";
  if (!y_axis.min) y_axis.min = 0.0;
  if (!y_axis.max) y_axis.max = 100.0;
  const Ticks xt = axis_ticks(xr, options.x, 6);
  Range yr;
  const Ticks yt = axis_ticks(yr, y_axis, 5);

  std::string desc = options.description;
  if (desc.empty()) {
    desc = "Cumulative distribution of " + std::to_string(vw.size()) + " values" +
           (vw.empty() ? "." : " from " + with_unit(vw.front().first, options.x.unit) + " to " +
                                   with_unit(vw.back().first, options.x.unit) + ".");
  }
  Canvas canvas(options, "cumulative", desc, Frame::fit(options, 0));
  canvas.axes(xt, yt, axis_title(options.x), axis_title(y_axis));
  if (total > 0) {
    // The step curve F(x) at each distinct value; beyond ~4 vertices per pixel column the
    // extra steps are invisible, so long samples are thinned to F at evenly spaced x (exact
    // at those x, so the drawn curve never leaves the true one by more than a pixel).
    std::vector<std::pair<double, double>> steps;  // (x, F after x) in %
    double cum = 0;
    for (std::size_t i = 0; i < vw.size(); ++i) {
      cum += vw[i].second;
      if (i + 1 < vw.size() && vw[i + 1].first == vw[i].first) continue;
      steps.emplace_back(vw[i].first, 100.0 * cum / total);
    }
    const std::size_t max_steps = static_cast<std::size_t>(4 * options.width_px);
    if (steps.size() > max_steps) {
      std::vector<std::pair<double, double>> thin;
      const double x0 = steps.front().first, x1 = steps.back().first;
      std::size_t j = 0;
      for (std::size_t k = 0; k <= max_steps; ++k) {
        const double x = k == max_steps ? x1 : x0 + (x1 - x0) * static_cast<double>(k) / static_cast<double>(max_steps);
        while (j + 1 < steps.size() && steps[j + 1].first <= x) ++j;
        thin.emplace_back(x, steps[j].second);
      }
      steps.swap(thin);
    }
    std::vector<std::pair<double, double>> path;
    path.emplace_back(xt.lo, 0.0);
    double previous = 0;
    for (const auto& [x, f] : steps) {
      path.emplace_back(x, previous);
      path.emplace_back(x, f);
      previous = f;
    }
    path.emplace_back(xt.hi, previous);
    canvas.begin_clip();
    canvas.polyline(path, kPalette[0], 2.0, "");
    canvas.end_clip();
  } else {
    chart.diagnostics.push_back({"plot.empty", "no finite values with positive weight"});
    canvas.note("no finite values with positive weight");
  }
  draw_markers(canvas, options.x_markers);
  chart.n_points_drawn = static_cast<std::int64_t>(vw.size());
  note_skipped(chart, canvas, "value");
  chart.svg = canvas.finish();
  return chart;
}

SvgChart line_plot_svg(const std::vector<Series>& series, const PlotOptions& options) {
  check_options(options);
  if (series.empty()) throw InvalidInput("report::line_plot_svg: no series to draw");
  SvgChart chart;
  auto usable = [&](double x, double y) {
    return std::isfinite(x) && std::isfinite(y) && (!options.x.log_scale || x > 0) && (!options.y.log_scale || y > 0);
  };
  Range xr, yr;
  for (const Series& s : series) {
    if (s.x.size() != s.y.size()) {
      throw InvalidInput("report::line_plot_svg: series '" + s.name + "' has " + std::to_string(s.x.size()) +
                         " x values and " + std::to_string(s.y.size()) + " y values");
    }
    for (std::size_t i = 0; i < s.x.size(); ++i) {
      if (!usable(s.x[i], s.y[i])) {
        ++chart.n_points_skipped;
        continue;
      }
      xr.add(s.x[i]);
      yr.add(s.y[i]);
      ++chart.n_points_drawn;
    }
  }
  for (const auto* axis : {&options.x, &options.y}) {
    if (axis->log_scale && ((axis->min && *axis->min <= 0) || (axis->max && *axis->max <= 0))) {
      throw InvalidInput("report::line_plot_svg: a log axis needs a positive range");
    }
  }
  if (!options.x.log_scale) {
    for (const Marker& m : options.x_markers) xr.add(m.value);
  }
  // Errors are magnitudes: show zero on a linear y axis unless a range is given.
  if (!options.y.log_scale && !yr.empty() && yr.lo > 0 && !options.y.min) yr.add(0);
  const Ticks xt = options.x.log_scale ? detail::log_ticks(xr, options.x) : axis_ticks(xr, options.x, 6);
  const Ticks yt = options.y.log_scale ? detail::log_ticks(yr, options.y) : axis_ticks(yr, options.y, 5);

  std::vector<std::string> names;
  for (const Series& s : series) names.push_back(s.name);
  std::string desc = options.description;
  if (desc.empty()) {
    desc = "Line plot of " + std::to_string(series.size()) + " series: ";
    for (std::size_t i = 0; i < names.size(); ++i) desc += (i ? ", " : "") + names[i];
    desc += ".";
  }
  Canvas canvas(options, "line", desc, Frame::fit(options, detail::legend_width(names)));
  canvas.set_log(options.x.log_scale, options.y.log_scale);
  canvas.axes(xt, yt, axis_title(options.x), axis_title(options.y));
  canvas.begin_clip();
  for (std::size_t k = 0; k < series.size(); ++k) {
    const Series& s = series[k];
    const std::string colour = kPalette[k % kPalette.size()];
    std::vector<std::pair<double, double>> run;
    for (std::size_t i = 0; i <= s.x.size(); ++i) {
      if (i < s.x.size() && usable(s.x[i], s.y[i])) {
        run.emplace_back(s.x[i], s.y[i]);
        continue;
      }
      if (run.size() >= 2 && s.lines) canvas.polyline(run, colour, 1.8, "");
      run.clear();
    }
    for (std::size_t i = 0; i < s.x.size() && s.markers; ++i) {
      if (!usable(s.x[i], s.y[i])) continue;
      const std::string tip = s.name + ": " + with_unit(s.x[i], options.x.unit, 6) + ", " +
                              with_unit(s.y[i], options.y.unit, 6);
      canvas.marker(s.x[i], s.y[i], static_cast<int>(k), colour, tip);
    }
  }
  canvas.end_clip();
  if (!options.x.log_scale) draw_markers(canvas, options.x_markers);
  canvas.legend(names);
  note_skipped(chart, canvas, "point");
  chart.svg = canvas.finish();
  return chart;
}

SvgChart scatter_identity_svg(const std::vector<double>& x, const std::vector<double>& y,
                              const std::vector<std::string>& labels, const PlotOptions& options) {
  check_options(options);
  if (x.size() != y.size()) {
    throw InvalidInput("report::scatter_identity_svg: " + std::to_string(x.size()) + " x values and " +
                       std::to_string(y.size()) + " y values");
  }
  if (!labels.empty() && labels.size() != x.size()) {
    throw InvalidInput("report::scatter_identity_svg: " + std::to_string(labels.size()) + " labels for " +
                       std::to_string(x.size()) + " points");
  }
  SvgChart chart;
  Range r;
  for (std::size_t i = 0; i < x.size(); ++i) {
    if (std::isfinite(x[i]) && std::isfinite(y[i])) {
      r.add(x[i]);
      r.add(y[i]);
    }
  }
  // Equal, square axes: the identity line is the diagonal and distances from it read the same
  // in x and y. The x axis' fixed range (if any) sets both.
  const Ticks t = axis_ticks(r, options.x, 5);
  std::string desc = options.description;
  if (desc.empty()) {
    desc = "Scatter of " + std::to_string(x.size()) + " paired measurements with the identity line y = x.";
  }
  Canvas canvas(options, "scatter", desc, Frame::square(options));
  canvas.axes(t, t, axis_title(options.x), axis_title(options.y));
  canvas.begin_clip();
  canvas.polyline({{t.lo, t.lo}, {t.hi, t.hi}}, "#555555", 1.2, "6 4");
  for (std::size_t i = 0; i < x.size(); ++i) {
    if (!std::isfinite(x[i]) || !std::isfinite(y[i])) {
      ++chart.n_points_skipped;
      continue;
    }
    std::string tip = labels.empty() ? std::string() : labels[i] + ": ";
    tip += with_unit(x[i], options.x.unit, 6) + " vs " + with_unit(y[i], options.y.unit, 6);
    canvas.marker(x[i], y[i], 0, kPalette[0], tip);
    ++chart.n_points_drawn;
  }
  canvas.end_clip();
  canvas.line_label(t.hi, t.hi, "y = x", "#555555", true);
  note_skipped(chart, canvas, "pair");
  chart.svg = canvas.finish();
  return chart;
}

BlandAltmanStats bland_altman_stats(const std::vector<double>& a, const std::vector<double>& b) {
  if (a.size() != b.size()) {
    throw InvalidInput("report::bland_altman_stats: " + std::to_string(a.size()) + " reference values and " +
                       std::to_string(b.size()) + " compared values");
  }
  std::vector<double> d;
  for (std::size_t i = 0; i < a.size(); ++i) {
    if (std::isfinite(a[i]) && std::isfinite(b[i])) d.push_back(b[i] - a[i]);
  }
  BlandAltmanStats s;
  s.n = static_cast<std::int64_t>(d.size());
  if (d.empty()) return s;
  // Two passes in index order: the mean first, then squared deviations (no cancellation).
  double sum = 0;
  for (double v : d) sum += v;
  s.bias = sum / static_cast<double>(d.size());
  if (d.size() >= 2) {
    double ss = 0;
    for (double v : d) ss += (v - s.bias) * (v - s.bias);
    s.sd = std::sqrt(ss / static_cast<double>(d.size() - 1));
    s.lower_limit = s.bias - 1.96 * *s.sd;
    s.upper_limit = s.bias + 1.96 * *s.sd;
  }
  return s;
}

namespace {

SvgChart draw_bland_altman(const std::vector<double>& a, const std::vector<double>& b,
                           const std::vector<std::string>& labels, const PlotOptions& options,
                           const BlandAltmanStats& stats, double k) {
  if (!labels.empty() && labels.size() != a.size()) {
    throw InvalidInput("report::bland_altman_svg: " + std::to_string(labels.size()) + " labels for " +
                       std::to_string(a.size()) + " pairs");
  }
  SvgChart chart;
  Range xr, yr;
  for (std::size_t i = 0; i < a.size(); ++i) {
    if (!std::isfinite(a[i]) || !std::isfinite(b[i])) continue;
    xr.add(0.5 * (a[i] + b[i]));
    yr.add(b[i] - a[i]);
  }
  if (stats.n > 0) {
    yr.add(0);
    yr.add(stats.bias);
  }
  if (stats.lower_limit) {
    yr.add(*stats.lower_limit);
    yr.add(*stats.upper_limit);
  }
  if (!yr.empty() && yr.hi > yr.lo) {
    // Headroom, so that a limit line is not drawn on the frame and its label fits inside.
    const double pad = 0.08 * (yr.hi - yr.lo);
    yr.add(yr.lo - pad);
    yr.add(yr.hi + pad);
  }
  Axis x_axis = options.x, y_axis = options.y;
  if (x_axis.label.empty()) x_axis.label = "mean of the two methods";
  if (y_axis.label.empty()) y_axis.label = "difference";
  const Ticks xt = axis_ticks(xr, x_axis, 6);
  const Ticks yt = axis_ticks(yr, y_axis, 6);
  std::string desc = options.description;
  if (desc.empty()) {
    desc = "Bland–Altman plot of " + std::to_string(stats.n) + " pairs";
    if (stats.n > 0) desc += ", bias " + with_unit(stats.bias, y_axis.unit);
    if (stats.lower_limit) {
      desc += ", limits of agreement " + with_unit(*stats.lower_limit, y_axis.unit) + " to " +
              with_unit(*stats.upper_limit, y_axis.unit);
    }
    desc += ".";
  }
  Canvas canvas(options, "bland-altman", desc, Frame::fit(options, 0));
  canvas.axes(xt, yt, axis_title(x_axis), axis_title(y_axis));
  canvas.begin_clip();
  canvas.polyline({{xt.lo, 0.0}, {xt.hi, 0.0}}, "#999999", 1.0, "");
  if (stats.n > 0) canvas.polyline({{xt.lo, stats.bias}, {xt.hi, stats.bias}}, kPalette[1], 1.8, "");
  if (stats.lower_limit) {
    canvas.polyline({{xt.lo, *stats.upper_limit}, {xt.hi, *stats.upper_limit}}, kPalette[0], 1.5, "6 4");
    canvas.polyline({{xt.lo, *stats.lower_limit}, {xt.hi, *stats.lower_limit}}, kPalette[0], 1.5, "6 4");
  }
  for (std::size_t i = 0; i < a.size(); ++i) {
    if (!std::isfinite(a[i]) || !std::isfinite(b[i])) {
      ++chart.n_points_skipped;
      continue;
    }
    const double mx = 0.5 * (a[i] + b[i]), dy = b[i] - a[i];
    std::string tip = labels.empty() ? std::string() : labels[i] + ": ";
    tip += "mean " + with_unit(mx, x_axis.unit, 6) + ", difference " + with_unit(dy, y_axis.unit, 6);
    canvas.marker(mx, dy, 0, "#333333", tip);
    ++chart.n_points_drawn;
  }
  canvas.end_clip();
  if (stats.n > 0) canvas.line_label(xt.hi, stats.bias, "bias " + with_unit(stats.bias, y_axis.unit), kPalette[1], false);
  if (stats.lower_limit) {
    const std::string kk = format_number(k, 3);
    canvas.line_label(xt.hi, *stats.upper_limit, "+" + kk + " SD " + with_unit(*stats.upper_limit, y_axis.unit),
                      kPalette[0], false);
    canvas.line_label(xt.hi, *stats.lower_limit, "−" + kk + " SD " + with_unit(*stats.lower_limit, y_axis.unit),
                      kPalette[0], true);
  } else {
    const std::string text = "limits of agreement need at least 2 pairs";
    chart.diagnostics.push_back({"plot.no_limits", text});
    canvas.note(text);
  }
  note_skipped(chart, canvas, "pair");
  chart.svg = canvas.finish();
  return chart;
}

}  // namespace

SvgChart bland_altman_svg(const std::vector<double>& a, const std::vector<double>& b,
                          const std::vector<std::string>& labels, const PlotOptions& options,
                          BlandAltmanStats* stats_out) {
  check_options(options);
  const BlandAltmanStats stats = bland_altman_stats(a, b);
  if (stats_out) *stats_out = stats;
  return draw_bland_altman(a, b, labels, options, stats, 1.96);
}

SvgChart bland_altman_svg(const std::vector<double>& a, const std::vector<double>& b,
                          const std::vector<std::string>& labels, const BlandAltmanStats& stats,
                          const PlotOptions& options, double loa_multiplier) {
  check_options(options);
  if (a.size() != b.size()) {
    throw InvalidInput("report::bland_altman_svg: " + std::to_string(a.size()) + " reference values and " +
                       std::to_string(b.size()) + " compared values");
  }
  if (!std::isfinite(stats.bias) || (stats.sd && !std::isfinite(*stats.sd)) ||
      (stats.lower_limit && !std::isfinite(*stats.lower_limit)) ||
      (stats.upper_limit && !std::isfinite(*stats.upper_limit)) || !std::isfinite(loa_multiplier)) {
    throw InvalidInput("report::bland_altman_svg: a given bias, SD, limit or multiplier is NaN or inf");
  }
  if (stats.lower_limit.has_value() != stats.upper_limit.has_value()) {
    throw InvalidInput("report::bland_altman_svg: give both limits of agreement or neither");
  }
  return draw_bland_altman(a, b, labels, options, stats, loa_multiplier);
}

}  // namespace osteon::report
