// The drawing primitives shared by the charts of svg_plot.cpp. Private to osteon_report.
#pragma once

#include <array>
#include <limits>
#include <string>
#include <utility>
#include <vector>

#include "osteon/report/svg_plot.h"

namespace osteon::report::detail {

/// Okabe & Ito (2008) colour-blind-safe palette, in the order blue, vermilion, green,
/// reddish purple, orange, sky blue, yellow, black.
inline const std::array<std::string, 8> kPalette = {"#0072B2", "#D55E00", "#009E73", "#CC79A7",
                                                    "#E69F00", "#56B4E9", "#F0E442", "#000000"};

struct Range {
  double lo = std::numeric_limits<double>::infinity();
  double hi = -std::numeric_limits<double>::infinity();
  void add(double v) {
    if (v < lo) lo = v;
    if (v > hi) hi = v;
  }
  bool empty() const { return lo > hi; }
};

/// Decade ticks (with 2 and 5 between decades when the range spans at most two decades).
Ticks log_ticks(Range data, const Axis& axis);

/// Width [px] a legend of these names needs to the right of the plot (0 when all are empty).
int legend_width(const std::vector<std::string>& names);

/// The plot rectangle inside the viewBox [px].
struct Frame {
  double left = 72, top = 40, width = 0, height = 0;
  static Frame fit(const PlotOptions& options, int legend_px);
  static Frame square(const PlotOptions& options);
};

/// Writes one <svg> element. Data coordinates are mapped to the frame by the ticks given to
/// axes(); every number is written in fixed notation with two decimals.
class Canvas {
 public:
  Canvas(const PlotOptions& options, const std::string& kind, const std::string& description, Frame frame);
  void set_log(bool x_log, bool y_log) {
    x_log_ = x_log;
    y_log_ = y_log;
  }
  void axes(const Ticks& x, const Ticks& y, const std::string& x_title, const std::string& y_title);
  void begin_clip();
  void end_clip();
  void bar(double x0, double x1, double height, const std::string& tip);
  void polyline(const std::vector<std::pair<double, double>>& points, const std::string& colour, double width,
                const std::string& dash);
  void marker(double x, double y, int shape, const std::string& colour, const std::string& tip);
  /// Dashed vertical lines with their labels laid out in up to kMarkerRows rows so that no two
  /// labels overlap; a label that fits in no row is left off the plot and kept as the line's
  /// tooltip.
  void vertical_markers(const std::vector<Marker>& markers);
  static constexpr int kMarkerRows = 4;
  void line_label(double x, double y, const std::string& text, const std::string& colour, bool below);
  void legend(const std::vector<std::string>& names);
  void note(const std::string& text);
  std::string finish();

 private:
  double px(double x) const;
  double py(double y) const;
  void marker_px(double cx, double cy, int shape, const std::string& colour, const std::string& tip);

  std::string out_;
  std::string id_;
  Frame frame_;
  int width_px_, height_px_;
  Ticks xt_, yt_;
  bool x_log_ = false, y_log_ = false;
  int n_notes_ = 0;
};

}  // namespace osteon::report::detail
