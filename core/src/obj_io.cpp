// Wavefront OBJ: the polygon subset (v, vn, f); everything about materials, texture
// coordinates, groups and free-form geometry is accepted and ignored.
//
// Vertex identity is kept exactly as the file numbers it: OBJ attaches normals to face corners,
// and splitting a vertex whose corners disagree would change the topology that later modules
// measure, so a vertex keeps the first normal it is used with.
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

// Statements a triangle mesh has no place for: groups, materials, smoothing and display
// attributes are dropped silently; free-form geometry (curves, surfaces) is counted in a
// diagnostic because it is geometry the user may expect to see.
constexpr std::array<std::string_view, 13> kSilentStatements = {
    "o", "g", "s", "usemtl", "mtllib", "maplib", "usemap", "lod", "bevel", "c_interp", "d_interp",
    "shadow_obj", "trace_obj"};
constexpr std::array<std::string_view, 18> kFreeformStatements = {
    "vp", "cstype", "deg", "bmat", "step", "curv", "curv2", "surf", "parm", "trim", "hole", "scrv",
    "sp", "end", "con", "mg", "ctech", "stech"};

template <std::size_t N>
bool contains(const std::array<std::string_view, N>& list, std::string_view keyword) {
  return std::find(list.begin(), list.end(), keyword) != list.end();
}

// The next token of the statement, or "" at the line end or at a trailing '#' comment.
std::string_view next_token(TextCursor& cur) {
  const std::string_view token = cur.token();
  if (!token.empty() && token.front() == '#') {
    cur.rest_of_line();
    return {};
  }
  return token;
}

// A corner whose vertex or normal is defined later in the file (resolved at the end).
struct Deferred {
  std::int64_t vertex;  // 0-based
  std::int64_t normal;  // 0-based
};

class ObjReader {
 public:
  ObjReader(std::string_view bytes, const std::string& path) : bytes_(bytes), path_(path) {}

  GeometryData read() {
    TextCursor cur(bytes_, path_);
    while (!cur.at_end()) {
      const std::size_t start = cur.offset();
      std::size_t end = bytes_.find('\n', start);
      if (end == std::string_view::npos) end = bytes_.size();
      std::size_t last = end;
      while (last > start && bytes_[last - 1] == '\r') --last;
      if (last > start && bytes_[last - 1] == '\\') {
        read_continued(cur);
      } else {
        statement(cur);
        cur.next_line();
      }
    }
    return finish();
  }

 private:
  // A statement split over several lines with trailing backslashes is joined into one line
  // (the backslash and newline become a space) and parsed with the first line's number.
  void read_continued(TextCursor& cur) {
    const std::int64_t first_line = cur.line();
    std::string joined;
    while (true) {
      std::string_view line = cur.rest_of_line();
      const bool continues = !line.empty() && line.back() == '\\';
      if (continues) line.remove_suffix(1);
      joined.append(line);
      joined.push_back(' ');
      cur.next_line();
      if (!continues || cur.at_end()) break;
    }
    TextCursor sub(joined, path_, first_line);
    statement(sub);
  }

  void statement(TextCursor& cur) {
    const std::string_view keyword = cur.token();
    if (keyword.empty()) return;
    if (keyword.front() == '#') {
      std::string_view text = cur.rest_of_line();
      if (!seen_statement_) {
        std::string comment(keyword.substr(1));
        comment.append(text);
        const std::size_t first = comment.find_first_not_of(" \t");
        data_.info.comments.push_back(first == std::string::npos ? std::string() : comment.substr(first));
      }
      return;
    }
    seen_statement_ = true;
    if (keyword == "v") {
      vertex(cur);
    } else if (keyword == "vn") {
      normal(cur);
    } else if (keyword == "f") {
      face(cur);
    } else if (keyword == "l") {
      ++n_lines_;
    } else if (keyword == "p") {
      ++n_points_;
    } else if (keyword == "vt") {
      ++n_texcoords_;
    } else if (contains(kFreeformStatements, keyword)) {
      ++n_freeform_;
    } else if (!contains(kSilentStatements, keyword)) {
      cur.fail("unknown OBJ statement '" + quote_for_message(keyword) +
               "' (expected v, vn, vt, f, l, p, o, g, s, usemtl, mtllib or a '#' comment)");
    }
  }

  void vertex(TextCursor& cur) {
    std::array<double, 6> values{};
    std::size_t n = 0;
    for (std::string_view token = next_token(cur); !token.empty(); token = next_token(cur)) {
      if (n == values.size()) {
        cur.fail("too many numbers on a 'v' line (expected x y z, x y z w or x y z r g b)");
      }
      if (!parse_double(token, values[n])) {
        cur.fail("expected a number on a 'v' line, found '" + quote_for_message(token) + "'");
      }
      ++n;
    }
    if (n != 3 && n != 4 && n != 6) {
      cur.fail("a 'v' line needs x y z, x y z w or x y z r g b, found " + std::to_string(n) + " numbers");
    }
    if (!std::isfinite(values[0]) || !std::isfinite(values[1]) || !std::isfinite(values[2])) {
      cur.fail("vertex coordinate is NaN or infinite");
    }
    if (n == 4 && values[3] != 1.0) ++n_weighted_;
    positions_.insert(positions_.end(), values.begin(), values.begin() + 3);
    if (n == 6) {
      for (std::size_t k = 3; k < 6; ++k) {
        if (!std::isfinite(values[k])) cur.fail("vertex colour is NaN or infinite");
        max_colour_ = std::max(max_colour_, values[k]);
      }
      colours_.insert(colours_.end(), values.begin() + 3, values.begin() + 6);
    }
    vertex_normal_.push_back(-1);
    conflicted_.push_back(false);
  }

  void normal(TextCursor& cur) {
    std::array<double, 3> n{};
    for (double& value : n) {
      const std::string_view token = next_token(cur);
      if (token.empty()) cur.fail("a 'vn' line needs 3 numbers (nx ny nz)");
      if (!parse_double(token, value)) {
        cur.fail("expected a number on a 'vn' line, found '" + quote_for_message(token) + "'");
      }
    }
    if (!next_token(cur).empty()) cur.fail("a 'vn' line needs exactly 3 numbers (nx ny nz)");
    if (!std::isfinite(n[0]) || !std::isfinite(n[1]) || !std::isfinite(n[2])) {
      cur.fail("normal component is NaN or infinite");
    }
    normalise_unless_unit(n.data());
    normals_.insert(normals_.end(), n.begin(), n.end());
  }

  // Resolves a 1-based (or negative, relative) OBJ index to 0-based. Positive indices may point
  // forward (some exporters write faces first); they are checked against the final count.
  std::int64_t resolve(TextCursor& cur, std::string_view text, std::int64_t defined_so_far,
                       const char* what, std::int64_t& max_index, std::int64_t& max_index_line) {
    std::int64_t index = 0;
    if (!parse_int(text, index)) {
      cur.fail(std::string("expected a ") + what + " index, found '" + quote_for_message(text) + "'");
    }
    if (index == 0) cur.fail(std::string(what) + " index 0 is invalid: OBJ indices start at 1");
    if (index < 0) {
      if (-index > defined_so_far) {
        cur.fail("relative " + std::string(what) + " index " + std::to_string(index) +
                 " points before the first " + what + " (" + std::to_string(defined_so_far) +
                 " defined so far)");
      }
      return defined_so_far + index;
    }
    if (index > std::numeric_limits<std::int32_t>::max()) {
      cur.fail(std::string(what) + " index " + std::to_string(index) + " is out of range");
    }
    if (index > max_index) {
      max_index = index;
      max_index_line = cur.line();
    }
    return index - 1;
  }

  void face(TextCursor& cur) {
    corners_.clear();
    const auto n_v = static_cast<std::int64_t>(vertex_normal_.size());
    const auto n_n = static_cast<std::int64_t>(normals_.size() / 3);
    for (std::string_view token = next_token(cur); !token.empty(); token = next_token(cur)) {
      const std::size_t slash1 = token.find('/');
      const std::string_view v_text = token.substr(0, slash1);
      std::string_view n_text;
      if (slash1 != std::string_view::npos) {
        const std::size_t slash2 = token.find('/', slash1 + 1);
        if (slash2 != std::string_view::npos) {
          n_text = token.substr(slash2 + 1);
          if (n_text.find('/') != std::string_view::npos) {
            cur.fail("face corner '" + quote_for_message(token) + "' has more than three parts (v/t/n)");
          }
        }
      }
      const std::int64_t v = resolve(cur, v_text, n_v, "vertex", max_vertex_index_, max_vertex_line_);
      std::int64_t n = -1;
      if (!n_text.empty()) n = resolve(cur, n_text, n_n, "normal", max_normal_index_, max_normal_line_);
      corners_.push_back(v);
      if (n >= 0) {
        if (v < n_v && n < n_n) {
          assign_normal(v, n);
        } else {
          deferred_.push_back({v, n});
        }
      }
    }
    if (corners_.size() < 3) {
      cur.fail("a face needs at least 3 vertices, found " + std::to_string(corners_.size()));
    }
    ++n_faces_in_file_;
    if (corners_.size() > 3) ++n_polygons_triangulated_;
    // Fan from the first corner: exact for the convex polygons scanners and exporters write.
    for (std::size_t k = 1; k + 1 < corners_.size(); ++k) {
      triangles_.push_back(static_cast<std::int32_t>(corners_[0]));
      triangles_.push_back(static_cast<std::int32_t>(corners_[k]));
      triangles_.push_back(static_cast<std::int32_t>(corners_[k + 1]));
    }
  }

  bool same_normal(std::int64_t a, std::int64_t b) const {
    const auto ia = static_cast<std::size_t>(3 * a);
    const auto ib = static_cast<std::size_t>(3 * b);
    return normals_[ia] == normals_[ib] && normals_[ia + 1] == normals_[ib + 1] &&
           normals_[ia + 2] == normals_[ib + 2];
  }

  void assign_normal(std::int64_t v, std::int64_t n) {
    std::int64_t& current = vertex_normal_[static_cast<std::size_t>(v)];
    if (current < 0) {
      current = n;
    } else if (current != n && !same_normal(current, n) && !conflicted_[static_cast<std::size_t>(v)]) {
      conflicted_[static_cast<std::size_t>(v)] = true;
      ++n_conflicting_vertices_;
    }
  }

  void add_diagnostic(std::string code, std::string message) {
    data_.diagnostics.push_back({std::move(code), std::move(message)});
  }

  GeometryData finish() {
    const auto n_v = static_cast<std::int64_t>(vertex_normal_.size());
    const auto n_n = static_cast<std::int64_t>(normals_.size() / 3);
    if (max_vertex_index_ > n_v) {
      throw FileError::at_line(path_, max_vertex_line_,
                               "vertex index " + std::to_string(max_vertex_index_) +
                                   " is out of range: the file defines " + std::to_string(n_v) +
                                   " vertices");
    }
    if (max_normal_index_ > n_n) {
      throw FileError::at_line(path_, max_normal_line_,
                               "normal index " + std::to_string(max_normal_index_) +
                                   " is out of range: the file defines " + std::to_string(n_n) +
                                   " normals");
    }
    for (const Deferred& d : deferred_) assign_normal(d.vertex, d.normal);

    TriMesh& mesh = data_.mesh;
    mesh.V = Eigen::Map<const Points3>(positions_.data(), n_v, 3);
    mesh.F = Eigen::Map<const Triangles>(triangles_.data(), static_cast<Eigen::Index>(triangles_.size() / 3), 3);
    set_normals(n_v, n_n);
    set_colours(n_v);

    data_.info.format = FileFormat::Obj;
    data_.info.encoding = Encoding::Ascii;
    data_.info.n_polygons_triangulated = n_polygons_triangulated_;
    ElementInfo vertex{"vertex", n_v, {{"x", "ascii", ""}, {"y", "ascii", ""}, {"z", "ascii", ""}}};
    if (mesh.has_colors()) {
      for (const char* name : {"red", "green", "blue"}) vertex.properties.push_back({name, "ascii", ""});
    }
    data_.info.elements.push_back(std::move(vertex));
    if (n_n > 0) {
      data_.info.elements.push_back(
          {"normal", n_n, {{"nx", "ascii", ""}, {"ny", "ascii", ""}, {"nz", "ascii", ""}}});
    }
    if (n_texcoords_ > 0) {
      data_.info.elements.push_back({"texcoord", n_texcoords_, {{"u", "ascii", ""}, {"v", "ascii", ""}}});
    }
    data_.info.elements.push_back({"face", n_faces_in_file_, {{"vertex_indices", "ascii", "ascii"}}});

    if (n_lines_ > 0 || n_points_ > 0) {
      add_diagnostic("obj.lines_points_ignored",
                     "ignored " + std::to_string(n_lines_) + " 'l' (polyline) and " +
                         std::to_string(n_points_) + " 'p' (point) statements: only faces are read");
    }
    if (n_freeform_ > 0) {
      add_diagnostic("obj.freeform_ignored", "ignored " + std::to_string(n_freeform_) +
                                                 " free-form geometry or display statements");
    }
    if (n_weighted_ > 0) {
      add_diagnostic("obj.vertex_weight_ignored",
                     std::to_string(n_weighted_) +
                         " 'v' lines carry a weight w != 1, which is ignored (x y z are used as written)");
    }
    return std::move(data_);
  }

  void set_normals(std::int64_t n_v, std::int64_t n_n) {
    TriMesh& mesh = data_.mesh;
    const bool any_corner_normal =
        std::any_of(vertex_normal_.begin(), vertex_normal_.end(), [](std::int64_t n) { return n >= 0; });
    if (!any_corner_normal) {
      // Point-set OBJ files (v + vn, no faces) pair the i-th normal with the i-th vertex.
      if (triangles_.empty() && n_n == n_v && n_v > 0) {
        mesh.N = Eigen::Map<const Points3>(normals_.data(), n_v, 3);
        add_diagnostic("obj.normals_by_position",
                       "no faces: the i-th 'vn' is taken as the normal of the i-th vertex");
      }
      return;
    }
    const auto missing = std::count(vertex_normal_.begin(), vertex_normal_.end(), std::int64_t{-1});
    if (missing > 0) {
      add_diagnostic("obj.normals_incomplete",
                     std::to_string(missing) + " of " + std::to_string(n_v) +
                         " vertices get no normal from any face corner: vertex normals dropped");
      return;
    }
    mesh.N.resize(n_v, 3);
    for (std::int64_t v = 0; v < n_v; ++v) {
      const auto n = static_cast<std::size_t>(vertex_normal_[static_cast<std::size_t>(v)]);
      mesh.N.row(v) << normals_[3 * n], normals_[3 * n + 1], normals_[3 * n + 2];
    }
    if (n_conflicting_vertices_ > 0) {
      add_diagnostic("obj.conflicting_normals",
                     std::to_string(n_conflicting_vertices_) +
                         " vertices are used with different normals by different faces (a crease or "
                         "seam); each keeps the first normal it is used with and is not split");
    }
  }

  void set_colours(std::int64_t n_v) {
    const auto n_coloured = static_cast<std::int64_t>(colours_.size() / 3);
    if (n_coloured == 0) return;
    if (n_coloured != n_v) {
      add_diagnostic("obj.colours_incomplete", std::to_string(n_coloured) + " of " + std::to_string(n_v) +
                                                   " vertices have a colour: vertex colours dropped");
      return;
    }
    // MeshLab writes 0..1 floats; a few exporters write 0..255. A value above 1 settles it.
    const double scale = max_colour_ > 1.0 ? 1.0 : 255.0;
    if (scale == 1.0) {
      add_diagnostic("obj.colours_0_255", "vertex colours exceed 1 and are read as 0..255 values");
    }
    Colors& C = data_.mesh.C;
    C.resize(n_v, 3);
    for (std::int64_t i = 0; i < 3 * n_v; ++i) {
      const double value = std::clamp(std::round(colours_[static_cast<std::size_t>(i)] * scale), 0.0, 255.0);
      C(i / 3, i % 3) = static_cast<std::uint8_t>(value);
    }
  }

  std::string_view bytes_;
  const std::string& path_;
  GeometryData data_;
  bool seen_statement_ = false;

  std::vector<double> positions_;
  std::vector<double> colours_;
  std::vector<double> normals_;
  std::vector<std::int64_t> vertex_normal_;  // per vertex: index into normals_/3, or -1
  std::vector<bool> conflicted_;             // per vertex: already counted as conflicting
  std::vector<std::int32_t> triangles_;
  std::vector<std::int64_t> corners_;
  std::vector<Deferred> deferred_;
  double max_colour_ = 0;

  std::int64_t max_vertex_index_ = 0, max_vertex_line_ = 0;
  std::int64_t max_normal_index_ = 0, max_normal_line_ = 0;
  std::int64_t n_faces_in_file_ = 0, n_polygons_triangulated_ = 0;
  std::int64_t n_lines_ = 0, n_points_ = 0, n_texcoords_ = 0, n_freeform_ = 0, n_weighted_ = 0;
  std::int64_t n_conflicting_vertices_ = 0;
};

}  // namespace

GeometryData read_obj(std::string_view bytes, const std::string& path) {
  return ObjReader(bytes, path).read();
}

std::string write_obj(const MeshView& mesh, const std::vector<std::string>& comments) {
  std::string out;
  out.reserve(static_cast<std::size_t>(mesh.n_vertices()) * (mesh.has_normals() ? 120 : 60) +
              static_cast<std::size_t>(mesh.n_faces()) * 40 + 64);
  for (const std::string& comment : comments) {
    // One '#' per physical line: a newline inside a comment must not start a statement.
    out += "# ";
    for (char c : comment) {
      out += c;
      if (c == '\n') out += "# ";
    }
    out += '\n';
  }
  for (Eigen::Index i = 0; i < mesh.n_vertices(); ++i) {
    out += 'v';
    append_row(out, mesh.V, i, true);
    if (mesh.has_colors()) {
      // MeshLab's per-vertex colour extension: 0..1 floats after x y z.
      for (int k = 0; k < 3; ++k) {
        out += ' ';
        append_number(out, static_cast<double>(mesh.C(i, k)) / 255.0);
      }
    }
    out += '\n';
  }
  if (mesh.has_normals()) {
    for (Eigen::Index i = 0; i < mesh.n_vertices(); ++i) {
      out += "vn";
      append_row(out, mesh.N, i, true);
      out += '\n';
    }
  }
  for (Eigen::Index f = 0; f < mesh.n_faces(); ++f) {
    out += 'f';
    for (int k = 0; k < 3; ++k) {
      const std::int64_t index = std::int64_t{mesh.F(f, k)} + 1;
      out += ' ';
      append_number(out, index);
      if (mesh.has_normals()) {
        out += "//";
        append_number(out, index);
      }
    }
    out += '\n';
  }
  return out;
}

}  // namespace osteon::detail
