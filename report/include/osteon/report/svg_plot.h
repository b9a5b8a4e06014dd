// osteon::report: charts as self-contained inline SVG strings for the HTML report.
//
// Hand-written on purpose: Debian 12 packages no C++ library that returns a self-contained SVG
// fragment. PLplot (libplplot-dev) and MathGL (libmgl-dev) have SVG output devices that write
// whole files with their own font and id handling, no <title>/<desc> for screen readers, and
// no guarantee of byte-identical output; matplot++ and sciplot (not packaged) drive a gnuplot
// process. Five small charts are a few hundred lines of text we control byte for byte:
// deterministic output (numbers go through std::to_chars, never a locale), every text
// XML-escaped, no NaN or inf ever written.
//
// Conventions shared by every chart (docs/report.md):
// - Axis titles carry the unit in brackets, "signed distance [mm]".
// - Ticks follow the 1-2-5 rule (nice_ticks below); the axis range is widened to whole ticks.
// - Non-finite input points are skipped, counted in the result's diagnostics and noted in the
//   chart itself ("2 points with NaN/inf not shown"); structurally wrong input (mismatched
//   lengths, decreasing bin edges, negative counts) throws InvalidInput.
// - The root <svg> has role="img", a <title> and a <desc> referenced by aria-labelledby, and a
//   viewBox, so it scales with the page. Styling is inline (no <style> element), so several
//   charts can sit in one page without their CSS colliding.
// - Series colours are the Okabe–Ito palette (distinguishable with colour-vision deficiency),
//   and each series also has its own marker shape, so the chart survives greyscale printing.
#pragma once

#include "osteon/core/diagnostic.h"

#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

namespace osteon::report {

/// Escapes & < > " ' for XML/HTML text and attribute values. Control characters other than
/// tab, LF and CR (invalid in XML 1.0) become U+FFFD.
std::string xml_escape(std::string_view text);

/// Locale-independent number text: `significant` significant digits, shortest form, no "-0".
/// Throws InvalidInput for NaN or inf (they must never reach a report).
std::string format_number(double x, int significant = 6);

/// Tick positions by the 1-2-5 rule: the step is 1, 2 or 5 × 10^k chosen so that about
/// `target_count` intervals cover [lo, hi]; the range is widened to whole steps.
struct Ticks {
  double lo = 0, hi = 1;       ///< widened range, multiples of step
  double step = 1;
  std::vector<double> values;  ///< lo, lo + step, ..., hi (computed as k·step, not summed)
  int decimals = 0;            ///< digits after the point that show every tick exactly
};
/// lo == hi (a constant sample) is widened to a unit-sized interval around it.
/// Throws InvalidInput for non-finite bounds, lo > hi, or target_count < 1.
Ticks nice_ticks(double lo, double hi, int target_count = 5);
/// The tick label of `value` on an axis with these ticks ("0.25", "-1", "1.5e+06").
std::string tick_label(const Ticks& ticks, double value);

/// One axis: its title, unit and optional fixed range (otherwise fitted to the data).
struct Axis {
  std::string label;  ///< e.g. "signed distance"
  std::string unit;   ///< e.g. "mm"; empty for dimensionless ("count", "share")
  std::optional<double> min, max;
  bool log_scale = false;  ///< decades (line plot only: e.g. triangle counts); data must be > 0
};

/// A vertical reference line (e.g. a tolerance) drawn across the plot with its label.
struct Marker {
  double value = 0;
  std::string label;
};

struct PlotOptions {
  std::string title;        ///< shown above the chart and in <title>
  std::string description;  ///< <desc> for screen readers; a generated summary when empty
  Axis x, y;
  int width_px = 640, height_px = 400;  ///< viewBox size; >= 200 × 150
  /// Prefix for element ids (aria-labelledby needs ids unique in a page); when empty, one is
  /// derived from a hash of the title and chart kind, so equal inputs give equal output.
  std::string id;
  std::vector<Marker> x_markers;  ///< histogram, cumulative curve and line plot (linear x)
};

/// A chart and what was left out of it.
struct SvgChart {
  std::string svg;          ///< one <svg>…</svg> element, UTF-8, no XML declaration
  std::int64_t n_points_drawn = 0;
  std::int64_t n_points_skipped = 0;  ///< non-finite input points not drawn
  Diagnostics diagnostics;  ///< e.g. {"plot.skipped_non_finite", "3 points ..."}
};

/// Counts (or weight fractions) per bin, as metrics::Histogram holds them.
struct HistogramData {
  std::vector<double> edges;   ///< #bins + 1 strictly increasing finite edges [x unit]
  std::vector<double> counts;  ///< #bins values >= 0 (finite)
};
/// Bars of height count, bin edges on x. Throws InvalidInput for < 1 bin, edges that are not
/// strictly increasing or not finite, a count that is negative or not finite, or a size
/// mismatch. All-zero counts draw an empty chart with a note.
SvgChart histogram_svg(const HistogramData& data, const PlotOptions& options);

/// Empirical cumulative distribution: F(x) = share (in %) of the weight with value <= x, drawn
/// as a step curve. `weights` is empty (all 1) or one weight >= 0 per value (e.g. the area a
/// surface sample stands for). Non-finite values are skipped with a note; a weight that is
/// negative or not finite, or a size mismatch, throws InvalidInput.
SvgChart cumulative_svg(const std::vector<double>& values, const std::vector<double>& weights,
                        const PlotOptions& options);

/// One polyline with markers, e.g. the RMS error of each level of detail.
struct Series {
  std::string name;  ///< legend entry
  std::vector<double> x, y;
  /// Draw a marker at every point (off for dense curves, e.g. 101 quantiles of a distribution,
  /// where the markers would hide the line; the legend keeps its marker shape).
  bool markers = true;
  /// Join the points with a line (off for a dot plot of unordered items, e.g. one per sample).
  bool lines = true;
};
/// Line plot of several series with markers and a legend (error vs level of detail). Points
/// with a non-finite coordinate (or <= 0 on a log axis) are skipped with a note and break the
/// line. Throws InvalidInput when x and y of a series differ in length or there is no series.
SvgChart line_plot_svg(const std::vector<Series>& series, const PlotOptions& options);

/// Digital vs caliper (or any method B vs method A): a scatter on equal, square axes with the
/// identity line y = x. `labels` is empty or one name per point (shown as a hover <title>).
/// Throws InvalidInput when the lengths differ.
SvgChart scatter_identity_svg(const std::vector<double>& x, const std::vector<double>& y,
                              const std::vector<std::string>& labels, const PlotOptions& options);

/// Bland & Altman (1986, Lancet 327:307–310) agreement statistics of paired measurements a_i
/// (reference, e.g. caliper) and b_i (e.g. digital), over the pairs where both are finite:
/// d_i = b_i − a_i, bias = mean d, sd = sample SD of d (n − 1), limits of agreement
/// bias ± 1.96 sd. sd and the limits are defined only for n >= 2.
struct BlandAltmanStats {
  std::int64_t n = 0;
  double bias = 0;
  std::optional<double> sd, lower_limit, upper_limit;
};
///
/// Same estimator as osteon::agreement::compare_pair with its default PairOptions (bias, SD with
/// n − 1, loa_multiplier 1.96); a test in tests/report checks that the two agree.
BlandAltmanStats bland_altman_stats(const std::vector<double>& a, const std::vector<double>& b);

/// Bland–Altman plot: x = (a + b)/2, y = b − a, with the bias line and the two limits of
/// agreement drawn and labelled with their values and units (options.y.unit). Pairs with a
/// non-finite member are skipped with a note. Throws InvalidInput when the lengths differ.
/// `stats` receives the statistics drawn, when not null.
SvgChart bland_altman_svg(const std::vector<double>& a, const std::vector<double>& b,
                          const std::vector<std::string>& labels, const PlotOptions& options,
                          BlandAltmanStats* stats = nullptr);

/// The same plot with the bias and limits given (e.g. read from report.json, as
/// osteon::agreement computed them), so that the page shows the numbers of the analysis
/// itself and never a second computation. `stats.n` is the number of pairs the analysis used;
/// `loa_multiplier` (e.g. 1.96) labels the limit lines. Throws InvalidInput for lengths that
/// differ, a non-finite given value, or only one of the two limits.
SvgChart bland_altman_svg(const std::vector<double>& a, const std::vector<double>& b,
                          const std::vector<std::string>& labels, const BlandAltmanStats& stats,
                          const PlotOptions& options, double loa_multiplier = 1.96);

}  // namespace osteon::report
