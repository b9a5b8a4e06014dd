// The Goldman Osteometric Data Set as a reference population (docs/morpho.md, "Reference
// population"): a small RFC 4180 reader that names file, line and column in every error.
#include "osteon/morpho/reference_population.h"

#include "osteon/core/error.h"

#include <algorithm>
#include <cctype>
#include <charconv>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <set>
#include <sstream>
#include <string>
#include <utility>
#include <vector>

namespace osteon::morpho {
namespace {

const std::set<std::string>& base_columns() {
  static const std::set<std::string> names = {"HML", "HEB",  "HHD",  "HMLD", "HAPD", "RML", "RMLD",
                                              "RAPD", "FML", "FBL",  "FEB",  "FAB",  "FHD", "FMLD",
                                              "FAPD", "TML", "TPB",  "TMLD", "TAPD"};
  return names;
}

struct Row {
  std::int64_t line = 0;  // 1-based line where the row starts
  std::vector<std::string> fields;
};

// RFC 4180 records; a line ends at LF, CRLF or a lone CR (the original file is classic Mac).
std::vector<Row> parse_csv(const std::string& path, const std::string& text) {
  std::vector<Row> rows;
  Row row;
  std::string field;
  bool quoted = false, field_started = false, any = false;
  std::int64_t line = 1, quote_line = 0;
  row.line = 1;
  auto end_field = [&] {
    row.fields.push_back(std::move(field));
    field.clear();
    field_started = false;
  };
  auto end_row = [&] {
    if (any) {
      end_field();
      rows.push_back(std::move(row));
    }
    row = Row();
    any = false;
    field.clear();
    field_started = false;
  };
  for (std::size_t i = 0; i < text.size(); ++i) {
    const char c = text[i];
    if (quoted) {
      if (c == '"') {
        if (i + 1 < text.size() && text[i + 1] == '"') {
          field += '"';
          ++i;
        } else {
          quoted = false;
        }
      } else {
        if (c == '\n' || (c == '\r' && !(i + 1 < text.size() && text[i + 1] == '\n'))) ++line;
        field += c;
      }
      continue;
    }
    if (c == '\r' || c == '\n') {
      if (c == '\r' && i + 1 < text.size() && text[i + 1] == '\n') ++i;
      end_row();
      ++line;
      row.line = line;
      continue;
    }
    if (!any) row.line = line;
    any = true;
    if (c == ',') {
      end_field();
    } else if (c == '"' && !field_started) {
      quoted = true;
      field_started = true;
      quote_line = line;
    } else {
      field += c;
      field_started = true;
    }
  }
  if (quoted) throw FileError::at_line(path, quote_line, "unterminated quoted field");
  end_row();
  return rows;
}

std::string trim(const std::string& s) {
  std::size_t a = 0, b = s.size();
  while (a < b && std::isspace(static_cast<unsigned char>(s[a]))) ++a;
  while (b > a && std::isspace(static_cast<unsigned char>(s[b - 1]))) --b;
  return s.substr(a, b - a);
}

std::string lower(std::string s) {
  for (char& c : s) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return s;
}

}  // namespace

const char* to_string(Sex sex) {
  switch (sex) {
    case Sex::Unknown: return "unknown";
    case Sex::Female: return "female";
    case Sex::Male: return "male";
  }
  return "?";
}

std::optional<Sex> parse_sex(const std::string& text) {
  const std::string t = lower(text);
  if (t == "f" || t == "female") return Sex::Female;
  if (t == "m" || t == "male") return Sex::Male;
  return std::nullopt;
}

ReferencePopulation ReferencePopulation::read_csv(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) {
    throw FileError(path, "", std::filesystem::exists(path) ? "cannot be opened for reading"
                                                              : "does not exist (the reference population CSV)");
  }
  const std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  const std::vector<Row> rows = parse_csv(path, text);
  if (rows.empty()) throw FileError(path, "", "is empty: expected a header row naming the columns");
  const Row& header = rows[0];
  int sex_col = -1;
  std::vector<std::pair<int, std::string>> measures;
  std::set<std::string> seen;
  for (std::size_t k = 0; k < header.fields.size(); ++k) {
    const std::string name = trim(header.fields[k]);
    if (name.empty()) continue;  // Goldman's separator columns ("Element:" etc. have names; some files leave blanks)
    if (!seen.insert(name).second) {
      throw FileError::at_line(path, header.line, "column '" + name + "' appears twice in the header");
    }
    if (name == "Sex") sex_col = static_cast<int>(k);
    if (name.size() >= 4 && (name[0] == 'L' || name[0] == 'R') && base_columns().count(name.substr(1))) {
      measures.emplace_back(static_cast<int>(k), name);
    }
  }
  if (sex_col < 0) throw FileError::at_line(path, header.line, "the header has no 'Sex' column");
  if (measures.empty()) {
    throw FileError::at_line(path, header.line,
                             "the header names no measurement column (e.g. LFML, RFML, LTML, LHML)");
  }
  ReferencePopulation pop;
  pop.path_ = path;
  for (const auto& [k, name] : measures) pop.columns_[name];
  for (std::size_t r = 1; r < rows.size(); ++r) {
    const Row& row = rows[r];
    if (row.fields.size() != header.fields.size()) {
      throw FileError::at_line(path, row.line,
                               "has " + std::to_string(row.fields.size()) + " fields, the header has " +
                                   std::to_string(header.fields.size()));
    }
    const std::string sex_text = trim(row.fields[static_cast<std::size_t>(sex_col)]);
    Sex sex = Sex::Unknown;
    if (sex_text == "0") {
      sex = Sex::Male;
    } else if (sex_text == "1") {
      sex = Sex::Female;
    } else if (!(sex_text.empty() || sex_text == "0?" || sex_text == "1?")) {
      throw FileError::at_line(path, row.line,
                               "column 'Sex': '" + sex_text + "' is not a sex code (0 = male, 1 = female, 0? / 1? "
                               "uncertain, empty)");
    }
    for (const auto& [k, name] : measures) {
      const std::string cell = trim(row.fields[static_cast<std::size_t>(k)]);
      if (cell.empty()) continue;
      double v = 0;
      const auto [end, ec] = std::from_chars(cell.data(), cell.data() + cell.size(), v);
      if (ec != std::errc() || end != cell.data() + cell.size() || !std::isfinite(v)) {
        throw FileError::at_line(path, row.line, "column '" + name + "': '" + cell + "' is not a number");
      }
      if (!(v > 0)) {
        throw FileError::at_line(path, row.line, "column '" + name + "': " + cell + " is not a length > 0 mm");
      }
      pop.columns_[name].push_back({v, sex});
    }
    ++pop.n_rows_;
  }
  return pop;
}

std::string ReferencePopulation::default_goldman_path(const std::string& project_dir) {
  if (const char* env = std::getenv("OSTEON_GOLDMAN_CSV"); env && *env) {
    return std::filesystem::exists(env) ? std::string(env) : std::string();
  }
  const std::filesystem::path p = std::filesystem::path(project_dir) / ".." / "shared" / "data" / "osteometry" / "Goldman.csv";
  return std::filesystem::exists(p) ? p.lexically_normal().string() : std::string();
}

bool ReferencePopulation::has_column(const std::string& base_column) const {
  return columns_.count("L" + base_column) || columns_.count("R" + base_column);
}

std::vector<double> ReferencePopulation::values(const std::string& base_column, Sex sex, Side side) const {
  if (!has_column(base_column)) {
    throw InvalidInput("reference population '" + path_ + "' has no column " + base_column + " (L" + base_column +
                       " / R" + base_column + ")");
  }
  std::vector<double> out;
  for (const char* prefix : {"L", "R"}) {
    if ((side == Side::Left && prefix[0] == 'R') || (side == Side::Right && prefix[0] == 'L')) continue;
    const auto it = columns_.find(prefix + base_column);
    if (it == columns_.end()) continue;
    for (const Value& v : it->second)
      if (sex == Sex::Unknown || v.sex == sex) out.push_back(v.mm);
  }
  return out;
}

ReferenceStats ReferencePopulation::stats(const std::string& base_column, Sex sex, Side side) const {
  const std::vector<double> v = values(base_column, sex, side);
  ReferenceStats s;
  s.column = base_column;
  s.sex = sex;
  s.side = side;
  s.n = static_cast<std::int64_t>(v.size());
  if (v.empty()) return s;
  double sum = 0;
  for (double x : v) sum += x;
  s.mean_mm = sum / static_cast<double>(v.size());
  double ss = 0;
  for (double x : v) ss += (x - s.mean_mm) * (x - s.mean_mm);
  s.sd_mm = v.size() >= 2 ? std::sqrt(ss / static_cast<double>(v.size() - 1)) : 0;
  s.min_mm = *std::min_element(v.begin(), v.end());
  s.max_mm = *std::max_element(v.begin(), v.end());
  return s;
}

std::optional<ReferenceComparison> ReferencePopulation::compare(const std::string& base_column, Sex sex, Side side,
                                                                double value_mm) const {
  if (!std::isfinite(value_mm)) throw InvalidInput("ReferencePopulation::compare: the value is not finite");
  ReferenceComparison c;
  c.stats = stats(base_column, sex, side);
  if (c.stats.n < 2 || !(c.stats.sd_mm > 0)) return std::nullopt;
  c.value_mm = value_mm;
  c.z = (value_mm - c.stats.mean_mm) / c.stats.sd_mm;
  std::int64_t below = 0, equal = 0;
  for (double x : values(base_column, sex, side)) {
    below += x < value_mm;
    equal += x == value_mm;
  }
  c.percentile = 100.0 * (static_cast<double>(below) + 0.5 * static_cast<double>(equal)) / static_cast<double>(c.stats.n);
  c.implausible = std::abs(c.z) > 3;
  return c;
}

}  // namespace osteon::morpho
