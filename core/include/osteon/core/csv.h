// Small CSV helpers shared by the readers of landmark and measurement tables.
#pragma once

#include <cstdint>
#include <functional>
#include <string>
#include <string_view>
#include <vector>

namespace osteon {

/// `text` without leading and trailing spaces, tabs and carriage returns.
std::string_view trim_csv_blank(std::string_view text);

/// Splits one CSV line into `fields` (RFC 4180 quoting for fields written "like ""this"""; an
/// unquoted field is trimmed, a quoted one kept as written). Returns false on an unterminated quote.
bool split_csv_line(std::string_view line, std::vector<std::string>& fields);

/// Walks the records of CSV text: every line, trimmed, that is neither blank nor a comment
/// (starting with '#'), split by split_csv_line, is passed to `record` with its 1-based line
/// number. Throws FileError naming `name` and the line for an unterminated quoted field.
void for_each_csv_record(std::string_view text, const std::string& name,
                         const std::function<void(std::int64_t line_number, const std::vector<std::string>& fields)>& record);

}  // namespace osteon
