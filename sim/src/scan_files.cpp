#include "osteon/sim/scan_files.h"

#include <cmath>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <string>
#include <system_error>

#include "osteon/core/atomic_file.h"
#include "osteon/core/error.h"
#include "osteon/core/io.h"

namespace osteon::sim {
namespace {

using Json = nlohmann::ordered_json;
constexpr double kDegPerRad = 180.0 / 3.14159265358979323846264338327950288;

Json vec_json(const Eigen::Vector3d& v) {
  return Json::array({v.x(), v.y(), v.z()});
}

Json transform_json(const Eigen::Isometry3d& T) {
  const Eigen::Matrix4d M = T.matrix();
  Json rows = Json::array();
  for (int r = 0; r < 4; ++r) rows.push_back(Json::array({M(r, 0), M(r, 1), M(r, 2), M(r, 3)}));
  return rows;
}

Json points_json(const Points3& P) {
  Json rows = Json::array();
  for (Eigen::Index i = 0; i < P.rows(); ++i) rows.push_back(vec_json(P.row(i).transpose()));
  return rows;
}

// True when a and b name the same file (existing or not): outputs must never replace an input.
bool same_file(const std::filesystem::path& a, const std::filesystem::path& b) {
  std::error_code ec;
  if (std::filesystem::exists(a, ec) && std::filesystem::exists(b, ec)) {
    const bool equivalent = std::filesystem::equivalent(a, b, ec);
    if (!ec) return equivalent;
  }
  return std::filesystem::weakly_canonical(a, ec) == std::filesystem::weakly_canonical(b, ec);
}

}  // namespace


PointCloud truth_point_cloud(const ScanPass& pass) {
  PointCloud cloud;
  cloud.P = pass.truth.P_true;
  const auto n = static_cast<Eigen::Index>(pass.truth.label.size());
  auto field = [&](const char* name, auto&& value_of) {
    ScalarField f{name, Eigen::VectorXd(n)};
    for (Eigen::Index i = 0; i < n; ++i) f.values[i] = value_of(static_cast<std::size_t>(i));
    cloud.scalars.push_back(std::move(f));
  };
  field("label", [&](std::size_t i) { return static_cast<double>(pass.truth.label[i]); });
  field("surface", [&](std::size_t i) { return static_cast<double>(pass.truth.surface[i]); });
  field("view", [&](std::size_t i) { return static_cast<double>(pass.truth.view[i]); });
  field("source_face", [&](std::size_t i) { return static_cast<double>(pass.truth.source_face[i]); });
  field("beam_offset_mm",
        [&](std::size_t i) { return pass.truth.beam_offset_mm[static_cast<Eigen::Index>(i)]; });
  field("ray_id", [&](std::size_t i) { return static_cast<double>(pass.truth.ray_id[i]); });
  return cloud;
}

std::string scan_truth_json(const ScanSimResult& result, const ScanSimOptions& o,
                            const LandmarkSet& landmarks, const ScanFilesOptions& files) {
  Json j;
  j["schema"] = "osteon.scan_sim.truth/1";
  j["generator"] = files.generator;

  Json input;
  input["mesh"] = files.input_mesh_path;
  input["unit"] = files.input_unit;
  input["boundary_edges"] = result.n_boundary_edges;
  input["non_manifold_edges"] = result.n_non_manifold_edges;
  input["landmarks"] = files.landmarks_path.empty() ? Json(nullptr) : Json(files.landmarks_path);
  j["input"] = input;
  j["seed"] = o.seed;

  Json options;
  options["n_passes"] = o.n_passes;
  options["spacing_mm"] = o.spacing_mm;
  options["noise_sigma_mm"] = o.noise_sigma_mm;
  options["noise_truncation_sigmas"] =
      std::isfinite(o.noise_truncation_sigmas) ? Json(o.noise_truncation_sigmas) : Json(nullptr);
  options["outlier_fraction"] = o.outlier_fraction;
  options["outlier_min_offset_mm"] = o.outlier_min_offset_mm;
  options["outlier_max_offset_mm"] = o.outlier_max_offset_mm;
  options["max_incidence_deg"] = o.max_incidence_rad * kDegPerRad;
  options["standoff_mm"] = o.standoff_mm;
  Json elevations = Json::array();
  for (double e : o.view_elevations_rad) elevations.push_back(e * kDegPerRad);
  options["view_elevations_deg"] = elevations;
  options["azimuths_per_elevation"] = o.azimuths_per_elevation;
  options["gap_mm"] = o.gap_mm;
  options["n_blobs"] = o.n_blobs;
  options["blob_radius_mm"] = o.blob_radius_mm;
  options["blob_embed_mm"] = o.blob_embed_mm;
  options["slab_margin_mm"] = o.slab_margin_mm;
  options["randomize_pass_frames"] = o.randomize_pass_frames;
  options["max_pass_translation_mm"] = o.max_pass_translation_mm;
  options["max_rays_per_pass"] = o.max_rays_per_pass;
  j["options"] = options;

  Json noise;
  noise["model"] = "gaussian_along_beam";
  noise["sigma_mm"] = o.noise_sigma_mm;
  noise["truncation_sigmas"] = options["noise_truncation_sigmas"];
  noise["outlier_fraction"] = o.outlier_fraction;
  noise["outlier_offset_mm"] = Json::array({o.outlier_min_offset_mm, o.outlier_max_offset_mm});
  noise["description"] =
      "point = noise-free hit + offset * unit beam direction; offset = sigma_mm * z with z standard normal "
      "truncated to |z| <= truncation_sigmas (rejection; null: no truncation); with probability "
      "outlier_fraction the point is an outlier (label 3) and offset also gets a push uniform in "
      "outlier_offset_mm, toward or away from the scanner with probability 1/2 each";
  noise["rng"] =
      "ray r draws only from osteon::rng_for(seed, r), in this order: normal() until accepted, uniform01() < "
      "outlier_fraction, then for an outlier uniform(min, max) and uniform01() < 0.5 for the sign (toward "
      "the "
      "scanner)";
  j["noise_model"] = noise;

  j["labels"] = Json::array({"bone", "slab", "plasticine", "outlier"});
  Json conventions;
  conventions["unit"] = "mm";
  conventions["transforms"] =
      "4x4 rigid transforms written as 4 rows of 4 numbers (row-major); dst_from_src maps a point x given in "
      "src to dst: x_dst = R x_src + t";
  conventions["frames"] =
      "mesh: the input mesh; table: slab top is z = 0, bone long axis along x; pass k: the frame of "
      "pass<k>.ply, an unknown rigid pose of the table frame";
  conventions["plane"] = "points x with normal . x = offset_mm; the normal points up, toward the bone";
  j["conventions"] = conventions;

  Json mesh_frame;
  mesh_frame["surface_centroid_mm"] = vec_json(result.centroid_mesh_mm);
  Json axes = Json::array();
  for (int k = 0; k < 3; ++k) axes.push_back(vec_json(result.principal_axes_mesh.col(k)));
  mesh_frame["principal_axes"] = axes;
  j["mesh_frame"] = mesh_frame;

  Json passes = Json::array();
  const Eigen::Isometry3d first_pass_from_mesh =
      result.passes.empty() ? Eigen::Isometry3d::Identity() : result.passes.front().pass_from_mesh;
  for (const ScanPass& pass : result.passes) {
    Json p;
    const std::string stem = "pass" + std::to_string(pass.index + 1);
    p["index"] = pass.index + 1;
    p["scan_file"] = stem + ".ply";
    p["truth_file"] = stem + "_truth.ply";
    p["rotation_about_long_axis_deg"] = pass.rotation_about_long_axis_rad * kDegPerRad;
    p["points"] = pass.cloud.n_points();
    Json by_label;
    for (int l = 0; l < kScanLabelCount; ++l) {
      by_label[std::string(to_string(static_cast<ScanLabel>(l)))] =
          pass.n_points_by_label[static_cast<std::size_t>(l)];
    }
    p["points_by_label"] = by_label;
    p["rays"] = pass.n_rays;
    p["rays_missed"] = pass.n_rays_missed;
    p["rays_grazing"] = pass.n_rays_grazing;
    p["mesh_from_pass"] = transform_json(pass.mesh_from_pass);
    p["pass_from_mesh"] = transform_json(pass.pass_from_mesh);
    p["first_pass_from_pass"] = transform_json(first_pass_from_mesh * pass.mesh_from_pass);
    p["table_from_mesh"] = transform_json(pass.table_from_mesh);
    p["pass_from_table"] = transform_json(pass.pass_from_table);
    p["slab_plane"] = Json{{"normal", vec_json(pass.slab_normal_pass)}, {"offset_mm", pass.slab_offset_mm}};
    p["viewpoints_mm"] = points_json(pass.viewpoints_pass_mm);
    Json blobs = Json::array();
    for (const Blob& blob : pass.blobs) {
      Json b;
      b["centre_table_mm"] = vec_json(blob.centre_table_mm);
      b["centre_mm"] = vec_json(pass.pass_from_table * blob.centre_table_mm);
      b["semi_axes_mm"] = vec_json(blob.semi_axes_mm);
      blobs.push_back(b);
    }
    p["blobs"] = blobs;
    Json marks = Json::array();
    for (Eigen::Index i = 0; i < pass.landmarks_pass_mm.rows(); ++i) {
      marks.push_back(Json{{"name", landmarks.names[static_cast<std::size_t>(i)]},
                           {"position_mm", vec_json(pass.landmarks_pass_mm.row(i).transpose())}});
    }
    p["landmarks"] = marks;
    passes.push_back(p);
  }
  j["passes"] = passes;
  Json diagnostics = Json::array();
  for (const Diagnostic& d : result.diagnostics)
    diagnostics.push_back(Json{{"code", d.code}, {"message", d.message}});
  j["diagnostics"] = diagnostics;
  return j.dump(2) + "\n";
}

ScanFiles scan_file_paths(const std::string& dir, int n_passes) {
  namespace fs = std::filesystem;
  ScanFiles out;
  for (int k = 0; k < n_passes; ++k) {
    const std::string stem = "pass" + std::to_string(k + 1);
    out.scan_paths.push_back((fs::path(dir) / (stem + ".ply")).string());
    out.truth_paths.push_back((fs::path(dir) / (stem + "_truth.ply")).string());
  }
  out.truth_json_path = (fs::path(dir) / "truth.json").string();
  return out;
}

void check_outputs_spare_inputs(const std::string& dir, int n_passes, const ScanFilesOptions& files) {
  const ScanFiles out = scan_file_paths(dir, n_passes);
  std::vector<std::string> outputs = out.scan_paths;
  outputs.insert(outputs.end(), out.truth_paths.begin(), out.truth_paths.end());
  outputs.push_back(out.truth_json_path);
  for (const std::string& input : {files.input_mesh_path, files.landmarks_path}) {
    if (input.empty()) continue;
    for (const std::string& output : outputs) {
      if (same_file(output, input)) {
        throw InvalidInput("scan-sim: output '" + output + "' would overwrite the input '" + input +
                           "'; choose another output folder");
      }
    }
  }
}

ScanFiles write_scan_files(const std::string& dir, const ScanSimResult& result, const ScanSimOptions& options,
                           const LandmarkSet& landmarks, const ScanFilesOptions& files) {
  namespace fs = std::filesystem;
  std::error_code ec;
  if (fs::exists(dir, ec) && !fs::is_directory(dir, ec))
    throw FileError(dir, "", "exists and is not a folder");
  const int n_passes = static_cast<int>(result.passes.size());
  for (int k = 0; k < n_passes; ++k) {
    if (result.passes[static_cast<std::size_t>(k)].index != k) {
      throw InvalidInput("sim::write_scan_files: pass " + std::to_string(k) + " has index " +
                         std::to_string(result.passes[static_cast<std::size_t>(k)].index));
    }
  }
  check_outputs_spare_inputs(dir, n_passes, files);
  const ScanFiles out = scan_file_paths(dir, n_passes);
  fs::create_directories(dir, ec);
  if (ec) throw FileError(dir, "", "cannot create the output folder: " + ec.message());

  WriteOptions write;
  write.format = FileFormat::Ply;
  write.encoding = Encoding::BinaryLittleEndian;
  for (std::size_t k = 0; k < result.passes.size(); ++k) {
    const ScanPass& pass = result.passes[k];
    WriteOptions scan_write = write;
    scan_write.comments = {"osteon scan-sim pass " + std::to_string(pass.index + 1) + " (simulated scan)",
                           "unit mm", "frame: pass " + std::to_string(pass.index + 1) + " (see truth.json)"};
    PointCloud scan;
    scan.P = pass.cloud.P;
    scan.N = pass.cloud.N;
    write_point_cloud(out.scan_paths[k], scan, scan_write);
    WriteOptions truth_write = write;
    truth_write.comments = {"osteon scan-sim pass " + std::to_string(pass.index + 1) + " truth", "unit mm",
                            "label: 0 bone, 1 slab, 2 plasticine, 3 outlier; surface: 0 bone, 1 slab, "
                            "2 plasticine; source_face: bone triangle or -1"};
    write_point_cloud(out.truth_paths[k], truth_point_cloud(pass), truth_write);
  }
  write_file_atomically(out.truth_json_path, scan_truth_json(result, options, landmarks, files));
  return out;
}

}  // namespace osteon::sim
