#include "osteon/report/html.h"

#include <string>

#include "osteon/core/atomic_file.h"
#include "osteon/core/error.h"
#include "osteon/report/png.h"
#include "osteon/report/svg_plot.h"

namespace osteon::report {
namespace {

// Print-friendly, no web fonts (the machines are offline), system font stack.
constexpr const char* kCss = R"(
:root { color-scheme: light; }
body { font-family: system-ui, "DejaVu Sans", Helvetica, Arial, sans-serif; margin: 0 auto; max-width: 1180px;
       padding: 16px 24px 48px; color: #1b1b1b; background: #ffffff; line-height: 1.4; }
h1 { font-size: 1.6em; margin: 0.4em 0 0.1em; }
h2 { font-size: 1.3em; margin-top: 1.6em; border-bottom: 2px solid #d0d7de; padding-bottom: 0.2em; }
h3 { font-size: 1.08em; margin-top: 1.2em; }
.subtitle { color: #555555; margin-top: 0; }
nav.contents { background: #f6f8fa; border: 1px solid #d0d7de; border-radius: 6px; padding: 8px 16px; }
nav.contents ol { margin: 4px 0; padding-left: 1.4em; columns: 2; }
.table-wrap { overflow-x: auto; margin: 0.6em 0 1em; }
table { border-collapse: collapse; font-size: 0.92em; }
caption { text-align: left; font-weight: 600; padding: 4px 0; }
th, td { border: 1px solid #d0d7de; padding: 3px 8px; text-align: left; vertical-align: top; }
th { background: #eef1f4; }
tbody tr:nth-child(even) { background: #f8f9fa; }
td.num, th.num { text-align: right; font-variant-numeric: tabular-nums; white-space: nowrap; }
figure { margin: 0.8em 0; }
figure svg, figure img { max-width: 100%; height: auto; display: block; }
figcaption { font-size: 0.9em; color: #444444; margin-top: 4px; }
.gallery { display: flex; flex-wrap: wrap; gap: 12px; }
.gallery figure { margin: 0; flex: 0 1 calc((100% - 60px) / 6); min-width: 150px; }
.gallery img { width: 100%; height: auto; background: #ffffff; border: 1px solid #e1e4e8; }
.gallery.natural figure { flex: 0 0 auto; min-width: 0; max-width: 100%; }
.gallery.natural img { width: auto; max-width: 100%; }
dl.kv { display: grid; grid-template-columns: max-content 1fr; gap: 2px 16px; font-size: 0.92em; }
dl.kv dt { font-weight: 600; } dl.kv dd { margin: 0; font-family: ui-monospace, "DejaVu Sans Mono", monospace; word-break: break-all; }
.status { padding: 6px 10px; border-radius: 4px; margin: 0.5em 0; border-left: 5px solid; }
.status.info { background: #eef6fc; border-color: #0072b2; }
.status.pass { background: #eefaf3; border-color: #009e73; }
.status.warn { background: #fff8e6; border-color: #e69f00; }
.status.fail { background: #fdeeee; border-color: #c0392b; }
@media print { nav.contents { display: none; } h2 { break-after: avoid; } figure { break-inside: avoid; } }
)";

void check_svg(const std::string& svg, const char* where) {
  const auto first = svg.find_first_not_of(" \t\r\n");
  const auto last = svg.find_last_not_of(" \t\r\n");
  if (first == std::string::npos || svg.compare(first, 4, "<svg") != 0 || last < 5 ||
      svg.compare(last - 5, 6, "</svg>") != 0) {
    throw InvalidInput(std::string("report::HtmlPage::") + where + ": expected one <svg>…</svg> element");
  }
}

std::string slug(const std::string& heading, std::size_t index) {
  std::string s = "s" + std::to_string(index + 1) + "-";
  for (const char c : heading) {
    if ((c >= 'a' && c <= 'z') || (c >= '0' && c <= '9')) {
      s += c;
    } else if (c >= 'A' && c <= 'Z') {
      s += static_cast<char>(c - 'A' + 'a');
    } else if (s.back() != '-') {
      s += '-';
    }
  }
  while (s.back() == '-') s.pop_back();
  return s;
}

}  // namespace

std::string html_escape(std::string_view text) { return xml_escape(text); }

HtmlPage::HtmlPage(std::string title, std::string subtitle) : title_(std::move(title)), subtitle_(std::move(subtitle)) {}

HtmlPage& HtmlPage::section(const std::string& heading) {
  if (in_section_) body_ += "</section>\n";
  const std::string id = slug(heading, contents_.size());
  contents_.emplace_back(id, heading);
  body_ += "<section id=\"" + id + "\">\n<h2>" + html_escape(heading) + "</h2>\n";
  in_section_ = true;
  return *this;
}

HtmlPage& HtmlPage::subheading(const std::string& heading) {
  body_ += "<h3>" + html_escape(heading) + "</h3>\n";
  return *this;
}

HtmlPage& HtmlPage::paragraph(const std::string& text) {
  body_ += "<p>" + html_escape(text) + "</p>\n";
  return *this;
}

HtmlPage& HtmlPage::status(Status status, const std::string& text) {
  static const char* const kClass[] = {"info", "pass", "warn", "fail"};
  static const char* const kWord[] = {"Note", "Pass", "Warning", "Fail"};
  const int k = static_cast<int>(status);
  body_ += std::string("<p class=\"status ") + kClass[k] + "\"><strong>" + kWord[k] + ":</strong> " +
           html_escape(text) + "</p>\n";
  return *this;
}

HtmlPage& HtmlPage::key_values(const std::vector<std::pair<std::string, std::string>>& items) {
  body_ += "<dl class=\"kv\">\n";
  for (const auto& [k, v] : items) body_ += "<dt>" + html_escape(k) + "</dt><dd>" + html_escape(v) + "</dd>\n";
  body_ += "</dl>\n";
  return *this;
}

HtmlPage& HtmlPage::table(const Table& t) {
  const std::size_t n = t.header.size();
  if (!t.numeric.empty() && t.numeric.size() != n) {
    throw InvalidInput("report::HtmlPage::table: " + std::to_string(t.numeric.size()) + " numeric flags for " +
                       std::to_string(n) + " columns");
  }
  for (std::size_t r = 0; r < t.rows.size(); ++r) {
    if (t.rows[r].size() != n) {
      throw InvalidInput("report::HtmlPage::table '" + t.caption + "': row " + std::to_string(r + 1) + " has " +
                         std::to_string(t.rows[r].size()) + " cells for " + std::to_string(n) + " columns");
    }
  }
  auto cls = [&](std::size_t c) { return !t.numeric.empty() && t.numeric[c] ? std::string(" class=\"num\"") : std::string(); };
  std::string s = "<div class=\"table-wrap\"><table>\n";
  if (!t.caption.empty()) s += "<caption>" + html_escape(t.caption) + "</caption>\n";
  s += "<thead><tr>";
  for (std::size_t c = 0; c < n; ++c) s += "<th scope=\"col\"" + cls(c) + ">" + html_escape(t.header[c]) + "</th>";
  s += "</tr></thead>\n<tbody>\n";
  for (const auto& row : t.rows) {
    s += "<tr>";
    for (std::size_t c = 0; c < n; ++c) s += "<td" + cls(c) + ">" + html_escape(row[c]) + "</td>";
    s += "</tr>\n";
  }
  s += "</tbody></table></div>\n";
  body_ += s;
  return *this;
}

HtmlPage& HtmlPage::svg(const std::string& svg, const std::string& caption) {
  check_svg(svg, "svg");
  body_ += "<figure>\n" + svg;
  if (!caption.empty()) body_ += "<figcaption>" + html_escape(caption) + "</figcaption>\n";
  body_ += "</figure>\n";
  return *this;
}

HtmlPage& HtmlPage::image(const Image& image, const std::string& caption) {
  body_ += "<figure><img src=\"" + png_data_uri(image) + "\" width=\"" + std::to_string(image.width) +
           "\" height=\"" + std::to_string(image.height) + "\" alt=\"" + html_escape(caption) + "\">";
  if (!caption.empty()) body_ += "<figcaption>" + html_escape(caption) + "</figcaption>";
  body_ += "</figure>\n";
  return *this;
}

HtmlPage& HtmlPage::gallery(const std::vector<GalleryImage>& images, const std::string& legend_svg,
                            bool natural_size) {
  if (!legend_svg.empty()) check_svg(legend_svg, "gallery");
  body_ += natural_size ? "<div class=\"gallery natural\">\n" : "<div class=\"gallery\">\n";
  for (const GalleryImage& g : images) {
    body_ += "<figure><img src=\"" + png_data_uri(g.image) + "\" width=\"" + std::to_string(g.image.width) +
             "\" height=\"" + std::to_string(g.image.height) + "\" alt=\"" + html_escape(g.caption) +
             "\"><figcaption>" + html_escape(g.caption) + "</figcaption></figure>\n";
  }
  body_ += "</div>\n";
  if (!legend_svg.empty()) body_ += "<figure>\n" + legend_svg + "</figure>\n";
  return *this;
}

std::string HtmlPage::str() const {
  std::string s = "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n";
  // No network: the browser blocks (and logs) any fetch the page might attempt.
  s += "<meta http-equiv=\"Content-Security-Policy\" content=\"default-src 'none'; img-src data:; "
       "style-src 'unsafe-inline'\">\n";
  s += "<meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">\n";
  s += "<meta name=\"generator\" content=\"osteon\">\n";
  s += "<title>" + html_escape(title_) + "</title>\n<style>" + kCss + "</style>\n</head>\n<body>\n";
  s += "<header>\n<h1>" + html_escape(title_) + "</h1>\n";
  if (!subtitle_.empty()) s += "<p class=\"subtitle\">" + html_escape(subtitle_) + "</p>\n";
  s += "</header>\n";
  if (!contents_.empty()) {
    s += "<nav class=\"contents\" aria-label=\"Contents\"><strong>Contents</strong><ol>\n";
    for (const auto& [id, heading] : contents_) {
      s += "<li><a href=\"#" + id + "\">" + html_escape(heading) + "</a></li>\n";
    }
    s += "</ol></nav>\n";
  }
  s += "<main>\n" + body_ + (in_section_ ? "</section>\n" : "") + "</main>\n</body>\n</html>\n";
  return s;
}

void HtmlPage::write(const std::string& path) const { write_file_atomically(path, str()); }

}  // namespace osteon::report
