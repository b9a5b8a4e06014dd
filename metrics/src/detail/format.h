// Numbers in diagnostic messages of the measurement code. Private to osteon_metrics.
#pragma once

#include <charconv>
#include <string>

namespace osteon::metrics::detail {

/// Six significant digits, locale-independent (std::to_chars never writes a decimal comma).
inline std::string format_number(double x) {
  char text[64];
  const auto end = std::to_chars(text, text + sizeof text, x, std::chars_format::general, 6).ptr;
  return std::string(text, end);
}

}  // namespace osteon::metrics::detail
