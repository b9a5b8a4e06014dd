// PCD (Point Cloud Library) files, read and written through PCL. PCL itself is only in the
// module osteon_core_pcd (pcd_module.cpp), loaded on first use (osteon/core/lazy_module.h):
// this file checks, converts and calls it through the table of detail/pcd_module.h.
//
// PCL trusts the header: pcl::PCDReader allocates POINTS × record bytes before looking at the
// data, memcpy's binary bodies without always checking their size, throws std::out_of_range on
// a DATA line without a kind, and keeps interpreting lines after DATA as header lines. So the
// header is parsed and checked here first, with the same rules PCL applies, and a file reaches
// PCL only when every count it declares is backed by bytes that are there.
#include "detail/file_bytes.h"
#include "detail/formats.h"
#include "detail/pcd_module.h"
#include "detail/text_cursor.h"
#include "osteon/core/error.h"
#include "osteon/core/lazy_module.h"

#include <algorithm>
#include <array>
#include <cctype>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <string>
#include <string_view>
#include <vector>

namespace osteon::detail {
namespace {

constexpr std::size_t kMaxHeaderBytes = 1 << 20;           // a header is a few hundred bytes
constexpr std::uint64_t kMaxRecordBytes = 1 << 24;         // PCL keeps point_step in 32 bits
constexpr std::uint64_t kMaxFieldCount = 1 << 20;          // e.g. FPFH is 33, SHOT 352
constexpr std::uint64_t kLzfMaxExpansion = 100;            // LZF expands at most ~88x (264 bytes / 3)

#ifndef OSTEON_CORE_PCD_MODULE
#define OSTEON_CORE_PCD_MODULE ""
#endif

// The PCL module, loaded on the first PCD read or write (DependencyError when it cannot be).
const PcdModuleApi& pcd_module() {
  static const LazyModule module("osteon_core_pcd.so", OSTEON_CORE_PCD_MODULE, "osteon_core_pcd_api",
                                 "reading and writing PCD files");
  return module.table<PcdModuleApi>(kPcdModuleAbi);
}

struct Field {
  std::string name;
  int size = 4;
  char type = 'F';
  std::uint64_t count = 1;
};

enum class DataKind { Ascii, Binary, BinaryCompressed };

struct Header {
  std::vector<Field> fields;
  bool has_fields = false, has_size = false, has_type = false, has_count = false;
  bool has_width = false, has_height = false, has_points = false, has_data = false, has_viewpoint = false;
  std::uint64_t width = 0, height = 1, points = 0;
  std::array<double, 7> viewpoint{0, 0, 0, 1, 0, 0, 0};
  DataKind kind = DataKind::Ascii;
  std::uint64_t data_offset = 0;  // first byte after the DATA line
  std::int64_t data_line = 0;     // line number of the DATA line
  std::vector<std::string> comments;

  std::uint64_t record_bytes() const {
    std::uint64_t total = 0;
    for (const Field& f : fields) total += static_cast<std::uint64_t>(f.size) * f.count;
    return total;
  }
  std::uint64_t values_per_point() const {
    std::uint64_t total = 0;
    for (const Field& f : fields) total += f.count;
    return total;
  }
  const Field* find(std::string_view name) const {
    for (const Field& f : fields) {
      if (f.name == name) return &f;
    }
    return nullptr;
  }
};

std::vector<std::string_view> split(std::string_view line, std::string_view separators = " \t\r") {
  std::vector<std::string_view> out;
  std::size_t pos = 0;
  while (pos < line.size()) {
    const std::size_t start = line.find_first_not_of(separators, pos);
    if (start == std::string_view::npos) break;
    std::size_t end = line.find_first_of(separators, start);
    if (end == std::string_view::npos) end = line.size();
    out.push_back(line.substr(start, end - start));
    pos = end;
  }
  return out;
}

std::string type_name(const Field& f) {
  std::string base;
  switch (f.type) {
    case 'F': base = f.size == 4 ? "float32" : "float64"; break;
    case 'I': base = "int" + std::to_string(8 * f.size); break;
    default: base = "uint" + std::to_string(8 * f.size); break;
  }
  return f.count == 1 ? base : base + "[" + std::to_string(f.count) + "]";
}

class HeaderParser {
 public:
  HeaderParser(std::string_view head, std::uint64_t file_size, const std::string& path)
      : head_(head), file_size_(file_size), path_(path) {}

  Header parse() {
    std::size_t pos = 0;
    std::int64_t line_no = 0;
    while (pos < head_.size() && !header_.has_data) {
      ++line_no;
      std::size_t end = head_.find('\n', pos);
      if (end == std::string_view::npos) {
        if (head_.size() < file_size_) {
          fail(line_no, "header line longer than " + std::to_string(kMaxHeaderBytes) + " bytes");
        }
        end = head_.size();
      }
      const std::string_view line = head_.substr(pos, end - pos);
      pos = end + 1;
      line_ = line_no;
      if (line.empty()) continue;  // PCL skips empty lines, and only those
      const std::vector<std::string_view> tokens = split(line);
      if (tokens.empty()) {
        fail(line_no, "a header line holds only blanks (PCL stops reading the header there)");
      }
      if (tokens[0].front() == '#') {
        std::string_view text = line.substr(line.find('#') + 1);
        const std::size_t first = text.find_first_not_of(" \t");
        text = first == std::string_view::npos ? std::string_view() : text.substr(first);
        if (!text.empty() && text.back() == '\r') text.remove_suffix(1);
        header_.comments.emplace_back(text);
        continue;
      }
      keyword(tokens, std::min<std::uint64_t>(pos, file_size_));
    }
    check_complete();
    return header_;
  }

 private:
  [[noreturn]] void fail(std::int64_t line, const std::string& problem) const {
    throw FileError::at_line(path_, line, problem);
  }
  [[noreturn]] void fail(const std::string& problem) const { fail(line_, problem); }

  std::uint64_t unsigned_value(std::string_view token, std::string_view what, std::uint64_t max_value) {
    std::int64_t value = 0;
    if (!parse_int(token, value)) {
      fail("expected " + std::string(what) + " (an integer), found '" + quote_for_message(token) + "'");
    }
    if (value < 0 || static_cast<std::uint64_t>(value) > max_value) {
      fail(std::string(what) + " " + std::to_string(value) + " is out of range [0, " + std::to_string(max_value) +
           "]");
    }
    return static_cast<std::uint64_t>(value);
  }

  void require_per_field(const std::vector<std::string_view>& tokens, std::string_view keyword) {
    if (!header_.has_fields) fail(std::string(keyword) + " comes before FIELDS");
    if (tokens.size() - 1 != header_.fields.size()) {
      fail(std::string(keyword) + " lists " + std::to_string(tokens.size() - 1) + " values for " +
           std::to_string(header_.fields.size()) + " FIELDS");
    }
  }

  void once(bool& seen, std::string_view keyword) {
    if (seen) fail(std::string(keyword) + " is given twice");
    seen = true;
  }

  void keyword(const std::vector<std::string_view>& tokens, std::uint64_t next_offset) {
    const std::string_view key = tokens[0];
    constexpr std::uint64_t u32 = std::numeric_limits<std::uint32_t>::max();
    if (key == "VERSION") return;
    if (key == "FIELDS" || key == "COLUMNS") {
      once(header_.has_fields, "FIELDS");
      if (tokens.size() < 2) fail("FIELDS names no field");
      for (std::size_t i = 1; i < tokens.size(); ++i) {
        Field field;
        field.name = std::string(tokens[i]);
        if (field.name != "_" && header_.find(field.name)) fail("FIELDS names '" + field.name + "' twice");
        header_.fields.push_back(std::move(field));
      }
    } else if (key == "SIZE") {
      once(header_.has_size, "SIZE");
      require_per_field(tokens, "SIZE");
      for (std::size_t i = 1; i < tokens.size(); ++i) {
        const std::uint64_t size = unsigned_value(tokens[i], "a field size", 8);
        if (size != 1 && size != 2 && size != 4 && size != 8) {
          fail("field '" + header_.fields[i - 1].name + "' has SIZE " + std::to_string(size) + " (1, 2, 4 or 8 expected)");
        }
        header_.fields[i - 1].size = static_cast<int>(size);
      }
    } else if (key == "TYPE") {
      once(header_.has_type, "TYPE");
      if (!header_.has_size) fail("TYPE comes before SIZE (PCL needs the sizes first)");
      require_per_field(tokens, "TYPE");
      for (std::size_t i = 1; i < tokens.size(); ++i) {
        Field& field = header_.fields[i - 1];
        const char type = tokens[i].size() == 1 ? static_cast<char>(std::toupper(tokens[i][0])) : '?';
        const bool valid = (type == 'F' && (field.size == 4 || field.size == 8)) || type == 'I' || type == 'U';
        if (!valid) {
          fail("field '" + field.name + "' has TYPE '" + quote_for_message(tokens[i]) + "' with SIZE " +
               std::to_string(field.size) + " (expected I or U with 1, 2, 4, 8, or F with 4 or 8)");
        }
        field.type = type;
      }
    } else if (key == "COUNT") {
      once(header_.has_count, "COUNT");
      if (!header_.has_type) fail("COUNT comes before SIZE and TYPE (PCL needs them first)");
      require_per_field(tokens, "COUNT");
      for (std::size_t i = 1; i < tokens.size(); ++i) {
        const std::uint64_t count = unsigned_value(tokens[i], "a field count", kMaxFieldCount);
        if (count == 0) fail("field '" + header_.fields[i - 1].name + "' has COUNT 0");
        header_.fields[i - 1].count = count;
      }
    } else if (key == "WIDTH" || key == "HEIGHT" || key == "POINTS") {
      if (tokens.size() != 2) fail(std::string(key) + " needs exactly one value");
      if (key == "WIDTH") {
        once(header_.has_width, "WIDTH");
        header_.width = unsigned_value(tokens[1], "WIDTH", u32);
      } else if (key == "HEIGHT") {
        once(header_.has_height, "HEIGHT");
        header_.height = unsigned_value(tokens[1], "HEIGHT", u32);
      } else {
        once(header_.has_points, "POINTS");
        if (!header_.has_size) fail("POINTS comes before SIZE (PCL needs the record size first)");
        header_.points = unsigned_value(tokens[1], "POINTS", u32);
      }
    } else if (key == "VIEWPOINT") {
      once(header_.has_viewpoint, "VIEWPOINT");
      if (tokens.size() != 8) fail("VIEWPOINT needs 7 values (tx ty tz qw qx qy qz)");
      for (std::size_t i = 1; i < 8; ++i) {
        if (!parse_double(tokens[i], header_.viewpoint[i - 1]) || !std::isfinite(header_.viewpoint[i - 1])) {
          fail("VIEWPOINT value '" + quote_for_message(tokens[i]) + "' is not a finite number");
        }
      }
    } else if (key == "DATA") {
      if (tokens.size() != 2) fail("DATA needs one of ascii, binary, binary_compressed");
      if (tokens[1] == "ascii") {
        header_.kind = DataKind::Ascii;
      } else if (tokens[1] == "binary") {
        header_.kind = DataKind::Binary;
      } else if (tokens[1] == "binary_compressed") {
        header_.kind = DataKind::BinaryCompressed;
      } else {
        fail("unknown DATA kind '" + quote_for_message(tokens[1]) + "' (ascii, binary or binary_compressed)");
      }
      header_.has_data = true;
      header_.data_offset = next_offset;
      header_.data_line = line_;
    } else {
      fail("unknown PCD header line '" + quote_for_message(key) +
           "' (expected VERSION, FIELDS, SIZE, TYPE, COUNT, WIDTH, HEIGHT, VIEWPOINT, POINTS or DATA)");
    }
  }

  void check_complete() {
    const auto missing = [this](bool present, const char* keyword) {
      if (!present) throw FileError(path_, "", std::string("the header has no ") + keyword + " line");
    };
    missing(header_.has_fields, "FIELDS");
    missing(header_.has_size, "SIZE");
    missing(header_.has_type, "TYPE");
    missing(header_.has_width, "WIDTH");
    missing(header_.has_points, "POINTS");
    missing(header_.has_data, "DATA");
    if (header_.width * header_.height != header_.points) {
      fail(header_.data_line, "WIDTH × HEIGHT (" + std::to_string(header_.width) + " × " +
                                  std::to_string(header_.height) + ") differs from POINTS (" +
                                  std::to_string(header_.points) + ")");
    }
    for (const char* axis : {"x", "y", "z"}) {
      const Field* field = header_.find(axis);
      if (!field || field->count != 1) {
        std::string names;
        for (const Field& f : header_.fields) names += (names.empty() ? "" : " ") + f.name;
        throw FileError(path_, "", "FIELDS has no single-valued '" + std::string(axis) +
                                       "' coordinate (found: " + names + ")");
      }
    }
    if (header_.record_bytes() > kMaxRecordBytes) {
      fail(header_.data_line, "a point record of " + std::to_string(header_.record_bytes()) +
                                  " bytes is more than PCL can hold");
    }
  }

  std::string_view head_;
  std::uint64_t file_size_;
  const std::string& path_;
  Header header_;
  std::int64_t line_ = 0;
};

std::string read_head(const std::string& path, std::uint64_t file_size) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw FileError(path, "", "cannot open for reading");
  std::string head(static_cast<std::size_t>(std::min<std::uint64_t>(file_size, kMaxHeaderBytes)), '\0');
  in.read(head.data(), static_cast<std::streamsize>(head.size()));
  head.resize(static_cast<std::size_t>(in.gcount()));
  return head;
}

std::uint32_t load_u32(std::string_view bytes, std::size_t at) {
  const auto* u = reinterpret_cast<const unsigned char*>(bytes.data() + at);
  return std::uint32_t{u[0]} | (std::uint32_t{u[1]} << 8) | (std::uint32_t{u[2]} << 16) | (std::uint32_t{u[3]} << 24);
}

// PCL keeps reading lines after DATA as header lines until one is not a keyword, a comment or
// empty (its loop only ends there). In a binary body such a line would make PCL re-size or
// re-declare the cloud from data bytes, so refuse it.
void check_body_start(std::string_view head, const Header& header, const std::string& path) {
  constexpr std::array<std::string_view, 10> kKeywords = {"FIELDS", "COLUMNS", "SIZE", "TYPE", "COUNT",
                                                          "WIDTH", "HEIGHT", "VIEWPOINT", "POINTS", "DATA"};
  std::size_t pos = static_cast<std::size_t>(header.data_offset);
  while (pos < head.size()) {
    std::size_t end = head.find('\n', pos);
    if (end == std::string_view::npos) end = head.size();
    const std::string_view line = head.substr(pos, end - pos);
    const std::size_t start = line.find_first_not_of(" \t\r\v\f");
    if (line.empty()) {
      pos = end + 1;
      continue;
    }
    const std::string_view word = start == std::string_view::npos ? std::string_view() : line.substr(start);
    if (word.substr(0, 1) == "#" || word.substr(0, 7) == "VERSION") {
      pos = end + 1;
      continue;
    }
    for (std::string_view keyword : kKeywords) {
      if (word.substr(0, keyword.size()) == keyword) {
        throw FileError::at_byte(path, static_cast<std::int64_t>(pos),
                                 "the data after the DATA line begins with '" + std::string(keyword) +
                                     "', which PCL would read as another header line");
      }
    }
    return;
  }
}

void check_binary_body(const std::string& path, std::string_view head, const Header& header, std::uint64_t file_size) {
  const std::uint64_t record = header.record_bytes();
  const std::uint64_t available = file_size - std::min(file_size, header.data_offset);
  const auto at = static_cast<std::int64_t>(header.data_offset);
  if (header.kind == DataKind::Binary) {
    if (header.points > available / std::max<std::uint64_t>(record, 1)) {
      throw FileError::at_byte(path, at, "POINTS " + std::to_string(header.points) + " × " + std::to_string(record) +
                                             "-byte records need " + std::to_string(header.points * record) +
                                             " bytes of binary data, but only " + std::to_string(available) +
                                             " bytes follow the header");
    }
    return;
  }
  if (available < 8 || head.size() < header.data_offset + 8) {
    throw FileError::at_byte(path, at, "binary_compressed data needs an 8-byte size prefix, but only " +
                                           std::to_string(available) + " bytes follow the header");
  }
  const std::uint64_t compressed = load_u32(head, static_cast<std::size_t>(header.data_offset));
  const std::uint64_t uncompressed = load_u32(head, static_cast<std::size_t>(header.data_offset + 4));
  if (compressed > available - 8) {
    throw FileError::at_byte(path, at, "the compressed block claims " + std::to_string(compressed) +
                                           " bytes, but only " + std::to_string(available - 8) + " follow");
  }
  if (uncompressed != header.points * record) {
    throw FileError::at_byte(path, at + 4, "the uncompressed size " + std::to_string(uncompressed) +
                                               " differs from POINTS × record size (" +
                                               std::to_string(header.points * record) + ")");
  }
  if (uncompressed > kLzfMaxExpansion * compressed + 1024) {
    throw FileError::at_byte(path, at, "a compressed block of " + std::to_string(compressed) +
                                           " bytes cannot expand to " + std::to_string(uncompressed) + " bytes");
  }
}

// PCL's ascii reader warns about and skips a line with the wrong number of values, and reads a
// bad number as 0: check every line, so that a damaged file is an error naming the line.
void check_ascii_body(const std::string& path, std::string_view bytes, const Header& header,
                      Diagnostics& diagnostics) {
  const std::uint64_t per_point = header.values_per_point();
  const std::uint64_t available = bytes.size() - std::min<std::uint64_t>(bytes.size(), header.data_offset);
  // Each value needs at least one character and one separator.
  if (header.points > (available + 1) / (2 * per_point)) {
    throw FileError::at_line(path, header.data_line,
                             "POINTS " + std::to_string(header.points) + " with " + std::to_string(per_point) +
                                 " values each need at least " + std::to_string(2 * per_point * header.points - 1) +
                                 " bytes, but only " + std::to_string(available) + " follow the header");
  }
  std::vector<const Field*> field_of_value;
  for (const Field& f : header.fields) {
    for (std::uint64_t c = 0; c < f.count; ++c) field_of_value.push_back(&f);
  }
  std::size_t pos = static_cast<std::size_t>(header.data_offset);
  std::int64_t line_no = header.data_line;
  std::uint64_t n_lines = 0;
  std::vector<std::string_view> tokens;
  while (pos < bytes.size()) {
    ++line_no;
    std::size_t end = bytes.find('\n', pos);
    if (end == std::string_view::npos) end = bytes.size();
    const std::string_view line = bytes.substr(pos, end - pos);
    pos = end + 1;
    if (line.empty()) continue;
    if (n_lines == header.points) {
      diagnostics.push_back({"pcd.extra_lines_ignored",
                             "lines after the " + std::to_string(header.points) + " declared points (from line " +
                                 std::to_string(line_no) + ") are ignored, as PCL does"});
      break;
    }
    tokens = split(line);
    if (tokens.size() != per_point) {
      throw FileError::at_line(path, line_no, std::to_string(tokens.size()) + " values, but FIELDS and COUNT declare " +
                                                  std::to_string(per_point) + " per point");
    }
    for (std::size_t k = 0; k < tokens.size(); ++k) {
      const Field& field = *field_of_value[k];
      bool ok = false;
      if (field.type == 'F') {
        double value = 0;
        ok = parse_double(tokens[k], value);
      } else {
        std::int64_t value = 0;
        ok = parse_int(tokens[k], value);
        if (ok && field.type == 'U') ok = value >= 0;
      }
      if (!ok) {
        throw FileError::at_line(path, line_no, "field '" + field.name + "': expected " +
                                                    (field.type == 'F' ? "a number" : "an integer") + ", found '" +
                                                    quote_for_message(tokens[k]) + "'");
      }
    }
    ++n_lines;
  }
  if (n_lines < header.points) {
    throw FileError::at_line(path, line_no, "the file ends after " + std::to_string(n_lines) + " of " +
                                                std::to_string(header.points) + " points (truncated?)");
  }
}

double load_value(const std::uint8_t* p, std::uint8_t datatype) {
  const auto get = [p](auto tag) {
    decltype(tag) value{};
    std::memcpy(&value, p, sizeof value);
    return static_cast<double>(value);
  };
  switch (datatype) {
    case kPcdInt8: return get(std::int8_t{});
    case kPcdUint8: return get(std::uint8_t{});
    case kPcdInt16: return get(std::int16_t{});
    case kPcdUint16: return get(std::uint16_t{});
    case kPcdInt32: return get(std::int32_t{});
    case kPcdUint32: return get(std::uint32_t{});
    case kPcdInt64: return get(std::int64_t{});
    case kPcdUint64: return get(std::uint64_t{});
    case kPcdFloat32: return get(float{});
    case kPcdFloat64: return get(double{});
    default: return std::numeric_limits<double>::quiet_NaN();
  }
}

const PcdField* find_field(const PcdCloud& cloud, std::string_view name) {
  for (const PcdField& f : cloud.fields) {
    if (f.name == name && f.count == 1) return &f;
  }
  return nullptr;
}

GeometryData convert(const PcdCloud& cloud, const Header& header, const std::string& path) {
  const std::uint64_t n = std::uint64_t{cloud.width} * cloud.height;
  if (n != header.points || cloud.data.size() < n * cloud.point_step) {
    throw FileError(path, "", "PCL returned " + std::to_string(n) + " points in " + std::to_string(cloud.data.size()) +
                                  " bytes, but the header declares " + std::to_string(header.points));
  }
  GeometryData data;
  const auto at = [&cloud](std::uint64_t i, const PcdField& f) {
    return load_value(cloud.data.data() + i * cloud.point_step + f.offset, f.datatype);
  };
  const PcdField* xyz[3] = {find_field(cloud, "x"), find_field(cloud, "y"), find_field(cloud, "z")};
  if (!xyz[0] || !xyz[1] || !xyz[2]) throw FileError(path, "", "PCL returned no x, y, z fields");

  // Organised clouds mark missing measurements with NaN points (is_dense false): drop them.
  std::vector<std::uint64_t> kept;
  kept.reserve(n);
  for (std::uint64_t i = 0; i < n; ++i) {
    if (std::isfinite(at(i, *xyz[0])) && std::isfinite(at(i, *xyz[1])) && std::isfinite(at(i, *xyz[2]))) {
      kept.push_back(i);
    }
  }
  const auto n_kept = static_cast<Eigen::Index>(kept.size());
  TriMesh& mesh = data.mesh;
  mesh.V.resize(n_kept, 3);
  for (Eigen::Index r = 0; r < n_kept; ++r) {
    for (int k = 0; k < 3; ++k) mesh.V(r, k) = at(kept[static_cast<std::size_t>(r)], *xyz[k]);
  }
  std::vector<std::string> used = {"x", "y", "z"};

  const PcdField* nrm[3] = {find_field(cloud, "normal_x"), find_field(cloud, "normal_y"),
                                      find_field(cloud, "normal_z")};
  if (nrm[0] && nrm[1] && nrm[2]) {
    used.insert(used.end(), {"normal_x", "normal_y", "normal_z"});
    Points3 N(n_kept, 3);
    Eigen::Index n_bad = 0;
    for (Eigen::Index r = 0; r < n_kept; ++r) {
      for (int k = 0; k < 3; ++k) N(r, k) = at(kept[static_cast<std::size_t>(r)], *nrm[k]);
      if (!N.row(r).allFinite()) ++n_bad;
    }
    if (n_bad == 0) {
      mesh.N = std::move(N);
    } else {
      data.diagnostics.push_back({"pcd.normals_not_finite", std::to_string(n_bad) +
                                                                " points have NaN or infinite normals: normals dropped"});
    }
  }

  const PcdField* packed = find_field(cloud, "rgb");
  if (!packed) packed = find_field(cloud, "rgba");
  if (packed && (packed->datatype == kPcdFloat32 || packed->datatype == kPcdUint32)) {
    used.push_back(packed->name);
    mesh.C.resize(n_kept, 3);
    for (Eigen::Index r = 0; r < n_kept; ++r) {
      std::uint32_t bits = 0;
      std::memcpy(&bits, cloud.data.data() + kept[static_cast<std::size_t>(r)] * cloud.point_step + packed->offset, 4);
      // PCL packs colour as 0x00RRGGBB (0xAARRGGBB for rgba) in a float's or uint32's bits.
      mesh.C(r, 0) = static_cast<std::uint8_t>((bits >> 16) & 0xffu);
      mesh.C(r, 1) = static_cast<std::uint8_t>((bits >> 8) & 0xffu);
      mesh.C(r, 2) = static_cast<std::uint8_t>(bits & 0xffu);
    }
  }

  std::vector<std::string> skipped;
  for (const PcdField& f : cloud.fields) {
    if (f.name == "_" || std::find(used.begin(), used.end(), f.name) != used.end()) continue;
    if (f.count != 1) {
      skipped.push_back(f.name + "[" + std::to_string(f.count) + "]");
      continue;
    }
    ScalarField field{f.name, Eigen::VectorXd(n_kept)};
    for (Eigen::Index r = 0; r < n_kept; ++r) field.values[r] = at(kept[static_cast<std::size_t>(r)], f);
    mesh.scalars.push_back(std::move(field));
  }

  if (static_cast<std::uint64_t>(n_kept) < n) {
    data.diagnostics.push_back({"pcd.nan_points_dropped", std::to_string(n - kept.size()) + " of " +
                                                              std::to_string(n) +
                                                              " points have NaN or infinite coordinates "
                                                              "(no measurement) and are dropped"});
  }
  if (!skipped.empty()) {
    std::string names;
    for (const std::string& s : skipped) names += (names.empty() ? "" : ", ") + s;
    data.diagnostics.push_back({"pcd.multi_value_fields_skipped", "fields with several values per point are not "
                                                                  "read: " + names});
  }
  const std::array<double, 7> identity{0, 0, 0, 1, 0, 0, 0};
  if (header.viewpoint != identity) {
    data.diagnostics.push_back({"pcd.viewpoint_ignored", "the VIEWPOINT is not the identity; points are returned "
                                                         "as stored, in the sensor frame"});
  }
  return data;
}

}  // namespace

GeometryData read_pcd_file(const std::string& path) {
  std::error_code ec;
  const std::uint64_t file_size = std::filesystem::file_size(path, ec);
  if (ec) throw FileError(path, "", "cannot read the file size: " + ec.message());
  if (file_size == 0) throw FileError(path, "", "file is empty");
  const std::string head = read_head(path, file_size);
  const Header header = HeaderParser(head, file_size, path).parse();

  Diagnostics diagnostics;
  if (header.kind == DataKind::Ascii) {
    const FileBytes bytes = FileBytes::load(path);
    check_ascii_body(path, bytes.view(), header, diagnostics);
  } else {
    check_body_start(head, header, path);
    check_binary_body(path, head, header, file_size);
  }

  GeometryData data;
  if (header.points > 0) {
    PcdCloud cloud;
    std::string error;
    const int result = pcd_module().read(path.c_str(), &cloud, &error);
    if (result == kPcdThrew) throw FileError(path, "", "PCL could not read the file: " + error);
    if (result < 0) {
      throw FileError(path, "", "PCL could not read the file (pcl::PCDReader::read returned " +
                                    std::to_string(result) + ")");
    }
    data = convert(cloud, header, path);
  }
  data.diagnostics.insert(data.diagnostics.begin(), diagnostics.begin(), diagnostics.end());
  if (header.points == 0) data.diagnostics.push_back({"pcd.no_points", "the file declares POINTS 0"});
  if (header.kind == DataKind::BinaryCompressed) {
    data.diagnostics.push_back({"pcd.binary_compressed", "point data is LZF-compressed (DATA binary_compressed)"});
  }

  data.info.format = FileFormat::Pcd;
  data.info.encoding = header.kind == DataKind::Ascii ? Encoding::Ascii : Encoding::BinaryLittleEndian;
  data.info.comments = header.comments;
  ElementInfo point{"point", static_cast<std::int64_t>(header.points), {}};
  for (const Field& f : header.fields) point.properties.push_back({f.name, type_name(f), ""});
  data.info.elements.push_back(std::move(point));
  return data;
}

/// Coordinates and normals are written as float32 (the PointXYZ / PointNormal layout every PCL
/// tool expects), which rounds them to 24-bit mantissas; colours as PCL's packed "rgb" (uint32,
/// which PCL matches to PointXYZRGB and which survives ascii exactly); scalar fields as float64.
/// Faces are not representable and are dropped.
void write_pcd_file(const std::string& path, const MeshView& points, Encoding encoding) {
  if (encoding == Encoding::BinaryBigEndian) {
    throw InvalidInput("write_pcd: PCD binary data is little-endian; big endian was requested");
  }
  const auto n = static_cast<std::size_t>(points.n_vertices());
  if (n > std::numeric_limits<std::uint32_t>::max()) {
    throw InvalidInput("write_pcd: " + std::to_string(n) + " points exceed PCD's 32-bit WIDTH");
  }
  PcdCloud cloud;
  std::uint32_t offset = 0;
  const auto add_field = [&cloud, &offset](const std::string& name, std::uint8_t datatype, std::uint32_t size) {
    cloud.fields.push_back({name, offset, datatype, 1});
    offset += size;
  };
  for (const char* name : {"x", "y", "z"}) add_field(name, kPcdFloat32, 4);
  if (points.has_normals()) {
    for (const char* name : {"normal_x", "normal_y", "normal_z"}) add_field(name, kPcdFloat32, 4);
  }
  if (points.has_colors()) add_field("rgb", kPcdUint32, 4);
  for (const ScalarField& field : points.scalars) {
    std::string name = field.name;
    for (char& c : name) {
      if (c == ' ' || c == '\t' || c == '\n' || c == '\r') c = '_';  // a FIELDS name is one token
    }
    for (const PcdField& existing : cloud.fields) {
      if (existing.name == name) {
        throw InvalidInput("write_pcd: scalar field '" + field.name + "' collides with the PCD field '" + name + "'");
      }
    }
    if (name.empty()) throw InvalidInput("write_pcd: a scalar field has an empty name");
    add_field(name, kPcdFloat64, 8);
  }
  cloud.width = static_cast<std::uint32_t>(n);
  cloud.height = 1;
  cloud.is_dense = 1;
  cloud.is_bigendian = 0;
  cloud.point_step = offset;
  cloud.row_step = offset * cloud.width;
  cloud.data.resize(n * offset);
  for (std::size_t i = 0; i < n; ++i) {
    std::uint8_t* p = cloud.data.data() + i * offset;
    std::size_t f = 0;
    const auto put_float = [&](double value) {
      const auto v = static_cast<float>(value);
      if (!std::isfinite(v)) {
        throw InvalidInput("write_pcd: point " + std::to_string(i) + " value " + std::to_string(value) +
                           " is outside the float32 range");
      }
      std::memcpy(p + cloud.fields[f++].offset, &v, 4);
    };
    for (int k = 0; k < 3; ++k) put_float(points.V(static_cast<Eigen::Index>(i), k));
    if (points.has_normals()) {
      for (int k = 0; k < 3; ++k) put_float(points.N(static_cast<Eigen::Index>(i), k));
    }
    if (points.has_colors()) {
      const auto row = static_cast<Eigen::Index>(i);
      const std::uint32_t rgb = (std::uint32_t{points.C(row, 0)} << 16) | (std::uint32_t{points.C(row, 1)} << 8) |
                                std::uint32_t{points.C(row, 2)};
      std::memcpy(p + cloud.fields[f++].offset, &rgb, 4);
    }
    for (const ScalarField& field : points.scalars) {
      const double value = field.values[static_cast<Eigen::Index>(i)];
      std::memcpy(p + cloud.fields[f++].offset, &value, 8);
    }
  }

  // n == 0: PCL refuses to write a cloud without data; an empty point set is still a valid file
  // (PCL's header and "DATA ascii"). Ascii: 17 significant digits, since scalars are float64 and
  // a float32 printed that way reads back exactly.
  const PcdWriteKind kind =
      n == 0 ? PcdWriteKind::HeaderOnly : encoding == Encoding::Ascii ? PcdWriteKind::Ascii : PcdWriteKind::Binary;
  std::string error;
  const int result = pcd_module().write(path.c_str(), &cloud, kind, &error);
  if (result == kPcdThrew) throw FileError(path, "", "PCL could not write the file: " + error);
  if (result < 0) {
    throw FileError(path, "", "PCL could not write the file (returned " + std::to_string(result) + ")");
  }
}

}  // namespace osteon::detail
