// osteon::morpho: a reference population of osteometric measurements, read from the Goldman
// Osteometric Data Set's CSV (Auerbach; ../shared/data/osteometry/SOURCES.md), and a digital
// measurement placed in it: n, mean, SD of the matching sex/side group, the z-score and the
// empirical percentile (docs/morpho.md, "Reference population").
#pragma once

#include <cstdint>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include "osteon/morpho/catalog.h"

namespace osteon::morpho {

/// Goldman's `Sex` column: 0 = male, 1 = female; "0?" / "1?" (uncertain) and empty cells count
/// only in the both-sexes group.
enum class Sex { Unknown, Female, Male };
/// "unknown", "female", "male".
const char* to_string(Sex sex);
/// From "F", "M", "female", "male" (case-insensitive); nullopt otherwise.
std::optional<Sex> parse_sex(const std::string& text);

/// One group's distribution of one measurement.
struct ReferenceStats {
  std::string column;  ///< base column, e.g. "FML"
  Sex sex = Sex::Unknown;    ///< Unknown: both sexes (and the uncertain / unrecorded)
  Side side = Side::Unknown; ///< Unknown: left and right values pooled (an individual can count twice)
  std::int64_t n = 0;        ///< non-empty values in the group
  double mean_mm = 0;        ///< arithmetic mean [mm]
  double sd_mm = 0;          ///< sample standard deviation (n − 1) [mm]; 0 when n < 2
  double min_mm = 0, max_mm = 0;
};

/// A value placed in its group.
struct ReferenceComparison {
  ReferenceStats stats;
  double value_mm = 0;
  double z = 0;  ///< (value − mean) / sd
  /// 100 × (#{v < value} + #{v = value} / 2) / n: the mid-rank empirical percentile (0-100).
  double percentile = 0;
  bool implausible = false;  ///< |z| > 3: e.g. a wrong unit or a broken landmark
};

/// The measurement columns of a Goldman-layout CSV, by sex.
class ReferencePopulation {
 public:
  /// Reads `path`: a header row, then one individual per row (RFC 4180 quoting; LF, CRLF or
  /// classic-Mac CR line ends; bytes that are not UTF-8 in text columns are ignored). Needs a
  /// `Sex` column; reads every column named L/R + one of the base measurement names
  /// (HML HEB HHD HMLD HAPD RML RMLD RAPD FML FBL FEB FAB FHD FMLD FAPD TML TPB TMLD TAPD); all
  /// other columns (Age, NOTE, ...) are ignored. Empty cells are missing values. Throws
  /// FileError naming the file, the line and the column for an unreadable file, no header, a
  /// repeated or missing column, a row with the wrong number of fields, an unterminated quote,
  /// an unknown sex code, or a measurement that is not a finite number > 0.
  static ReferencePopulation read_csv(const std::string& path);

  /// The Goldman file beside the project: $OSTEON_GOLDMAN_CSV if set, else
  /// ../shared/data/osteometry/Goldman.csv relative to `project_dir`; "" when absent.
  static std::string default_goldman_path(const std::string& project_dir);

  const std::string& path() const { return path_; }
  std::int64_t n_rows() const { return n_rows_; }
  /// Whether the file had the column (both sides: e.g. "FML" needs LFML or RFML).
  bool has_column(const std::string& base_column) const;

  /// The group's statistics (n = 0 when no value). Throws InvalidInput for a column the file
  /// does not have.
  ReferenceStats stats(const std::string& base_column, Sex sex, Side side) const;
  /// The value in its group; nullopt when the group has fewer than 2 values or SD 0. Throws
  /// InvalidInput for a column the file lacks or a non-finite value.
  std::optional<ReferenceComparison> compare(const std::string& base_column, Sex sex, Side side,
                                             double value_mm) const;

 private:
  std::vector<double> values(const std::string& base_column, Sex sex, Side side) const;

  struct Value {
    double mm;
    Sex sex;
  };
  std::string path_;
  std::int64_t n_rows_ = 0;
  std::map<std::string, std::vector<Value>> columns_;  ///< full column name ("LFML") → values
};

}  // namespace osteon::morpho
