#include "detail/text_cursor.h"

#include "osteon/core/error.h"

#include <charconv>
#include <cmath>
#include <limits>

namespace osteon::detail {

TextCursor::TextCursor(std::string_view text, std::string path, std::int64_t first_line)
    : text_(text), path_(std::move(path)), line_(first_line) {}

void TextCursor::skip_separators() {
  while (pos_ < text_.size() && text_[pos_] != '\n' &&
         separators_.find(text_[pos_]) != std::string_view::npos) {
    ++pos_;
  }
}

bool TextCursor::at_line_end() {
  skip_separators();
  return pos_ >= text_.size() || text_[pos_] == '\n';
}

void TextCursor::next_line() {
  const std::size_t newline = text_.find('\n', pos_);
  if (newline == std::string_view::npos) {
    pos_ = text_.size();
  } else {
    pos_ = newline + 1;
    ++line_;
  }
}

std::string_view TextCursor::rest_of_line() {
  std::size_t end = text_.find('\n', pos_);
  if (end == std::string_view::npos) end = text_.size();
  std::string_view out = text_.substr(pos_, end - pos_);
  pos_ = end;
  if (!out.empty() && out.back() == '\r') out.remove_suffix(1);
  return out;
}

std::string_view TextCursor::token() {
  skip_separators();
  const std::size_t start = pos_;
  while (pos_ < text_.size() && text_[pos_] != '\n' &&
         separators_.find(text_[pos_]) == std::string_view::npos) {
    ++pos_;
  }
  return text_.substr(start, pos_ - start);
}

double TextCursor::read_double(std::string_view what) {
  const std::string_view tok = token();
  double value = 0;
  if (tok.empty()) fail("expected " + std::string(what) + ", found the end of the line");
  if (!parse_double(tok, value)) {
    fail("expected " + std::string(what) + ", found '" + quote_for_message(tok) + "'");
  }
  return value;
}

std::int64_t TextCursor::read_int(std::string_view what, std::int64_t min_value,
                                  std::int64_t max_value) {
  const std::string_view tok = token();
  std::int64_t value = 0;
  if (tok.empty()) fail("expected " + std::string(what) + ", found the end of the line");
  if (!parse_int(tok, value)) {
    fail("expected " + std::string(what) + " (an integer), found '" + quote_for_message(tok) + "'");
  }
  if (value < min_value || value > max_value) {
    fail(std::string(what) + " " + std::to_string(value) + " is out of range [" +
         std::to_string(min_value) + ", " + std::to_string(max_value) + "]");
  }
  return value;
}

bool TextCursor::try_read_double(double& value) {
  const std::size_t saved = pos_;
  const std::string_view tok = token();
  if (!tok.empty() && parse_double(tok, value)) return true;
  pos_ = saved;
  return false;
}

void TextCursor::fail(const std::string& problem) const { throw FileError::at_line(path_, line_, problem); }

bool parse_double(std::string_view token, double& value) {
  if (!token.empty() && token.front() == '+') token.remove_prefix(1);
  if (token.empty()) return false;
  const char* first = token.data();
  const char* last = token.data() + token.size();
  const auto [end, ec] = std::from_chars(first, last, value, std::chars_format::general);
  if (ec == std::errc::result_out_of_range) {
    // from_chars leaves value unchanged on overflow/underflow: map to what strtod would give.
    const bool negative = token.front() == '-';
    // Underflow when the mantissa's exponent is very negative; the simplest robust test is
    // to look for an 'e-' exponent.
    const bool underflow = token.find("e-") != std::string_view::npos || token.find("E-") != std::string_view::npos;
    value = underflow ? 0.0 : (negative ? -std::numeric_limits<double>::infinity()
                                        : std::numeric_limits<double>::infinity());
    return end == last;
  }
  return ec == std::errc() && end == last;
}

bool parse_int(std::string_view token, std::int64_t& value) {
  if (!token.empty() && token.front() == '+') token.remove_prefix(1);
  if (token.empty()) return false;
  const char* last = token.data() + token.size();
  const auto [end, ec] = std::from_chars(token.data(), last, value);
  return ec == std::errc() && end == last;
}

std::string quote_for_message(std::string_view text) {
  std::string out;
  for (char c : text.substr(0, 40)) {
    const auto u = static_cast<unsigned char>(c);
    out += (u >= 0x20 && u < 0x7f) ? c : '?';
  }
  if (text.size() > 40) out += "...";
  return out;
}

}  // namespace osteon::detail
