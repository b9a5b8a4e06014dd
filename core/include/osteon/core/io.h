// osteon: reading and writing every scan and mesh format users bring.
//
// Formats: PLY (ascii, binary little and big endian), OBJ, STL (ascii and binary), OFF,
// text point files (XYZ / ASC / PTS / CSV style) and PCD (through PCL). The format is detected
// from the content first and the extension second. Readers never trust a header's counts
// before checking them against the bytes that are actually there.
#pragma once

#include "osteon/core/diagnostic.h"
#include "osteon/core/mesh.h"

#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

namespace osteon {

enum class FileFormat { Ply, Obj, Stl, Off, Xyz, Pcd };
enum class Encoding { Ascii, BinaryLittleEndian, BinaryBigEndian };

std::string_view to_string(FileFormat format);   ///< "ply", "obj", ...
std::string_view to_string(Encoding encoding);   ///< "ascii", "binary_little_endian", ...
/// Parses "ply", "obj", "stl", "off", "xyz", "pcd" (case-insensitive); nullopt otherwise.
std::optional<FileFormat> parse_file_format(std::string_view name);
/// The format an extension suggests (".ply", ".asc", ".pts", ".txt", ".csv" -> Xyz ...), or nullopt.
std::optional<FileFormat> format_from_extension(const std::string& path);
/// The format of `bytes` (the start of a file, a few KB is enough) judged from content alone.
std::optional<FileFormat> sniff_format(std::string_view bytes);
/// Content first, then the extension; throws FileError if the file is missing, empty or unknown.
FileFormat detect_format(const std::string& path);

/// One property of a PLY element (or its analogue in other formats) as declared in the file.
struct PropertyInfo {
  std::string name;
  std::string type;             ///< value type as written, e.g. "float32", "uchar"
  std::string list_count_type;  ///< non-empty for list properties, e.g. "uchar"
};
struct ElementInfo {
  std::string name;  ///< "vertex", "face", "range_grid", ...
  std::int64_t count = 0;
  std::vector<PropertyInfo> properties;
};

/// What a file declared, for `osteon info`.
struct FileInfo {
  std::string path;
  FileFormat format = FileFormat::Ply;
  Encoding encoding = Encoding::Ascii;
  std::int64_t size_bytes = 0;
  std::vector<ElementInfo> elements;  ///< as declared (PLY), or as found (other formats)
  /// Header comments: for a PLY `comment` line its text after "comment " (so that writing it
  /// back as a comment reproduces the line), for `obj_info` the whole line ("obj_info num_cols
  /// 512", written back as obj_info); for other formats their comment lines without the marker.
  std::vector<std::string> comments;
  std::int64_t n_polygons_triangulated = 0;  ///< faces with more than 3 corners split on read
};

/// A Stanford range image: a grid of cells, each holding zero or one vertex index.
struct RangeGrid {
  std::int32_t n_cols = 0;
  std::int32_t n_rows = 0;
  std::vector<std::int32_t> vertex_of_cell;  ///< n_rows*n_cols, row-major (row*n_cols + col); -1 = empty
};

/// Everything a file holds, converted to millimetres.
struct GeometryData {
  FileInfo info;
  TriMesh mesh;                        ///< vertices and attributes; F empty for a point set
  std::optional<RangeGrid> range_grid;
  Diagnostics diagnostics;             ///< skipped elements, unit guesses, ...
};

struct ReadOptions {
  std::optional<FileFormat> format;  ///< skip detection and read as this format
  double scale_to_mm = 1.0;          ///< coordinates are multiplied by this (1000 for metres); > 0
  /// Only positions and faces: vertex normals, colours and scalar fields are dropped. PLY skips
  /// them while reading (not stored, not checked for NaN), which saves their memory: a 6.7M-point
  /// scan's normals are 160 MB of doubles. Other formats read them and drop them afterwards.
  bool positions_only = false;
};

/// Reads any supported file. Throws FileError naming the file, the place and the problem.
GeometryData read_geometry(const std::string& path, const ReadOptions& options = {});
/// Same, from bytes already in memory (tests, fuzzing); `name` is used in messages and,
/// when no format is given, the content and then the extension of `name` pick the format.
GeometryData read_geometry_from_memory(std::string_view bytes, const std::string& name,
                                       const ReadOptions& options = {});
/// A mesh; throws FileError if the file has no faces ("holds points only").
TriMesh read_mesh(const std::string& path, const ReadOptions& options = {});
/// The vertices of any file as a point set (faces ignored).
PointCloud read_point_cloud(const std::string& path, const ReadOptions& options = {});

struct WriteOptions {
  std::optional<FileFormat> format;             ///< default: from the extension, else PLY
  Encoding encoding = Encoding::BinaryLittleEndian;  ///< PLY and STL; others are text formats
  std::vector<std::string> comments;            ///< written as header comments where the format has them
  /// PLY: write positions (and normals) as float32 when every one of their values is exactly a
  /// float32, as in a scan read from a float file without scaling; otherwise (and by default)
  /// double. Either way the values read back are bit-identical to those written.
  bool float32_when_exact = false;
};

/// Writes atomically (temporary file in the same folder, then rename): a reader never sees a
/// half-written file and a failed write leaves any existing file untouched.
void write_mesh(const std::string& path, const TriMesh& mesh, const WriteOptions& options = {});
void write_point_cloud(const std::string& path, const PointCloud& cloud,
                       const WriteOptions& options = {});

}  // namespace osteon
