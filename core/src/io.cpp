#include "osteon/core/io.h"

#include "detail/file_bytes.h"
#include "detail/formats.h"
#include "detail/text_cursor.h"
#include "osteon/core/atomic_file.h"
#include "osteon/core/error.h"
#include "osteon/core/units.h"
#include "osteon/core/validate.h"

#include <algorithm>
#include <array>
#include <cctype>
#include <cmath>
#include <charconv>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>

namespace osteon {
namespace {

std::string lower(std::string_view text) {
  std::string out(text);
  std::transform(out.begin(), out.end(), out.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return out;
}

bool starts_with(std::string_view text, std::string_view prefix) {
  return text.substr(0, prefix.size()) == prefix;
}

// First line that is neither blank nor a comment ('#', "//"), with leading blanks removed.
std::string_view first_content_line(std::string_view bytes) {
  std::size_t pos = 0;
  while (pos < bytes.size()) {
    std::size_t end = bytes.find('\n', pos);
    if (end == std::string_view::npos) end = bytes.size();
    std::string_view line = bytes.substr(pos, end - pos);
    const std::size_t first = line.find_first_not_of(" \t\r");
    if (first != std::string_view::npos) {
      line.remove_prefix(first);
      // CRLF files: "g\r" must compare equal to the keyword "g".
      while (!line.empty() && line.back() == '\r') line.remove_suffix(1);
      if (!starts_with(line, "#") && !starts_with(line, "//")) return line;
    }
    pos = end + 1;
  }
  return {};
}

bool is_off_magic(std::string_view line) {
  // [ST][C][N][4][n]OFF, e.g. OFF, NOFF, COFF, CNOFF, STCNOFF (the Geomview family).
  std::string_view word = line.substr(0, line.find_first_of(" \t\r"));
  std::size_t i = 0;
  if (starts_with(word.substr(i), "ST")) i += 2;
  if (i < word.size() && word[i] == 'C') ++i;
  if (i < word.size() && word[i] == 'N') ++i;
  if (i < word.size() && word[i] == '4') ++i;
  if (i < word.size() && word[i] == 'n') ++i;
  return word.substr(i) == "OFF";
}

bool looks_like_number_line(std::string_view line) {
  int numbers = 0;
  std::size_t pos = 0;
  while (pos < line.size()) {
    const std::size_t start = line.find_first_not_of(" \t\r,;", pos);
    if (start == std::string_view::npos) break;
    std::size_t end = line.find_first_of(" \t\r,;", start);
    if (end == std::string_view::npos) end = line.size();
    double value = 0;
    if (!detail::parse_double(line.substr(start, end - start), value)) return false;
    ++numbers;
    pos = end;
  }
  return numbers >= 3;
}

std::optional<FileFormat> sniff(std::string_view bytes, std::uint64_t total_size) {
  if (starts_with(bytes, "ply\n") || starts_with(bytes, "ply\r\n")) return FileFormat::Ply;
  // Binary STL: 80-byte header, uint32 count, 50 bytes per facet. Checked before "solid",
  // because many binary STL writers start the header with "solid" too.
  if (total_size >= 84 && bytes.size() >= 84) {
    std::uint32_t count = 0;
    std::memcpy(&count, bytes.data() + 80, 4);
    if (total_size == 84 + 50ull * count) return FileFormat::Stl;
  }
  // Ascii STL: "solid" in any case after leading blanks (some CAD exporters write "SOLID").
  const std::size_t first_char = bytes.find_first_not_of(" \t\r\n");
  if (first_char != std::string_view::npos && lower(bytes.substr(first_char, 5)) == "solid" &&
      lower(bytes.substr(first_char, 4096)).find("facet") != std::string::npos) {
    return FileFormat::Stl;
  }
  const std::string_view line = first_content_line(bytes);
  if (is_off_magic(line)) return FileFormat::Off;
  if (bytes.find("\nFIELDS ") != std::string_view::npos &&
      (starts_with(bytes, "#") || starts_with(bytes, "VERSION"))) {
    return FileFormat::Pcd;
  }
  if (starts_with(line, "VERSION") || starts_with(line, "FIELDS ")) return FileFormat::Pcd;
  static constexpr std::array<std::string_view, 9> obj_keywords = {
      "v ", "vn ", "vt ", "f ", "o ", "g ", "mtllib ", "usemtl ", "s "};
  for (std::string_view keyword : obj_keywords) {
    const std::string_view bare = keyword.substr(0, keyword.size() - 1);
    // Some exporters separate with tabs ("v\t1\t2\t3").
    if (starts_with(line, keyword) || line == bare ||
        (starts_with(line, bare) && line.size() > bare.size() && line[bare.size()] == '\t')) {
      return FileFormat::Obj;
    }
  }
  if (looks_like_number_line(line)) return FileFormat::Xyz;
  return std::nullopt;
}

std::string extension_of(const std::string& path) {
  return lower(std::filesystem::path(path).extension().string());
}

void require_positive_scale(double scale, const std::string& path) {
  if (!(scale > 0) || !std::isfinite(scale)) {
    throw InvalidInput("ReadOptions::scale_to_mm must be a finite number > 0 (reading '" + path +
                       "'), got " + std::to_string(scale));
  }
}

GeometryData dispatch_read(std::string_view bytes, const std::string& path, FileFormat format,
                           bool positions_only) {
  switch (format) {
    case FileFormat::Ply: return detail::read_ply(bytes, path, positions_only);
    case FileFormat::Obj: return detail::read_obj(bytes, path);
    case FileFormat::Stl: return detail::read_stl(bytes, path);
    case FileFormat::Off: return detail::read_off(bytes, path);
    case FileFormat::Xyz: return detail::read_xyz(bytes, path);
    case FileFormat::Pcd: break;
  }
  throw FileError(path, "", "PCD files are read through PCL from disk, not from memory");
}

FileFormat choose_format(std::string_view bytes, std::uint64_t size, const std::string& path) {
  if (size == 0) throw FileError(path, "", "file is empty");
  const std::optional<FileFormat> by_extension = format_from_extension(path);
  if (auto sniffed = sniff(bytes, size)) {
    // A line of numbers is the weakest evidence: an OFF file without its optional keyword starts
    // with the counts line "nv nf ne", which looks like a point. Let ".off" decide that case.
    if (*sniffed == FileFormat::Xyz && by_extension == FileFormat::Off) return FileFormat::Off;
    return *sniffed;
  }
  if (by_extension) return *by_extension;
  throw FileError(path, "", "unknown file format: the content is not PLY, OBJ, STL, OFF, PCD or "
                            "a text point list, and the extension does not say");
}

void finish(GeometryData& data, const std::string& path, std::uint64_t size, const ReadOptions& options) {
  data.info.path = path;
  if (options.positions_only) {  // PLY never read them; the other readers did
    data.mesh.N.resize(0, 3);
    data.mesh.C.resize(0, 3);
    data.mesh.scalars.clear();
  }
  const double scale = options.scale_to_mm;
  // Readers say where ("line 14: ..."); the user also needs to know which file.
  for (Diagnostic& d : data.diagnostics) {
    if (d.message.rfind(path + ": ", 0) != 0) d.message = path + ": " + d.message;
  }
  data.info.size_bytes = static_cast<std::int64_t>(size);
  if (scale != 1.0) {
    data.mesh.V *= scale;
    // A huge but finite coordinate can overflow once scaled; validate() would reject it later,
    // but only the reader knows the file, so say it here.
    if (!data.mesh.V.allFinite()) {
      throw FileError(path, "", "coordinates overflow to infinity when scaled to millimetres");
    }
  }
  if (data.mesh.V.rows() > 0) {
    if (auto warning = unit_diagnostic(bounding_box(data.mesh.V), path)) {
      data.diagnostics.push_back(*warning);
    }
  }
}

FileFormat output_format(const std::string& path, const WriteOptions& options) {
  if (options.format) return *options.format;
  return format_from_extension(path).value_or(FileFormat::Ply);
}

std::string serialise(const detail::MeshView& mesh, FileFormat format, const WriteOptions& options) {
  switch (format) {
    case FileFormat::Ply: return detail::write_ply(mesh, options.encoding, options.comments, options.float32_when_exact);
    case FileFormat::Obj: return detail::write_obj(mesh, options.comments);
    case FileFormat::Stl: return detail::write_stl(mesh, options.encoding, options.comments);
    case FileFormat::Off: return detail::write_off(mesh, options.comments);
    case FileFormat::Xyz: return detail::write_xyz(mesh, options.comments);
    case FileFormat::Pcd: break;
  }
  return {};
}

void write_any(const std::string& path, const detail::MeshView& mesh, const WriteOptions& options) {
  const FileFormat format = output_format(path, options);
  if (format == FileFormat::Pcd) {
    // PCL writes to a path itself: give it a temporary sibling, then rename into place.
    const std::string temp = unique_temporary_sibling(path, ".pcd");
    try {
      detail::write_pcd_file(temp, mesh, options.encoding);
    } catch (...) {
      std::remove(temp.c_str());
      throw;
    }
    if (std::rename(temp.c_str(), path.c_str()) != 0) {
      std::remove(temp.c_str());
      throw FileError(path, "", "cannot move the finished file into place");
    }
    return;
  }
  write_file_atomically(path, serialise(mesh, format, options));
}

}  // namespace

std::string_view to_string(FileFormat format) {
  switch (format) {
    case FileFormat::Ply: return "ply";
    case FileFormat::Obj: return "obj";
    case FileFormat::Stl: return "stl";
    case FileFormat::Off: return "off";
    case FileFormat::Xyz: return "xyz";
    case FileFormat::Pcd: return "pcd";
  }
  return "unknown";
}

std::string_view to_string(Encoding encoding) {
  switch (encoding) {
    case Encoding::Ascii: return "ascii";
    case Encoding::BinaryLittleEndian: return "binary_little_endian";
    case Encoding::BinaryBigEndian: return "binary_big_endian";
  }
  return "unknown";
}

std::optional<FileFormat> parse_file_format(std::string_view name) {
  const std::string key = lower(name);
  for (FileFormat format : {FileFormat::Ply, FileFormat::Obj, FileFormat::Stl, FileFormat::Off,
                            FileFormat::Xyz, FileFormat::Pcd}) {
    if (key == to_string(format)) return format;
  }
  return std::nullopt;
}

std::optional<FileFormat> format_from_extension(const std::string& path) {
  const std::string ext = extension_of(path);
  if (ext == ".ply") return FileFormat::Ply;
  if (ext == ".obj") return FileFormat::Obj;
  if (ext == ".stl") return FileFormat::Stl;
  if (ext == ".off") return FileFormat::Off;
  if (ext == ".pcd") return FileFormat::Pcd;
  if (ext == ".xyz" || ext == ".asc" || ext == ".pts" || ext == ".txt" || ext == ".csv" ||
      ext == ".xyzn") {
    return FileFormat::Xyz;
  }
  return std::nullopt;
}

std::optional<FileFormat> sniff_format(std::string_view bytes) { return sniff(bytes, bytes.size()); }

FileFormat detect_format(const std::string& path) {
  std::error_code ec;
  if (!std::filesystem::exists(path, ec)) throw FileError(path, "", "no such file");
  if (std::filesystem::is_directory(path, ec)) throw FileError(path, "", "is a directory, not a file");
  const std::uint64_t size = std::filesystem::file_size(path, ec);
  if (ec) throw FileError(path, "", "cannot read the file size: " + ec.message());
  std::ifstream in(path, std::ios::binary);
  if (!in) throw FileError(path, "", "cannot open for reading");
  std::string head(4096, '\0');
  in.read(head.data(), static_cast<std::streamsize>(head.size()));
  head.resize(static_cast<std::size_t>(in.gcount()));
  return choose_format(head, size, path);
}

GeometryData read_geometry(const std::string& path, const ReadOptions& options) {
  require_positive_scale(options.scale_to_mm, path);
  const FileFormat format = options.format ? *options.format : detect_format(path);
  if (format == FileFormat::Pcd) {
    GeometryData data = detail::read_pcd_file(path);
    std::error_code ec;
    finish(data, path, std::filesystem::file_size(path, ec), options);
    return data;
  }
  const detail::FileBytes bytes = detail::FileBytes::load(path);
  if (bytes.view().empty()) throw FileError(path, "", "file is empty");
  GeometryData data = dispatch_read(bytes.view(), path, format, options.positions_only);
  finish(data, path, bytes.view().size(), options);
  return data;
}

GeometryData read_geometry_from_memory(std::string_view bytes, const std::string& name,
                                       const ReadOptions& options) {
  require_positive_scale(options.scale_to_mm, name);
  const FileFormat format = options.format ? *options.format : choose_format(bytes, bytes.size(), name);
  GeometryData data = dispatch_read(bytes, name, format, options.positions_only);
  finish(data, name, bytes.size(), options);
  return data;
}

TriMesh read_mesh(const std::string& path, const ReadOptions& options) {
  GeometryData data = read_geometry(path, options);
  if (data.mesh.F.rows() == 0) {
    throw FileError(path, "", "holds points only (" + std::to_string(data.mesh.V.rows()) +
                                  " vertices, no faces), but a mesh is needed here");
  }
  return std::move(data.mesh);
}

PointCloud read_point_cloud(const std::string& path, const ReadOptions& options) {
  GeometryData data = read_geometry(path, options);
  // Move, not copy: a 6.7M-point scan with normals is 320 MB of doubles.
  PointCloud cloud;
  cloud.P = std::move(data.mesh.V);
  cloud.N = std::move(data.mesh.N);
  cloud.C = std::move(data.mesh.C);
  cloud.scalars = std::move(data.mesh.scalars);
  return cloud;
}

void write_mesh(const std::string& path, const TriMesh& mesh, const WriteOptions& options) {
  validate(mesh, "write_mesh: '" + path + "'");
  write_any(path, detail::MeshView::of(mesh), options);
}

void write_point_cloud(const std::string& path, const PointCloud& cloud, const WriteOptions& options) {
  validate(cloud, "write_point_cloud: '" + path + "'");
  write_any(path, detail::MeshView::of(cloud), options);
}

namespace detail {

MeshView MeshView::of(const PointCloud& cloud) {
  static const Triangles kNoFaces;
  static const ScalarFields kNoFields;
  return {cloud.P, kNoFaces, cloud.N, cloud.C, cloud.scalars, kNoFields};
}

}  // namespace detail

namespace detail {

void append_number(std::string& out, double value) {
  std::array<char, 32> buffer{};
  const auto [end, ec] = std::to_chars(buffer.data(), buffer.data() + buffer.size(), value);
  out.append(buffer.data(), ec == std::errc() ? static_cast<std::size_t>(end - buffer.data()) : 0);
}

void append_number(std::string& out, std::int64_t value) {
  std::array<char, 24> buffer{};
  const auto [end, ec] = std::to_chars(buffer.data(), buffer.data() + buffer.size(), value);
  out.append(buffer.data(), ec == std::errc() ? static_cast<std::size_t>(end - buffer.data()) : 0);
}

void append_row(std::string& out, const Points3& M, Eigen::Index row, bool leading_space) {
  for (int k = 0; k < 3; ++k) {
    if (k > 0 || leading_space) out += ' ';
    append_number(out, M(row, k));
  }
}

void normalise_unless_unit(double* n) {
  const double length = std::sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2]);
  if (length > 0 && std::abs(length - 1.0) > 1e-12) {
    for (int k = 0; k < 3; ++k) n[k] /= length;
  }
}

}  // namespace detail
}  // namespace osteon
