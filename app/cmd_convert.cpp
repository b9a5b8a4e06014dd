// osteon convert IN OUT: format conversion (and unit scaling) between every supported format,
// optionally moving the geometry by a rigid transform (e.g. a scan pass into the mesh frame).
#include "cli.h"

#include "osteon/core/error.h"
#include "osteon/core/io.h"
#include "osteon/core/range_grid.h"
#include "osteon/core/validate.h"

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include <Eigen/Geometry>

#include <cmath>
#include <fstream>
#include <iostream>
#include <memory>
#include <sstream>
#include <string>

namespace osteon::cli {
namespace {

struct ConvertOptions {
  std::string input, output;
  InputOptions input_options;
  std::string output_format;
  bool ascii = false;
  bool big_endian = false;
  bool triangulate_range_grid = false;
  std::string transform;  // FILE or FILE#/json/pointer
};

// A 4x4 row-major rigid transform [mm] from SPEC: "FILE" holding 16 numbers (text, any
// whitespace or commas) or a JSON 4x4 array, or "FILE#/json/pointer" for a matrix inside a
// JSON document (e.g. truth.json#/passes/0/mesh_from_pass, as scan-sim writes them).
Eigen::Isometry3d read_rigid_transform(const std::string& spec) {
  const std::size_t hash = spec.find('#');
  const std::string path = spec.substr(0, hash);
  const std::string pointer = hash == std::string::npos ? "" : spec.substr(hash + 1);
  std::ifstream in(path, std::ios::binary);
  if (!in) throw FileError(path, "", "cannot open the --transform file");
  std::stringstream buffer;
  buffer << in.rdbuf();
  const std::string text = buffer.str();
  Eigen::Matrix4d M;
  const nlohmann::json doc = nlohmann::json::parse(text, nullptr, /*allow_exceptions=*/false);
  if (!doc.is_discarded()) {
    nlohmann::json value;
    try {
      value = pointer.empty() ? doc : doc.at(nlohmann::json::json_pointer(pointer));
    } catch (const nlohmann::json::exception&) {
      throw FileError(path, "", "has no JSON value at '" + pointer + "' (a JSON pointer such as /passes/0/mesh_from_pass)");
    }
    bool ok = value.is_array() && value.size() == 4;
    for (int r = 0; ok && r < 4; ++r) {
      ok = value[static_cast<std::size_t>(r)].is_array() && value[static_cast<std::size_t>(r)].size() == 4;
      for (int c = 0; ok && c < 4; ++c) {
        const nlohmann::json& x = value[static_cast<std::size_t>(r)][static_cast<std::size_t>(c)];
        ok = x.is_number();
        if (ok) M(r, c) = x.get<double>();
      }
    }
    if (!ok) throw FileError(path, pointer.empty() ? "" : pointer, "is not a 4x4 array of numbers (row-major)");
  } else {
    if (!pointer.empty()) throw FileError(path, "", "is not JSON, so '#" + pointer + "' cannot select a value in it");
    std::string numbers = text;
    for (char& ch : numbers) {
      if (ch == ',' || ch == ';') ch = ' ';
    }
    std::istringstream stream(numbers);
    int n = 0;
    double x = 0;
    while (n < 16 && stream >> x) {
      M(n / 4, n % 4) = x;
      ++n;
    }
    std::string rest;
    if (n < 16 || (stream >> rest)) {
      throw FileError(path, "", "must hold exactly 16 numbers (a 4x4 row-major matrix) or a JSON 4x4 array");
    }
  }
  if (!M.allFinite()) throw FileError(path, pointer, "transform holds a NaN or infinite entry");
  const Eigen::Matrix3d R = M.topLeftCorner<3, 3>();
  const double orthogonality = (R.transpose() * R - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff();
  if (M(3, 0) != 0 || M(3, 1) != 0 || M(3, 2) != 0 || M(3, 3) != 1 || orthogonality > 1e-9 || R.determinant() < 0) {
    throw FileError(path, pointer,
                    "is not a rigid transform (rotation and translation: last row 0 0 0 1, orthonormal "
                    "rotation with determinant +1, to 1e-9)");
  }
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.matrix() = M;
  return T;
}

void run_convert(const ConvertOptions& options) {
  GeometryData data = read_geometry(options.input, to_read_options(options.input_options));
  for (const Diagnostic& d : data.diagnostics) print_warning(d.message);
  if (options.triangulate_range_grid) {
    if (!data.range_grid) {
      throw FileError(options.input, "", "has no range_grid element to triangulate");
    }
    data.mesh = triangulate_range_grid(data.mesh.V, *data.range_grid);
  }
  if (!options.transform.empty()) {
    const Eigen::Isometry3d T = read_rigid_transform(options.transform);
    const Eigen::Matrix3d R = T.linear();
    const Eigen::Vector3d t = T.translation();
    // Row-major #V×3: x' = R x + t is X' = X Rᵀ + tᵀ; normals turn with R only.
    data.mesh.V = (data.mesh.V * R.transpose()).rowwise() + t.transpose();
    if (data.mesh.has_normals()) data.mesh.N = data.mesh.N * R.transpose();
  }
  validate(data.mesh, "osteon convert: '" + options.input + "'");
  WriteOptions write;
  if (!options.output_format.empty()) {
    write.format = parse_file_format(options.output_format);
    if (!write.format) throw InvalidInput("--to must be one of ply, obj, stl, off, xyz, pcd");
  }
  if (options.ascii && options.big_endian) throw InvalidInput("--ascii and --big-endian exclude each other");
  write.encoding = options.ascii ? Encoding::Ascii
                                 : (options.big_endian ? Encoding::BinaryBigEndian : Encoding::BinaryLittleEndian);
  write.comments.push_back("converted by osteon from " + options.input);
  write.comments.push_back("unit mm");
  write_mesh(options.output, data.mesh, write);
  std::cout << "wrote " << options.output << " (" << data.mesh.n_vertices() << " vertices, "
            << data.mesh.n_faces() << " triangles)\n";
}

}  // namespace

void add_convert(CLI::App& app) {
  auto options = std::make_shared<ConvertOptions>();
  CLI::App* command = app.add_subcommand(
      "convert", "Convert a scan or mesh between formats (output format from OUT's extension), "
                 "scaling to millimetres with --unit");
  command->add_option("input", options->input, "Input file")->required();
  command->add_option("output", options->output, "Output file (written atomically)")->required();
  add_input_options(*command, options->input_options);
  command->add_option("--to", options->output_format, "Output format instead of the extension's");
  command->add_flag("--ascii", options->ascii, "Write PLY or STL as text (default: binary)");
  command->add_flag("--big-endian", options->big_endian, "Write binary PLY big-endian");
  command->add_flag("--triangulate-range-grid", options->triangulate_range_grid,
                    "Mesh a Stanford range image by joining neighbouring grid cells "
                    "(normals facing the scanner)");
  command->add_option("--transform", options->transform,
                      "Move the geometry by a rigid 4x4 row-major transform [mm], applied after --unit: "
                      "FILE (16 numbers or a JSON 4x4 array) or FILE#/json/pointer, e.g. "
                      "truth.json#/passes/0/mesh_from_pass");
  command->callback([options] { run_convert(*options); });
}

}  // namespace osteon::cli
