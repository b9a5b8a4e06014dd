// osteon (private): one reader and one writer per format, dispatched by io.cpp.
//
// Readers take the whole file in memory and the path for messages; they return vertices in
// file units (io.cpp applies ReadOptions::scale_to_mm) and must throw FileError (never crash,
// hang, or allocate more than the bytes can hold) on any malformed input.
// Writers return the file's bytes; io.cpp writes them atomically.
#pragma once

#include "osteon/core/io.h"
#include "osteon/core/mesh.h"

#include <string>
#include <string_view>
#include <vector>

namespace osteon::detail {

/// What a writer needs, by reference: a TriMesh or a PointCloud (no faces) without copying it
/// (a 6.7M-point scan is 320 MB of doubles). io.cpp validates before calling a writer.
struct MeshView {
  const Points3& V;
  const Triangles& F;
  const Points3& N;
  const Colors& C;
  const ScalarFields& scalars;
  const ScalarFields& face_scalars;

  static MeshView of(const TriMesh& mesh) {
    return {mesh.V, mesh.F, mesh.N, mesh.C, mesh.scalars, mesh.face_scalars};
  }
  static MeshView of(const PointCloud& cloud);

  Eigen::Index n_vertices() const { return V.rows(); }
  Eigen::Index n_faces() const { return F.rows(); }
  bool has_normals() const { return N.rows() > 0; }
  bool has_colors() const { return C.rows() > 0; }
};

/// positions_only: see ReadOptions::positions_only.
GeometryData read_ply(std::string_view bytes, const std::string& path, bool positions_only = false);
GeometryData read_obj(std::string_view bytes, const std::string& path);
GeometryData read_stl(std::string_view bytes, const std::string& path);
GeometryData read_off(std::string_view bytes, const std::string& path);
GeometryData read_xyz(std::string_view bytes, const std::string& path);
/// PCL's reader needs a file on disk.
GeometryData read_pcd_file(const std::string& path);

/// float32_when_exact: see WriteOptions::float32_when_exact.
std::string write_ply(const MeshView& mesh, Encoding encoding, const std::vector<std::string>& comments,
                      bool float32_when_exact = false);
std::string write_obj(const MeshView& mesh, const std::vector<std::string>& comments);
std::string write_stl(const MeshView& mesh, Encoding encoding, const std::vector<std::string>& comments);
std::string write_off(const MeshView& mesh, const std::vector<std::string>& comments);
/// "x y z [nx ny nz]" per line; faces are not representable and are dropped.
std::string write_xyz(const MeshView& mesh, const std::vector<std::string>& comments);
/// Writes a binary PCD through PCL at `path` (io.cpp passes a temporary path and renames it).
void write_pcd_file(const std::string& path, const MeshView& points, Encoding encoding);

/// Shortest decimal that round-trips (std::to_chars), locale-independent; for every text writer.
void append_number(std::string& out, double value);
void append_number(std::string& out, std::int64_t value);
/// The three values of row `row` of M, space-separated, after a space when leading_space.
void append_row(std::string& out, const Points3& M, Eigen::Index row, bool leading_space);

/// Scales n[0..2] to unit length unless it is zero or already unit to 1e-12, so that unit
/// normals stay bit-identical through a write/read round trip. Readers call it on file normals.
void normalise_unless_unit(double* n);

}  // namespace osteon::detail
