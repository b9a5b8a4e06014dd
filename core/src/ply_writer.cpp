// PLY writer: ascii, binary little endian and binary big endian.
//
// Layout written (the reader in ply_reader.cpp maps it back onto the same TriMesh):
//   element vertex: double x y z; double nx ny nz (when normals); uchar red green blue (when
//                   colours); one double property per vertex scalar field, in order.
//   element face:   list uchar int vertex_indices; one double property per face scalar field
//                   (omitted entirely when the mesh has no faces, as point-cloud PLYs are).
// Coordinates and normals are written as double, not float: the suite promises that a number
// it writes can be read back bit for bit (reconstructions and metrics must be reproducible
// from their files), and float would round every coordinate to ~7 digits (0.06 µm at 500 mm,
// and normals to ~1e-7). The cost is 2x the size of a float file, which tools like MeshLab,
// CloudCompare and Open3D all read. Ascii numbers are the shortest strings that round-trip.
// On request (WriteOptions::float32_when_exact), positions and normals that are all exactly
// float32 values (a float scan read back unscaled) are written as float32: same values, the
// input's type, half the bytes.
// Comments are written as `comment TEXT` lines, except those starting with "obj_info ", which
// the reader reports verbatim for obj_info lines and which are written back as obj_info lines;
// line breaks inside a comment are replaced by spaces (they would end the header line).
#include "detail/formats.h"
#include "osteon/core/error.h"
#include "osteon/core/memory.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <array>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <string>
#include <string_view>
#include <vector>

namespace osteon::detail {
namespace {

constexpr bool kHostIsLittleEndian = __BYTE_ORDER__ == __ORDER_LITTLE_ENDIAN__;

// PLY property names are single words; names that the reader maps onto V, N or C would not
// come back as scalar fields.
void check_property_names(const ScalarFields& fields, const char* per,
                          std::initializer_list<std::string_view> reserved) {
  for (std::size_t i = 0; i < fields.size(); ++i) {
    const std::string& name = fields[i].name;
    if (name.empty() || name.find_first_of(" \t\r\n") != std::string::npos) {
      throw InvalidInput("write PLY: " + std::string(per) + " scalar field '" + name +
                         "' cannot be a PLY property name (empty or containing whitespace)");
    }
    for (std::string_view r : reserved) {
      if (name == r) {
        throw InvalidInput("write PLY: " + std::string(per) + " scalar field '" + name +
                           "' would be read back as a built-in attribute; rename it");
      }
    }
    for (std::size_t j = 0; j < i; ++j) {
      if (fields[j].name == name) {
        throw InvalidInput("write PLY: two " + std::string(per) + " scalar fields are called '" + name + "'");
      }
    }
  }
}

// Whether every value of #N×3 rows is exactly representable as float32 (NaN counts as exact).
bool all_float32(const Eigen::Ref<const Points3>& values) {
  const double* v = values.data();
  const auto n = static_cast<std::size_t>(values.size());
  for (std::size_t i = 0; i < n; ++i) {
    const double x = v[i];
    if (static_cast<double>(static_cast<float>(x)) != x && !std::isnan(x)) return false;
  }
  return true;
}

// Types of the position and normal properties.
struct VertexTypes {
  bool float_positions = false;
  bool float_normals = false;
};

std::string header_text(const MeshView& mesh, Encoding encoding, const std::vector<std::string>& comments,
                        const VertexTypes& types) {
  std::string h = "ply\nformat ";
  h += to_string(encoding);
  h += " 1.0\n";
  for (std::string comment : comments) {
    for (char& c : comment) {
      if (c == '\n' || c == '\r') c = ' ';
    }
    h += comment.rfind("obj_info ", 0) == 0 ? comment : "comment " + comment;
    h += '\n';
  }
  h += "element vertex " + std::to_string(mesh.n_vertices()) + "\n";
  const char* position_type = types.float_positions ? "float" : "double";
  const char* normal_type = types.float_normals ? "float" : "double";
  for (const char* axis : {"x", "y", "z"}) h += std::string("property ") + position_type + " " + axis + "\n";
  if (mesh.has_normals()) {
    for (const char* axis : {"nx", "ny", "nz"}) h += std::string("property ") + normal_type + " " + axis + "\n";
  }
  if (mesh.has_colors()) h += "property uchar red\nproperty uchar green\nproperty uchar blue\n";
  for (const ScalarField& field : mesh.scalars) h += "property double " + field.name + "\n";
  if (mesh.n_faces() > 0) {
    h += "element face " + std::to_string(mesh.n_faces()) + "\n";
    h += "property list uchar int vertex_indices\n";
    for (const ScalarField& field : mesh.face_scalars) h += "property double " + field.name + "\n";
  }
  h += "end_header\n";
  return h;
}

template <typename T>
inline char* put(char* out, T value, bool swap) {
  if constexpr (sizeof(T) == 1) {
    std::memcpy(out, &value, 1);
  } else {
    using U = std::conditional_t<sizeof(T) == 4, std::uint32_t, std::uint64_t>;
    static_assert(sizeof(T) == sizeof(U));
    U bits;
    std::memcpy(&bits, &value, sizeof bits);
    if (swap) {
      if constexpr (sizeof(T) == 4) bits = __builtin_bswap32(bits);
      if constexpr (sizeof(T) == 8) bits = __builtin_bswap64(bits);
    }
    std::memcpy(out, &bits, sizeof bits);
  }
  return out + sizeof(T);
}

void write_binary_body(const MeshView& mesh, bool swap, std::string& out, std::size_t header_size,
                       const VertexTypes& types) {
  const auto n_v = static_cast<std::size_t>(mesh.n_vertices());
  const auto n_f = static_cast<std::size_t>(mesh.n_faces());
  const bool normals = mesh.has_normals();
  const bool colours = mesh.has_colors();
  const std::size_t position_size = types.float_positions ? 12 : 24;
  const std::size_t normal_size = normals ? (types.float_normals ? 12 : 24) : 0;
  const std::size_t vertex_size = position_size + normal_size + (colours ? 3 : 0) + 8 * mesh.scalars.size();
  const std::size_t face_size = 1 + 12 + 8 * mesh.face_scalars.size();
  const std::size_t total = header_size + n_v * vertex_size + n_f * face_size;
  out.reserve(total);
  prepare_for_writing(out.data(), total);  // before resize's fill touches every page
  out.resize(total);
  char* const vertex_base = out.data() + header_size;
  char* const face_base = vertex_base + n_v * vertex_size;

  auto write_vertices = [&](std::size_t begin, std::size_t end) {
    for (std::size_t i = begin; i < end; ++i) {
      char* p = vertex_base + i * vertex_size;
      const double* v = mesh.V.data() + 3 * i;  // row-major: one row is contiguous
      for (int k = 0; k < 3; ++k) p = types.float_positions ? put(p, static_cast<float>(v[k]), swap) : put(p, v[k], swap);
      if (normals) {
        const double* nrm = mesh.N.data() + 3 * i;
        for (int k = 0; k < 3; ++k) {
          p = types.float_normals ? put(p, static_cast<float>(nrm[k]), swap) : put(p, nrm[k], swap);
        }
      }
      if (colours) {
        const std::uint8_t* c = mesh.C.data() + 3 * i;
        for (int k = 0; k < 3; ++k) p = put(p, c[k], swap);
      }
      for (const ScalarField& field : mesh.scalars) p = put(p, field.values[static_cast<Eigen::Index>(i)], swap);
    }
  };
  auto write_faces = [&](std::size_t begin, std::size_t end) {
    for (std::size_t f = begin; f < end; ++f) {
      char* p = face_base + f * face_size;
      p = put(p, std::uint8_t{3}, swap);
      const std::int32_t* t = mesh.F.data() + 3 * f;
      for (int k = 0; k < 3; ++k) p = put(p, t[k], swap);
      for (const ScalarField& field : mesh.face_scalars) p = put(p, field.values[static_cast<Eigen::Index>(f)], swap);
    }
  };
  // Output positions are known in advance, so threads fill disjoint ranges: same bytes
  // whatever the thread count. Small meshes are not worth the thread start-up.
  constexpr std::size_t kGrain = 1 << 16;
  auto run = [&](std::size_t n, auto&& body) {
    if (n <= kGrain) {
      body(0, n);
    } else {
      tbb::parallel_for(tbb::blocked_range<std::size_t>(0, n, kGrain),
                        [&](const tbb::blocked_range<std::size_t>& r) { body(r.begin(), r.end()); });
    }
  };
  run(n_v, write_vertices);
  run(n_f, write_faces);
}

void write_ascii_body(const MeshView& mesh, std::string& out) {
  const Eigen::Index n_v = mesh.n_vertices();
  // About 20 characters per shortest round-trip double: one reservation for the whole body.
  const std::size_t values_per_vertex = 3 + (mesh.has_normals() ? 3 : 0) + mesh.scalars.size();
  out.reserve(out.size() + static_cast<std::size_t>(n_v) * (values_per_vertex * 21 + 12) +
              static_cast<std::size_t>(mesh.n_faces()) * (3 * 11 + 2 + mesh.face_scalars.size() * 21));
  for (Eigen::Index i = 0; i < n_v; ++i) {
    append_row(out, mesh.V, i, false);
    if (mesh.has_normals()) append_row(out, mesh.N, i, true);
    if (mesh.has_colors()) {
      for (int k = 0; k < 3; ++k) {
        out += ' ';
        append_number(out, static_cast<std::int64_t>(mesh.C(i, k)));
      }
    }
    for (const ScalarField& field : mesh.scalars) {
      out += ' ';
      append_number(out, field.values[i]);
    }
    out += '\n';
  }
  for (Eigen::Index f = 0; f < mesh.n_faces(); ++f) {
    out += '3';
    for (int k = 0; k < 3; ++k) {
      out += ' ';
      append_number(out, static_cast<std::int64_t>(mesh.F(f, k)));
    }
    for (const ScalarField& field : mesh.face_scalars) {
      out += ' ';
      append_number(out, field.values[f]);
    }
    out += '\n';
  }
}

}  // namespace

std::string write_ply(const MeshView& mesh, Encoding encoding, const std::vector<std::string>& comments,
                      bool float32_when_exact) {
  check_property_names(mesh.scalars, "vertex",
                       {"x", "y", "z", "nx", "ny", "nz", "normal_x", "normal_y", "normal_z", "red", "green", "blue"});
  check_property_names(mesh.face_scalars, "face", {"vertex_indices", "vertex_index"});
  VertexTypes types;
  if (float32_when_exact) {
    types.float_positions = all_float32(mesh.V);
    types.float_normals = mesh.has_normals() && all_float32(mesh.N);
  }
  std::string out = header_text(mesh, encoding, comments, types);
  if (encoding == Encoding::Ascii) {
    write_ascii_body(mesh, out);
  } else {
    const bool swap = (encoding == Encoding::BinaryBigEndian) == kHostIsLittleEndian;
    const std::size_t header_size = out.size();
    write_binary_body(mesh, swap, out, header_size, types);
  }
  return out;
}

}  // namespace osteon::detail
