#include "detail/svg_canvas.h"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstdint>

#include "osteon/core/error.h"

namespace osteon::report::detail {
namespace {

// Fixed, two decimals: 1/100 px is far below what a screen shows and keeps the text short.
// Clamped so that a point far outside a fixed axis range cannot produce absurd numbers.
std::string num(double v) {
  v = std::clamp(v, -1e6, 1e6);
  if (std::abs(v) < 0.005) v = 0;  // never "-0.00"
  char text[32];
  const auto end = std::to_chars(text, text + sizeof text, v, std::chars_format::fixed, 2).ptr;
  return std::string(text, end);
}

std::size_t code_points(const std::string& s) {
  std::size_t n = 0;
  for (const char c : s) n += (static_cast<unsigned char>(c) & 0xC0) != 0x80;
  return n;
}

std::uint64_t fnv1a(const std::string& s) {
  std::uint64_t h = 14695981039346656037ull;
  for (const char c : s) {
    h ^= static_cast<unsigned char>(c);
    h *= 1099511628211ull;
  }
  return h;
}

// An XML id: letters, digits, '-' and '_', starting with a letter.
std::string clean_id(const std::string& id) {
  std::string out;
  for (const char c : id) {
    const bool ok = (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') || c == '-' || c == '_';
    out += ok ? c : '-';
  }
  if (out.empty() || !((out[0] >= 'a' && out[0] <= 'z') || (out[0] >= 'A' && out[0] <= 'Z'))) out = "c" + out;
  return out;
}

const char* kHalo = " stroke=\"#ffffff\" stroke-width=\"3\" paint-order=\"stroke\"";

}  // namespace

Ticks log_ticks(Range data, const Axis& axis) {
  if (data.empty()) {
    data.lo = 1;
    data.hi = 10;
  }
  const double lo = axis.min.value_or(data.lo), hi = axis.max.value_or(data.hi);
  const int d0 = static_cast<int>(std::floor(std::log10(lo) + 1e-9));
  int d1 = static_cast<int>(std::ceil(std::log10(hi) - 1e-9));
  if (d1 <= d0) d1 = d0 + 1;
  Ticks t;
  t.lo = axis.min ? lo : std::pow(10.0, d0);
  t.hi = axis.max ? hi : std::pow(10.0, d1);
  t.step = 10;
  const bool fine = d1 - d0 <= 2;
  for (int d = d0; d <= d1; ++d) {
    for (const double m : {1.0, 2.0, 5.0}) {
      if (m != 1.0 && !fine) continue;
      const double v = m * std::pow(10.0, d);
      if (v >= t.lo * (1 - 1e-9) && v <= t.hi * (1 + 1e-9)) t.values.push_back(v);
    }
  }
  return t;
}

int legend_width(const std::vector<std::string>& names) {
  std::size_t longest = 0;
  for (const std::string& n : names) longest = std::max(longest, code_points(n));
  if (longest == 0) return 0;
  return static_cast<int>(std::min<std::size_t>(36 + 7 * longest, 240));
}

Frame Frame::fit(const PlotOptions& options, int legend_px) {
  Frame f;
  f.top = options.title.empty() ? 16 : 40;
  f.width = options.width_px - f.left - 24 - legend_px;
  f.height = options.height_px - f.top - 58;
  if (f.width < 60) throw InvalidInput("report: the chart is too narrow for its legend");
  return f;
}

Frame Frame::square(const PlotOptions& options) {
  Frame f = fit(options, 0);
  const double side = std::min(f.width, f.height);
  f.width = side;
  f.height = side;
  return f;
}

Canvas::Canvas(const PlotOptions& options, const std::string& kind, const std::string& description, Frame frame)
    : frame_(frame), width_px_(options.width_px), height_px_(options.height_px) {
  char hex[17];
  const auto end = std::to_chars(hex, hex + 16, fnv1a(kind + '\n' + options.title), 16).ptr;
  id_ = options.id.empty() ? "osteon-" + kind + "-" + std::string(hex, end) : clean_id(options.id);
  const std::string w = std::to_string(width_px_), h = std::to_string(height_px_);
  out_ += "<svg xmlns=\"http://www.w3.org/2000/svg\" class=\"osteon-chart\" viewBox=\"0 0 " + w + " " + h +
          "\" width=\"" + w + "\" height=\"" + h + "\" role=\"img\" aria-labelledby=\"" + id_ + "-title " + id_ +
          "-desc\" font-family=\"DejaVu Sans, Helvetica, Arial, sans-serif\" font-size=\"12\">\n";
  out_ += "<title id=\"" + id_ + "-title\">" + xml_escape(options.title.empty() ? kind : options.title) + "</title>\n";
  out_ += "<desc id=\"" + id_ + "-desc\">" + xml_escape(description) + "</desc>\n";
  out_ += "<defs><clipPath id=\"" + id_ + "-clip\"><rect x=\"" + num(frame_.left) + "\" y=\"" + num(frame_.top) +
          "\" width=\"" + num(frame_.width) + "\" height=\"" + num(frame_.height) + "\"/></clipPath></defs>\n";
  out_ += "<rect x=\"0\" y=\"0\" width=\"" + w + "\" height=\"" + h + "\" fill=\"#ffffff\"/>\n";
  if (!options.title.empty()) {
    out_ += "<text x=\"" + num(0.5 * width_px_) + "\" y=\"24\" text-anchor=\"middle\" font-size=\"15\" font-weight=\"bold\">" +
            xml_escape(options.title) + "</text>\n";
  }
}

double Canvas::px(double x) const {
  double lo = xt_.lo, hi = xt_.hi;
  if (x_log_) {
    x = std::log10(x);
    lo = std::log10(lo);
    hi = std::log10(hi);
  }
  return frame_.left + (x - lo) / (hi - lo) * frame_.width;
}

double Canvas::py(double y) const {
  double lo = yt_.lo, hi = yt_.hi;
  if (y_log_) {
    y = std::log10(y);
    lo = std::log10(lo);
    hi = std::log10(hi);
  }
  return frame_.top + frame_.height - (y - lo) / (hi - lo) * frame_.height;
}

void Canvas::axes(const Ticks& x, const Ticks& y, const std::string& x_title, const std::string& y_title) {
  xt_ = x;
  yt_ = y;
  const double bottom = frame_.top + frame_.height, right = frame_.left + frame_.width;
  out_ += "<g class=\"grid\" stroke=\"#e3e3e3\" stroke-width=\"1\">\n";
  for (double v : x.values) {
    out_ += "<line x1=\"" + num(px(v)) + "\" y1=\"" + num(frame_.top) + "\" x2=\"" + num(px(v)) + "\" y2=\"" +
            num(bottom) + "\"/>\n";
  }
  for (double v : y.values) {
    out_ += "<line x1=\"" + num(frame_.left) + "\" y1=\"" + num(py(v)) + "\" x2=\"" + num(right) + "\" y2=\"" +
            num(py(v)) + "\"/>\n";
  }
  out_ += "</g>\n<g class=\"x-ticks\" text-anchor=\"middle\">\n";
  for (double v : x.values) {
    const std::string label = x_log_ ? format_number(v) : tick_label(x, v);
    out_ += "<line x1=\"" + num(px(v)) + "\" y1=\"" + num(bottom) + "\" x2=\"" + num(px(v)) + "\" y2=\"" +
            num(bottom + 5) + "\" stroke=\"#333333\"/><text x=\"" + num(px(v)) + "\" y=\"" + num(bottom + 18) +
            "\">" + xml_escape(label) + "</text>\n";
  }
  out_ += "</g>\n<g class=\"y-ticks\" text-anchor=\"end\">\n";
  for (double v : y.values) {
    const std::string label = y_log_ ? format_number(v) : tick_label(y, v);
    out_ += "<line x1=\"" + num(frame_.left - 5) + "\" y1=\"" + num(py(v)) + "\" x2=\"" + num(frame_.left) +
            "\" y2=\"" + num(py(v)) + "\" stroke=\"#333333\"/><text x=\"" + num(frame_.left - 8) + "\" y=\"" +
            num(py(v) + 4) + "\">" + xml_escape(label) + "</text>\n";
  }
  out_ += "</g>\n";
  out_ += "<rect class=\"frame\" x=\"" + num(frame_.left) + "\" y=\"" + num(frame_.top) + "\" width=\"" +
          num(frame_.width) + "\" height=\"" + num(frame_.height) + "\" fill=\"none\" stroke=\"#333333\"/>\n";
  out_ += "<text class=\"x-title\" x=\"" + num(frame_.left + 0.5 * frame_.width) + "\" y=\"" + num(bottom + 40) +
          "\" text-anchor=\"middle\">" + xml_escape(x_title) + "</text>\n";
  out_ += "<text class=\"y-title\" transform=\"translate(16," + num(frame_.top + 0.5 * frame_.height) +
          ") rotate(-90)\" text-anchor=\"middle\">" + xml_escape(y_title) + "</text>\n";
}

void Canvas::begin_clip() { out_ += "<g clip-path=\"url(#" + id_ + "-clip)\">\n"; }
void Canvas::end_clip() { out_ += "</g>\n"; }

void Canvas::bar(double x0, double x1, double height, const std::string& tip) {
  const double base = py(std::max(yt_.lo, 0.0));
  const double top = py(height);
  out_ += "<rect class=\"bar\" x=\"" + num(px(x0)) + "\" y=\"" + num(std::min(top, base)) + "\" width=\"" +
          num(px(x1) - px(x0)) + "\" height=\"" + num(std::abs(base - top)) +
          "\" fill=\"#56B4E9\" stroke=\"#ffffff\" stroke-width=\"0.5\"><title>" + xml_escape(tip) + "</title></rect>\n";
}

void Canvas::polyline(const std::vector<std::pair<double, double>>& points, const std::string& colour, double width,
                      const std::string& dash) {
  if (points.size() < 2) return;
  std::string d;
  for (const auto& [x, y] : points) d += (d.empty() ? "" : " ") + num(px(x)) + "," + num(py(y));
  out_ += "<polyline points=\"" + d + "\" fill=\"none\" stroke=\"" + colour + "\" stroke-width=\"" + num(width) + "\"" +
          (dash.empty() ? std::string() : " stroke-dasharray=\"" + dash + "\"") + " stroke-linejoin=\"round\"/>\n";
}

void Canvas::marker(double x, double y, int shape, const std::string& colour, const std::string& tip) {
  marker_px(px(x), py(y), shape, colour, tip);
}

void Canvas::marker_px(double cx, double cy, int shape, const std::string& colour, const std::string& tip) {
  const std::string title = tip.empty() ? std::string() : "<title>" + xml_escape(tip) + "</title>";
  const std::string paint = " fill=\"" + colour + "\" stroke=\"#ffffff\" stroke-width=\"1\"";
  const double r = 4.5;
  std::string d;
  switch (shape % 5) {
    case 0:
      out_ += "<circle class=\"point\" cx=\"" + num(cx) + "\" cy=\"" + num(cy) + "\" r=\"" + num(r) + "\"" + paint +
              ">" + title + "</circle>\n";
      return;
    case 1:  // square
      d = "M" + num(cx - r) + "," + num(cy - r) + "H" + num(cx + r) + "V" + num(cy + r) + "H" + num(cx - r) + "Z";
      break;
    case 2:  // triangle up
      d = "M" + num(cx) + "," + num(cy - 1.2 * r) + "L" + num(cx + 1.1 * r) + "," + num(cy + 0.8 * r) + "L" +
          num(cx - 1.1 * r) + "," + num(cy + 0.8 * r) + "Z";
      break;
    case 3:  // diamond
      d = "M" + num(cx) + "," + num(cy - 1.3 * r) + "L" + num(cx + 1.3 * r) + "," + num(cy) + "L" + num(cx) + "," +
          num(cy + 1.3 * r) + "L" + num(cx - 1.3 * r) + "," + num(cy) + "Z";
      break;
    default:  // triangle down
      d = "M" + num(cx) + "," + num(cy + 1.2 * r) + "L" + num(cx + 1.1 * r) + "," + num(cy - 0.8 * r) + "L" +
          num(cx - 1.1 * r) + "," + num(cy - 0.8 * r) + "Z";
      break;
  }
  out_ += "<path class=\"point\" d=\"" + d + "\"" + paint + ">" + title + "</path>\n";
}

void Canvas::vertical_markers(const std::vector<Marker>& markers) {
  // Markers close in value (± tolerances around zero) would print their labels on top of each
  // other: place them left to right, each in the first row where it clears the previous label.
  struct Placed {
    double cx, x0, x1;
    const Marker* m;
  };
  std::vector<Placed> placed;
  for (const Marker& m : markers) {
    const double cx = px(m.value);
    // Labels sit right of the line, or left of it in the right quarter so they stay inside.
    const bool left = cx > frame_.left + 0.75 * frame_.width;
    const double w = 6.8 * static_cast<double>(code_points(m.label));  // a generous glyph width at 11 px
    placed.push_back({cx, left ? cx - 4 - w : cx + 4, left ? cx - 4 : cx + 4 + w, &m});
  }
  std::stable_sort(placed.begin(), placed.end(), [](const Placed& a, const Placed& b) { return a.x0 < b.x0; });
  std::array<double, kMarkerRows> row_end;
  row_end.fill(-std::numeric_limits<double>::infinity());
  for (const Placed& p : placed) {
    int row = -1;
    if (!p.m->label.empty()) {
      for (int r = 0; r < kMarkerRows && row < 0; ++r)
        if (p.x0 >= row_end[static_cast<std::size_t>(r)] + 3) row = r;
    }
    const std::string tip = row < 0 && !p.m->label.empty() ? "<title>" + xml_escape(p.m->label) + "</title>" : "";
    out_ += "<line class=\"marker\" x1=\"" + num(p.cx) + "\" y1=\"" + num(frame_.top) + "\" x2=\"" + num(p.cx) +
            "\" y2=\"" + num(frame_.top + frame_.height) +
            "\" stroke=\"#009E73\" stroke-width=\"1.5\" stroke-dasharray=\"4 3\">" + tip + "</line>\n";
    if (row < 0) continue;
    row_end[static_cast<std::size_t>(row)] = p.x1;
    const bool left = p.x1 <= p.cx;
    out_ += "<text x=\"" + num(left ? p.cx - 4 : p.cx + 4) + "\" y=\"" + num(frame_.top + 14 + 13 * row) + "\"" +
            (left ? " text-anchor=\"end\"" : "") + " font-size=\"11\" fill=\"#00704f\"" + kHalo + ">" +
            xml_escape(p.m->label) + "</text>\n";
  }
}

void Canvas::line_label(double x, double y, const std::string& text, const std::string& colour, bool below) {
  // Flip to the side of the line that has room inside the frame.
  const double cy = py(y);
  if (below && cy + 15 > frame_.top + frame_.height - 2) below = false;
  if (!below && cy - 14 < frame_.top) below = true;
  out_ += "<text class=\"line-label\" x=\"" + num(px(x) - 6) + "\" y=\"" + num(cy + (below ? 15 : -5)) +
          "\" text-anchor=\"end\" font-size=\"11\" fill=\"" + colour + "\"" + kHalo + ">" + xml_escape(text) +
          "</text>\n";
}

void Canvas::legend(const std::vector<std::string>& names) {
  if (legend_width(names) == 0) return;
  const double x = frame_.left + frame_.width + 14;
  out_ += "<g class=\"legend\">\n";
  for (std::size_t i = 0; i < names.size(); ++i) {
    const double y = frame_.top + 10 + 20 * static_cast<double>(i);
    const std::string colour = kPalette[i % kPalette.size()];
    out_ += "<line x1=\"" + num(x) + "\" y1=\"" + num(y) + "\" x2=\"" + num(x + 24) + "\" y2=\"" + num(y) +
            "\" stroke=\"" + colour + "\" stroke-width=\"1.8\"/>\n";
    marker_px(x + 12, y, static_cast<int>(i), colour, "");
    out_ += "<text x=\"" + num(x + 30) + "\" y=\"" + num(y + 4) + "\">" + xml_escape(names[i]) + "</text>\n";
  }
  out_ += "</g>\n";
}

void Canvas::note(const std::string& text) {
  out_ += "<text class=\"note\" x=\"" + num(frame_.left + 6) + "\" y=\"" + num(frame_.top + 16 + 14 * n_notes_) +
          "\" font-size=\"11\" font-style=\"italic\" fill=\"#a00000\"" + kHalo + ">" + xml_escape(text) + "</text>\n";
  ++n_notes_;
}

std::string Canvas::finish() {
  out_ += "</svg>\n";
  return std::move(out_);
}

}  // namespace osteon::report::detail
