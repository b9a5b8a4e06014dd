// PLY reader: ascii, binary little endian and binary big endian.
//
// Written by hand rather than through a library (rply, tinyply, happly, PCL, Open3D) because
// none of them meets both needs at once: (1) a 6.7M-point scan must load at memory bandwidth,
// which means decoding whole fixed-size records from one in-memory buffer with a layout
// computed once, and (2) every malformed file must give a FileError naming the byte or line,
// with every header count checked against the bytes actually present before anything is
// allocated (a header claiming 10^12 vertices must not become a 24 TB allocation).
//
// Mapping of the file onto GeometryData:
//   vertex      x,y,z -> mesh.V; nx,ny,nz (or normal_x,normal_y,normal_z) -> mesh.N;
//               red,green,blue -> mesh.C (integer types clamped to 0..255, float types
//               scaled from 0..1); every other scalar property -> a ScalarField named as in
//               the file (alpha included); list properties are skipped with a Diagnostic.
//   face        vertex_indices (or vertex_index) -> mesh.F, polygons fan-triangulated;
//               other scalar properties -> mesh.face_scalars, one value per triangle.
//   range_grid  -> GeometryData::range_grid, sized by `obj_info num_cols/num_rows`.
//   others      skipped (by size when records are fixed-size), with a Diagnostic.
// FileInfo::comments holds the text after `comment ` for comment lines (so that writing the
// comments back reproduces them) and the whole line for obj_info lines ("obj_info num_cols 512").
//
// Ascii bodies are read as a stream of whitespace-separated tokens, as the PLY spec and rply
// (Open3D's reader) do, so a record wrapped over several lines still reads; error messages give
// the line of the offending token.
#include "detail/formats.h"
#include "detail/text_cursor.h"
#include "osteon/core/error.h"
#include "osteon/core/memory.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <array>
#include <atomic>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <limits>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

namespace osteon::detail {
namespace {

constexpr bool kHostIsLittleEndian = __BYTE_ORDER__ == __ORDER_LITTLE_ENDIAN__;

enum class PlyType : std::uint8_t { Int8, Uint8, Int16, Uint16, Int32, Uint32, Float32, Float64 };

struct TypeName {
  std::string_view name;
  PlyType type;
};
constexpr std::array<TypeName, 16> kTypeNames = {{{"char", PlyType::Int8},
                                                  {"int8", PlyType::Int8},
                                                  {"uchar", PlyType::Uint8},
                                                  {"uint8", PlyType::Uint8},
                                                  {"short", PlyType::Int16},
                                                  {"int16", PlyType::Int16},
                                                  {"ushort", PlyType::Uint16},
                                                  {"uint16", PlyType::Uint16},
                                                  {"int", PlyType::Int32},
                                                  {"int32", PlyType::Int32},
                                                  {"uint", PlyType::Uint32},
                                                  {"uint32", PlyType::Uint32},
                                                  {"float", PlyType::Float32},
                                                  {"float32", PlyType::Float32},
                                                  {"double", PlyType::Float64},
                                                  {"float64", PlyType::Float64}}};

std::optional<PlyType> parse_type(std::string_view name) {
  for (const TypeName& entry : kTypeNames) {
    if (entry.name == name) return entry.type;
  }
  return std::nullopt;
}

constexpr std::size_t type_size(PlyType type) {
  switch (type) {
    case PlyType::Int8:
    case PlyType::Uint8: return 1;
    case PlyType::Int16:
    case PlyType::Uint16: return 2;
    case PlyType::Int32:
    case PlyType::Uint32:
    case PlyType::Float32: return 4;
    case PlyType::Float64: return 8;
  }
  return 1;
}

constexpr bool is_integer(PlyType type) { return type != PlyType::Float32 && type != PlyType::Float64; }

template <typename T>
T load_raw(const char* p, bool swap) {
  static_assert(sizeof(T) == 1 || sizeof(T) == 2 || sizeof(T) == 4 || sizeof(T) == 8);
  if constexpr (sizeof(T) == 1) {
    T value;
    std::memcpy(&value, p, 1);
    return value;
  } else {
    using U = std::conditional_t<sizeof(T) == 2, std::uint16_t,
                                 std::conditional_t<sizeof(T) == 4, std::uint32_t, std::uint64_t>>;
    U bits;
    std::memcpy(&bits, p, sizeof bits);  // records are unaligned: memcpy, never a cast
    if (swap) {
      if constexpr (sizeof(T) == 2) bits = __builtin_bswap16(bits);
      if constexpr (sizeof(T) == 4) bits = __builtin_bswap32(bits);
      if constexpr (sizeof(T) == 8) bits = __builtin_bswap64(bits);
    }
    T value;
    std::memcpy(&value, &bits, sizeof value);
    return value;
  }
}

// Every PLY type converts to double exactly (uint32 < 2^53), so this loses nothing.
inline double load_as_double(const char* p, PlyType type, bool swap) {
  switch (type) {
    case PlyType::Int8: return load_raw<std::int8_t>(p, swap);
    case PlyType::Uint8: return load_raw<std::uint8_t>(p, swap);
    case PlyType::Int16: return load_raw<std::int16_t>(p, swap);
    case PlyType::Uint16: return load_raw<std::uint16_t>(p, swap);
    case PlyType::Int32: return load_raw<std::int32_t>(p, swap);
    case PlyType::Uint32: return load_raw<std::uint32_t>(p, swap);
    case PlyType::Float32: return load_raw<float>(p, swap);
    case PlyType::Float64: return load_raw<double>(p, swap);
  }
  return 0;
}

// For list counts and indices, which must be integer types (checked in the header).
inline std::int64_t load_as_int(const char* p, PlyType type, bool swap) {
  switch (type) {
    case PlyType::Int8: return load_raw<std::int8_t>(p, swap);
    case PlyType::Uint8: return load_raw<std::uint8_t>(p, swap);
    case PlyType::Int16: return load_raw<std::int16_t>(p, swap);
    case PlyType::Uint16: return load_raw<std::uint16_t>(p, swap);
    case PlyType::Int32: return load_raw<std::int32_t>(p, swap);
    case PlyType::Uint32: return load_raw<std::uint32_t>(p, swap);
    case PlyType::Float32:
    case PlyType::Float64: break;
  }
  return 0;
}

struct Property {
  std::string name;
  std::string type_text;
  std::string count_type_text;  // non-empty for lists
  PlyType type = PlyType::Float32;
  PlyType count_type = PlyType::Uint8;
  bool is_list = false;
};

struct Element {
  std::string name;
  std::int64_t count = 0;
  std::int64_t header_line = 0;
  std::vector<Property> properties;

  bool has_lists() const {
    return std::any_of(properties.begin(), properties.end(), [](const Property& p) { return p.is_list; });
  }
  // Bytes of one binary record with every list empty: a lower bound on its real size.
  std::size_t min_record_size() const {
    std::size_t size = 0;
    for (const Property& p : properties) size += type_size(p.is_list ? p.count_type : p.type);
    return size;
  }
  int find(std::string_view property_name) const {
    for (std::size_t i = 0; i < properties.size(); ++i) {
      if (properties[i].name == property_name) return static_cast<int>(i);
    }
    return -1;
  }
};

struct Header {
  Encoding encoding = Encoding::Ascii;
  std::vector<Element> elements;
  std::vector<std::string> comments;
  std::size_t body_offset = 0;       // first byte after end_header's newline
  std::int64_t body_first_line = 1;  // line number of that byte (ascii bodies)
  std::optional<std::int64_t> num_cols, num_rows;
};

bool is_blank(char c) { return c == ' ' || c == '\t' || c == '\r'; }

// The text after the keyword and one separator, verbatim (trailing '\r' already removed).
std::string_view text_after_keyword(std::string_view line, std::string_view keyword) {
  std::string_view rest = line.substr(std::min(line.size(), line.find(keyword) + keyword.size()));
  if (!rest.empty() && is_blank(rest.front())) rest.remove_prefix(1);
  return rest;
}

std::vector<std::string_view> split_words(std::string_view line) {
  std::vector<std::string_view> words;
  std::size_t pos = 0;
  while (pos < line.size()) {
    while (pos < line.size() && is_blank(line[pos])) ++pos;
    const std::size_t start = pos;
    while (pos < line.size() && !is_blank(line[pos])) ++pos;
    if (pos > start) words.push_back(line.substr(start, pos - start));
  }
  return words;
}

std::string quoted(std::string_view text) { return "'" + quote_for_message(text) + "'"; }

Header parse_header(std::string_view bytes, const std::string& path) {
  Header header;
  TextCursor cursor(bytes, path);
  std::string_view magic = cursor.rest_of_line();
  while (!magic.empty() && is_blank(magic.back())) magic.remove_suffix(1);
  if (magic != "ply") {
    throw FileError::at_line(path, 1, "not a PLY file: the first line must be 'ply', found " + quoted(magic));
  }
  bool have_format = false;
  while (true) {
    cursor.next_line();
    if (cursor.at_end()) {
      throw FileError::at_line(path, cursor.line(),
                               "missing end_header: the file ends inside the PLY header");
    }
    const std::int64_t line_no = cursor.line();
    const std::string_view line = cursor.rest_of_line();
    const std::vector<std::string_view> words = split_words(line);
    auto fail = [&](const std::string& problem) -> FileError {
      return FileError::at_line(path, line_no, problem);
    };
    if (words.empty()) continue;  // blank header lines are harmless
    const std::string_view keyword = words[0];
    if (keyword == "comment") {
      header.comments.emplace_back(text_after_keyword(line, "comment"));
    } else if (keyword == "obj_info") {
      // Kept whole, so a reader of FileInfo can tell obj_info from comments.
      header.comments.emplace_back(line.substr(line.find("obj_info")));
      if (words.size() == 3 && (words[1] == "num_cols" || words[1] == "num_rows")) {
        std::int64_t value = 0;
        if (!parse_int(words[2], value) || value < 1 || value > std::numeric_limits<std::int32_t>::max()) {
          throw fail("obj_info " + std::string(words[1]) + " must be a positive integer, found " +
                     quoted(words[2]));
        }
        (words[1] == "num_cols" ? header.num_cols : header.num_rows) = value;
      }
    } else if (keyword == "format") {
      if (have_format) throw fail("a second 'format' line");
      if (!header.elements.empty()) throw fail("'format' must come before the first element");
      if (words.size() != 3) throw fail("malformed format line " + quoted(line) + ": expected 'format ENCODING 1.0'");
      if (words[1] == "ascii") {
        header.encoding = Encoding::Ascii;
      } else if (words[1] == "binary_little_endian") {
        header.encoding = Encoding::BinaryLittleEndian;
      } else if (words[1] == "binary_big_endian") {
        header.encoding = Encoding::BinaryBigEndian;
      } else {
        throw fail("unknown PLY format " + quoted(words[1]) +
                   " (expected ascii, binary_little_endian or binary_big_endian)");
      }
      if (words[2] != "1.0" && words[2] != "1") {
        throw fail("unsupported PLY version " + quoted(words[2]) + " (only 1.0 exists)");
      }
      have_format = true;
    } else if (keyword == "element") {
      if (!have_format) throw fail("'element' before the 'format' line");
      if (words.size() != 3) throw fail("malformed element line " + quoted(line) + ": expected 'element NAME COUNT'");
      Element element;
      element.name = std::string(words[1]);
      element.header_line = line_no;
      if (!parse_int(words[2], element.count) || element.count < 0) {
        throw fail("element '" + element.name + "' has an invalid count " + quoted(words[2]) +
                   " (expected an integer >= 0)");
      }
      for (const Element& other : header.elements) {
        if (other.name == element.name) throw fail("element '" + element.name + "' is declared twice");
      }
      header.elements.push_back(std::move(element));
    } else if (keyword == "property") {
      if (header.elements.empty()) throw fail("'property' before any 'element' line");
      Element& element = header.elements.back();
      Property property;
      if (words.size() >= 2 && words[1] == "list") {
        if (words.size() != 5) {
          throw fail("malformed list property " + quoted(line) + ": expected 'property list COUNTTYPE TYPE NAME'");
        }
        const auto count_type = parse_type(words[2]);
        const auto item_type = parse_type(words[3]);
        if (!count_type) throw fail("unknown PLY type " + quoted(words[2]) + " for a list count");
        if (!item_type) throw fail("unknown PLY type " + quoted(words[3]));
        if (!is_integer(*count_type)) {
          throw fail("list count type " + quoted(words[2]) + " must be an integer type");
        }
        property.is_list = true;
        property.count_type = *count_type;
        property.type = *item_type;
        property.count_type_text = std::string(words[2]);
        property.type_text = std::string(words[3]);
        property.name = std::string(words[4]);
      } else {
        if (words.size() != 3) throw fail("malformed property line " + quoted(line) + ": expected 'property TYPE NAME'");
        const auto type = parse_type(words[1]);
        if (!type) {
          throw fail("unknown PLY type " + quoted(words[1]) +
                     " (expected char, uchar, short, ushort, int, uint, float, double or int8..float64)");
        }
        property.type = *type;
        property.type_text = std::string(words[1]);
        property.name = std::string(words[2]);
      }
      if (element.find(property.name) >= 0) {
        throw fail("property '" + property.name + "' is declared twice in element '" + element.name + "'");
      }
      element.properties.push_back(std::move(property));
    } else if (keyword == "end_header") {
      if (!have_format) throw fail("end_header before any 'format' line");
      header.body_offset = cursor.at_end() ? bytes.size() : cursor.offset() + 1;
      header.body_first_line = line_no + 1;
      return header;
    } else {
      throw fail("unexpected " + quoted(line) +
                 " in the PLY header: expected comment, obj_info, element, property or end_header "
                 "(is end_header missing?)");
    }
  }
}

// The list of vertex indices of a face or range_grid element, or -1.
int find_index_list(const Element& element) {
  for (const char* name : {"vertex_indices", "vertex_index"}) {
    const int i = element.find(name);
    if (i >= 0 && element.properties[static_cast<std::size_t>(i)].is_list) return i;
  }
  return -1;
}

// What the elements osteon reads must contain, checked before any byte of the body is looked at.
void check_element_structure(const Header& header, const std::string& path) {
  bool have_vertex = false;
  for (const Element& element : header.elements) {
    auto fail = [&](const std::string& problem) { return FileError::at_line(path, element.header_line, problem); };
    if (element.name == "vertex") {
      have_vertex = true;
      for (const char* axis : {"x", "y", "z"}) {
        const int i = element.find(axis);
        if (i < 0 || element.properties[static_cast<std::size_t>(i)].is_list) {
          throw fail(std::string("element 'vertex' has no scalar property '") + axis + "' (x, y and z are required)");
        }
      }
    } else if (element.name == "face" || element.name == "range_grid") {
      const int list = find_index_list(element);
      if (list < 0) {
        throw fail("element '" + element.name + "' has no list property 'vertex_indices' (or 'vertex_index')");
      }
      const Property& property = element.properties[static_cast<std::size_t>(list)];
      if (!is_integer(property.type)) {
        throw fail("list '" + property.name + "' of element '" + element.name + "' has item type '" +
                   property.type_text + "'; vertex indices must be an integer type");
      }
      if (element.name == "range_grid") {
        if (!header.num_cols || !header.num_rows) {
          throw fail("element 'range_grid' needs 'obj_info num_cols N' and 'obj_info num_rows N' "
                     "in the header to know the grid's shape");
        }
        if (*header.num_cols * *header.num_rows != element.count) {
          throw fail("element 'range_grid' has " + std::to_string(element.count) + " cells but obj_info says " +
                     std::to_string(*header.num_cols) + " x " + std::to_string(*header.num_rows) + " = " +
                     std::to_string(*header.num_cols * *header.num_rows));
        }
      }
    }
  }
  if (!have_vertex) throw FileError(path, "", "the PLY header declares no 'vertex' element");
}

// Every count in the header against the bytes that follow it, before anything is allocated.
// Binary: each record needs at least its fixed part (lists empty). Ascii: each property value
// is at least one character plus a separator (the last one may lack its separator).
// The comparisons divide instead of multiplying, so absurd counts cannot overflow.
void check_counts_fit(const Header& header, std::size_t file_size, const std::string& path) {
  const bool ascii = header.encoding == Encoding::Ascii;
  const std::size_t body_size = file_size - header.body_offset;
  std::uint64_t remaining = ascii ? body_size + 1 : body_size;
  for (const Element& element : header.elements) {
    const std::uint64_t per_record =
        ascii ? 2 * static_cast<std::uint64_t>(element.properties.size()) : element.min_record_size();
    if (per_record == 0) continue;  // no properties: the element holds no data at all
    const auto count = static_cast<std::uint64_t>(element.count);
    if (count <= remaining / per_record) {
      remaining -= count * per_record;
      continue;
    }
    const std::string claim = "element '" + element.name + "' (header line " + std::to_string(element.header_line) +
                              ") declares " + std::to_string(element.count) + " records of at least " +
                              std::to_string(per_record) + " bytes each";
    if (ascii) {
      throw FileError::at_line(path, element.header_line,
                               "element '" + element.name + "' declares " + std::to_string(element.count) +
                                   " records, more than the " + std::to_string(body_size) +
                                   " bytes after the header can hold: the header is corrupt or the file is truncated");
    }
    const std::uint64_t start = header.body_offset + (body_size - remaining);  // where this element begins at the earliest
    throw FileError::at_byte(path, static_cast<std::int64_t>(file_size),
                             "file is truncated or its header is corrupt: " + claim + " from byte " +
                                 std::to_string(start) + ", but the file ends here");
  }
}

// What to do with each vertex property.
// Skip: a value the caller did not ask for (ReadOptions::positions_only); SkipList: a list.
enum class Sink : std::uint8_t { Coordinate, Normal, Colour, Scalar, Skip, SkipList };

struct VertexOp {
  Sink sink = Sink::Scalar;
  int column = 0;        // 0..2 for coordinates, normals, colours; field index for scalars
  std::size_t offset = 0;  // byte offset within a fixed-size binary record
  PlyType type = PlyType::Float32;
};

inline std::uint8_t to_colour(double value, PlyType type) {
  const double scaled = is_integer(type) ? value : value * 255.0;
  if (!(scaled >= 0.0)) return 0;  // also NaN: converting NaN to an integer is undefined
  if (scaled >= 255.0) return 255;
  return static_cast<std::uint8_t>(std::lround(scaled));
}

class PlyBodyReader {
 public:
  PlyBodyReader(std::string_view bytes, const std::string& path, const Header& header, GeometryData& out,
                bool positions_only)
      : positions_only_(positions_only),
        bytes_(bytes),
        path_(path),
        header_(header),
        out_(out),
        swap_((header.encoding == Encoding::BinaryBigEndian) == kHostIsLittleEndian),
        cursor_(bytes.substr(header.body_offset), path, header.body_first_line),
        pos_(header.body_offset),
        last_token_line_(header.body_first_line - 1) {}

  void read() {
    for (const Element& element : header_.elements) {
      if (element.name == "vertex") n_vertices_ = element.count;  // present: checked in the header
    }
    for (const Element& element : header_.elements) {
      if (element.name == "vertex") {
        read_vertices(element);
      } else if (element.name == "face") {
        read_faces(element);
      } else if (element.name == "range_grid") {
        read_range_grid(element);
      } else {
        skip_element(element);
        out_.diagnostics.push_back({"ply.element_skipped", "element '" + element.name + "' (" +
                                                               std::to_string(element.count) +
                                                               " records) is not used and was skipped"});
      }
    }
    check_trailing_data();
  }

 private:
  bool ascii() const { return header_.encoding == Encoding::Ascii; }

  // ---- binary primitives -------------------------------------------------------------

  [[noreturn]] void fail_byte(std::size_t offset, const std::string& problem) const {
    throw FileError::at_byte(path_, static_cast<std::int64_t>(offset), problem);
  }
  // The next `n` bytes, or a "truncated" error naming what was being read.
  const char* take(std::size_t n, const Element& element, std::int64_t record) {
    if (n > bytes_.size() - pos_) {
      fail_byte(pos_, "file is truncated: " + element.name + " " + std::to_string(record) + " of " +
                          std::to_string(element.count) + " needs " + std::to_string(n) +
                          " more bytes, only " + std::to_string(bytes_.size() - pos_) + " remain");
    }
    const char* p = bytes_.data() + pos_;
    pos_ += n;
    return p;
  }
  // `count` fixed-size records at once; a short file names the first incomplete record.
  const char* take_records(std::size_t count, std::size_t record_size, const Element& element) {
    const std::size_t remaining = bytes_.size() - pos_;
    if (count > remaining / record_size) {
      const std::size_t complete = remaining / record_size;
      fail_byte(pos_ + complete * record_size,
                "file is truncated: " + element.name + " " + std::to_string(complete) + " of " +
                    std::to_string(element.count) + " is incomplete (a record is " + std::to_string(record_size) +
                    " bytes, only " + std::to_string(remaining - complete * record_size) + " remain)");
    }
    return take(count * record_size, element, 0);
  }
  // A list count, checked against the bytes its items need.
  std::int64_t take_list_count(const Property& property, const Element& element, std::int64_t record) {
    const std::size_t at = pos_;
    const std::int64_t count = load_as_int(take(type_size(property.count_type), element, record),
                                           property.count_type, swap_);
    if (count < 0) {
      fail_byte(at, element.name + " " + std::to_string(record) + ": negative list count " +
                        std::to_string(count) + " for property '" + property.name + "'");
    }
    const std::size_t item_size = type_size(property.type);
    if (static_cast<std::uint64_t>(count) > (bytes_.size() - pos_) / item_size) {
      fail_byte(at, element.name + " " + std::to_string(record) + ": list count " + std::to_string(count) +
                        " for property '" + property.name + "' needs " +
                        std::to_string(static_cast<std::uint64_t>(count) * item_size) + " bytes, only " +
                        std::to_string(bytes_.size() - pos_) + " remain (corrupt count or truncated file)");
    }
    return count;
  }

  // ---- ascii primitives --------------------------------------------------------------

  // The next token of the body, across line breaks.
  std::string_view next_token(const Element& element, std::int64_t record) {
    while (cursor_.at_line_end()) {
      if (cursor_.at_end()) {
        // Named at the last line that held data, not at the line past the end.
        throw FileError::at_line(path_, last_token_line_,
                                 "file is truncated: the data ends in " + element.name + " " +
                                     std::to_string(record) + " of " + std::to_string(element.count));
      }
      cursor_.next_line();
    }
    last_token_line_ = cursor_.line();
    return cursor_.token();
  }
  // Moves over blank line ends to the next token and returns its line (at the end of the data,
  // the current line: the read that follows reports the truncation).
  std::int64_t line_of_next_token() {
    while (cursor_.at_line_end() && !cursor_.at_end()) cursor_.next_line();
    return cursor_.line();
  }
  double next_double(const Element& element, std::int64_t record, const Property& property) {
    const std::string_view token = next_token(element, record);
    double value = 0;
    if (!parse_double(token, value)) {
      cursor_.fail(element.name + " " + std::to_string(record) + ": expected a number for property '" +
                   property.name + "', found " + quoted(token));
    }
    return value;
  }
  std::int64_t next_int(const Element& element, std::int64_t record, const Property& property,
                        std::string_view what) {
    const std::string_view token = next_token(element, record);
    std::int64_t value = 0;
    if (!parse_int(token, value)) {
      cursor_.fail(element.name + " " + std::to_string(record) + ": expected an integer " + std::string(what) +
                   " for property '" + property.name + "', found " + quoted(token));
    }
    return value;
  }
  std::int64_t next_list_count(const Element& element, std::int64_t record, const Property& property) {
    const std::int64_t count = next_int(element, record, property, "list count");
    if (count < 0) {
      cursor_.fail(element.name + " " + std::to_string(record) + ": negative list count " +
                   std::to_string(count) + " for property '" + property.name + "'");
    }
    // Each item takes at least 2 bytes ("1 "): a larger count cannot be satisfied.
    const std::size_t remaining = cursor_.at_end() ? 0 : bytes_.size() - header_.body_offset - cursor_.offset();
    if (static_cast<std::uint64_t>(count) > remaining / 2 + 1) {
      cursor_.fail(element.name + " " + std::to_string(record) + ": list count " + std::to_string(count) +
                   " for property '" + property.name + "' is larger than the rest of the file can hold");
    }
    return count;
  }

  // ---- vertices ----------------------------------------------------------------------

  void read_vertices(const Element& element) {
    const std::int64_t n = element.count;
    const std::array<int, 3> xyz{element.find("x"), element.find("y"), element.find("z")};  // checked in the header
    std::array<int, 3> normal{element.find("nx"), element.find("ny"), element.find("nz")};
    if (std::any_of(normal.begin(), normal.end(), [](int i) { return i < 0; })) {
      normal = {element.find("normal_x"), element.find("normal_y"), element.find("normal_z")};  // PCL's names
    }
    const std::array<int, 3> colour{element.find("red"), element.find("green"), element.find("blue")};
    auto complete = [&](const std::array<int, 3>& indices) {
      return std::all_of(indices.begin(), indices.end(), [&](int i) {
        return i >= 0 && !element.properties[static_cast<std::size_t>(i)].is_list;
      });
    };
    const bool has_normals = !positions_only_ && complete(normal);
    const bool has_colours = !positions_only_ && complete(colour);

    ops_.assign(element.properties.size(), VertexOp{});
    std::size_t offset = 0;
    std::vector<std::string> skipped_lists;
    for (std::size_t i = 0; i < element.properties.size(); ++i) {
      const Property& property = element.properties[i];
      VertexOp& op = ops_[i];
      op.type = property.type;
      op.offset = offset;
      offset += type_size(property.is_list ? property.count_type : property.type);
      auto column_in = [&](const std::array<int, 3>& indices) {
        for (int k = 0; k < 3; ++k) {
          if (indices[static_cast<std::size_t>(k)] == static_cast<int>(i)) return k;
        }
        return -1;
      };
      if (property.is_list) {
        op.sink = Sink::SkipList;
        skipped_lists.push_back(property.name);
      } else if (column_in(xyz) >= 0) {
        op.sink = Sink::Coordinate;
        op.column = column_in(xyz);
      } else if (has_normals && column_in(normal) >= 0) {
        op.sink = Sink::Normal;
        op.column = column_in(normal);
      } else if (has_colours && column_in(colour) >= 0) {
        op.sink = Sink::Colour;
        op.column = column_in(colour);
      } else if (positions_only_) {
        op.sink = Sink::Skip;
      } else {
        op.sink = Sink::Scalar;
        op.column = static_cast<int>(out_.mesh.scalars.size());
        out_.mesh.scalars.push_back({property.name, Eigen::VectorXd(n)});
      }
    }
    for (const std::string& name : skipped_lists) {
      out_.diagnostics.push_back({"ply.list_property_skipped",
                                  "vertex list property '" + name + "' is not supported and was skipped"});
    }

    TriMesh& mesh = out_.mesh;
    mesh.V.resize(n, 3);
    if (has_normals) mesh.N.resize(n, 3);
    if (has_colours) mesh.C.resize(n, 3);
    targets_.coordinates = mesh.V.data();
    targets_.normals = has_normals ? mesh.N.data() : nullptr;
    targets_.colours = has_colours ? mesh.C.data() : nullptr;
    targets_.scalars.clear();
    for (ScalarField& field : mesh.scalars) targets_.scalars.push_back(field.values.data());
    // Whole buffers at once: huge pages need 2 MiB-aligned ranges (see osteon/core/memory.h).
    const auto rows = static_cast<std::size_t>(n);
    prepare_for_writing(mesh.V.data(), rows * 3 * sizeof(double));
    if (has_normals) prepare_for_writing(mesh.N.data(), rows * 3 * sizeof(double));
    if (has_colours) prepare_for_writing(mesh.C.data(), rows * 3);
    for (ScalarField& field : mesh.scalars) prepare_for_writing(field.values.data(), rows * sizeof(double));

    if (ascii()) {
      read_vertices_ascii(element);
    } else if (!element.has_lists()) {
      read_vertices_binary_fixed(element, offset);
    } else {
      read_vertices_binary_lists(element);
    }
  }

  struct Targets {
    double* coordinates = nullptr;
    double* normals = nullptr;
    std::uint8_t* colours = nullptr;
    std::vector<double*> scalars;
  };

  // Stores one decoded value; returns false when a coordinate or normal is not finite.
  bool store(const VertexOp& op, std::int64_t row, double value) const {
    const auto r = static_cast<std::size_t>(row);
    switch (op.sink) {
      case Sink::Coordinate:
        targets_.coordinates[3 * r + static_cast<std::size_t>(op.column)] = value;
        return std::isfinite(value);
      case Sink::Normal:
        targets_.normals[3 * r + static_cast<std::size_t>(op.column)] = value;
        return std::isfinite(value);
      case Sink::Colour:
        targets_.colours[3 * r + static_cast<std::size_t>(op.column)] = to_colour(value, op.type);
        return true;
      case Sink::Scalar: targets_.scalars[static_cast<std::size_t>(op.column)][r] = value; return true;
      case Sink::Skip:
      case Sink::SkipList: return true;
    }
    return true;
  }

  // "vertex 17: coordinate is not finite" or "... normal ...": which one, from the stored row.
  std::string non_finite_problem(std::int64_t row) const {
    const bool coordinate_ok = out_.mesh.V.row(row).allFinite();
    return "vertex " + std::to_string(row) + (coordinate_ok ? ": normal is not finite" : ": coordinate is not finite") +
           " (NaN or Inf)";
  }

  // One step of decoding a fixed-size record: a whole x,y,z (or nx,ny,nz) triple of one
  // floating type at consecutive offsets (the layout nearly every file has), or one value.
  struct FixedOp {
    enum class Kind : std::uint8_t { Triple, Value, Colour };
    Kind kind = Kind::Value;
    PlyType type = PlyType::Float32;
    bool must_be_finite = false;
    std::size_t offset = 0;
    double* values = nullptr;         // Triple: row-major #n×3 base; Value: first element
    std::size_t stride = 1;           // Value: 3 for a column of V or N, 1 for a scalar field
    std::uint8_t* colours = nullptr;  // Colour: first element of a column of C
  };

  std::vector<FixedOp> fixed_ops() const {
    std::vector<FixedOp> ops;
    // Coordinates and normals first, as triples when their layout allows.
    for (const Sink sink : {Sink::Coordinate, Sink::Normal}) {
      std::array<const VertexOp*, 3> parts{};
      for (const VertexOp& op : ops_) {
        if (op.sink == sink) parts[static_cast<std::size_t>(op.column)] = &op;
      }
      if (!parts[0]) continue;  // no normals
      double* base = sink == Sink::Coordinate ? targets_.coordinates : targets_.normals;
      const std::size_t size = type_size(parts[0]->type);
      const bool triple = !is_integer(parts[0]->type) && parts[1]->type == parts[0]->type &&
                          parts[2]->type == parts[0]->type && parts[1]->offset == parts[0]->offset + size &&
                          parts[2]->offset == parts[0]->offset + 2 * size;
      if (triple) {
        ops.push_back({FixedOp::Kind::Triple, parts[0]->type, true, parts[0]->offset, base, 3, nullptr});
      } else {
        for (std::size_t k = 0; k < 3; ++k) {
          ops.push_back({FixedOp::Kind::Value, parts[k]->type, true, parts[k]->offset, base + k, 3, nullptr});
        }
      }
    }
    for (const VertexOp& op : ops_) {
      if (op.sink == Sink::Colour) {
        ops.push_back({FixedOp::Kind::Colour, op.type, false, op.offset, nullptr, 3,
                       targets_.colours + op.column});
      } else if (op.sink == Sink::Scalar) {
        ops.push_back({FixedOp::Kind::Value, op.type, false, op.offset,
                       targets_.scalars[static_cast<std::size_t>(op.column)], 1, nullptr});
      }
    }
    return ops;
  }

  // Decodes records [begin, end); returns the first row holding a non-finite coordinate or
  // normal, or `end`.
  template <bool kSwap>
  static std::int64_t decode_fixed(const char* base, std::size_t record_size, const std::vector<FixedOp>& ops,
                                   std::int64_t begin, std::int64_t end) {
    std::int64_t first_bad = end;
    for (std::int64_t i = begin; i < end; ++i) {
      const auto row = static_cast<std::size_t>(i);
      const char* record = base + row * record_size;
      bool ok = true;
      for (const FixedOp& op : ops) {
        const char* p = record + op.offset;
        switch (op.kind) {
          case FixedOp::Kind::Triple: {
            double* out = op.values + 3 * row;
            if (op.type == PlyType::Float32) {
              out[0] = load_raw<float>(p, kSwap);
              out[1] = load_raw<float>(p + 4, kSwap);
              out[2] = load_raw<float>(p + 8, kSwap);
            } else {
              out[0] = load_raw<double>(p, kSwap);
              out[1] = load_raw<double>(p + 8, kSwap);
              out[2] = load_raw<double>(p + 16, kSwap);
            }
            ok &= std::isfinite(out[0]) & std::isfinite(out[1]) & std::isfinite(out[2]);
            break;
          }
          case FixedOp::Kind::Value: {
            const double value = load_as_double(p, op.type, kSwap);
            op.values[row * op.stride] = value;
            if (op.must_be_finite) ok &= std::isfinite(value);
            break;
          }
          case FixedOp::Kind::Colour:
            op.colours[3 * row] = to_colour(load_as_double(p, op.type, kSwap), op.type);
            break;
        }
      }
      if (!ok && first_bad == end) first_bad = i;
    }
    return first_bad;
  }

  // The hot path: records of one fixed size, so record i starts at i*size and the rows can be
  // decoded in parallel; the first bad row (lowest index) is reported whatever the schedule.
  void read_vertices_binary_fixed(const Element& element, std::size_t record_size) {
    const std::int64_t n = element.count;
    const char* base = take_records(static_cast<std::size_t>(n), record_size, element);
    if (n == 0) return;  // the output arrays are empty and their data() may be null
    const std::size_t base_offset = static_cast<std::size_t>(base - bytes_.data());
    const std::vector<FixedOp> ops = fixed_ops();
    std::atomic<std::int64_t> first_bad{n};
    auto decode = [&](std::int64_t begin, std::int64_t end) {
      const std::int64_t bad = swap_ ? decode_fixed<true>(base, record_size, ops, begin, end)
                                     : decode_fixed<false>(base, record_size, ops, begin, end);
      if (bad < end) {
        std::int64_t seen = first_bad.load();
        while (bad < seen && !first_bad.compare_exchange_weak(seen, bad)) {
        }
      }
    };
    // Below ~64k records the thread start-up costs more than it saves. Chunks are disjoint
    // row ranges, so the result does not depend on the thread count.
    constexpr std::int64_t kGrain = 1 << 16;
    if (n <= kGrain) {
      decode(0, n);
    } else {
      tbb::parallel_for(tbb::blocked_range<std::int64_t>(0, n, kGrain),
                        [&](const tbb::blocked_range<std::int64_t>& range) { decode(range.begin(), range.end()); });
    }
    const std::int64_t bad = first_bad.load();
    if (bad < n) fail_byte(base_offset + static_cast<std::size_t>(bad) * record_size, non_finite_problem(bad));
  }

  void read_vertices_binary_lists(const Element& element) {
    for (std::int64_t i = 0; i < element.count; ++i) {
      const std::size_t record_start = pos_;
      bool ok = true;
      for (std::size_t j = 0; j < element.properties.size(); ++j) {
        const Property& property = element.properties[j];
        if (property.is_list) {
          const std::int64_t count = take_list_count(property, element, i);
          take(static_cast<std::size_t>(count) * type_size(property.type), element, i);
        } else {
          ok &= store(ops_[j], i, load_as_double(take(type_size(property.type), element, i), property.type, swap_));
        }
      }
      if (!ok) fail_byte(record_start, non_finite_problem(i));
    }
  }

  void read_vertices_ascii(const Element& element) {
    for (std::int64_t i = 0; i < element.count; ++i) {
      const std::int64_t line = line_of_next_token();
      bool ok = true;
      for (std::size_t j = 0; j < element.properties.size(); ++j) {
        const Property& property = element.properties[j];
        if (property.is_list) {
          const std::int64_t count = next_list_count(element, i, property);
          for (std::int64_t k = 0; k < count; ++k) next_double(element, i, property);
        } else {
          ok &= store(ops_[j], i, next_double(element, i, property));
        }
      }
      if (!ok) throw FileError::at_line(path_, line, non_finite_problem(i));
    }
  }

  // ---- faces -------------------------------------------------------------------------

  void read_faces(const Element& element) {
    const int index_list = find_index_list(element);  // present and integer: checked in the header
    const Property& list = element.properties[static_cast<std::size_t>(index_list)];
    // Scalars other than the index list go to face_scalars; other lists are skipped.
    std::vector<int> scalar_of_property(element.properties.size(), -1);
    TriMesh& mesh = out_.mesh;
    for (std::size_t j = 0; j < element.properties.size(); ++j) {
      const Property& property = element.properties[j];
      if (static_cast<int>(j) == index_list) continue;
      if (property.is_list) {
        out_.diagnostics.push_back({"ply.list_property_skipped",
                                    "face list property '" + property.name + "' is not supported and was skipped"});
      } else {
        scalar_of_property[j] = static_cast<int>(mesh.face_scalars.size());
        mesh.face_scalars.push_back({property.name, Eigen::VectorXd()});
      }
    }
    // Sized for triangles, but never beyond what the remaining bytes can hold (a face needs at
    // least 3 indices); grown if polygons come.
    const std::size_t min_face_size =
        ascii() ? 2 * (element.properties.size() + 3) - 1 : element.min_record_size() + 3 * type_size(list.type);
    const std::size_t remaining = ascii() ? bytes_.size() - header_.body_offset - cursor_.offset()
                                          : bytes_.size() - pos_;
    Eigen::Index capacity = static_cast<Eigen::Index>(
        std::min<std::uint64_t>(static_cast<std::uint64_t>(element.count), remaining / min_face_size + 1));
    mesh.F.resize(capacity, 3);
    prepare_for_writing(mesh.F.data(), static_cast<std::size_t>(capacity) * 3 * sizeof(std::int32_t));
    for (ScalarField& field : mesh.face_scalars) field.values.resize(capacity);
    Eigen::Index n_triangles = 0;
    std::vector<std::int64_t> corners;
    std::vector<double> scalar_values(mesh.face_scalars.size());

    // Binary files whose faces hold only the index list (nearly all of them): triangles are
    // decoded directly, other polygons fall through to the general path below.
    const bool index_list_only = !ascii() && element.properties.size() == 1;
    const std::size_t item_size = type_size(list.type);
    for (std::int64_t f = 0; f < element.count; ++f) {
      if (index_list_only) {
        const std::size_t at = pos_;
        if (take_list_count(list, element, f) == 3 && n_triangles < capacity) {
          const char* p = take(3 * item_size, element, f);
          for (Eigen::Index k = 0; k < 3; ++k) {
            const std::int64_t index = load_as_int(p + static_cast<std::size_t>(k) * item_size, list.type, swap_);
            if (index < 0 || index >= n_vertices_) {
              fail_byte(static_cast<std::size_t>(p - bytes_.data()) + static_cast<std::size_t>(k) * item_size,
                        "face " + std::to_string(f) + ": vertex index " + std::to_string(index) +
                            " is out of range [0, " + std::to_string(n_vertices_) + ")");
            }
            mesh.F(n_triangles, k) = static_cast<std::int32_t>(index);
          }
          ++n_triangles;
          continue;
        }
        pos_ = at;  // not a triangle: read it again below
      }
      corners.clear();
      std::size_t list_offset = 0;
      std::int64_t line = 0;
      for (std::size_t j = 0; j < element.properties.size(); ++j) {
        const Property& property = element.properties[j];
        if (static_cast<int>(j) == index_list) {
          read_corners(element, property, f, corners, list_offset, line);
        } else if (property.is_list) {
          skip_list(element, property, f);
        } else {
          const double value = ascii() ? next_double(element, f, property)
                                       : load_as_double(take(type_size(property.type), element, f),
                                                        property.type, swap_);
          if (scalar_of_property[j] >= 0) scalar_values[static_cast<std::size_t>(scalar_of_property[j])] = value;
        }
      }
      if (corners.size() < 3) {
        fail_face(list_offset, line, "face " + std::to_string(f) + " has " + std::to_string(corners.size()) +
                                         " corners; a face needs at least 3");
      }
      const Eigen::Index needed = n_triangles + static_cast<Eigen::Index>(corners.size()) - 2;
      if (needed > capacity) {
        capacity = std::max(needed, 2 * capacity);
        mesh.F.conservativeResize(capacity, 3);
        for (ScalarField& field : mesh.face_scalars) field.values.conservativeResize(capacity);
      }
      if (corners.size() > 3) ++out_.info.n_polygons_triangulated;
      // Fan triangulation keeps the polygon's winding; exact for the convex polygons that
      // scanners and mesh editors write.
      for (std::size_t k = 1; k + 1 < corners.size(); ++k) {
        mesh.F(n_triangles, 0) = static_cast<std::int32_t>(corners[0]);
        mesh.F(n_triangles, 1) = static_cast<std::int32_t>(corners[k]);
        mesh.F(n_triangles, 2) = static_cast<std::int32_t>(corners[k + 1]);
        for (std::size_t s = 0; s < scalar_values.size(); ++s) mesh.face_scalars[s].values[n_triangles] = scalar_values[s];
        ++n_triangles;
      }
    }
    mesh.F.conservativeResize(n_triangles, 3);
    for (ScalarField& field : mesh.face_scalars) field.values.conservativeResize(n_triangles);
  }

  [[noreturn]] void fail_face(std::size_t offset, std::int64_t line, const std::string& problem) const {
    if (ascii()) throw FileError::at_line(path_, line, problem);
    fail_byte(offset, problem);
  }

  // Reads one index list, checking every index against the declared vertex count.
  void read_corners(const Element& element, const Property& property, std::int64_t record,
                    std::vector<std::int64_t>& corners, std::size_t& list_offset, std::int64_t& line) {
    list_offset = pos_;
    std::int64_t count = 0;
    if (ascii()) {
      count = next_list_count(element, record, property);
      line = cursor_.line();
    } else {
      count = take_list_count(property, element, record);
    }
    const std::size_t item_size = type_size(property.type);
    for (std::int64_t k = 0; k < count; ++k) {
      const std::size_t at = pos_;
      const std::int64_t index = ascii() ? next_int(element, record, property, "vertex index")
                                         : load_as_int(take(item_size, element, record), property.type, swap_);
      if (index < 0 || index >= n_vertices_) {
        fail_face(at, cursor_.line(),
                  element.name + " " + std::to_string(record) + ": vertex index " + std::to_string(index) +
                      " is out of range [0, " + std::to_string(n_vertices_) + ")");
      }
      corners.push_back(index);
    }
  }

  void skip_list(const Element& element, const Property& property, std::int64_t record) {
    if (ascii()) {
      const std::int64_t count = next_list_count(element, record, property);
      for (std::int64_t k = 0; k < count; ++k) next_double(element, record, property);
    } else {
      const std::int64_t count = take_list_count(property, element, record);
      take(static_cast<std::size_t>(count) * type_size(property.type), element, record);
    }
  }

  // ---- range grid --------------------------------------------------------------------

  void read_range_grid(const Element& element) {
    const int index_list = find_index_list(element);  // list and shape: checked in the header
    RangeGrid grid;
    grid.n_cols = static_cast<std::int32_t>(*header_.num_cols);
    grid.n_rows = static_cast<std::int32_t>(*header_.num_rows);
    grid.vertex_of_cell.assign(static_cast<std::size_t>(element.count), -1);
    std::int64_t crowded_cells = 0;
    std::vector<std::int64_t> corners;
    for (std::int64_t cell = 0; cell < element.count; ++cell) {
      for (std::size_t j = 0; j < element.properties.size(); ++j) {
        const Property& property = element.properties[j];
        if (static_cast<int>(j) == index_list) {
          corners.clear();
          std::size_t offset = 0;
          std::int64_t line = 0;
          read_corners(element, property, cell, corners, offset, line);
          if (!corners.empty()) grid.vertex_of_cell[static_cast<std::size_t>(cell)] = static_cast<std::int32_t>(corners[0]);
          if (corners.size() > 1) ++crowded_cells;
        } else if (property.is_list) {
          skip_list(element, property, cell);
        } else if (ascii()) {
          next_double(element, cell, property);
        } else {
          take(type_size(property.type), element, cell);
        }
      }
    }
    if (crowded_cells > 0) {
      out_.diagnostics.push_back({"ply.range_grid_multiple_indices",
                                  std::to_string(crowded_cells) +
                                      " range_grid cells list more than one vertex; the first was kept"});
    }
    if (element.properties.size() > 1) {
      out_.diagnostics.push_back({"ply.range_grid_properties_skipped",
                                  "range_grid properties other than the vertex index list were skipped"});
    }
    out_.range_grid = std::move(grid);
  }

  // ---- everything else ---------------------------------------------------------------

  void skip_element(const Element& element) {
    if (element.properties.empty() || element.count == 0) return;
    if (!ascii() && !element.has_lists()) {
      take_records(static_cast<std::size_t>(element.count), element.min_record_size(), element);
      return;
    }
    for (std::int64_t i = 0; i < element.count; ++i) {
      for (const Property& property : element.properties) {
        if (property.is_list) {
          skip_list(element, property, i);
        } else if (ascii()) {
          next_double(element, i, property);
        } else {
          take(type_size(property.type), element, i);
        }
      }
    }
  }

  void check_trailing_data() {
    if (ascii()) {
      while (!cursor_.at_end()) {
        if (!cursor_.at_line_end()) {
          out_.diagnostics.push_back({"ply.trailing_data", "line " + std::to_string(cursor_.line()) +
                                                               ": data after the last declared element "
                                                               "was ignored"});
          return;
        }
        cursor_.next_line();
      }
    } else if (pos_ < bytes_.size()) {
      out_.diagnostics.push_back({"ply.trailing_data", std::to_string(bytes_.size() - pos_) +
                                                           " bytes after the last declared element (from byte " +
                                                           std::to_string(pos_) + ") were ignored"});
    }
  }

  bool positions_only_;  // ReadOptions::positions_only
  std::string_view bytes_;
  const std::string& path_;
  const Header& header_;
  GeometryData& out_;
  bool swap_;
  TextCursor cursor_;     // ascii bodies
  std::size_t pos_;       // binary bodies: absolute offset of the next byte
  std::int64_t last_token_line_;  // ascii: line of the last token read (end_header's before any)
  std::int64_t n_vertices_ = 0;
  std::vector<VertexOp> ops_;
  Targets targets_;
};

FileInfo describe(const Header& header) {
  FileInfo info;
  info.format = FileFormat::Ply;
  info.encoding = header.encoding;
  info.comments = header.comments;
  for (const Element& element : header.elements) {
    ElementInfo e;
    e.name = element.name;
    e.count = element.count;
    for (const Property& p : element.properties) e.properties.push_back({p.name, p.type_text, p.count_type_text});
    info.elements.push_back(std::move(e));
  }
  return info;
}

}  // namespace

GeometryData read_ply(std::string_view bytes, const std::string& path, bool positions_only) {
  if (bytes.empty()) throw FileError(path, "", "file is empty");
  const Header header = parse_header(bytes, path);
  check_element_structure(header, path);
  check_counts_fit(header, bytes.size(), path);
  for (const Element& element : header.elements) {
    // After check_counts_fit, so that an absurd count is reported as such; this one needs 25 GB.
    if (element.name == "vertex" && element.count > std::numeric_limits<std::int32_t>::max()) {
      throw FileError::at_line(path, element.header_line,
                               "element 'vertex' declares " + std::to_string(element.count) +
                                   " vertices; more than 2^31-1 cannot be indexed by 32-bit faces");
    }
  }
  GeometryData data;
  data.info = describe(header);
  PlyBodyReader(bytes, path, header, data, positions_only).read();
  return data;
}

}  // namespace osteon::detail
