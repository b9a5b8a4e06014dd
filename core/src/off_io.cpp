// Geomview OFF and its per-vertex variants: [ST][C][N]OFF (texture coordinates, colours,
// normals). The 4-dimensional (4OFF), n-dimensional other than 3 (nOFF) and binary OFF
// variants are refused by name.
//
// OFF is nominally free-form whitespace, but every writer puts one vertex or face per line, and
// reading by line is what lets colours with an optional alpha and face colours be told apart
// (and errors name the right line).
#include "detail/formats.h"
#include "detail/text_cursor.h"
#include "osteon/core/error.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <limits>
#include <string>
#include <string_view>
#include <vector>

namespace osteon::detail {
namespace {

struct Magic {
  bool texture = false;  // ST: s t per vertex
  bool colour = false;   // C: r g b [a] per vertex
  bool normal = false;   // N: nx ny nz per vertex
  bool four_d = false;   // 4: homogeneous coordinates
  bool n_dim = false;    // n: dimension given after the keyword
};

bool parse_magic(std::string_view word, Magic& magic) {
  std::size_t i = 0;
  if (word.substr(0, 2) == "ST") {
    magic.texture = true;
    i = 2;
  }
  if (i < word.size() && word[i] == 'C') magic.colour = true, ++i;
  if (i < word.size() && word[i] == 'N') magic.normal = true, ++i;
  if (i < word.size() && word[i] == '4') magic.four_d = true, ++i;
  if (i < word.size() && word[i] == 'n') magic.n_dim = true, ++i;
  return word.substr(i) == "OFF";
}

class OffReader {
 public:
  OffReader(std::string_view bytes, const std::string& path) : bytes_(bytes), path_(path), cur_(bytes, path) {}

  GeometryData read() {
    if (!seek_content()) throw FileError(path_, "", "no OFF header: the file holds only blanks and comments");
    header();
    check_counts_fit();
    read_vertices();
    read_faces();
    if (seek_content()) {
      data_.diagnostics.push_back({"off.trailing_data", "data after the last declared face (from line " +
                                                            std::to_string(cur_.line()) + ") is ignored"});
    }
    return finish();
  }

 private:
  // Moves to the next line that holds a token other than a comment; false at the end.
  bool seek_content() {
    while (!cur_.at_end()) {
      if (!cur_.at_line_end() && bytes_[cur_.offset()] != '#') return true;
      cur_.next_line();
    }
    return false;
  }

  // The next token on the current line, or "" at the line end or a '#' comment.
  std::string_view next_token() {
    const std::string_view token = cur_.token();
    if (!token.empty() && token.front() == '#') {
      cur_.rest_of_line();
      return {};
    }
    return token;
  }

  std::int64_t count(std::string_view token, std::string_view what) {
    if (token.empty()) cur_.fail("the counts line needs the " + std::string(what) + " count");
    std::int64_t value = 0;
    if (!parse_int(token, value)) {
      cur_.fail("expected the " + std::string(what) + " count (an integer), found '" + quote_for_message(token) + "'");
    }
    if (value < 0 || value > std::numeric_limits<std::int32_t>::max()) {
      cur_.fail(std::string(what) + " count " + std::to_string(value) + " is out of range [0, 2^31)");
    }
    return value;
  }

  // The tokens of the current line up to a comment; the cursor stays on the line.
  std::vector<std::string_view> line_tokens() {
    std::vector<std::string_view> tokens;
    for (std::string_view token = next_token(); !token.empty(); token = next_token()) tokens.push_back(token);
    return tokens;
  }

  // The tokens of the next content line, failing with `missing` at the end of the file.
  std::vector<std::string_view> next_line_tokens(const std::string& missing) {
    cur_.next_line();
    if (!seek_content()) cur_.fail(missing);
    return line_tokens();
  }

  void header() {
    std::vector<std::string_view> tokens = line_tokens();
    std::size_t t = 0;
    const std::string word(tokens[0]);
    std::int64_t ignored = 0;
    if (parse_magic(word, magic_)) {
      t = 1;
      if (magic_.four_d) cur_.fail("4-dimensional OFF ('" + word + "') is not supported");
      if (magic_.n_dim) {
        if (t == tokens.size()) {
          tokens = next_line_tokens("file ends after '" + word + "', before the dimension");
          t = 0;
        }
        const std::int64_t dimension = count(tokens[t++], "dimension");
        if (dimension != 3) {
          cur_.fail("'" + word + "' with dimension " + std::to_string(dimension) + " is not supported (only 3)");
        }
      }
      if (t < tokens.size() && tokens[t] == "BINARY") {
        cur_.fail("binary OFF ('" + word + " BINARY') is not supported");
      }
      if (t == tokens.size()) {
        tokens = next_line_tokens("file ends after the OFF header, before the counts line");
        t = 0;
      }
    } else if (parse_int(word, ignored)) {
      // The keyword is optional in Geomview's format: this line is already the counts line.
      data_.diagnostics.push_back({"off.no_header_keyword", "no 'OFF' keyword: read as plain OFF"});
    } else {
      cur_.fail("expected an OFF header ('OFF', 'COFF', 'NOFF', 'CNOFF', ...), found '" +
                quote_for_message(word) + "'");
    }
    counts_line_ = cur_.line();
    if (tokens.size() - t < 2) cur_.fail("the counts line needs 'vertices faces [edges]'");
    if (tokens.size() - t > 3) cur_.fail("the counts line holds more than 'vertices faces edges'");
    n_vertices_ = count(tokens[t], "vertex");
    n_faces_ = count(tokens[t + 1], "face");
    // The edge count is ignored (as Geomview does), but it must be a number.
    if (tokens.size() - t == 3) count(tokens[t + 2], "edge");
    cur_.next_line();
  }

  void check_counts_fit() {
    // The shortest vertex line is "0 0 0\n" (6 bytes) and the shortest face "3 0 1 2\n" (8).
    const std::int64_t need = 6 * n_vertices_ + 8 * n_faces_ - 1;
    const auto remaining = static_cast<std::int64_t>(bytes_.size() - cur_.offset());
    if (n_vertices_ + n_faces_ > 0 && need > remaining) {
      throw FileError::at_line(path_, counts_line_,
                               "header claims " + std::to_string(n_vertices_) + " vertices and " +
                                   std::to_string(n_faces_) + " faces, which need at least " +
                                   std::to_string(need) + " bytes, but only " + std::to_string(remaining) +
                                   " bytes follow");
    }
  }

  void read_vertices() {
    const std::size_t n = static_cast<std::size_t>(n_vertices_);
    positions_.reserve(3 * n);
    if (magic_.normal) normals_.reserve(3 * n);
    if (magic_.colour) colours_.reserve(4 * n);
    const int fixed = (magic_.normal ? 3 : 0) + (magic_.texture ? 2 : 0);
    std::array<double, 16> extra{};
    for (std::size_t i = 0; i < n; ++i) {
      if (!seek_content()) {
        cur_.fail("file ends after " + std::to_string(i) + " of " + std::to_string(n) + " vertices (truncated?)");
      }
      std::array<double, 3> p{};
      for (double& value : p) value = number("a vertex coordinate");
      if (!std::isfinite(p[0]) || !std::isfinite(p[1]) || !std::isfinite(p[2])) {
        cur_.fail("vertex coordinate is NaN or infinite");
      }
      positions_.insert(positions_.end(), p.begin(), p.end());
      int n_extra = 0;
      for (std::string_view token = next_token(); !token.empty(); token = next_token()) {
        if (n_extra == static_cast<int>(extra.size())) cur_.fail("too many values on a vertex line");
        if (!parse_double(token, extra[static_cast<std::size_t>(n_extra)])) {
          cur_.fail("expected a number on a vertex line, found '" + quote_for_message(token) + "'");
        }
        ++n_extra;
      }
      const int n_colour = n_extra - fixed;
      const bool ok = magic_.colour ? (n_colour == 3 || n_colour == 4) : n_colour == 0;
      if (!ok) {
        cur_.fail("a " + keyword() + " vertex line holds x y z" + layout() + ", found " +
                  std::to_string(3 + n_extra) + " numbers");
      }
      std::size_t k = 0;
      if (magic_.normal) {
        std::array<double, 3> n3{extra[0], extra[1], extra[2]};
        if (!std::isfinite(n3[0]) || !std::isfinite(n3[1]) || !std::isfinite(n3[2])) {
          cur_.fail("vertex normal is NaN or infinite");
        }
        normalise_unless_unit(n3.data());
        normals_.insert(normals_.end(), n3.begin(), n3.end());
        k = 3;
      }
      if (magic_.colour) {
        std::array<double, 4> rgba{0, 0, 0, -1};
        for (int c = 0; c < n_colour; ++c) {
          const double value = extra[k + static_cast<std::size_t>(c)];
          if (!std::isfinite(value)) cur_.fail("vertex colour is NaN or infinite");
          rgba[static_cast<std::size_t>(c)] = value;
          max_colour_ = std::max(max_colour_, value);
        }
        colours_.insert(colours_.end(), rgba.begin(), rgba.begin() + 3);
      }
      cur_.next_line();
    }
  }

  void read_faces() {
    const auto n_v = static_cast<std::int32_t>(n_vertices_);
    std::vector<std::int32_t> corners;
    for (std::int64_t f = 0; f < n_faces_; ++f) {
      if (!seek_content()) {
        cur_.fail("file ends after " + std::to_string(f) + " of " + std::to_string(n_faces_) +
                  " faces (truncated?)");
      }
      const std::string_view size_token = next_token();
      std::int64_t size = 0;
      if (!parse_int(size_token, size)) {
        cur_.fail("expected a face's vertex count, found '" + quote_for_message(size_token) + "'");
      }
      if (size < 3) cur_.fail("a face needs at least 3 vertices, found " + std::to_string(size));
      corners.clear();
      for (std::int64_t k = 0; k < size; ++k) {
        const std::string_view token = next_token();
        if (token.empty()) {
          cur_.fail("face declares " + std::to_string(size) + " vertices but the line ends after " +
                    std::to_string(k));
        }
        std::int64_t index = 0;
        if (!parse_int(token, index)) {
          cur_.fail("expected a vertex index, found '" + quote_for_message(token) + "'");
        }
        if (index < 0 || index >= n_v) {
          cur_.fail("vertex index " + std::to_string(index) + " is out of range [0, " + std::to_string(n_v) + ")");
        }
        corners.push_back(static_cast<std::int32_t>(index));
      }
      // What may follow is a face colour: a colour-map index, or r g b [a].
      int n_colour = 0;
      for (std::string_view token = next_token(); !token.empty(); token = next_token()) {
        double ignored = 0;
        if (!parse_double(token, ignored)) {
          cur_.fail("expected a face colour after the vertex indices, found '" + quote_for_message(token) + "'");
        }
        ++n_colour;
      }
      if (n_colour == 2 || n_colour > 4) {
        cur_.fail("a face line holds n, n indices and an optional colour (1, 3 or 4 numbers); found " +
                  std::to_string(n_colour) + " numbers after the indices");
      }
      if (n_colour > 0) ++n_face_colours_;
      if (size > 3) ++n_polygons_;
      // Fan from the first corner: exact for the convex polygons OFF writers produce.
      for (std::size_t k = 1; k + 1 < corners.size(); ++k) {
        triangles_.insert(triangles_.end(), {corners[0], corners[k], corners[k + 1]});
      }
      cur_.next_line();
    }
  }

  double number(const char* what) {
    const std::string_view token = next_token();
    if (token.empty()) cur_.fail(std::string("the line ends before ") + what);
    double value = 0;
    if (!parse_double(token, value)) {
      cur_.fail(std::string("expected ") + what + ", found '" + quote_for_message(token) + "'");
    }
    return value;
  }

  std::string keyword() const {
    return std::string(magic_.texture ? "ST" : "") + (magic_.colour ? "C" : "") + (magic_.normal ? "N" : "") + "OFF";
  }

  std::string layout() const {
    return std::string(magic_.normal ? " nx ny nz" : "") + (magic_.colour ? " r g b [a]" : "") +
           (magic_.texture ? " s t" : "");
  }

  GeometryData finish() {
    TriMesh& mesh = data_.mesh;
    const auto n_v = static_cast<Eigen::Index>(n_vertices_);
    mesh.V = Eigen::Map<const Points3>(positions_.data(), n_v, 3);
    mesh.F = Eigen::Map<const Triangles>(triangles_.data(), static_cast<Eigen::Index>(triangles_.size() / 3), 3);
    if (magic_.normal) mesh.N = Eigen::Map<const Points3>(normals_.data(), n_v, 3);
    if (magic_.colour) {
      // Geomview writes 0..1 floats, MeshLab 0..255 integers (always with alpha 255): any value
      // above 1 means integers.
      const double scale = max_colour_ > 1.0 ? 1.0 : 255.0;
      mesh.C.resize(n_v, 3);
      for (Eigen::Index i = 0; i < 3 * n_v; ++i) {
        const double value = std::clamp(std::round(colours_[static_cast<std::size_t>(i)] * scale), 0.0, 255.0);
        mesh.C(i / 3, i % 3) = static_cast<std::uint8_t>(value);
      }
    }
    data_.info.format = FileFormat::Off;
    data_.info.encoding = Encoding::Ascii;
    data_.info.n_polygons_triangulated = n_polygons_;
    ElementInfo vertex{"vertex", n_vertices_, {{"x", "ascii", ""}, {"y", "ascii", ""}, {"z", "ascii", ""}}};
    if (magic_.normal) {
      for (const char* name : {"nx", "ny", "nz"}) vertex.properties.push_back({name, "ascii", ""});
    }
    if (magic_.colour) {
      for (const char* name : {"red", "green", "blue"}) vertex.properties.push_back({name, "ascii", ""});
    }
    if (magic_.texture) {
      for (const char* name : {"s", "t"}) vertex.properties.push_back({name, "ascii", ""});
    }
    data_.info.elements.push_back(std::move(vertex));
    data_.info.elements.push_back({"face", n_faces_, {{"vertex_indices", "ascii", "ascii"}}});
    if (magic_.texture) {
      data_.diagnostics.push_back({"off.texture_ignored", "per-vertex texture coordinates (ST) are ignored"});
    }
    if (n_face_colours_ > 0) {
      data_.diagnostics.push_back({"off.face_colours_ignored",
                                   std::to_string(n_face_colours_) + " face colours are ignored"});
    }
    return std::move(data_);
  }

  std::string_view bytes_;
  const std::string& path_;
  TextCursor cur_;
  GeometryData data_;
  Magic magic_;
  std::int64_t counts_line_ = 0;
  std::int64_t n_vertices_ = 0, n_faces_ = 0;
  std::vector<double> positions_, normals_, colours_;
  std::vector<std::int32_t> triangles_;
  double max_colour_ = 0;
  std::int64_t n_face_colours_ = 0, n_polygons_ = 0;
};

}  // namespace

GeometryData read_off(std::string_view bytes, const std::string& path) { return OffReader(bytes, path).read(); }

std::string write_off(const MeshView& mesh, const std::vector<std::string>& comments) {
  std::string out;
  out.reserve(static_cast<std::size_t>(mesh.n_vertices()) * (mesh.has_normals() ? 120 : 60) +
              static_cast<std::size_t>(mesh.n_faces()) * 32 + 64);
  // Geomview's order of prefixes is [ST][C][N]: colours before normals in the keyword.
  out += mesh.has_colors() ? "C" : "";
  out += mesh.has_normals() ? "N" : "";
  out += "OFF\n";
  // Comments after the keyword: simple readers expect the keyword on the first line.
  for (const std::string& comment : comments) {
    out += "# ";
    for (char c : comment) {
      out += c;
      if (c == '\n') out += "# ";
    }
    out += '\n';
  }
  append_number(out, std::int64_t{mesh.n_vertices()});
  out += ' ';
  append_number(out, std::int64_t{mesh.n_faces()});
  out += " 0\n";
  for (Eigen::Index i = 0; i < mesh.n_vertices(); ++i) {
    append_row(out, mesh.V, i, false);
    if (mesh.has_normals()) append_row(out, mesh.N, i, true);
    if (mesh.has_colors()) {
      // 0..255 integers with alpha 255, as MeshLab writes: the 255 keeps the file unambiguous
      // for readers that tell 0..1 floats from integers by the largest value.
      for (int k = 0; k < 3; ++k) {
        out += ' ';
        append_number(out, std::int64_t{mesh.C(i, k)});
      }
      out += " 255";
    }
    out += '\n';
  }
  for (Eigen::Index f = 0; f < mesh.n_faces(); ++f) {
    out += '3';
    for (int k = 0; k < 3; ++k) {
      out += ' ';
      append_number(out, std::int64_t{mesh.F(f, k)});
    }
    out += '\n';
  }
  return out;
}

}  // namespace osteon::detail
