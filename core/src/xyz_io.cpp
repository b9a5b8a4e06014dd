// Text point lists: XYZ, ASC, PTS, CSV and the many scanner exports like them.
//
// There is no standard, so the reader is explicit about what it guesses: a header line (or the
// last comment line before the data, as CloudCompare writes "//X,Y,Z,Nx,Ny,Nz") that names the
// columns wins; without one the column count decides, and every guess that could be wrong
// (e.g. x y z r g b rather than x y z nx ny nz) is reported as a diagnostic.
#include "detail/formats.h"
#include "detail/text_cursor.h"
#include "osteon/core/error.h"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdint>
#include <initializer_list>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

namespace osteon::detail {
namespace {

constexpr std::string_view kSeparators = " \t\r,;";

std::string lower(std::string_view text) {
  std::string out(text);
  for (char& c : out) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return out;
}

// What a column holds.
enum class Role { X, Y, Z, Nx, Ny, Nz, Red, Green, Blue, Scalar };

std::optional<Role> role_of(const std::string& name) {
  const std::string key = lower(name);
  if (key == "x") return Role::X;
  if (key == "y") return Role::Y;
  if (key == "z") return Role::Z;
  if (key == "nx" || key == "normal_x" || key == "normalx" || key == "n_x") return Role::Nx;
  if (key == "ny" || key == "normal_y" || key == "normaly" || key == "n_y") return Role::Ny;
  if (key == "nz" || key == "normal_z" || key == "normalz" || key == "n_z") return Role::Nz;
  if (key == "r" || key == "red") return Role::Red;
  if (key == "g" || key == "green") return Role::Green;
  if (key == "b" || key == "blue") return Role::Blue;
  return std::nullopt;
}

struct Column {
  std::string name;
  Role role = Role::Scalar;
};

bool is_number(std::string_view token) {
  double value = 0;
  return parse_double(token, value);
}

// Splits a line (or a comment's text) into separator-delimited tokens.
std::vector<std::string> split_names(std::string_view text) {
  std::vector<std::string> out;
  std::size_t pos = 0;
  while (pos < text.size()) {
    const std::size_t start = text.find_first_not_of(kSeparators, pos);
    if (start == std::string_view::npos) break;
    std::size_t end = text.find_first_of(kSeparators, start);
    if (end == std::string_view::npos) end = text.size();
    out.emplace_back(text.substr(start, end - start));
    pos = end;
  }
  return out;
}

// "1,5 2,5 3,5" or "1,5;2,5;3,5" (European exports): every field between blanks or semicolons
// holds exactly one comma with digits on both sides. Read with ',' as a separator, such a line
// would silently become twice as many columns.
bool uses_decimal_commas(std::string_view line) {
  std::size_t n_fields = 0;
  std::size_t pos = 0;
  while (pos < line.size()) {
    const std::size_t start = line.find_first_not_of(" \t\r;", pos);
    if (start == std::string_view::npos) break;
    std::size_t end = line.find_first_of(" \t\r;", start);
    if (end == std::string_view::npos) end = line.size();
    const std::string_view field = line.substr(start, end - start);
    const std::size_t comma = field.find(',');
    if (comma == std::string_view::npos || comma == 0 || comma + 1 == field.size() ||
        field.find(',', comma + 1) != std::string_view::npos ||
        !std::isdigit(static_cast<unsigned char>(field[comma - 1])) ||
        !std::isdigit(static_cast<unsigned char>(field[comma + 1]))) {
      return false;
    }
    ++n_fields;
    pos = end;
  }
  return n_fields >= 2;
}

bool names_xyz(const std::vector<std::string>& names) {
  bool x = false, y = false, z = false;
  for (const std::string& name : names) {
    const std::optional<Role> role = role_of(name);
    x |= role == Role::X;
    y |= role == Role::Y;
    z |= role == Role::Z;
  }
  return x && y && z;
}

bool all_names(const std::vector<std::string>& names) {
  return !names.empty() && std::none_of(names.begin(), names.end(), is_number);
}

class XyzReader {
 public:
  XyzReader(std::string_view bytes, const std::string& path) : bytes_(bytes), path_(path), cur_(bytes, path) {
    cur_.set_separators(kSeparators);
  }

  GeometryData read() {
    while (!cur_.at_end()) {
      line();
      cur_.next_line();
    }
    if (n_columns_ == 0) {
      throw FileError(path_, "", "no data lines: the file holds no points (only blanks, comments or a header)");
    }
    return finish();
  }

 private:
  void line() {
    if (cur_.at_line_end()) return;
    const std::string_view rest = bytes_.substr(cur_.offset(), 2);
    if (rest.substr(0, 1) == "#" || rest == "//") {
      comment(cur_.rest_of_line());
      return;
    }
    const std::size_t start = cur_.offset();
    tokens_.clear();
    for (std::string_view token = cur_.token(); !token.empty(); token = cur_.token()) tokens_.push_back(token);
    const std::string_view raw = bytes_.substr(start, cur_.offset() - start);
    // PTS files (Leica) open each scan with its point count on a line of its own. After the
    // data has started, a lone integer is a count only where the previous scan is complete:
    // otherwise it is a damaged line and must fail as one.
    std::int64_t count = 0;
    if (tokens_.size() == 1 && parse_int(tokens_[0], count) && count >= 0 &&
        (n_columns_ == 0 || (n_pts_counts_ > 0 && n_points_ - points_before_count_ == last_count_))) {
      pts_count_ += count;
      ++n_pts_counts_;
      last_count_ = count;
      points_before_count_ = n_points_;
      return;
    }
    if (n_columns_ == 0) {
      if (!std::all_of(tokens_.begin(), tokens_.end(), is_number)) {
        header_line();
        return;
      }
      if (uses_decimal_commas(raw)) {
        cur_.fail("the numbers use decimal commas (e.g. '" + quote_for_message(raw.substr(0, raw.find_first_of(" \t;"))) +
                  "'), which cannot be told from comma separators: use '.' as the decimal separator");
      }
      first_data_line(static_cast<int>(tokens_.size()));
    }
    data_line();
  }

  void comment(std::string_view text) {
    if (n_columns_ > 0) return;
    text.remove_prefix(text.substr(0, 2) == "//" ? 2 : 1);
    const std::size_t first = text.find_first_not_of(" \t");
    const std::string_view trimmed = first == std::string_view::npos ? std::string_view() : text.substr(first);
    data_.info.comments.emplace_back(trimmed);
    comment_names_ = split_names(trimmed);
  }

  void header_line() {
    if (!header_.empty()) {
      cur_.fail("expected numbers, found '" + quote_for_message(first_non_number()) +
                "' (the header was line " + std::to_string(header_line_) + ")");
    }
    std::vector<std::string> names(tokens_.begin(), tokens_.end());
    if (!all_names(names) || !names_xyz(names)) {
      cur_.fail("expected numbers or a header line naming the x, y and z columns, found '" +
                quote_for_message(first_non_number()) + "'");
    }
    header_ = std::move(names);
    header_line_ = cur_.line();
  }

  std::string_view first_non_number() const {
    for (std::string_view token : tokens_) {
      if (!is_number(token)) return token;
    }
    return {};
  }

  void first_data_line(int n) {
    first_data_line_ = cur_.line();
    if (!header_.empty()) {
      if (static_cast<int>(header_.size()) != n) {
        cur_.fail(std::to_string(n) + " columns, but the header (line " + std::to_string(header_line_) +
                  ") names " + std::to_string(header_.size()));
      }
      set_columns_from_names(header_);
    } else if (all_names(comment_names_) && names_xyz(comment_names_) &&
               static_cast<int>(comment_names_.size()) == n) {
      set_columns_from_names(comment_names_);
    } else {
      if (n < 3) cur_.fail("a point needs at least 3 columns (x y z), found " + std::to_string(n));
    }
    n_columns_ = n;
  }

  void set_columns_from_names(const std::vector<std::string>& names) {
    for (std::size_t i = 0; i < names.size(); ++i) {
      for (std::size_t j = 0; j < i; ++j) {
        if (lower(names[i]) == lower(names[j])) {
          cur_.fail("the header names the column '" + names[i] + "' twice");
        }
      }
    }
    for (const std::string& name : names) {
      std::string clean = name;
      if (clean.substr(0, 2) == "//") clean.erase(0, 2);
      columns_.push_back({clean, role_of(clean).value_or(Role::Scalar)});
    }
    // Normals and colours need all three of their columns; a lone "r" is just a scalar.
    demote_incomplete({Role::Nx, Role::Ny, Role::Nz});
    demote_incomplete({Role::Red, Role::Green, Role::Blue});
  }

  void demote_incomplete(std::initializer_list<Role> group) {
    int found = 0;
    for (Role role : group) {
      found += std::any_of(columns_.begin(), columns_.end(), [role](const Column& c) { return c.role == role; });
    }
    if (found == 3) return;
    for (Column& column : columns_) {
      if (std::find(group.begin(), group.end(), column.role) != group.end()) column.role = Role::Scalar;
    }
  }

  void data_line() {
    if (static_cast<int>(tokens_.size()) != n_columns_) {
      cur_.fail(std::to_string(tokens_.size()) + " columns, but the first data line (line " +
                std::to_string(first_data_line_) + ") has " + std::to_string(n_columns_) +
                ": every line must have the same number of columns");
    }
    for (std::size_t k = 0; k < tokens_.size(); ++k) {
      double value = 0;
      if (!parse_double(tokens_[k], value)) {
        cur_.fail("column " + std::to_string(k + 1) + ": expected a number, found '" +
                  quote_for_message(tokens_[k]) + "'");
      }
      values_.push_back(value);
    }
    // x y z are the first three columns unless a header says otherwise; checked in finish()
    // for headers, here for the common case so that the error names the line.
    if (columns_.empty()) {
      const std::size_t base = values_.size() - tokens_.size();
      for (std::size_t k = 0; k < 3; ++k) {
        if (!std::isfinite(values_[base + k])) cur_.fail("x, y or z is NaN or infinite");
      }
    } else {
      const std::size_t base = values_.size() - tokens_.size();
      for (std::size_t k = 0; k < columns_.size(); ++k) {
        const Role role = columns_[k].role;
        if (role != Role::Scalar && !std::isfinite(values_[base + k])) {
          cur_.fail("'" + columns_[k].name + "' is NaN or infinite");
        }
      }
    }
    ++n_points_;
  }

  double value(std::int64_t row, std::size_t column) const {
    return values_[static_cast<std::size_t>(row) * static_cast<std::size_t>(n_columns_) + column];
  }

  bool unit_length(std::size_t first) const {
    for (std::int64_t i = 0; i < n_points_; ++i) {
      const double a = value(i, first), b = value(i, first + 1), c = value(i, first + 2);
      if (std::abs(std::sqrt(a * a + b * b + c * c) - 1.0) > 1e-2) return false;
    }
    return true;
  }

  bool colour_like(std::size_t first) const {
    for (std::int64_t i = 0; i < n_points_; ++i) {
      for (std::size_t k = first; k < first + 3; ++k) {
        const double v = value(i, k);
        if (!(v >= 0 && v <= 255 && v == std::floor(v))) return false;
      }
    }
    return true;
  }

  void guess_columns() {
    const int n = n_columns_;
    columns_ = {{"x", Role::X}, {"y", Role::Y}, {"z", Role::Z}};
    const auto add = [this](std::string name, Role role) { columns_.push_back({std::move(name), role}); };
    const auto numbered = [this, &add](int from) {
      for (int k = from; k <= n_columns_; ++k) add("column_" + std::to_string(k), Role::Scalar);
    };
    std::string guess;
    if (n == 4) {
      add("intensity", Role::Scalar);
      guess = "x y z intensity";
    } else if (n == 7) {
      add("intensity", Role::Scalar);
      add("red", Role::Red);
      add("green", Role::Green);
      add("blue", Role::Blue);
      guess = "x y z intensity r g b (PTS)";
    } else if (n == 6) {
      // Six columns are x y z nx ny nz by convention, but x y z r g b exports are common: integer
      // values in 0..255 that are not unit vectors can only be colours.
      if (!unit_length(3) && colour_like(3)) {
        add("red", Role::Red);
        add("green", Role::Green);
        add("blue", Role::Blue);
        guess = "x y z r g b (columns 4-6 are integers in 0..255, not unit normals)";
      } else {
        add("nx", Role::Nx);
        add("ny", Role::Ny);
        add("nz", Role::Nz);
      }
    } else if (n >= 8 && unit_length(3)) {
      add("nx", Role::Nx);
      add("ny", Role::Ny);
      add("nz", Role::Nz);
      numbered(7);
      guess = "x y z nx ny nz (unit vectors in columns 4-6) then column_7...";
    } else {
      numbered(4);
      if (n > 3) guess = "x y z then column_4...";
    }
    if (!guess.empty()) {
      data_.diagnostics.push_back({"xyz.columns_guessed", "no header naming the columns: " +
                                                              std::to_string(n) + " columns read as " + guess});
    }
  }

  GeometryData finish() {
    if (columns_.empty()) guess_columns();
    const std::int64_t n = n_points_;
    TriMesh& mesh = data_.mesh;
    std::size_t col[9] = {};
    bool has[9] = {};
    for (std::size_t k = 0; k < columns_.size(); ++k) {
      if (columns_[k].role == Role::Scalar) continue;
      const auto r = static_cast<std::size_t>(columns_[k].role);
      col[r] = k;
      has[r] = true;
    }
    mesh.V.resize(n, 3);
    for (std::int64_t i = 0; i < n; ++i) {
      for (std::size_t k = 0; k < 3; ++k) mesh.V(i, static_cast<Eigen::Index>(k)) = value(i, col[k]);
    }
    if (has[static_cast<std::size_t>(Role::Nx)]) {
      mesh.N.resize(n, 3);
      for (std::int64_t i = 0; i < n; ++i) {
        Eigen::Vector3d v(value(i, col[3]), value(i, col[4]), value(i, col[5]));
        if (!v.allFinite()) {
          throw FileError(path_, "", "the normal of point " + std::to_string(i + 1) +
                                         " (the data line of that number) is NaN or infinite");
        }
        normalise_unless_unit(v.data());
        mesh.N.row(i) = v.transpose();
      }
    }
    if (has[static_cast<std::size_t>(Role::Red)]) {
      double max_value = 0;
      for (std::int64_t i = 0; i < n; ++i) {
        for (std::size_t k = 6; k < 9; ++k) max_value = std::max(max_value, value(i, col[k]));
      }
      // 0..255 integers are the norm; all values within 0..1 means floats.
      const double scale = max_value > 1.0 ? 1.0 : 255.0;
      mesh.C.resize(n, 3);
      for (std::int64_t i = 0; i < n; ++i) {
        for (std::size_t k = 6; k < 9; ++k) {
          const double c = std::clamp(std::round(value(i, col[k]) * scale), 0.0, 255.0);
          mesh.C(i, static_cast<Eigen::Index>(k - 6)) = static_cast<std::uint8_t>(c);
        }
      }
    }
    for (std::size_t k = 0; k < columns_.size(); ++k) {
      if (columns_[k].role != Role::Scalar) continue;
      ScalarField field{columns_[k].name, Eigen::VectorXd(n)};
      for (std::int64_t i = 0; i < n; ++i) field.values[i] = value(i, k);
      mesh.scalars.push_back(std::move(field));
    }
    if (n_pts_counts_ > 0 && pts_count_ != n) {
      data_.diagnostics.push_back({"xyz.pts_count_mismatch", "the PTS count line(s) announce " +
                                                                 std::to_string(pts_count_) + " points, the file holds " +
                                                                 std::to_string(n)});
    }
    data_.info.format = FileFormat::Xyz;
    data_.info.encoding = Encoding::Ascii;
    ElementInfo vertex{"vertex", n, {}};
    for (const Column& column : columns_) vertex.properties.push_back({column.name, "ascii", ""});
    data_.info.elements.push_back(std::move(vertex));
    return std::move(data_);
  }

  std::string_view bytes_;
  const std::string& path_;
  TextCursor cur_;
  GeometryData data_;
  std::vector<std::string_view> tokens_;
  std::vector<std::string> header_;        // a non-comment header line
  std::vector<std::string> comment_names_;  // tokens of the last comment before the data
  std::int64_t header_line_ = 0, first_data_line_ = 0;
  int n_columns_ = 0;
  std::vector<Column> columns_;  // empty until known: filled by a header, or guessed in finish()
  std::vector<double> values_;   // row-major, n_columns_ per point
  std::int64_t n_points_ = 0;
  std::int64_t pts_count_ = 0, n_pts_counts_ = 0, last_count_ = 0, points_before_count_ = 0;
};

}  // namespace

GeometryData read_xyz(std::string_view bytes, const std::string& path) { return XyzReader(bytes, path).read(); }

std::string write_xyz(const MeshView& mesh, const std::vector<std::string>& comments) {
  std::string out;
  out.reserve(static_cast<std::size_t>(mesh.n_vertices()) * (mesh.has_normals() ? 120 : 60) + 64);
  for (const std::string& comment : comments) {
    out += "# ";
    for (char c : comment) {
      out += c;
      if (c == '\n') out += "# ";
    }
    out += '\n';
  }
  // The last comment before the data names the columns: this reader (and CloudCompare's
  // "//" variant) maps columns by it.
  out += mesh.has_normals() ? "# x y z nx ny nz\n" : "# x y z\n";
  for (Eigen::Index i = 0; i < mesh.n_vertices(); ++i) {
    append_row(out, mesh.V, i, false);
    if (mesh.has_normals()) append_row(out, mesh.N, i, true);
    out += '\n';
  }
  return out;
}

}  // namespace osteon::detail
