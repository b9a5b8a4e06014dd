// osteon morpho labels make | transfer | check: the canonical labels file of a sample
// ("osteon.labels/1", docs/morpho.md "Labels"): author it from a surface and the files users
// have (landmark files, 3D Slicer ClosedCurve / Curve markups), carry it onto any mesh, validate it.
#include "cli.h"

#include "osteon/core/atomic_file.h"
#include "osteon/core/error.h"
#include "osteon/core/hash.h"
#include "osteon/core/io.h"
#include "osteon/morpho/labels.h"
#include "osteon/morpho/landmark_files.h"

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include <filesystem>
#include <iostream>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <vector>

namespace osteon::cli {
namespace {

using morpho::LabelKind;
using morpho::LabelSource;

struct MakeCliOptions {
  std::string surface;
  InputOptions input;
  std::vector<std::string> landmarks;
  std::string specimen;
  std::vector<std::string> regions, lines, damaged, parents, notes;
  std::string sample_id;
  double spacing_mm = 1.0;
  std::string out;
};

struct TransferCliOptions {
  std::string labels, mesh;
  InputOptions input;
  bool target_pose = false;
  std::string out;
  bool json = false;
};

struct CheckCliOptions {
  std::string labels;
  bool json = false;
};

// "NAME=VALUE" of `flag`.
std::pair<std::string, std::string> split_assignment(const std::string& text, const std::string& flag) {
  const std::size_t eq = text.find('=');
  if (eq == std::string::npos || eq == 0 || eq + 1 == text.size()) {
    throw InvalidInput(flag + " '" + text + "': expected NAME=VALUE");
  }
  return {text.substr(0, eq), text.substr(eq + 1)};
}

// The curve of `file` for label `name`: the markup called `name`, else the only curve.
morpho::SlicerCurve pick_curve(const std::string& file, const std::string& name, bool closed, const std::string& flag) {
  const std::vector<morpho::SlicerCurve> curves = morpho::read_slicer_curves(file);
  const morpho::SlicerCurve* pick = nullptr;
  for (const auto& c : curves) if (c.name == name) pick = &c;
  if (!pick && curves.size() == 1) pick = &curves.front();
  if (!pick) {
    std::string names;
    for (const auto& c : curves) names += (names.empty() ? "'" : ", '") + c.name + "'";
    throw FileError(file, "", "holds " + std::to_string(curves.size()) + " curve markups (" + names +
                                  ") and none is called '" + name + "' (" + flag + ")");
  }
  if (pick->closed != closed) {
    throw FileError(file, "", std::string("curve '") + pick->name + "' is a " + (pick->closed ? "ClosedCurve" : "Curve") +
                                  ": " + flag + " needs a " + (closed ? "ClosedCurve (a region boundary)" : "Curve (an open line)"));
  }
  return *pick;
}

void run_make(const MakeCliOptions& o) {
  if (same_file(o.surface, o.out)) throw InvalidInput("--out '" + o.out + "' is the surface file");
  const TriMesh surface = read_mesh(o.surface, to_read_options(o.input));
  if (surface.n_faces() == 0) throw FileError(o.surface, "", "has no faces: --surface needs a triangle mesh");
  if (!(o.spacing_mm > 0)) throw InvalidInput("--spacing-mm must be > 0");

  std::vector<LabelSource> sources;
  std::map<std::string, std::size_t> index;
  std::map<std::string, Eigen::Vector3d> landmark_at;
  const auto add = [&](LabelSource s, const std::string& flag) -> LabelSource& {
    if (index.count(s.name)) throw InvalidInput(flag + ": label '" + s.name + "' is given twice");
    index[s.name] = sources.size();
    sources.push_back(std::move(s));
    return sources.back();
  };
  for (const std::string& file : o.landmarks) {
    const morpho::LandmarkFile lf = morpho::read_landmark_file(file);
    for (const Diagnostic& d : lf.diagnostics) print_warning(file + ": " + d.message);
    const morpho::LandmarkList& list = morpho::select_specimen(
        lf, file, o.specimen.empty() ? std::nullopt : std::optional<std::string>(o.specimen));
    for (const morpho::Landmark& l : list.landmarks) {
      if (!l.position_mm) {
        print_warning(file + ": landmark '" + l.name + "' is missing: left out of the labels");
        continue;
      }
      LabelSource s;
      s.name = l.name;
      s.kind = LabelKind::Landmark;
      s.point_mm = *l.position_mm;
      s.notes = l.description;
      landmark_at[l.name] = *l.position_mm;
      add(std::move(s), "--landmarks " + file);
    }
  }
  for (const std::string& spec : o.regions) {
    auto [name, value] = split_assignment(spec, "--region");
    std::string file = value, seed;
    if (!std::filesystem::exists(file)) {
      const std::size_t colon = value.rfind(':');
      if (colon != std::string::npos) {
        file = value.substr(0, colon);
        seed = value.substr(colon + 1);
      }
    }
    if (!std::filesystem::exists(file)) throw InvalidInput("--region " + spec + ": no file '" + file + "'");
    const morpho::SlicerCurve curve = pick_curve(file, name, true, "--region " + name);
    if (index.count(name) && sources[index[name]].kind == LabelKind::Region) {
      sources[index[name]].loops_mm.push_back(curve.points_mm);  // another loop of the same region
    } else {
      LabelSource s;
      s.name = name;
      s.kind = LabelKind::Region;
      s.loops_mm.push_back(curve.points_mm);
      add(std::move(s), "--region");
    }
    if (!seed.empty()) {
      const auto it = landmark_at.find(seed);
      if (it == landmark_at.end()) {
        throw InvalidInput("--region " + spec + ": seed '" + seed + "' is not a landmark of --landmarks");
      }
      sources[index[name]].seed_mm = it->second;
    }
  }
  for (const std::string& spec : o.lines) {
    auto [name, file] = split_assignment(spec, "--line");
    const morpho::SlicerCurve curve = pick_curve(file, name, false, "--line " + name);
    LabelSource s;
    s.name = name;
    s.kind = LabelKind::Line;
    s.polyline_mm = curve.points_mm;
    add(std::move(s), "--line");
  }
  for (const std::string& name : o.damaged) {
    if (!index.count(name) || sources[index[name]].kind != LabelKind::Region) {
      throw InvalidInput("--damaged " + name + ": not a region given with --region");
    }
    sources[index[name]].damaged = true;
  }
  for (const std::string& spec : o.parents) {
    auto [child, parent] = split_assignment(spec, "--parent");
    if (!index.count(child)) throw InvalidInput("--parent " + spec + ": no label '" + child + "'");
    sources[index[child]].parent = parent;
  }
  for (const std::string& spec : o.notes) {
    auto [name, text] = split_assignment(spec, "--notes");
    if (!index.count(name)) throw InvalidInput("--notes " + spec + ": no label '" + name + "'");
    sources[index[name]].notes = text;
  }
  if (sources.empty()) throw InvalidInput("no labels: give --landmarks, --region or --line");

  morpho::MakeLabelsOptions mo;
  mo.sample_id = o.sample_id;
  mo.reference_file = std::filesystem::path(o.surface).filename().string();
  mo.reference_sha256 = sha256_file_hex(o.surface);
  mo.max_spacing_mm = o.spacing_mm;
  morpho::SampleLabels labels;
  try {
    labels = morpho::make_labels(sources, surface, mo);
  } catch (const InvalidInput& e) {
    throw InvalidInput(std::string(e.what()) + " (check --parent, --region and --line)");
  }
  morpho::write_labels(o.out, labels);
  std::size_t n[3] = {0, 0, 0}, points = 0;
  for (const morpho::Label& l : labels.labels) {
    ++n[static_cast<int>(l.kind)];
    for (const Points3& loop : l.loops_bone_mm) points += static_cast<std::size_t>(loop.rows());
    points += static_cast<std::size_t>(l.polyline_bone_mm.rows());
  }
  std::cout << "wrote " << o.out << " (" << n[0] << " landmarks, " << n[1] << " regions, " << n[2] << " lines, "
            << points << " curve points; anchored on " << o.surface << ", " << surface.n_faces() << " triangles)\n";
}

nlohmann::ordered_json vec_json(const Eigen::Vector3d& p) { return {p.x(), p.y(), p.z()}; }

void run_transfer(const TransferCliOptions& o) {
  const morpho::SampleLabels labels = morpho::read_labels(o.labels);
  const TriMesh mesh = read_mesh(o.mesh, to_read_options(o.input));
  if (mesh.n_faces() == 0) throw FileError(o.mesh, "", "has no faces: labels transfer onto a triangle mesh");
  if (!o.out.empty() && (same_file(o.out, o.labels) || same_file(o.out, o.mesh))) {
    throw InvalidInput("--out '" + o.out + "' is an input file");
  }
  morpho::LabelTransferOptions to;
  to.placement = o.target_pose ? morpho::Placement::TargetPose : morpho::Placement::SampleFrame;
  to.name = "'" + o.mesh + "'";
  const morpho::MeshLabels m = morpho::transfer_labels(labels, mesh, to);
  for (const Diagnostic& d : m.diagnostics) print_warning(d.message);

  const auto summary = [&](bool full) {
    nlohmann::ordered_json j;
    j["schema"] = "osteon.mesh_labels/1";
    j["labels"] = o.labels;
    j["mesh"] = o.mesh;
    j["faces"] = mesh.n_faces();
    j["placement"] = o.target_pose ? "target_pose" : "sample_frame";
    nlohmann::ordered_json w = nlohmann::ordered_json::array();
    for (int i = 0; i < 4; ++i) {
      w.push_back({m.world_from_bone.matrix()(i, 0), m.world_from_bone.matrix()(i, 1), m.world_from_bone.matrix()(i, 2),
                   m.world_from_bone.matrix()(i, 3)});
    }
    j["world_from_bone"] = w;
    j["surface_area_mm2"] = m.surface_area_mm2;
    nlohmann::ordered_json lm = nlohmann::ordered_json::array();
    for (const auto& l : m.landmarks) {
      lm.push_back({{"name", l.name}, {"position_mm", vec_json(l.position_mm)}, {"face", l.face}, {"moved_mm", l.moved_mm}});
    }
    j["landmarks"] = lm;
    nlohmann::ordered_json rg = nlohmann::ordered_json::array();
    for (const auto& r : m.regions) {
      nlohmann::ordered_json rj{{"name", r.name}, {"damaged", r.damaged}, {"seeded", r.seeded},
                                {"n_faces", r.faces.size()}, {"area_mm2", r.area_mm2}};
      if (full) rj["faces"] = r.faces;
      rg.push_back(rj);
    }
    j["regions"] = rg;
    nlohmann::ordered_json ln = nlohmann::ordered_json::array();
    for (const auto& l : m.lines) {
      nlohmann::ordered_json lj{{"name", l.name}, {"length_mm", l.length_mm}, {"connected", l.connected},
                                {"n_points", l.points_mm.rows()}};
      if (full) {
        nlohmann::ordered_json pts = nlohmann::ordered_json::array();
        for (Eigen::Index i = 0; i < l.points_mm.rows(); ++i) pts.push_back(vec_json(l.points_mm.row(i).transpose()));
        lj["points_mm"] = pts;
      }
      ln.push_back(lj);
    }
    j["lines"] = ln;
    nlohmann::ordered_json diagnostics = nlohmann::ordered_json::array();
    for (const Diagnostic& d : m.diagnostics) diagnostics.push_back({{"code", d.code}, {"message", d.message}});
    j["diagnostics"] = diagnostics;
    return j;
  };
  if (!o.out.empty()) write_file_atomically(o.out, summary(true).dump(1) + "\n");
  if (o.json) {
    std::cout << summary(false).dump(2) << "\n";
    return;
  }
  std::cout << o.labels << " -> " << o.mesh << " (" << mesh.n_faces() << " faces, area "
            << fixed(m.surface_area_mm2, 1) << " mm^2; placement " << (o.target_pose ? "target pose" : "sample frame")
            << ")\n";
  for (const auto& l : m.landmarks) {
    std::cout << "  landmark " << l.name << ": " << fixed(l.position_mm.x(), 3) << " " << fixed(l.position_mm.y(), 3)
              << " " << fixed(l.position_mm.z(), 3) << " mm, moved " << fixed(l.moved_mm, 3) << " mm\n";
  }
  for (const auto& r : m.regions) {
    std::cout << "  region " << r.name << (r.damaged ? " (damaged)" : "") << ": " << r.faces.size() << " faces, "
              << fixed(r.area_mm2, 2) << " mm^2\n";
  }
  for (const auto& l : m.lines) {
    std::cout << "  line " << l.name << ": " << fixed(l.length_mm, 2) << " mm, "
              << (l.connected ? "connected" : "NOT connected") << "\n";
  }
  if (!o.out.empty()) std::cout << "wrote " << o.out << "\n";
}

void run_check(const CheckCliOptions& o) {
  const morpho::SampleLabels labels = morpho::read_labels(o.labels);
  std::size_t n[3] = {0, 0, 0};
  for (const morpho::Label& l : labels.labels) ++n[static_cast<int>(l.kind)];
  if (o.json) {
    nlohmann::ordered_json j;
    j["schema"] = morpho::kLabelsSchema;
    j["path"] = o.labels;
    j["valid"] = true;
    j["sample_id"] = labels.sample_id;
    j["reference_surface"] = labels.reference_surface;
    j["n_landmarks"] = n[0];
    j["n_regions"] = n[1];
    j["n_lines"] = n[2];
    nlohmann::ordered_json list = nlohmann::ordered_json::array();
    for (const morpho::Label& l : labels.labels) {
      list.push_back({{"name", l.name}, {"kind", morpho::to_string(l.kind)}, {"parent", l.parent}, {"damaged", l.damaged}});
    }
    j["labels"] = list;
    std::cout << j.dump(2) << "\n";
    return;
  }
  std::cout << o.labels << ": valid " << morpho::kLabelsSchema << " (" << n[0] << " landmarks, " << n[1] << " regions, "
            << n[2] << " lines); reference surface " << labels.reference_surface << "\n";
  for (const morpho::Label& l : labels.labels) {
    std::cout << "  " << morpho::to_string(l.kind) << " " << l.name;
    if (!l.parent.empty()) std::cout << " (in " << l.parent << ")";
    if (l.damaged) std::cout << " [damaged]";
    if (l.kind == LabelKind::Region) {
      std::size_t pts = 0;
      for (const Points3& loop : l.loops_bone_mm) pts += static_cast<std::size_t>(loop.rows());
      std::cout << ": " << l.loops_bone_mm.size() << (l.loops_bone_mm.size() == 1 ? " loop, " : " loops, ") << pts
                << " points" << (l.seed_bone_mm ? ", seeded" : ", smaller side");
    } else if (l.kind == LabelKind::Line) {
      std::cout << ": " << l.polyline_bone_mm.rows() << " points";
    }
    std::cout << "\n";
  }
}

}  // namespace

void add_morpho_labels(CLI::App& app) {
  CLI::App* group = morpho_group(app).add_subcommand(
      "labels", "A sample's landmarks, regions and lines in one resolution-independent file (osteon.labels/1, "
                "docs/morpho.md \"Labels\")");
  group->require_subcommand(1);

  auto make = std::make_shared<MakeCliOptions>();
  CLI::App* m = group->add_subcommand(
      "make", "Anchor landmarks, region boundaries and lines on the sample's highest-resolution surface and write "
              "the canonical labels file (positions in the surface's canonical bone frame)");
  m->add_option("--surface", make->surface, "The reference surface (the sample's highest-resolution mesh)")
      ->required()->check(CLI::ExistingFile);
  m->add_option("--landmarks", make->landmarks, "Landmark file (.mrk.json, .fcsv, .tps, .csv) in the surface's frame; repeatable")
      ->check(CLI::ExistingFile);
  m->add_option("--specimen", make->specimen, "The specimen to take from a landmark file holding several");
  m->add_option("--region", make->regions,
                "NAME=BOUNDARY.mrk.json[:SEED]: a region bounded by a Slicer ClosedCurve (the markup called NAME, "
                "or the file's only curve); SEED names a landmark inside it (default: the smaller side). Repeat a "
                "NAME for more loops (a hole needs a seed)");
  m->add_option("--line", make->lines, "NAME=CURVE.mrk.json: a line from a Slicer (open) Curve markup; repeatable");
  m->add_option("--damaged", make->damaged, "Mark region NAME as damaged (a region called 'damaged' always is); repeatable");
  m->add_option("--parent", make->parents, "CHILD=PARENT: hierarchy (e.g. fovea_capitis=femoral_head); repeatable");
  m->add_option("--notes", make->notes, "NAME=TEXT: free-form notes for a label; repeatable");
  m->add_option("--sample-id", make->sample_id, "The sample's ID, recorded in the file");
  m->add_option("--spacing-mm", make->spacing_mm, "Curves are densified to this spacing before anchoring [mm]")
      ->capture_default_str();
  m->add_option("--out", make->out, "The labels file to write (atomically)")->required();
  add_input_options(*m, make->input);
  m->callback([make] { run_make(*make); });

  auto transfer = std::make_shared<TransferCliOptions>();
  CLI::App* t = group->add_subcommand(
      "transfer", "Carry a labels file onto a mesh of the same sample (any level of detail, a Poisson mesh) and "
                  "print each landmark's position, each region's faces and exact area, each line's length");
  t->add_option("labels", transfer->labels, "Labels file (osteon.labels/1)")->required()->check(CLI::ExistingFile);
  t->add_option("mesh", transfer->mesh, "Target mesh")->required()->check(CLI::ExistingFile);
  t->add_flag("--target-pose", transfer->target_pose,
              "Place the labels by the mesh's own canonical pose (a mesh in another frame); default: the mesh is in "
              "the sample frame and the file's world_from_bone places them");
  t->add_option("--out", transfer->out, "Write the mesh labels (region face lists, line points) as JSON");
  t->add_flag("--json", transfer->json, "Machine-readable summary (schema osteon.mesh_labels/1)");
  add_input_options(*t, transfer->input);
  t->callback([transfer] { run_transfer(*transfer); });

  auto check = std::make_shared<CheckCliOptions>();
  CLI::App* c = group->add_subcommand("check", "Validate a labels file and list its labels");
  c->add_option("labels", check->labels, "Labels file (osteon.labels/1)")->required()->check(CLI::ExistingFile);
  c->add_flag("--json", check->json, "Machine-readable output");
  c->callback([check] { run_check(*check); });
}

}  // namespace osteon::cli
