// osteon convert IN OUT: format conversion (and unit scaling) between every supported format,
// optionally moving the geometry by a rigid transform (e.g. a scan pass into the mesh frame).
#include "cli.h"

#include "osteon/core/error.h"
#include "osteon/core/io.h"
#include "osteon/core/range_grid.h"
#include "osteon/core/validate.h"

#include <CLI/CLI.hpp>

#include <Eigen/Geometry>

#include <cmath>
#include <iostream>
#include <memory>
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
