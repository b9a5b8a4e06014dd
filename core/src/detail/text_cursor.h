// osteon (private): a line-aware tokenizer shared by every text reader (PLY ascii, OBJ, OFF,
// STL ascii, XYZ), so that all of them report "path: line N: problem" the same way.
#pragma once

#include <cstdint>
#include <string>
#include <string_view>

namespace osteon::detail {

class TextCursor {
 public:
  /// @param text the bytes to read; @param path used in error messages;
  /// @param first_line line number of text[0] (1-based).
  TextCursor(std::string_view text, std::string path, std::int64_t first_line = 1);

  /// Characters treated as separators within a line; default " \t\r".
  void set_separators(std::string_view separators) { separators_ = separators; }

  bool at_end() const { return pos_ >= text_.size(); }
  std::int64_t line() const { return line_; }
  std::size_t offset() const { return pos_; }
  const std::string& path() const { return path_; }

  /// Skips separators on the current line (never a newline).
  void skip_separators();
  /// After skip_separators: at '\n' or at the end of the text.
  bool at_line_end();
  /// Moves past the next '\n' (or to the end).
  void next_line();
  /// The rest of the current line without its '\n' (and without a trailing '\r'); moves to the '\n'.
  std::string_view rest_of_line();
  /// The next separator-delimited token on the current line, or "" at the line end.
  std::string_view token();

  /// Next token as a number; throws FileError "line N: expected <what>, found '...'" otherwise.
  /// Accepts a leading '+', "nan", "inf" (finiteness is checked by the caller, which knows
  /// whether a non-finite value is an error).
  double read_double(std::string_view what);
  /// Next token as an integer in [min_value, max_value]; throws FileError otherwise.
  std::int64_t read_int(std::string_view what, std::int64_t min_value = INT64_MIN,
                        std::int64_t max_value = INT64_MAX);
  /// Like read_double but returns false (consuming nothing) when the next token is not a number.
  bool try_read_double(double& value);

  /// Throws FileError at the current line.
  [[noreturn]] void fail(const std::string& problem) const;

 private:
  std::string_view text_;
  std::string path_;
  std::size_t pos_ = 0;
  std::int64_t line_ = 1;
  std::string_view separators_ = " \t\r";
};

/// Parses a whole token as a double (leading '+' allowed); false if any character is left over.
bool parse_double(std::string_view token, double& value);
/// Parses a whole token as a signed 64-bit integer; false if not an integer or out of range.
bool parse_int(std::string_view token, std::int64_t& value);
/// `text` shortened to at most 40 printable characters, for quoting in error messages.
std::string quote_for_message(std::string_view text);

}  // namespace osteon::detail
