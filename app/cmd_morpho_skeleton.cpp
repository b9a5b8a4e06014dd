// osteon morpho skeleton SCENE.json --out skeleton.obj|skeleton.ply [--table transforms.csv|.json] [--json]:
// a subject's bones placed in the ground-plane frame from their recorded poses, written as one
// OBJ with one object per bone or one PLY with a per-face bone index, plus the per-bone 4x4
// transforms (docs/morpho.md, "Skeleton scene").
#include "cli.h"

#include "osteon/core/atomic_file.h"
#include "osteon/core/error.h"
#include "osteon/morpho/skeleton.h"

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include <algorithm>
#include <cctype>
#include <iostream>
#include <memory>
#include <string>

namespace osteon::cli {
namespace {

struct SkeletonCliOptions {
  std::string scene;
  std::string out;
  std::string table;
  bool json = false;
  double rigid_tolerance = morpho::kDefaultRigidTolerance;
};

bool ends_with(std::string s, const std::string& suffix) {
  std::transform(s.begin(), s.end(), s.begin(), [](unsigned char c) { return std::tolower(c); });
  return s.size() >= suffix.size() && s.compare(s.size() - suffix.size(), suffix.size(), suffix) == 0;
}

nlohmann::ordered_json matrix4(const Eigen::Matrix4d& m) {
  nlohmann::ordered_json rows = nlohmann::ordered_json::array();
  for (int i = 0; i < 4; ++i) rows.push_back({m(i, 0), m(i, 1), m(i, 2), m(i, 3)});
  return rows;
}

nlohmann::ordered_json subject_json(const morpho::Subject& s) {
  nlohmann::ordered_json j;
  j["id"] = s.id.empty() ? nlohmann::ordered_json() : nlohmann::ordered_json(s.id);
  j["age_at_death"] = s.age_at_death ? nlohmann::ordered_json(*s.age_at_death) : nlohmann::ordered_json();
  j["sex"] = s.sex.empty() ? nlohmann::ordered_json() : nlohmann::ordered_json(s.sex);
  j["origin"] = s.origin.empty() ? nlohmann::ordered_json() : nlohmann::ordered_json(s.origin);
  return j;
}

nlohmann::ordered_json bones_json(const morpho::SkeletonResult& r) {
  nlohmann::ordered_json bones = nlohmann::ordered_json::array();
  for (const morpho::PlacedBone& b : r.bones) {
    nlohmann::ordered_json j;
    j["name"] = b.entry.name;
    j["side"] = b.entry.side.empty() ? nlohmann::ordered_json() : nlohmann::ordered_json(b.entry.side);
    j["mesh"] = b.entry.mesh;
    j["mesh_path"] = b.entry.mesh_path;
    j["vertices"] = b.mesh.n_vertices();
    j["faces"] = b.mesh.n_faces();
    j["recorded_pose"] = morpho::to_string(b.entry.recorded);
    j["bone_frame_method"] = morpho::to_string(b.pose_method);
    j["ground_from_mesh"] = matrix4(b.ground_from_mesh);
    j["ground_from_bone"] = matrix4(b.ground_from_bone);
    bones.push_back(std::move(j));
  }
  return bones;
}

const char* kFrame = "ground: mm, ground plane z = 0, z up, x to the subject's left, y posterior";

void run_skeleton(const SkeletonCliOptions& options) {
  const bool ply = ends_with(options.out, ".ply");
  if (!ply && !ends_with(options.out, ".obj")) {
    throw InvalidInput("--out '" + options.out + "': unknown extension; the skeleton scene is written as Wavefront OBJ "
                       "(.obj, one object per bone) or binary PLY (.ply, face property bone); give a .obj or .ply path");
  }
  if (!options.table.empty() && !ends_with(options.table, ".csv") && !ends_with(options.table, ".json")) {
    throw InvalidInput("--table '" + options.table + "': give a .csv or .json path");
  }
  if (!options.table.empty() && same_file(options.table, options.out)) {
    throw InvalidInput("--table and --out name the same file '" + options.out + "'");
  }
  const morpho::SkeletonScene scene = morpho::read_skeleton_scene(options.scene, options.rigid_tolerance);
  // Inputs are never overwritten.
  for (const std::string& output : {options.out, options.table}) {
    if (output.empty()) continue;
    if (same_file(output, options.scene)) throw InvalidInput("the output '" + output + "' is the scene manifest");
    for (const morpho::SkeletonBoneEntry& b : scene.bones) {
      if (same_file(output, b.mesh_path)) {
        throw InvalidInput("the output '" + output + "' is the mesh of bone '" + b.name + "'");
      }
    }
  }
  const morpho::SkeletonResult result = morpho::assemble_skeleton(scene);
  if (ply) {
    morpho::write_skeleton_ply(options.out, result);
  } else {
    morpho::write_skeleton_obj(options.out, result);
  }
  if (!options.table.empty()) {
    if (ends_with(options.table, ".json")) {
      nlohmann::ordered_json t;
      t["schema"] = "osteon.skeleton.transforms/1";
      t["scene"] = options.scene;
      t["subject"] = subject_json(result.subject);
      t["frame"] = kFrame;
      t["bones"] = bones_json(result);
      write_file_atomically(options.table, t.dump(2) + "\n");
    } else {
      write_file_atomically(options.table, morpho::skeleton_table_csv(result));
    }
  }
  if (options.json) {
    nlohmann::ordered_json j;
    j["schema"] = "osteon.morpho.skeleton/1";
    j["scene"] = options.scene;
    j["subject"] = subject_json(result.subject);
    j["frame"] = kFrame;
    j["output"] = options.out;
    j["table"] = options.table.empty() ? nlohmann::ordered_json() : nlohmann::ordered_json(options.table);
    j["min_z_mm"] = result.min_z_mm;
    j["bones"] = bones_json(result);
    nlohmann::ordered_json diagnostics = nlohmann::ordered_json::array();
    for (const Diagnostic& d : result.diagnostics) diagnostics.push_back({{"code", d.code}, {"message", d.message}});
    j["diagnostics"] = std::move(diagnostics);
    std::cout << j.dump(2) << "\n";
    return;
  }
  for (const Diagnostic& d : result.diagnostics) print_warning(d.message);
  const morpho::Subject& s = result.subject;
  std::cout << "skeleton of subject " << (s.id.empty() ? "-" : s.id) << " (age at death "
            << (s.age_at_death ? fixed(*s.age_at_death, 0) : std::string("-")) << ", sex " << (s.sex.empty() ? "-" : s.sex)
            << ", origin " << (s.origin.empty() ? "-" : s.origin) << "): " << result.bones.size() << " bones\n";
  Eigen::Index vertices = 0, faces = 0;
  for (const morpho::PlacedBone& b : result.bones) {
    vertices += b.mesh.n_vertices();
    faces += b.mesh.n_faces();
    const Eigen::Vector3d origin = b.ground_from_bone.topRightCorner<3, 1>();
    std::cout << "  " << b.entry.name << (b.entry.side.empty() ? "" : " (" + b.entry.side + ")") << ": "
              << b.mesh.n_vertices() << " vertices, " << b.mesh.n_faces() << " faces; pose "
              << morpho::to_string(b.entry.recorded) << "; bone centroid in ground " << fixed(origin.x(), 2) << " "
              << fixed(origin.y(), 2) << " " << fixed(origin.z(), 2) << " mm\n";
  }
  std::cout << "  lowest point z = " << fixed(result.min_z_mm, 3) << " mm\n";
  std::cout << "wrote " << options.out << " (" << result.bones.size() << (ply ? " bones" : " objects") << ", " << vertices
            << " vertices, " << faces << " faces)";
  if (!options.table.empty()) std::cout << " and " << options.table;
  std::cout << "\n";
}

}  // namespace

void add_morpho_skeleton(CLI::App& app) {
  auto options = std::make_shared<SkeletonCliOptions>();
  CLI::App* command = morpho_group(app).add_subcommand(
      "skeleton", "Assemble a subject's bones into one scene (OBJ with one object per bone, or PLY with a per-face "
                  "bone index) in the ground-plane frame from a scene manifest (osteon.skeleton/1) with each bone's "
                  "recorded pose");
  command->add_option("scene", options->scene, "Scene manifest (JSON, schema osteon.skeleton/1)")
      ->required()
      ->check(CLI::ExistingFile);
  command->add_option("--out", options->out, "Output scene, .obj or .ply by extension (written atomically)")->required();
  command->add_option("--table", options->table,
                      "Also write the per-bone 4x4 transforms (ground_from_mesh, ground_from_bone; .csv or .json)");
  command->add_flag("--json", options->json, "Print one JSON object (schema osteon.morpho.skeleton/1) on stdout");
  command->add_option("--rigid-tolerance", options->rigid_tolerance,
                      "Largest |RᵀR − I| and |det R − 1| accepted in a recorded pose (default 1e-9)");
  command->callback([options] { run_skeleton(*options); });
}

}  // namespace osteon::cli
