#include "osteon/core/landmarks.h"

#include <charconv>
#include <cmath>
#include <limits>
#include <set>
#include <string>
#include <system_error>

#include "osteon/core/atomic_file.h"
#include "osteon/core/csv.h"
#include "osteon/core/error.h"

namespace osteon {
namespace {


bool parse_number(const std::string& text, double& value) {
  const char* begin = text.data();
  const char* end = begin + text.size();
  if (begin != end && *begin == '+') ++begin;  // from_chars rejects a leading '+'
  const auto [ptr, ec] = std::from_chars(begin, end, value);
  return ec == std::errc() && ptr == end;
}

bool is_missing_field(const std::string& field) {
  return field.empty() || ((field.size() == 2) && (field[0] == 'N' || field[0] == 'n') &&
                           (field[1] == 'A' || field[1] == 'a'));
}

// Both public readers; allow_missing: a row with x, y and z all empty or NA is a missing
// landmark (NaN row, flagged in *missing).
LandmarkSet parse_csv(std::string_view text, const std::string& name, double scale_to_mm, const char* function,
                      bool allow_missing, std::vector<bool>* missing) {
  if (!(std::isfinite(scale_to_mm) && scale_to_mm > 0)) {
    throw InvalidInput(std::string(function) + ": scale_to_mm must be a finite number > 0 (reading '" + name +
                       "')");
  }
  LandmarkSet out;
  std::vector<Eigen::Vector3d> points;
  std::set<std::string> seen;
  bool header_seen = false;
  for_each_csv_record(text, name, [&](std::int64_t line_number, const std::vector<std::string>& fields) {
    if (!header_seen) {
      // The header names the columns; only its column count is checked (name,x,y,z or similar).
      if (fields.size() != 4) {
        throw FileError::at_line(
            name, line_number,
            "header must have 4 columns (name,x,y,z), found " + std::to_string(fields.size()));
      }
      header_seen = true;
      return;
    }
    if (fields.size() != 4) {
      throw FileError::at_line(name, line_number,
                               "expected 4 fields (name,x,y,z), found " + std::to_string(fields.size()));
    }
    if (fields[0].empty()) throw FileError::at_line(name, line_number, "empty landmark name");
    if (!seen.insert(fields[0]).second) {
      throw FileError::at_line(name, line_number, "landmark '" + fields[0] + "' appears twice");
    }
    if (allow_missing && is_missing_field(fields[1]) && is_missing_field(fields[2]) &&
        is_missing_field(fields[3])) {
      out.names.push_back(fields[0]);
      points.push_back(Eigen::Vector3d::Constant(std::numeric_limits<double>::quiet_NaN()));
      missing->push_back(true);
      return;
    }
    Eigen::Vector3d p;
    for (int k = 0; k < 3; ++k) {
      const std::string& field = fields[static_cast<std::size_t>(k + 1)];
      if (!parse_number(field, p[k]) || !std::isfinite(p[k])) {
        throw FileError::at_line(name, line_number,
                                 std::string("coordinate ") + "xyz"[k] + " of '" + fields[0] +
                                     "' is not a finite number: '" + field + "'");
      }
    }
    out.names.push_back(fields[0]);
    points.push_back(p * scale_to_mm);
    if (missing) missing->push_back(false);
  });
  if (points.empty())
    throw FileError(name, "", "holds no landmark (expected a header line, then name,x,y,z lines)");
  out.P.resize(static_cast<Eigen::Index>(points.size()), 3);
  for (std::size_t i = 0; i < points.size(); ++i)
    out.P.row(static_cast<Eigen::Index>(i)) = points[i].transpose();
  return out;
}

}  // namespace

LandmarkSet parse_landmarks_csv(std::string_view text, const std::string& name, double scale_to_mm) {
  return parse_csv(text, name, scale_to_mm, "parse_landmarks_csv", false, nullptr);
}

LandmarkSet read_landmarks_csv(const std::string& path, double scale_to_mm) {
  return parse_landmarks_csv(read_file(path), path, scale_to_mm);
}

LandmarkCsv parse_landmarks_csv_with_missing(std::string_view text, const std::string& name, double scale_to_mm) {
  LandmarkCsv out;
  out.landmarks = parse_csv(text, name, scale_to_mm, "parse_landmarks_csv_with_missing", true, &out.missing);
  return out;
}

}  // namespace osteon
