// osteon info FILE [--json]: what a file holds; the first command a user runs on a new scan.
#include "cli.h"
#include "json_fields.h"

#include "osteon/core/io.h"
#include "osteon/core/topology.h"
#include "osteon/core/units.h"
#include "osteon/core/validate.h"

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include <cstdio>
#include <iostream>
#include <memory>

namespace osteon::cli {
namespace {

struct InfoOptions {
  std::string path;
  InputOptions input;
  bool json = false;
};

nlohmann::ordered_json info_json(const GeometryData& data, const std::optional<MeshTopology>& topology,
                                 double scale_to_mm) {
  nlohmann::ordered_json j;
  j["schema"] = "osteon.info/1";
  j["path"] = data.info.path;
  j["format"] = to_string(data.info.format);
  j["encoding"] = to_string(data.info.encoding);
  j["size_bytes"] = data.info.size_bytes;
  j["kind"] = data.mesh.n_faces() > 0 ? "mesh" : "points";
  j["vertices"] = data.mesh.n_vertices();
  j["faces"] = data.mesh.n_faces();
  j["polygons_triangulated"] = data.info.n_polygons_triangulated;
  j["has_normals"] = data.mesh.has_normals();
  j["has_colors"] = data.mesh.has_colors();
  nlohmann::ordered_json scalars = nlohmann::ordered_json::array();
  for (const ScalarField& field : data.mesh.scalars) scalars.push_back(field.name);
  j["vertex_scalars"] = scalars;
  nlohmann::ordered_json face_scalars = nlohmann::ordered_json::array();
  for (const ScalarField& field : data.mesh.face_scalars) face_scalars.push_back(field.name);
  j["face_scalars"] = face_scalars;
  nlohmann::ordered_json elements = nlohmann::ordered_json::array();
  for (const ElementInfo& element : data.info.elements) {
    nlohmann::ordered_json e;
    e["name"] = element.name;
    e["count"] = element.count;
    nlohmann::ordered_json props = nlohmann::ordered_json::array();
    for (const PropertyInfo& p : element.properties) {
      nlohmann::ordered_json pj;
      pj["name"] = p.name;
      pj["type"] = p.type;
      if (!p.list_count_type.empty()) pj["list_count_type"] = p.list_count_type;
      props.push_back(pj);
    }
    e["properties"] = props;
    elements.push_back(e);
  }
  j["elements"] = elements;
  j["comments"] = data.info.comments;
  if (data.range_grid) {
    j["range_grid"] = {{"cols", data.range_grid->n_cols}, {"rows", data.range_grid->n_rows}};
  }
  const BoundingBox box = bounding_box(data.mesh.V);
  j["scale_to_mm"] = scale_to_mm;
  if (!box.is_empty()) {
    j["bbox_min_mm"] = vector_json(box.min_mm);
    j["bbox_max_mm"] = vector_json(box.max_mm);
    j["extent_mm"] = vector_json(box.extent_mm());
    j["diagonal_mm"] = box.diagonal_mm();
  }
  // The unit guess is about the file's own numbers, before --unit scaling.
  BoundingBox file_box = box;
  if (!box.is_empty()) {
    file_box.min_mm /= scale_to_mm;
    file_box.max_mm /= scale_to_mm;
  }
  const UnitGuess guess = guess_unit(file_box);
  j["unit_guess"] = {{"unit", to_string(guess.unit)},
                     {"plausible_as_mm", guess.plausible_as_mm},
                     {"reason", guess.reason}};
  if (topology) j["topology"] = topology_json(*topology);
  nlohmann::ordered_json diagnostics = nlohmann::ordered_json::array();
  for (const Diagnostic& d : data.diagnostics) diagnostics.push_back({{"code", d.code}, {"message", d.message}});
  j["diagnostics"] = diagnostics;
  return j;
}

std::string fmt(const char* format, double a, double b, double c) {
  char text[128];
  std::snprintf(text, sizeof text, format, a, b, c);
  return text;
}

void print_human(const nlohmann::ordered_json& j) {
  std::cout << j["path"].get<std::string>() << '\n';
  std::cout << "  format      " << j["format"].get<std::string>() << " ("
            << j["encoding"].get<std::string>() << "), " << j["size_bytes"].get<std::int64_t>()
            << " bytes\n";
  std::cout << "  holds       " << j["vertices"].get<std::int64_t>() << " vertices, "
            << j["faces"].get<std::int64_t>() << " triangles";
  if (j["polygons_triangulated"].get<std::int64_t>() > 0) {
    std::cout << " (" << j["polygons_triangulated"].get<std::int64_t>() << " polygons triangulated)";
  }
  std::cout << '\n';
  std::cout << "  attributes  normals " << (j["has_normals"].get<bool>() ? "yes" : "no") << ", colours "
            << (j["has_colors"].get<bool>() ? "yes" : "no");
  for (const auto& name : j["vertex_scalars"]) std::cout << ", " << name.get<std::string>();
  for (const auto& name : j["face_scalars"]) std::cout << ", face:" << name.get<std::string>();
  std::cout << '\n';
  for (const auto& e : j["elements"]) {
    std::cout << "  element     " << e["name"].get<std::string>() << " " << e["count"].get<std::int64_t>()
              << ":";
    for (const auto& p : e["properties"]) {
      std::cout << ' ' << p["name"].get<std::string>() << '(';
      if (p.contains("list_count_type")) std::cout << "list " << p["list_count_type"].get<std::string>() << ' ';
      std::cout << p["type"].get<std::string>() << ')';
    }
    std::cout << '\n';
  }
  if (j.contains("range_grid")) {
    std::cout << "  range grid  " << j["range_grid"]["cols"] << " x " << j["range_grid"]["rows"]
              << " cells\n";
  }
  if (j.contains("bbox_min_mm")) {
    const auto& mn = j["bbox_min_mm"];
    const auto& mx = j["bbox_max_mm"];
    const auto& ex = j["extent_mm"];
    std::cout << "  bbox min    " << fmt("%.3f %.3f %.3f mm", mn[0], mn[1], mn[2]) << '\n';
    std::cout << "  bbox max    " << fmt("%.3f %.3f %.3f mm", mx[0], mx[1], mx[2]) << '\n';
    std::cout << "  extent      " << fmt("%.3f x %.3f x %.3f mm", ex[0], ex[1], ex[2]) << '\n';
  }
  std::cout << "  unit        " << j["unit_guess"]["reason"].get<std::string>() << '\n';
  if (j.contains("topology")) {
    const auto& t = j["topology"];
    std::cout << "  topology    " << (t["closed"].get<bool>() ? "closed" : "open") << ", "
              << (t["manifold"].get<bool>() ? "manifold" : "NON-MANIFOLD") << ", "
              << (t["oriented"].get<bool>() ? "consistently oriented" : "NOT consistently oriented")
              << ", " << t["components"] << " component(s), Euler characteristic "
              << t["euler_characteristic"];
    if (!t["genus"].is_null()) std::cout << ", genus " << t["genus"];
    std::cout << '\n';
    std::cout << "              " << t["edges"] << " edges, " << t["boundary_edges"] << " boundary edges in "
              << t["boundary_loops"] << " loop(s), " << t["non_manifold_edges"] << " non-manifold edges, "
              << t["non_manifold_vertices"] << " non-manifold vertices\n";
    std::cout << "              " << t["degenerate_faces"] << " degenerate, " << t["zero_area_faces"]
              << " zero-area, " << t["duplicate_faces"] << " duplicate faces; " << t["isolated_vertices"]
              << " isolated vertices\n";
  }
}

void run_info(const InfoOptions& options) {
  const ReadOptions read = to_read_options(options.input);
  const GeometryData data = read_geometry(options.path, read);
  validate(data.mesh, "osteon info: '" + options.path + "'");
  std::optional<MeshTopology> topology;
  if (data.mesh.n_faces() > 0) topology = mesh_topology(data.mesh);
  const nlohmann::ordered_json j = info_json(data, topology, read.scale_to_mm);
  if (options.json) {
    std::cout << j.dump(2) << '\n';
  } else {
    print_human(j);
    for (const Diagnostic& d : data.diagnostics) print_warning(d.message);
  }
}

}  // namespace

void add_info(CLI::App& app) {
  auto options = std::make_shared<InfoOptions>();
  CLI::App* command = app.add_subcommand(
      "info", "Print what a scan or mesh file holds: format, counts, properties, bounding box, "
              "unit guess and (for meshes) the topology summary");
  command->add_option("file", options->path, "Scan or mesh file (PLY, OBJ, STL, OFF, XYZ/ASC/PTS, PCD)")
      ->required();
  add_input_options(*command, options->input);
  command->add_flag("--json", options->json, "Print one JSON object on stdout instead of text");
  command->callback([options] { run_info(*options); });
}

}  // namespace osteon::cli
