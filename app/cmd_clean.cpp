// osteon clean SCAN --out CLEAN.ply: the recon clean stage on one scan pass (support slab,
// plasticine blobs and stray clusters removed; osteon/recon/clean.h), docs/recon.md "On the
// command line".
//
// Exit code 1 for a scan that cannot be cleaned (unreadable, empty, no normals with plasticine
// removal on, "no bone found") and for a flag out of range, named as the user typed it.
#include <CLI/CLI.hpp>
#include <algorithm>
#include <array>
#include <chrono>
#include <cstdio>
#include <iostream>
#include <memory>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "cli.h"
#include "json_fields.h"
#include "osteon/core/error.h"
#include "osteon/core/io.h"
#include "osteon/recon/clean.h"

namespace osteon::cli {
namespace {

constexpr double kRadPerDeg = 3.14159265358979323846 / 180.0;

struct CleanCommand {
  std::string scan_path;
  std::string out_path;
  std::string removed_path;
  InputOptions input;
  bool json = false;
  recon::CleanOptions clean;
  std::vector<double> crop_box_mm;  // xmin ymin zmin xmax ymax zmax, empty: no crop
  // Angles in degrees on the command line, radians in the library.
  double smooth_angle_deg = 15;
  double convex_angle_deg = 75;
};

// CleanOptions field -> the flag that sets it, so that the library's messages name the flag.
const std::vector<std::pair<std::string, std::string>>& flag_names() {
  static const std::vector<std::pair<std::string, std::string>> names = {
      {"crop_box", "--crop-box"},
      {"plane_threshold_mm", "--plane-threshold-mm"},
      {"ransac_max_iterations", "--ransac-max-iterations"},
      {"ransac_probability", "--ransac-probability"},
      {"ransac_max_points", "--ransac-max-points"},
      {"slab_margin_mm", "--slab-margin-mm"},
      {"min_slab_fraction", "--min-slab-fraction"},
      {"min_footprint_fraction", "--min-footprint-fraction"},
      {"foot_height_mm", "--foot-height-mm"},
      {"min_foot_points", "--min-foot-points"},
      {"growth_radius_mm", "--growth-radius-mm"},
      {"smooth_angle_rad", "--smooth-angle-deg"},
      {"convex_angle_rad", "--convex-angle-deg"},
      {"max_plasticine_height_mm", "--max-plasticine-height-mm"},
      {"max_blob_fraction", "--max-blob-fraction"},
      {"cluster_tolerance_mm", "--cluster-tolerance-mm"},
      {"min_cluster_fraction", "--min-cluster-fraction"},
      {"min_bone_points", "--min-bone-points"},
      {"remove_plasticine = false", "--no-plasticine"},
  };
  return names;
}

// The library's message with "CleanOptions::" and "recon::clean_scan: " dropped and every
// option name replaced, as a whole word, by its flag.
std::string in_flag_terms(const std::string& message) {
  return cli::in_flag_terms(message, {"CleanOptions::", "recon::clean_scan: "}, flag_names());
}

// Refuse to write over the scan (the tool never modifies what it reads), or both outputs to one file.
void check_outputs(const CleanCommand& c) {
  for (const auto& [path, flag] : {std::pair<std::string, const char*>{c.out_path, "--out"},
                                   std::pair<std::string, const char*>{c.removed_path, "--removed"}}) {
    if (path.empty()) continue;
    if (same_file(path, c.scan_path)) {
      throw InvalidInput(std::string(flag) + " '" + path + "' is the input scan; choose another output path");
    }
    const std::optional<FileFormat> format = format_from_extension(path);
    if (format && *format != FileFormat::Ply) {
      throw InvalidInput(std::string(flag) + " '" + path +
                         "': osteon clean writes PLY (every attribute kept); " + "give the file a .ply name");
    }
  }
  if (!c.removed_path.empty() && same_file(c.removed_path, c.out_path)) {
    throw InvalidInput("--removed '" + c.removed_path + "' is also the --out file; choose another path");
  }
}

// The options as the flags set them; throws InvalidInput naming the flag.
recon::CleanOptions clean_options(const CleanCommand& c) {
  recon::CleanOptions o = c.clean;
  if (!c.crop_box_mm.empty()) {
    recon::CropBox box;
    box.min_mm = Eigen::Vector3d(c.crop_box_mm[0], c.crop_box_mm[1], c.crop_box_mm[2]);
    box.max_mm = Eigen::Vector3d(c.crop_box_mm[3], c.crop_box_mm[4], c.crop_box_mm[5]);
    o.crop_box = box;
  }
  for (const auto& [value, flag] :
       {std::pair<double, const char*>{c.smooth_angle_deg, "--smooth-angle-deg"},
        std::pair<double, const char*>{c.convex_angle_deg, "--convex-angle-deg"}}) {
    if (!(value > 0 && value < 180)) {
      char got[32];
      std::snprintf(got, sizeof got, "%g", value);
      throw InvalidInput(std::string(flag) + " must be in (0, 180) degrees, got " + got);
    }
  }
  o.smooth_angle_rad = c.smooth_angle_deg * kRadPerDeg;
  o.convex_angle_rad = c.convex_angle_deg * kRadPerDeg;
  try {
    recon::check_options(o);
  } catch (const InvalidInput& e) {
    throw InvalidInput(in_flag_terms(e.what()));
  }
  return o;
}

// "kept", "crop", "slab_band", "below_slab", "plasticine", "small_cluster": the JSON keys.
std::string rule_name(int code) {
  return std::string(recon::to_string(static_cast<recon::CleanRule>(code)));
}

// The removed points in input order, every attribute kept, plus `removed_by` (the rule code).
PointCloud removed_points(const PointCloud& scan, const recon::CleanResult& r, bool& replaced) {
  std::vector<std::int64_t> rows;
  for (std::size_t i = 0; i < r.removed_by.size(); ++i) {
    if (r.removed_by[i] != static_cast<std::uint8_t>(recon::CleanRule::Kept)) rows.push_back(static_cast<std::int64_t>(i));
  }
  PointCloud out = select_points(scan, rows);
  // Cleaning a --removed file: its own code is replaced by this run's.
  const auto own = std::find_if(out.scalars.begin(), out.scalars.end(),
                                [](const ScalarField& field) { return field.name == "removed_by"; });
  replaced = own != out.scalars.end();
  if (replaced) out.scalars.erase(own);
  Eigen::VectorXd code(static_cast<Eigen::Index>(rows.size()));
  for (std::size_t k = 0; k < rows.size(); ++k) code[static_cast<Eigen::Index>(k)] = r.removed_by[static_cast<std::size_t>(rows[k])];
  out.scalars.push_back({"removed_by", code});
  return out;
}

nlohmann::ordered_json options_json(const CleanCommand& c, const recon::CleanOptions& o) {
  nlohmann::ordered_json j;
  j["crop_box_mm"] = o.crop_box ? nlohmann::ordered_json{{"min_mm", vector_json(o.crop_box->min_mm)},
                                                         {"max_mm", vector_json(o.crop_box->max_mm)}}
                                : nlohmann::ordered_json(nullptr);
  j["remove_slab"] = o.remove_slab;
  j["plane_threshold_mm"] = o.plane_threshold_mm;
  j["ransac_max_iterations"] = o.ransac_max_iterations;
  j["ransac_probability"] = o.ransac_probability;
  j["ransac_max_points"] = o.ransac_max_points;
  j["seed"] = o.seed;
  j["slab_margin_mm"] = o.slab_margin_mm;
  j["min_slab_fraction"] = o.min_slab_fraction;
  j["min_footprint_fraction"] = o.min_footprint_fraction;
  j["remove_plasticine"] = o.remove_plasticine;
  j["foot_height_mm"] = o.foot_height_mm;
  j["min_foot_points"] = o.min_foot_points;
  j["growth_radius_mm"] = o.growth_radius_mm;
  j["smooth_angle_deg"] = c.smooth_angle_deg;
  j["convex_angle_deg"] = c.convex_angle_deg;
  j["max_plasticine_height_mm"] = o.max_plasticine_height_mm;
  j["max_blob_fraction"] = o.max_blob_fraction;
  j["cluster_tolerance_mm"] = o.cluster_tolerance_mm;
  j["min_cluster_fraction"] = o.min_cluster_fraction;
  j["min_bone_points"] = o.min_bone_points;
  return j;
}

void run_clean(const CleanCommand& c) {
  const auto start = Clock::now();
  const double cpu_start = process_cpu_s();
  const recon::CleanOptions options = clean_options(c);
  check_outputs(c);
  const ReadOptions read = to_read_options(c.input);

  auto phase = Clock::now();
  GeometryData data = read_geometry(c.scan_path, read);
  Diagnostics diagnostics = data.diagnostics;
  if (data.mesh.n_faces() > 0) {
    diagnostics.push_back(
        {"clean.faces_ignored", "'" + c.scan_path + "' holds " + std::to_string(data.mesh.n_faces()) +
                                    " triangles: only its vertices are cleaned, --out has no faces"});
  }
  PointCloud scan;
  scan.P = std::move(data.mesh.V);
  scan.N = std::move(data.mesh.N);
  scan.C = std::move(data.mesh.C);
  scan.scalars = std::move(data.mesh.scalars);
  const double load_s = seconds_since(phase);
  if (scan.n_points() == 0) throw FileError(c.scan_path, "", "holds no points; osteon clean needs a scan");
  if (options.remove_slab && options.remove_plasticine && !scan.has_normals()) {
    throw FileError(c.scan_path, "",
                    "has no normals (" + std::to_string(scan.n_points()) +
                        " points), but plasticine removal needs the scanner's normals; give a scan with "
                        "normals or pass --no-plasticine");
  }

  const double cpu_loaded = process_cpu_s();
  recon::CleanResult r;
  try {
    r = recon::clean_scan(scan, options);
  } catch (const InvalidInput& e) {
    throw FileError(c.scan_path, "", in_flag_terms(e.what()));
  }
  const double cpu_cleaned = process_cpu_s();
  diagnostics.insert(diagnostics.end(), r.diagnostics.begin(), r.diagnostics.end());

  phase = Clock::now();
  WriteOptions write;
  write.format = FileFormat::Ply;
  write.float32_when_exact = true;  // x, y, z and normals keep the input's float type when exact
  write.comments = {"osteon clean: the points of '" + c.scan_path + "' that clean kept, in input order",
                    "x, y, z (and normals) as read, in mm: float32 when every input value is a float32"};
  write_point_cloud(c.out_path, r.cloud, write);
  std::int64_t n_removed_written = 0;
  if (!c.removed_path.empty()) {
    bool replaced = false;
    const PointCloud removed = removed_points(scan, r, replaced);
    if (replaced) {
      diagnostics.push_back(
          {"clean.field_replaced", "the scan's own 'removed_by' field was replaced in --removed"});
    }
    WriteOptions w = write;
    w.comments = {
        "osteon clean: the points of '" + c.scan_path + "' that clean removed, in input order",
        "removed_by: the rule that removed the point: 1 crop, 2 slab_band, 3 below_slab, 4 plasticine, "
        "5 small_cluster (docs/recon.md)",
        "x, y, z (and normals) as read, in mm: float32 when every input value is a float32"};
    write_point_cloud(c.removed_path, removed, w);
    n_removed_written = removed.n_points();
  }
  const double write_s = seconds_since(phase);

  nlohmann::ordered_json j;
  j["schema"] = "osteon.clean/1";
  j["scan"] = {{"path", c.scan_path},  {"format", to_string(data.info.format)},
               {"unit", c.input.unit}, {"scale_to_mm", read.scale_to_mm},
               {"points", r.n_input},  {"normals", scan.has_normals()}};
  j["unit"] = "mm";
  j["options"] = options_json(c, options);
  j["points"] = {{"input", r.n_input}, {"kept", r.n_kept}, {"removed", r.n_input - r.n_kept}};
  nlohmann::ordered_json by_rule;
  for (int k = 1; k < recon::kCleanRuleCount; ++k)
    by_rule[rule_name(k)] = r.n_by_rule[static_cast<std::size_t>(k)];
  j["removed_by"] = by_rule;
  nlohmann::ordered_json codes;
  for (int k = 0; k < recon::kCleanRuleCount; ++k) codes[rule_name(k)] = k;
  j["rule_codes"] = codes;
  nlohmann::ordered_json slab;
  slab["found"] = r.slab_found;
  slab["normal"] = r.slab_found ? vector_json(r.slab_normal) : nlohmann::ordered_json(nullptr);
  slab["offset_mm"] =
      r.slab_found ? nlohmann::ordered_json(r.slab_offset_mm) : nlohmann::ordered_json(nullptr);
  slab["inliers"] = r.n_slab_inliers;
  slab["inlier_rms_mm"] =
      r.slab_found ? nlohmann::ordered_json(r.slab_rms_mm) : nlohmann::ordered_json(nullptr);
  slab["footprint_fraction"] = r.slab_footprint_fraction;
  slab["ransac_iterations"] = r.ransac_iterations;
  slab["ransac_points"] = r.n_ransac_points;
  slab["reason"] =
      r.slab_found ? nlohmann::ordered_json(nullptr)
      : !options.remove_slab
          ? nlohmann::ordered_json("not searched (--no-slab)")
          : nlohmann::ordered_json("no plane passed --min-slab-fraction and --min-footprint-fraction");
  j["slab"] = slab;
  nlohmann::ordered_json blobs = nlohmann::ordered_json::array();
  for (const recon::CleanBlob& b : r.blobs) {
    blobs.push_back({{"foot_points", b.n_foot_points},
                     {"points", b.n_points},
                     {"max_height_mm", b.max_height_mm},
                     {"leaked", b.leaked}});
  }
  j["blobs"] = blobs;
  j["clusters"] = {{"count", r.n_clusters}, {"bone_points", r.n_bone_cluster_points}};
  j["timings_s"] = {
      {"load", load_s},          {"crop", r.crop_s},   {"slab", r.slab_s}, {"plasticine", r.plasticine_s},
      {"clusters", r.cluster_s}, {"clean", r.total_s}, {"write", write_s}, {"total", seconds_since(start)}};
  j["cpu_s"] = {{"load", cpu_loaded - cpu_start},
                {"clean", cpu_cleaned - cpu_loaded},
                {"total", process_cpu_s() - cpu_start}};
  nlohmann::ordered_json outputs = {{"kept", c.out_path}};
  if (!c.removed_path.empty()) outputs["removed"] = c.removed_path;
  j["outputs"] = outputs;
  nlohmann::ordered_json list = nlohmann::ordered_json::array();
  for (const Diagnostic& d : diagnostics)
    list.push_back({{"code", d.code}, {"message", in_flag_terms(d.message)}});
  j["diagnostics"] = list;

  if (c.json) {
    std::cout << j.dump(2) << '\n';
    return;
  }
  const auto percent = [&](std::int64_t k) {
    return fixed(100.0 * static_cast<double>(k) / static_cast<double>(r.n_input), 1);
  };
  std::cout << c.scan_path << ": " << r.n_input << " points, " << r.n_kept << " kept (" << percent(r.n_kept)
            << "%), " << (r.n_input - r.n_kept) << " removed\n";
  std::cout << "  removed     ";
  for (int k = 1; k < recon::kCleanRuleCount; ++k) {
    std::cout << (k > 1 ? ", " : "") << rule_name(k) << ' ' << r.n_by_rule[static_cast<std::size_t>(k)];
  }
  std::cout << '\n';
  if (r.slab_found) {
    std::cout << "  slab plane  normal (" << fixed(r.slab_normal.x(), 4) << ", "
              << fixed(r.slab_normal.y(), 4) << ", " << fixed(r.slab_normal.z(), 4) << "), offset "
              << fixed(r.slab_offset_mm, 3) << " mm, " << r.n_slab_inliers << " inliers, RMS "
              << fixed(r.slab_rms_mm, 4) << " mm\n";
  } else {
    std::cout << "  slab plane  " << (options.remove_slab ? "none found" : "not searched (--no-slab)")
              << '\n';
  }
  std::int64_t blob_points = 0, leaked = 0;
  for (const recon::CleanBlob& b : r.blobs) {
    if (!b.leaked) blob_points += b.n_points;
    leaked += b.leaked;
  }
  if (!(r.slab_found && options.remove_plasticine)) {
    std::cout << "  plasticine  not run ("
              << (options.remove_plasticine ? "no support plane" : "--no-plasticine") << ")\n";
  } else {
    std::cout << "  plasticine  " << r.blobs.size() << (r.blobs.size() == 1 ? " region" : " regions")
              << " grown (" << blob_points << " points), " << leaked << " leaked and kept\n";
  }
  std::cout << "  clusters    " << r.n_clusters << ", bone " << r.n_bone_cluster_points << " points\n";
  std::cout << "  time        load " << fixed(load_s, 2) << " s, clean " << fixed(r.total_s, 2)
            << " s, write " << fixed(write_s, 2) << " s, total " << fixed(seconds_since(start), 2) << " s\n";
  std::cout << "  kept        " << c.out_path << '\n';
  if (!c.removed_path.empty())
    std::cout << "  removed     " << c.removed_path << " (" << n_removed_written
              << " points, field removed_by)\n";
  for (const Diagnostic& d : diagnostics) print_warning(in_flag_terms(d.message));
}

}  // namespace

void add_clean(CLI::App& app) {
  auto c = std::make_shared<CleanCommand>();
  recon::CleanOptions& o = c->clean;
  CLI::App* command = app.add_subcommand(
      "clean",
      "Clean one scan pass: remove the support slab (RANSAC plane), the plasticine blobs (region "
      "growing from their feet) and stray clusters, keep the bone; see docs/recon.md");
  command
      ->add_option("scan", c->scan_path,
                   "Scan pass with scanner normals (PLY, XYZ/ASC/PTS, PCD, or a mesh's vertices)")
      ->required()
      ->check(CLI::ExistingFile);
  command->add_option("--out", c->out_path, "PLY of the kept points, in input order, every attribute kept")
      ->required();
  command->add_option(
      "--removed", c->removed_path,
      "PLY of the removed points, in input order, plus the field removed_by: 1 crop, 2 slab_band, "
      "3 below_slab, 4 plasticine, 5 small_cluster");
  add_input_options(*command, c->input);
  command->add_flag("--json", c->json, "Print one JSON object (schema osteon.clean/1) instead of text");
  command
      ->add_option(
          "--crop-box", c->crop_box_mm,
          "Keep only points inside this axis-aligned box, applied first: XMIN YMIN ZMIN XMAX YMAX ZMAX "
          "[mm], in the scan's frame (default: no crop)")
      ->expected(6);
  command->add_flag("!--no-slab", o.remove_slab, "Skip the support plane and plasticine rules");
  command
      ->add_option("--plane-threshold-mm", o.plane_threshold_mm,
                   "RANSAC and refinement inlier distance [mm], > 0")
      ->capture_default_str();
  command->add_option("--ransac-max-iterations", o.ransac_max_iterations, "RANSAC iteration cap, >= 1")
      ->capture_default_str();
  command
      ->add_option("--ransac-probability", o.ransac_probability,
                   "RANSAC confidence for its adaptive stop, in (0, 1)")
      ->capture_default_str();
  command
      ->add_option("--ransac-max-points", o.ransac_max_points,
                   "RANSAC runs on every k-th point, at most this many, >= 3")
      ->capture_default_str();
  command->add_option("--seed", o.seed, "Seed of the RANSAC sample draws: same seed, same output")
      ->capture_default_str()
      ->check(CLI::Validator(
          [](std::string& value) {
            // Not CLI11's NonNegativeNumber, whose message prints the range limit in full.
            const std::string max = "18446744073709551615";
            const std::string digits = value.substr(std::min(value.find_first_not_of('0'), value.size()));
            return !value.empty() && value.find_first_not_of("0123456789") == std::string::npos &&
                           (digits.size() < max.size() || (digits.size() == max.size() && digits <= max))
                       ? std::string()
                       : "must be an integer in [0, 2^64), got '" + value + "'";
          },
          "UINT64"));
  command
      ->add_option("--slab-margin-mm", o.slab_margin_mm,
                   "Points lower than this above the support plane (or beyond it) are slab [mm], >= 0")
      ->capture_default_str();
  command
      ->add_option("--min-slab-fraction", o.min_slab_fraction,
                   "Least share of the points on the plane for it to be the support, in [0, 1]")
      ->capture_default_str();
  command
      ->add_option("--min-footprint-fraction", o.min_footprint_fraction,
                   "Least share of the points off the plane lying over its inliers, in [0, 1]")
      ->capture_default_str();
  command->add_flag("!--no-plasticine", o.remove_plasticine,
                    "Skip the plasticine rule (and the need for normals)");
  command
      ->add_option("--foot-height-mm", o.foot_height_mm,
                   "Top of the blob-foot band above the support [mm], > --slab-margin-mm")
      ->capture_default_str();
  command->add_option("--min-foot-points", o.min_foot_points, "Least points in a blob foot, >= 1")
      ->capture_default_str();
  command
      ->add_option("--growth-radius-mm", o.growth_radius_mm,
                   "Neighbourhood of the plasticine growth [mm], > 0 (2-4 point spacings)")
      ->capture_default_str();
  command
      ->add_option("--smooth-angle-deg", c->smooth_angle_deg,
                   "Growth always crosses normals this close [deg], in (0, 180)")
      ->capture_default_str();
  command
      ->add_option("--convex-angle-deg", c->convex_angle_deg,
                   "Growth crosses convex bends up to this [deg], in (0, 180)")
      ->capture_default_str();
  command
      ->add_option("--max-plasticine-height-mm", o.max_plasticine_height_mm,
                   "Growth ceiling above the support [mm], > --foot-height-mm")
      ->capture_default_str();
  command
      ->add_option("--max-blob-fraction", o.max_blob_fraction,
                   "A grown region with more of the points above the slab has leaked and is kept, in (0, 1]")
      ->capture_default_str();
  command
      ->add_option("--cluster-tolerance-mm", o.cluster_tolerance_mm,
                   "Euclidean cluster distance [mm], > 0 (2-4 point spacings)")
      ->capture_default_str();
  command
      ->add_option("--min-cluster-fraction", o.min_cluster_fraction,
                   "Clusters smaller than this share of the largest (the bone) are removed, in [0, 1]")
      ->capture_default_str();
  command
      ->add_option("--min-bone-points", o.min_bone_points,
                   "Fail with 'no bone found' when the largest cluster has fewer points, >= 1")
      ->capture_default_str();
  command->callback([c] { run_clean(*c); });
}

}  // namespace osteon::cli
