// STL, ascii and binary.
//
// STL stores every facet with its own three corners, so a mesh read naively has no shared
// vertices and every edge looks like a boundary. Corners are welded when their coordinates are
// exactly equal as read (no tolerance: merging nearby but distinct vertices would change the
// topology that later modules measure, and a scanner's 1e-7 mm apart points are real points).
// The stored facet normals are not kept: they are per face, and the winding says the same.
#include "detail/formats.h"
#include "detail/text_cursor.h"
#include "osteon/core/error.h"

#include <Eigen/Geometry>

#include <algorithm>
#include <array>
#include <cctype>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <limits>
#include <string>
#include <string_view>
#include <unordered_map>
#include <vector>

namespace osteon::detail {
namespace {

constexpr std::size_t kHeaderBytes = 80;
constexpr std::size_t kFacetBytes = 50;  // 12 float32 + uint16 attribute byte count

struct Key {
  std::array<std::uint64_t, 3> bits;
  bool operator==(const Key& other) const { return bits == other.bits; }
};

struct KeyHash {
  std::size_t operator()(const Key& key) const {
    // SplitMix64 finaliser per coordinate: coordinates on a regular grid differ in few bits.
    std::uint64_t h = 0x9e3779b97f4a7c15ull;
    for (std::uint64_t b : key.bits) {
      std::uint64_t z = b + h;
      z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ull;
      z = (z ^ (z >> 27)) * 0x94d049bb133111ebull;
      h ^= z ^ (z >> 31);
      h *= 0x9e3779b97f4a7c15ull;
    }
    return static_cast<std::size_t>(h);
  }
};

// Assigns each distinct position an index in order of first appearance.
class Welder {
 public:
  explicit Welder(std::size_t expected_vertices) { index_.reserve(expected_vertices); }

  std::int32_t add(const std::array<double, 3>& p) {
    Key key{};
    for (int k = 0; k < 3; ++k) {
      // -0.0 and 0.0 compare equal and are the same point: give them one bit pattern.
      const double value = p[static_cast<std::size_t>(k)] == 0.0 ? 0.0 : p[static_cast<std::size_t>(k)];
      std::memcpy(&key.bits[static_cast<std::size_t>(k)], &value, sizeof value);
    }
    const auto next = static_cast<std::int32_t>(positions_.size() / 3);
    const auto [it, inserted] = index_.try_emplace(key, next);
    if (inserted) {
      for (int k = 0; k < 3; ++k) {
        const double value = p[static_cast<std::size_t>(k)];
        positions_.push_back(value == 0.0 ? 0.0 : value);
      }
    }
    return it->second;
  }

  Points3 positions() const {
    return Eigen::Map<const Points3>(positions_.data(), static_cast<Eigen::Index>(positions_.size() / 3), 3);
  }

 private:
  std::unordered_map<Key, std::int32_t, KeyHash> index_;
  std::vector<double> positions_;
};

// Facets collected from either encoding, plus what the diagnostics need.
struct FacetSink {
  explicit FacetSink(std::size_t expected_facets) : welder(expected_facets / 2 + 16) {
    triangles.reserve(3 * expected_facets);
  }

  void add(const std::array<double, 3>& stored_normal, const std::array<std::array<double, 3>, 3>& corners) {
    std::array<std::int32_t, 3> ids{};
    for (std::size_t k = 0; k < 3; ++k) ids[k] = welder.add(corners[k]);
    triangles.insert(triangles.end(), ids.begin(), ids.end());
    if (ids[0] == ids[1] || ids[1] == ids[2] || ids[0] == ids[2]) ++n_degenerate;
    const Eigen::Vector3d a(corners[0][0], corners[0][1], corners[0][2]);
    const Eigen::Vector3d b(corners[1][0], corners[1][1], corners[1][2]);
    const Eigen::Vector3d c(corners[2][0], corners[2][1], corners[2][2]);
    const Eigen::Vector3d winding = (b - a).cross(c - a);
    const Eigen::Vector3d stored(stored_normal[0], stored_normal[1], stored_normal[2]);
    if (stored.allFinite() && stored.squaredNorm() > 0 && winding.squaredNorm() > 0 &&
        stored.dot(winding) < 0) {
      ++n_normal_disagrees;
    }
  }

  Welder welder;
  std::vector<std::int32_t> triangles;
  std::int64_t n_degenerate = 0;
  std::int64_t n_normal_disagrees = 0;
};

std::uint32_t load_u32(const char* p) {
  const auto* u = reinterpret_cast<const unsigned char*>(p);
  return std::uint32_t{u[0]} | (std::uint32_t{u[1]} << 8) | (std::uint32_t{u[2]} << 16) |
         (std::uint32_t{u[3]} << 24);
}

float load_f32(const char* p) {
  const std::uint32_t bits = load_u32(p);
  float value = 0;
  std::memcpy(&value, &bits, sizeof value);
  return value;
}

void store_u32(std::string& out, std::uint32_t v) {
  for (int shift = 0; shift < 32; shift += 8) out += static_cast<char>((v >> shift) & 0xffu);
}

void store_f32(std::string& out, float value) {
  std::uint32_t bits = 0;
  std::memcpy(&bits, &value, sizeof bits);
  store_u32(out, bits);
}

bool iequals(std::string_view a, std::string_view b) {
  if (a.size() != b.size()) return false;
  for (std::size_t i = 0; i < a.size(); ++i) {
    if (std::tolower(static_cast<unsigned char>(a[i])) != std::tolower(static_cast<unsigned char>(b[i]))) {
      return false;
    }
  }
  return true;
}

std::string printable(std::string_view text) {
  std::string out;
  for (char c : text) {
    const auto u = static_cast<unsigned char>(c);
    if (u == 0) break;
    out += (u >= 0x20 && u < 0x7f) ? c : ' ';
  }
  const std::size_t last = out.find_last_not_of(' ');
  out.erase(last == std::string::npos ? 0 : last + 1);
  const std::size_t first = out.find_first_not_of(' ');
  return first == std::string::npos ? std::string() : out.substr(first);
}

// True when the file opens with the ascii keyword "solid" (any case, after blanks) and holds no
// NUL byte. Binary files almost always contain NULs (small counts, zero coordinates), and many
// binary writers start their header with "solid" too, so the keyword alone proves nothing.
bool looks_ascii(std::string_view bytes) {
  const std::size_t first = bytes.find_first_not_of(" \t\r\n");
  if (first == std::string_view::npos || !iequals(bytes.substr(first, 5), "solid")) return false;
  return bytes.find('\0') == std::string_view::npos;
}

void finish_info(GeometryData& data, FacetSink& sink, std::int64_t n_facets, Encoding encoding,
                 const std::string& type) {
  data.mesh.V = sink.welder.positions();
  data.mesh.F = Eigen::Map<const Triangles>(sink.triangles.data(),
                                            static_cast<Eigen::Index>(sink.triangles.size() / 3), 3);
  data.info.format = FileFormat::Stl;
  data.info.encoding = encoding;
  const bool binary = encoding != Encoding::Ascii;
  ElementInfo facet{"facet", n_facets,
                    {{"normal", binary ? type + "[3]" : type, ""}, {"vertices", binary ? type + "[9]" : type, ""}}};
  if (binary) facet.properties.push_back({"attribute_byte_count", "uint16", ""});
  data.info.elements.push_back(std::move(facet));
  data.info.elements.push_back(
      {"vertex", data.mesh.n_vertices(), {{"x", type, ""}, {"y", type, ""}, {"z", type, ""}}});
  if (n_facets == 0) data.diagnostics.push_back({"stl.no_facets", "the file holds no facets"});
  if (sink.n_degenerate > 0) {
    data.diagnostics.push_back({"stl.degenerate_facets",
                                std::to_string(sink.n_degenerate) +
                                    " facets repeat a vertex after exact welding (zero-area facets)"});
  }
  if (sink.n_normal_disagrees > 0) {
    data.diagnostics.push_back(
        {"stl.normals_disagree_with_winding",
         std::to_string(sink.n_normal_disagrees) + " of " + std::to_string(n_facets) +
             " facets store a normal pointing against their vertex winding; the winding is used"});
  }
}

GeometryData read_binary(std::string_view bytes, const std::string& path) {
  if (bytes.size() < kHeaderBytes + 4) {
    throw FileError(path, "", "too short for a binary STL (" + std::to_string(bytes.size()) +
                                  " bytes; the header alone is 84) and not an ascii STL (no 'solid')");
  }
  const std::uint32_t count = load_u32(bytes.data() + kHeaderBytes);
  const std::uint64_t expected = kHeaderBytes + 4 + std::uint64_t{kFacetBytes} * count;
  if (expected != bytes.size()) {
    const std::string claim = "header claims " + std::to_string(count) + " facets, which need " +
                              std::to_string(expected) + " bytes, but the file has " +
                              std::to_string(bytes.size());
    throw FileError::at_byte(path, static_cast<std::int64_t>(kHeaderBytes),
                             expected > bytes.size() ? claim + " (truncated, or not an STL)"
                                                     : claim + " (trailing data, or not an STL)");
  }
  GeometryData data;
  const std::string header = printable(bytes.substr(0, kHeaderBytes));
  if (!header.empty()) data.info.comments.push_back(header);
  FacetSink sink(count);
  for (std::uint32_t f = 0; f < count; ++f) {
    const std::size_t base = kHeaderBytes + 4 + std::size_t{kFacetBytes} * f;
    const char* p = bytes.data() + base;
    std::array<double, 3> normal{};
    for (std::size_t k = 0; k < 3; ++k) normal[k] = load_f32(p + 4 * k);
    std::array<std::array<double, 3>, 3> corners{};
    for (std::size_t c = 0; c < 3; ++c) {
      for (std::size_t k = 0; k < 3; ++k) {
        const std::size_t offset = 12 + 12 * c + 4 * k;
        const float value = load_f32(p + offset);
        if (!std::isfinite(value)) {
          throw FileError::at_byte(path, static_cast<std::int64_t>(base + offset),
                                   "facet " + std::to_string(f) + ": vertex coordinate is NaN or infinite");
        }
        corners[c][k] = value;
      }
    }
    sink.add(normal, corners);
  }
  finish_info(data, sink, count, Encoding::BinaryLittleEndian, "float32");
  return data;
}

class AsciiReader {
 public:
  AsciiReader(std::string_view bytes, const std::string& path) : cur_(bytes, path), sink_(bytes.size() / 200) {}

  GeometryData read() {
    GeometryData data;
    std::int64_t n_solids = 0;
    while (true) {
      const std::string_view word = next_word();
      if (word.empty()) break;
      if (!iequals(word, "solid")) {
        cur_.fail("expected 'solid'" + std::string(n_solids > 0 ? " or the end of the file" : "") +
                  ", found '" + quote_for_message(word) + "'");
      }
      ++n_solids;
      const std::string name = printable(cur_.rest_of_line());
      if (!name.empty()) data.info.comments.push_back("solid " + name);
      solid(name);
    }
    if (n_solids == 0) cur_.fail("no 'solid' found: the file is empty");
    finish_info(data, sink_, n_facets_, Encoding::Ascii, "ascii");
    data.info.n_polygons_triangulated = n_polygons_;
    return data;
  }

 private:
  // The next word, crossing line ends; "" at the end of the text.
  std::string_view next_word() {
    while (!cur_.at_end()) {
      const std::string_view word = cur_.token();
      if (!word.empty()) return word;
      cur_.next_line();
    }
    return {};
  }

  void expect(std::string_view keyword, std::string_view context) {
    const std::string_view word = next_word();
    if (word.empty()) {
      cur_.fail("file ends " + std::string(context) + " before '" + std::string(keyword) + "' (truncated?)");
    }
    if (!iequals(word, keyword)) {
      cur_.fail("expected '" + std::string(keyword) + "' " + std::string(context) + ", found '" +
                quote_for_message(word) + "'");
    }
  }

  double number(std::string_view what) {
    const std::string_view word = next_word();
    if (word.empty()) cur_.fail("file ends inside a facet, before its " + std::string(what) + " (truncated?)");
    double value = 0;
    if (!parse_double(word, value)) {
      cur_.fail("expected a number for the " + std::string(what) + ", found '" + quote_for_message(word) + "'");
    }
    return value;
  }

  void solid(const std::string& name) {
    while (true) {
      const std::string_view word = next_word();
      if (word.empty()) {
        cur_.fail("file ends inside solid '" + name + "' without 'endsolid' (truncated?)");
      }
      if (iequals(word, "endsolid")) {
        cur_.rest_of_line();
        return;
      }
      if (!iequals(word, "facet")) {
        cur_.fail("expected 'facet' or 'endsolid', found '" + quote_for_message(word) + "'");
      }
      facet();
    }
  }

  void facet() {
    expect("normal", "after 'facet'");
    std::array<double, 3> normal{};
    for (double& value : normal) value = number("facet normal");
    expect("outer", "in a facet");
    expect("loop", "after 'outer'");
    corners_.clear();
    while (true) {
      const std::string_view word = next_word();
      if (word.empty()) cur_.fail("file ends inside a facet's loop, before 'endloop' (truncated?)");
      if (iequals(word, "endloop")) break;
      if (!iequals(word, "vertex")) {
        cur_.fail("expected 'vertex' or 'endloop', found '" + quote_for_message(word) + "'");
      }
      std::array<double, 3> p{};
      for (double& value : p) value = number("vertex coordinates");
      if (!std::isfinite(p[0]) || !std::isfinite(p[1]) || !std::isfinite(p[2])) {
        cur_.fail("vertex coordinate is NaN or infinite");
      }
      corners_.push_back(p);
    }
    if (corners_.size() < 3) {
      cur_.fail("a facet needs 3 vertices, its loop has " + std::to_string(corners_.size()));
    }
    expect("endfacet", "after 'endloop'");
    ++n_facets_;
    // A few exporters write planar polygons in one loop: fan them like every other reader does.
    if (corners_.size() > 3) ++n_polygons_;
    for (std::size_t k = 1; k + 1 < corners_.size(); ++k) {
      sink_.add(normal, {corners_[0], corners_[k], corners_[k + 1]});
    }
  }

  TextCursor cur_;
  FacetSink sink_;
  std::vector<std::array<double, 3>> corners_;
  std::int64_t n_facets_ = 0;
  std::int64_t n_polygons_ = 0;
};

Eigen::Vector3d facet_normal(const MeshView& mesh, Eigen::Index f) {
  const Eigen::Vector3d a = mesh.V.row(mesh.F(f, 0)).transpose();
  const Eigen::Vector3d b = mesh.V.row(mesh.F(f, 1)).transpose();
  const Eigen::Vector3d c = mesh.V.row(mesh.F(f, 2)).transpose();
  const Eigen::Vector3d n = (b - a).cross(c - a);
  const double length = n.norm();
  // A zero-area facet gets the zero normal, which STL readers treat as "compute it yourself".
  return length > 0 ? Eigen::Vector3d(n / length) : Eigen::Vector3d::Zero();
}

// One line of free text for the header or the solid name.
std::string one_line(const std::vector<std::string>& comments) {
  std::string out;
  for (const std::string& comment : comments) {
    if (!out.empty()) out += "; ";
    out += comment;
  }
  for (char& c : out) {
    const auto u = static_cast<unsigned char>(c);
    if (u < 0x20 || u >= 0x7f) c = ' ';
  }
  return out;
}

std::string write_binary(const MeshView& mesh, const std::vector<std::string>& comments) {
  if (mesh.n_faces() > std::numeric_limits<std::uint32_t>::max()) {
    throw InvalidInput("write_stl: " + std::to_string(mesh.n_faces()) +
                       " faces exceed the binary STL limit of 2^32 - 1");
  }
  std::string header = comments.empty() ? std::string("binary STL written by osteon (float32)") : one_line(comments);
  // A binary header that starts with "solid" makes naive readers parse the file as ascii.
  const std::size_t first = header.find_first_not_of(' ');
  if (first != std::string::npos && iequals(std::string_view(header).substr(first, 5), "solid")) {
    header = "osteon: " + header;
  }
  header.resize(kHeaderBytes, ' ');
  std::string out;
  out.reserve(kHeaderBytes + 4 + kFacetBytes * static_cast<std::size_t>(mesh.n_faces()));
  out += header;
  store_u32(out, static_cast<std::uint32_t>(mesh.n_faces()));
  const auto to_float = [](double value, Eigen::Index vertex) {
    const auto f = static_cast<float>(value);
    if (!std::isfinite(f)) {
      throw InvalidInput("write_stl: vertex " + std::to_string(vertex) + " coordinate " + std::to_string(value) +
                         " is outside the float32 range of binary STL");
    }
    return f;
  };
  for (Eigen::Index f = 0; f < mesh.n_faces(); ++f) {
    const Eigen::Vector3d n = facet_normal(mesh, f);
    for (int k = 0; k < 3; ++k) store_f32(out, static_cast<float>(n[k]));
    for (int c = 0; c < 3; ++c) {
      const Eigen::Index v = mesh.F(f, c);
      for (int k = 0; k < 3; ++k) store_f32(out, to_float(mesh.V(v, k), v));
    }
    out += '\0';
    out += '\0';
  }
  return out;
}

std::string write_ascii(const MeshView& mesh, const std::vector<std::string>& comments) {
  std::string name = one_line(comments);
  if (name.empty()) name = "osteon";
  std::string out;
  out.reserve(static_cast<std::size_t>(mesh.n_faces()) * 250 + 64);
  out += "solid " + name + "\n";
  const auto append_xyz = [&out](const auto& row) {
    for (int k = 0; k < 3; ++k) {
      out += ' ';
      append_number(out, static_cast<double>(row[k]));
    }
  };
  for (Eigen::Index f = 0; f < mesh.n_faces(); ++f) {
    const Eigen::Vector3d n = facet_normal(mesh, f);
    out += "  facet normal";
    append_xyz(n);
    out += "\n    outer loop\n";
    for (int c = 0; c < 3; ++c) {
      out += "      vertex";
      append_xyz(mesh.V.row(mesh.F(f, c)));
      out += '\n';
    }
    out += "    endloop\n  endfacet\n";
  }
  out += "endsolid " + name + "\n";
  return out;
}

}  // namespace

GeometryData read_stl(std::string_view bytes, const std::string& path) {
  if (bytes.empty()) throw FileError(path, "", "file is empty");
  // The size identity is decisive: a binary file whose header starts with "solid" still
  // satisfies 84 + 50 n = size, while in an ascii file bytes 80..83 are text, which reads as a
  // count of at least 0x20202020 facets: the identity would need a file of 27 GB or more.
  if (bytes.size() >= kHeaderBytes + 4) {
    const std::uint32_t count = load_u32(bytes.data() + kHeaderBytes);
    if (kHeaderBytes + 4 + std::uint64_t{kFacetBytes} * count == bytes.size()) return read_binary(bytes, path);
  }
  if (looks_ascii(bytes)) return AsciiReader(bytes, path).read();
  return read_binary(bytes, path);
}

/// Binary STL stores float32: coordinates are rounded to 24-bit mantissas (an error of up to
/// 1.5e-5 mm at 500 mm, far below a laser scanner's 0.035 mm, but not a lossless round trip of
/// our doubles; the test StlRoundTrip.BinaryKeepsTopologyAndFloat32Positions pins this down).
/// The ascii encoding writes shortest round-trip doubles and is lossless. Facet normals are
/// computed from the winding; STL has no place for vertex normals, colours or scalars.
std::string write_stl(const MeshView& mesh, Encoding encoding, const std::vector<std::string>& comments) {
  if (encoding == Encoding::BinaryBigEndian) {
    throw InvalidInput("write_stl: binary STL is little-endian by definition; big endian was requested");
  }
  return encoding == Encoding::Ascii ? write_ascii(mesh, comments) : write_binary(mesh, comments);
}

}  // namespace osteon::detail
