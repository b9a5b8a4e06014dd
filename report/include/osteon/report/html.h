// osteon::report: a small builder for one self-contained HTML page.
//
// Everything the page shows is inside the file: CSS inline in <head>, charts as inline SVG,
// images as PNG data URIs. No scripts, no fonts, no network: a Content-Security-Policy meta
// element (default-src 'none') makes the browser refuse any external fetch, so a page that
// accidentally referenced one would show it as a console error in the headless browser test.
// All text given to the builder is HTML-escaped; only SVG produced by svg_plot.h and
// render.h (color_bar_svg) is inserted as markup.
#pragma once

#include <cstdint>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "osteon/report/render.h"

namespace osteon::report {

/// Escapes & < > " ' (same as xml_escape).
std::string html_escape(std::string_view text);

/// A table: an optional caption, a header row and body rows of already formatted text.
struct Table {
  std::string caption;
  std::vector<std::string> header;
  std::vector<std::vector<std::string>> rows;  ///< each as long as header
  /// Empty, or one flag per column: right-aligned with tabular figures (numbers line up).
  std::vector<bool> numeric;
};

/// One image of a gallery (e.g. one view of the bone) with its caption.
struct GalleryImage {
  Image image;
  std::string caption;  ///< also the alt text
};

enum class Status { Info, Pass, Warn, Fail };

class HtmlPage {
 public:
  /// `title` goes to <title> and the top heading; `subtitle` (optional) below it.
  explicit HtmlPage(std::string title, std::string subtitle = "");

  /// Starts a new top-level section (<section> with an <h2>), listed in the page's contents.
  HtmlPage& section(const std::string& heading);
  HtmlPage& subheading(const std::string& heading);
  HtmlPage& paragraph(const std::string& text);
  /// A highlighted one-line message, e.g. {Status::Fail, "alignment did not converge"}.
  HtmlPage& status(Status status, const std::string& text);
  /// A two-column list of names and values (provenance, parameters).
  HtmlPage& key_values(const std::vector<std::pair<std::string, std::string>>& items);
  /// Throws InvalidInput when a row's length differs from the header's or `numeric` has the
  /// wrong length.
  HtmlPage& table(const Table& table);
  /// An inline chart from svg_plot.h or color_bar_svg. Throws InvalidInput unless `svg` is
  /// one <svg …>…</svg> element.
  HtmlPage& svg(const std::string& svg, const std::string& caption = "");
  /// An image embedded as a PNG data URI.
  HtmlPage& image(const Image& image, const std::string& caption);
  /// Images side by side, wrapping on narrow screens (e.g. six views), with an optional
  /// element below them (e.g. the colour bar SVG, same rule as svg()). By default each image is
  /// scaled to a sixth of the page width; with `natural_size` each keeps its own pixel size (so
  /// images cropped from views of one scale keep that scale on the page).
  HtmlPage& gallery(const std::vector<GalleryImage>& images, const std::string& legend_svg = "",
                    bool natural_size = false);

  /// The whole document, UTF-8.
  std::string str() const;
  /// Writes str() to `path` atomically. Throws FileError.
  void write(const std::string& path) const;

 private:
  std::string title_, subtitle_;
  std::vector<std::pair<std::string, std::string>> contents_;  // (id, heading)
  std::string body_;
  bool in_section_ = false;
};

}  // namespace osteon::report
