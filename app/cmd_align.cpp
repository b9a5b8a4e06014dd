// osteon align MOVING FIXED: the rigid pose of one scan pass onto another (osteon/recon/align.h,
// osteon/recon/icp.h): an initial pose from homologous landmarks (Umeyama), a 4x4 file
// (--initial) or, without either, the automatic coarse alignment (FPFH + RANSAC,
// osteon/recon/coarse_align.h), refined by robust point-to-plane ICP; docs/recon.md "ICP
// refinement", "Coarse alignment", "On the command line".
//
// Exit code 1 for input that cannot be aligned (unreadable cloud or landmark file, fewer than 3
// common landmarks, no fixed normals) and for a flag out of range, named as the user typed it;
// and when the coarse alignment or ICP does not converge: then nothing is written, never a pose
// that may be wrong.
#include <CLI/CLI.hpp>
#include <chrono>
#include <cmath>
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
#include "osteon/core/atomic_file.h"
#include "osteon/core/error.h"
#include "osteon/core/io.h"
#include "osteon/core/landmarks.h"
#include "osteon/core/range_grid.h"
#include "osteon/recon/align.h"
#include "osteon/recon/coarse_align.h"
#include "osteon/recon/icp.h"

namespace osteon::cli {
namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kRadPerDeg = kPi / 180.0;

struct AlignCommand {
  std::string moving_path, fixed_path;
  std::vector<std::string> landmark_paths;  // MOVING.csv FIXED.csv, or empty
  std::string initial_spec;                 // FILE or FILE#/json/pointer, or empty
  bool no_icp = false;
  std::string out_path, pose_path;
  InputOptions input;
  bool json = false;
  recon::IcpOptions icp;
  recon::CoarseAlignOptions coarse;  // used when neither --landmarks nor --initial is given
  double max_normal_angle_deg = 45;  // degrees on the command line, radians in the library
  std::string loss = "tukey";
};

// IcpOptions field -> the flag that sets it, so that the library's messages name the flag.
const std::vector<std::pair<std::string, std::string>>& flag_names() {
  static const std::vector<std::pair<std::string, std::string>> names = {
      {"max_correspondence_distance_mm", "--max-distance-mm"},
      {"max_normal_angle_rad", "--max-normal-angle-deg"},
      {"trim_fraction", "--trim-fraction"},
      {"moving_step", "--moving-step"},
      {"max_iterations", "--max-iterations"},
  };
  return names;
}

// The library's message with "IcpOptions::" and "recon::refine_icp: " dropped and every option
// that has a flag replaced, as a whole word, by its flag.
std::string in_flag_terms(const std::string& message) {
  return cli::in_flag_terms(message, {"IcpOptions::", "recon::refine_icp: ", "recon::align_coarse: "}, flag_names());
}

std::string number(double value) {
  char text[32];
  std::snprintf(text, sizeof text, "%g", value);
  return text;
}

// Refuse to write over an input (the tool never modifies what it reads), or both outputs to one file.
void check_outputs(const AlignCommand& c) {
  std::vector<std::string> inputs = {c.moving_path, c.fixed_path};
  inputs.insert(inputs.end(), c.landmark_paths.begin(), c.landmark_paths.end());
  if (!c.initial_spec.empty()) inputs.push_back(c.initial_spec.substr(0, c.initial_spec.find('#')));
  for (const auto& [path, flag] : {std::pair<std::string, const char*>{c.out_path, "--out"},
                                   std::pair<std::string, const char*>{c.pose_path, "--pose-out"}}) {
    if (path.empty()) continue;
    for (const std::string& input : inputs) {
      if (same_file(path, input)) {
        throw InvalidInput(std::string(flag) + " '" + path + "' is an input (" + input +
                           "); choose another output path");
      }
    }
  }
  if (!c.out_path.empty()) {
    const std::optional<FileFormat> format = format_from_extension(c.out_path);
    if (format && *format != FileFormat::Ply) {
      throw InvalidInput("--out '" + c.out_path +
                         "': osteon align writes PLY (every attribute kept); give the file a .ply name");
    }
  }
  if (!c.out_path.empty() && !c.pose_path.empty() && same_file(c.out_path, c.pose_path)) {
    throw InvalidInput("--pose-out '" + c.pose_path + "' is also the --out file; choose another path");
  }
}

// The ICP options as the flags set them; throws InvalidInput naming the flag.
recon::IcpOptions icp_options(const AlignCommand& c) {
  recon::IcpOptions o = c.icp;
  if (!(c.max_normal_angle_deg > 0 && c.max_normal_angle_deg <= 180)) {
    throw InvalidInput("--max-normal-angle-deg must be in (0, 180] degrees, got " + number(c.max_normal_angle_deg));
  }
  o.max_normal_angle_rad = c.max_normal_angle_deg >= 180 ? kPi : c.max_normal_angle_deg * kRadPerDeg;
  if (c.loss == "l2") {
    o.loss = recon::IcpLoss::L2;
  } else if (c.loss == "huber") {
    o.loss = recon::IcpLoss::Huber;
  } else if (c.loss == "tukey") {
    o.loss = recon::IcpLoss::Tukey;
  } else {
    throw InvalidInput("--loss must be one of l2, huber, tukey; got '" + c.loss + "'");
  }
  try {
    recon::check_options(o);
  } catch (const InvalidInput& e) {
    throw InvalidInput(in_flag_terms(e.what()));
  }
  return o;
}

nlohmann::ordered_json transform_json(const Eigen::Isometry3d& T) {
  nlohmann::ordered_json rows = nlohmann::ordered_json::array();
  for (int r = 0; r < 4; ++r) rows.push_back({T(r, 0), T(r, 1), T(r, 2), T(r, 3)});
  return rows;
}

double rotation_angle_deg(const Eigen::Matrix3d& R) {
  return Eigen::AngleAxisd(R).angle() / kRadPerDeg;
}

nlohmann::ordered_json pose_summary_json(const Eigen::Isometry3d& T) {
  const Eigen::AngleAxisd aa(T.linear());
  nlohmann::ordered_json j;
  j["fixed_from_moving"] = transform_json(T);
  j["rotation_deg"] = aa.angle() / kRadPerDeg;
  j["rotation_axis"] = aa.angle() > 0 ? vector_json(aa.axis()) : nlohmann::ordered_json(nullptr);
  j["translation_mm"] = vector_json(T.translation());
  return j;
}

PointCloud read_cloud(const std::string& path, const ReadOptions& read, const char* role, FileFormat& format,
                      Diagnostics& diagnostics) {
  GeometryData data = read_geometry(path, read);
  diagnostics.insert(diagnostics.end(), data.diagnostics.begin(), data.diagnostics.end());
  if (data.mesh.n_faces() > 0) {
    diagnostics.push_back({"align.faces_ignored", "'" + path + "' holds " + std::to_string(data.mesh.n_faces()) +
                                                      " triangles: only its vertices are aligned"});
  }
  format = data.info.format;
  // A Stanford range image without normals: the normals of its grid triangulation, facing the
  // scanner (osteon/core/range_grid.h), as point-to-plane ICP and the coarse features need them.
  if (data.mesh.N.rows() == 0 && data.range_grid && data.mesh.n_faces() == 0) {
    try {
      data.mesh.N = triangulate_range_grid(data.mesh.V, *data.range_grid).N;
    } catch (const InvalidInput& e) {
      throw FileError(path, "range_grid", e.what());
    }
    diagnostics.push_back({"align.range_grid_normals", "'" + path +
                                                           "' has no normals: using those of its range grid "
                                                           "triangulation, facing the scanner (+z)"});
  }
  PointCloud cloud;
  cloud.P = std::move(data.mesh.V);
  cloud.N = std::move(data.mesh.N);
  cloud.C = std::move(data.mesh.C);
  cloud.scalars = std::move(data.mesh.scalars);
  if (cloud.n_points() == 0) throw FileError(path, "", std::string("holds no points; osteon align needs a ") + role + " cloud");
  return cloud;
}

nlohmann::ordered_json landmarks_json(const AlignCommand& c, const recon::LandmarkAlignResult& l) {
  nlohmann::ordered_json j;
  j["moving"] = c.landmark_paths[0];
  j["fixed"] = c.landmark_paths[1];
  j["names"] = l.names;
  nlohmann::ordered_json residuals;
  for (std::size_t i = 0; i < l.names.size(); ++i) residuals[l.names[i]] = l.residuals_mm[static_cast<Eigen::Index>(i)];
  j["residuals_mm"] = residuals;
  j["rms_mm"] = l.rms_mm;
  j["max_mm"] = l.max_mm;
  j["only_in_moving"] = l.only_in_moving;
  j["only_in_fixed"] = l.only_in_fixed;
  j["fixed_from_moving"] = transform_json(l.fixed_from_moving);
  return j;
}

nlohmann::ordered_json icp_options_json(const AlignCommand& c, const recon::IcpOptions& o) {
  nlohmann::ordered_json j;
  j["max_correspondence_distance_mm"] = o.max_correspondence_distance_mm;
  j["max_normal_angle_deg"] = c.max_normal_angle_deg;
  j["max_tangential_distance_mm"] = o.max_tangential_distance_mm;
  j["symmetric_normals"] = o.symmetric_normals;
  j["trim_fraction"] = o.trim_fraction;
  j["loss"] = std::string(recon::to_string(o.loss));
  j["loss_k"] = o.loss_k;
  j["min_robust_scale_mm"] = o.min_robust_scale_mm;
  j["moving_step"] = o.moving_step;
  j["rotation_tolerance_rad"] = o.rotation_tolerance_rad;
  j["translation_tolerance_mm"] = o.translation_tolerance_mm;
  j["max_iterations"] = o.max_iterations;
  j["min_overlap_fraction"] = o.min_overlap_fraction;
  j["min_inliers"] = o.min_inliers;
  return j;
}

nlohmann::ordered_json icp_json(const AlignCommand& c, const recon::IcpOptions& o, const recon::IcpResult& r) {
  nlohmann::ordered_json j;
  j["options"] = icp_options_json(c, o);
  j["iterations"] = r.iterations;
  j["converged"] = r.converged;
  j["cycle_period"] = r.cycle_period;
  j["rms_mm"] = r.rms_mm;
  j["overlap_fraction"] = r.overlap_fraction;
  j["n_inliers"] = r.n_inliers;
  j["n_moving_used"] = r.n_moving_used;
  j["robust_scale_mm"] = r.robust_scale_mm;
  j["fixed_spacing_mm"] = r.fixed_spacing_mm;
  j["tangential_gate_mm"] = r.tangential_gate_mm;
  return j;
}

nlohmann::ordered_json coarse_json(const recon::CoarseAlignOptions& o, const recon::CoarseAlignResult& r) {
  nlohmann::ordered_json j;
  j["method"] = "fpfh_ransac";
  j["seed"] = o.seed;
  j["max_iterations"] = o.max_iterations;
  // The lengths as used (the automatic ones resolved) [mm].
  j["voxel_mm"] = r.voxel_mm;
  j["normal_radius_mm"] = r.normal_radius_mm;
  j["feature_radius_mm"] = r.feature_radius_mm;
  j["inlier_distance_mm"] = r.inlier_distance_mm;
  j["moving_spacing_mm"] = r.moving_spacing_mm;
  j["fixed_spacing_mm"] = r.fixed_spacing_mm;
  j["n_moving_samples"] = r.n_moving_samples;
  j["n_fixed_samples"] = r.n_fixed_samples;
  j["n_matches"] = r.n_matches;
  j["mutual_matches"] = r.mutual_matches;
  j["n_iterations"] = r.n_iterations;
  j["n_prerejected"] = r.n_prerejected;
  j["best_match_inliers"] = r.best_match_inliers;
  j["second_match_inliers"] = r.second_match_inliers;
  j["inlier_fraction"] = r.inlier_fraction;
  j["second_inlier_fraction"] = r.second_inlier_fraction;
  j["rms_mm"] = r.rms_mm;
  j["converged"] = r.converged;
  j["fixed_from_moving"] = transform_json(r.fixed_from_moving);
  return j;
}

void run_align(const AlignCommand& c) {
  const auto start = Clock::now();
  const double cpu_start = process_cpu_s();
  const recon::IcpOptions options = icp_options(c);
  try {
    recon::check_options(c.coarse);
  } catch (const InvalidInput& e) {
    throw InvalidInput(cli::in_flag_terms(e.what(), {"CoarseAlignOptions::"},
                                          {{"voxel_mm", "--coarse-voxel-mm"}, {"max_iterations", "--coarse-iterations"}}));
  }
  check_outputs(c);
  const ReadOptions read = to_read_options(c.input);

  // The initial pose first: a bad landmark or transform file fails before the clouds are read.
  auto phase = Clock::now();
  Diagnostics diagnostics;
  std::optional<recon::LandmarkAlignResult> landmarks;
  Eigen::Isometry3d initial = Eigen::Isometry3d::Identity();
  std::string initial_source = "coarse";  // neither --landmarks nor --initial
  if (!c.landmark_paths.empty()) {
    const LandmarkSet moving_marks = read_landmarks_csv(c.landmark_paths[0], read.scale_to_mm);
    const LandmarkSet fixed_marks = read_landmarks_csv(c.landmark_paths[1], read.scale_to_mm);
    try {
      landmarks = recon::align_landmarks(moving_marks, fixed_marks, {}, c.landmark_paths[0], c.landmark_paths[1]);
    } catch (const InvalidInput& e) {
      // The message names the file(s) concerned: "'a.csv' and 'b.csv' have 1 landmark names in common ..."
      std::string message = e.what();
      const std::string prefix = "recon::align_landmarks: ";
      if (message.rfind(prefix, 0) == 0) message.erase(0, prefix.size());
      throw InvalidInput("--landmarks: " + message);
    }
    diagnostics.insert(diagnostics.end(), landmarks->diagnostics.begin(), landmarks->diagnostics.end());
    initial = landmarks->fixed_from_moving;
    initial_source = "landmarks";
  } else if (!c.initial_spec.empty()) {
    initial = read_rigid_transform(c.initial_spec, "--initial");
    initial_source = "initial";
  }
  const double landmarks_s = seconds_since(phase);

  phase = Clock::now();
  FileFormat moving_format{}, fixed_format{};
  const PointCloud moving = read_cloud(c.moving_path, read, "moving", moving_format, diagnostics);
  const PointCloud fixed_cloud = read_cloud(c.fixed_path, read, "fixed", fixed_format, diagnostics);
  const double load_s = seconds_since(phase);
  if (!c.no_icp && !fixed_cloud.has_normals()) {
    throw FileError(c.fixed_path, "",
                    "has no normals (" + std::to_string(fixed_cloud.n_points()) +
                        " points), but point-to-plane ICP needs the fixed cloud's normals; give a cloud "
                        "with normals or pass --no-icp");
  }

  // Without landmarks or --initial: the pose from the shapes alone (FPFH + RANSAC).
  std::optional<recon::CoarseAlignResult> coarse;
  if (initial_source == "coarse") {
    try {
      coarse = recon::align_coarse(moving, fixed_cloud, c.coarse);
    } catch (const InvalidInput& e) {
      const std::string message = e.what();
      const bool about_fixed = message.find("the fixed cloud") != std::string::npos;
      throw FileError(about_fixed ? c.fixed_path : c.moving_path, "", in_flag_terms(message));
    }
    if (!coarse->converged) {
      std::string why;
      for (const Diagnostic& d : coarse->diagnostics) why += (why.empty() ? "" : "; ") + d.message + " (" + d.code + ")";
      throw FileError(c.moving_path, "",
                      "no --landmarks or --initial given, and the automatic coarse alignment onto '" + c.fixed_path +
                          "' found no reliable pose, nothing written: " + why);
    }
    initial = coarse->fixed_from_moving;
  }

  const double cpu_loaded = process_cpu_s();
  std::optional<recon::IcpResult> icp;
  Eigen::Isometry3d pose = initial;
  if (!c.no_icp) {
    try {
      icp = recon::refine_icp(moving, fixed_cloud, initial, options);
    } catch (const InvalidInput& e) {
      const std::string message = e.what();
      const bool about_fixed = message.find("the fixed cloud") != std::string::npos;
      throw FileError(about_fixed ? c.fixed_path : c.moving_path, "", in_flag_terms(message));
    }
    if (!icp->converged) {
      std::string why;
      for (const Diagnostic& d : icp->diagnostics) {
        why += (why.empty() ? "" : "; ") + in_flag_terms(d.message) + " (" + d.code + ")";
      }
      throw FileError(c.moving_path, "",
                      "ICP onto '" + c.fixed_path + "' failed after " + std::to_string(icp->iterations) +
                          " iterations, nothing written: " + why);
    }
    pose = icp->pose;
  }
  const double cpu_aligned = process_cpu_s();
  const double icp_s = icp ? icp->time_s : 0.0;
  const double coarse_s = coarse ? coarse->seconds : 0.0;

  nlohmann::ordered_json initial_json;
  initial_json["source"] = initial_source;
  initial_json["spec"] = c.initial_spec.empty() ? nlohmann::ordered_json(nullptr) : nlohmann::ordered_json(c.initial_spec);
  initial_json["fixed_from_moving"] = transform_json(initial);
  const nlohmann::ordered_json landmarks_j =
      landmarks ? landmarks_json(c, *landmarks) : nlohmann::ordered_json(nullptr);
  const nlohmann::ordered_json icp_j = icp ? icp_json(c, options, *icp) : nlohmann::ordered_json(nullptr);
  const nlohmann::ordered_json coarse_j = coarse ? coarse_json(c.coarse, *coarse) : nlohmann::ordered_json(nullptr);

  phase = Clock::now();
  if (!c.pose_path.empty()) {
    nlohmann::ordered_json p;
    p["schema"] = "osteon.pose/1";
    p["fixed_from_moving"] = transform_json(pose);
    p["unit"] = "mm";
    p["moving"] = c.moving_path;
    p["fixed"] = c.fixed_path;
    p["initial"] = initial_json;
    p["landmarks"] = landmarks_j;
    p["coarse"] = coarse_j;
    p["icp"] = icp_j;
    write_file_atomically(c.pose_path, p.dump(2) + "\n");
  }
  if (!c.out_path.empty()) {
    PointCloud moved = moving;
    const Eigen::Matrix3d R = pose.linear();
    // Row-major #P×3: x' = R x + t is X' = X Rᵀ + tᵀ; normals turn with R only.
    moved.P = (moving.P * R.transpose()).rowwise() + pose.translation().transpose();
    if (moving.has_normals()) moved.N = moving.N * R.transpose();
    WriteOptions write;
    write.format = FileFormat::Ply;
    write.float32_when_exact = true;  // x, y, z and normals as float32 when every moved value is one
    write.comments = {"osteon align: the points of '" + c.moving_path + "' moved onto '" + c.fixed_path + "'",
                      "x, y, z in mm in the fixed frame, normals rotated, every other attribute as read"};
    write_point_cloud(c.out_path, moved, write);
  }
  const double write_s = seconds_since(phase);

  if (c.json) {
    nlohmann::ordered_json j;
    j["schema"] = "osteon.align/1";
    j["moving"] = {{"path", c.moving_path},         {"format", to_string(moving_format)},
                   {"unit", c.input.unit},          {"scale_to_mm", read.scale_to_mm},
                   {"points", moving.n_points()},   {"normals", moving.has_normals()}};
    j["fixed"] = {{"path", c.fixed_path},           {"format", to_string(fixed_format)},
                  {"unit", c.input.unit},           {"scale_to_mm", read.scale_to_mm},
                  {"points", fixed_cloud.n_points()}, {"normals", fixed_cloud.has_normals()}};
    j["unit"] = "mm";
    j["pose"] = pose_summary_json(pose);
    j["initial_method"] = initial_source;
    j["initial"] = initial_json;
    j["landmarks"] = landmarks_j;
    j["coarse"] = coarse_j;
    j["icp"] = icp_j;
    if (icp) {
      nlohmann::ordered_json history = nlohmann::ordered_json::array();
      for (const recon::IcpIteration& s : icp->history) {
        history.push_back({{"n_pairs", s.n_pairs},
                           {"n_inliers", s.n_inliers},
                           {"overlap_fraction", s.overlap_fraction},
                           {"robust_scale_mm", s.robust_scale_mm},
                           {"rms_mm", s.rms_mm},
                           {"rotation_step_rad", s.rotation_step_rad},
                           {"translation_step_mm", s.translation_step_mm}});
      }
      j["icp"]["history"] = history;
    }
    j["timings_s"] = {{"load", load_s},   {"landmarks", landmarks_s}, {"coarse", coarse_s}, {"icp", icp_s},
                      {"write", write_s}, {"total", seconds_since(start)}};
    const double cpu_end = process_cpu_s();
    j["cpu_s"] = {{"load", cpu_loaded - cpu_start}, {"align", cpu_aligned - cpu_loaded}, {"total", cpu_end - cpu_start}};
    j["outputs"] = {{"moved", c.out_path.empty() ? nlohmann::ordered_json(nullptr) : nlohmann::ordered_json(c.out_path)},
                    {"pose", c.pose_path.empty() ? nlohmann::ordered_json(nullptr) : nlohmann::ordered_json(c.pose_path)}};
    nlohmann::ordered_json diag = nlohmann::ordered_json::array();
    for (const Diagnostic& d : diagnostics) diag.push_back({{"code", d.code}, {"message", d.message}});
    j["diagnostics"] = diag;
    std::cout << j.dump(2) << '\n';
    return;
  }

  std::cout << c.moving_path << " onto " << c.fixed_path << ": " << moving.n_points() << " moving, "
            << fixed_cloud.n_points() << " fixed points\n";
  if (landmarks) {
    std::cout << "  landmarks   " << landmarks->names.size() << " matched, residual RMS " << fixed(landmarks->rms_mm, 3)
              << " mm, max " << fixed(landmarks->max_mm, 3) << " mm\n";
  }
  if (coarse) {
    std::cout << "  coarse      FPFH + RANSAC on " << coarse->n_moving_samples << " + " << coarse->n_fixed_samples
              << " samples (" << fixed(coarse->voxel_mm, 3) << " mm voxels), " << coarse->n_matches
              << " matches: overlap " << fixed(coarse->inlier_fraction, 3) << " (next pose "
              << fixed(coarse->second_inlier_fraction, 3) << "), " << fixed(coarse->seconds, 2) << " s\n";
  }
  std::cout << "  initial     " << initial_source;
  if (!c.initial_spec.empty()) std::cout << " (" << c.initial_spec << ")";
  std::cout << ": rotation " << fixed(rotation_angle_deg(initial.linear()), 4) << " deg\n";
  if (icp) {
    const Eigen::Isometry3d change = pose * initial.inverse();
    const Eigen::Vector3d centroid = moving.P.colwise().mean().transpose();
    std::cout << "  icp         converged in " << icp->iterations << " iterations";
    if (icp->cycle_period > 0) {
      std::cout << " (a limit cycle of period " << icp->cycle_period << ", steps of "
                << icp->history.back().rotation_step_rad << " rad)";
    }
    std::cout << ", RMS " << fixed(icp->rms_mm, 4) << " mm, overlap " << fixed(icp->overlap_fraction, 3) << ", "
              << icp->n_inliers << " inliers\n";
    std::cout << "  refinement  " << fixed(rotation_angle_deg(change.linear()), 4) << " deg, "
              << fixed((pose * centroid - initial * centroid).norm(), 4) << " mm at the moving centroid\n";
  } else {
    std::cout << "  icp         not run (--no-icp)\n";
  }
  const Eigen::Vector3d t = pose.translation();
  std::cout << "  pose        rotation " << fixed(rotation_angle_deg(pose.linear()), 4) << " deg, translation ("
            << fixed(t.x(), 3) << ", " << fixed(t.y(), 3) << ", " << fixed(t.z(), 3) << ") mm\n";
  std::cout << "  time        load " << fixed(load_s, 2) << " s, coarse " << fixed(coarse_s, 2) << " s, icp " << fixed(icp_s, 2) << " s, write "
            << fixed(write_s, 2) << " s, total " << fixed(seconds_since(start), 2) << " s\n";
  if (!c.out_path.empty()) std::cout << "  moved       " << c.out_path << '\n';
  if (!c.pose_path.empty()) std::cout << "  pose file   " << c.pose_path << '\n';
  for (const Diagnostic& d : diagnostics) print_warning(d.message);
}

}  // namespace

void add_align(CLI::App& app) {
  auto c = std::make_shared<AlignCommand>();
  recon::IcpOptions& o = c->icp;
  CLI::App* command = app.add_subcommand(
      "align",
      "Rigid pose of the MOVING scan pass onto the FIXED one: from landmarks, --initial or, without "
      "either, an automatic coarse alignment (FPFH + RANSAC), refined by robust point-to-plane ICP; see "
      "docs/recon.md");
  command->add_option("moving", c->moving_path, "Cloud to move (PLY, XYZ/ASC/PTS, PCD, or a mesh's vertices)")
      ->required()
      ->check(CLI::ExistingFile);
  command->add_option("fixed", c->fixed_path, "Cloud to align onto, with normals unless --no-icp")
      ->required()
      ->check(CLI::ExistingFile);
  CLI::Option* marks =
      command
          ->add_option("--landmarks", c->landmark_paths,
                       "Initial pose from homologous landmarks: MOVING.csv FIXED.csv (name,x,y,z; in --unit), "
                       "matched by name, at least 3 common")
          ->expected(2);
  command
      ->add_option("--initial", c->initial_spec,
                   "Initial pose fixed_from_moving as a rigid 4x4 row-major transform [mm]: FILE (16 numbers "
                   "or a JSON 4x4 array) or FILE#/json/pointer, e.g. pose.json#/fixed_from_moving")
      ->excludes(marks);
  command->add_flag("--no-icp", c->no_icp, "Keep the initial pose, no ICP refinement");
  command
      ->add_option("--coarse-voxel-mm", c->coarse.voxel_mm,
                   "Without --landmarks/--initial: voxel of the coarse alignment's samples [mm], >= 0; 0 = automatic")
      ->capture_default_str();
  command
      ->add_option("--coarse-iterations", c->coarse.max_iterations,
                   "Without --landmarks/--initial: RANSAC triples drawn by the coarse alignment, >= 1")
      ->capture_default_str();
  command->add_option("--seed", c->coarse.seed, "Seed of the coarse alignment's RANSAC: same seed, same pose")
      ->capture_default_str();
  command->add_option("--out", c->out_path, "PLY of the moving cloud in the fixed frame, every attribute kept");
  command->add_option("--pose-out", c->pose_path,
                      "JSON (schema osteon.pose/1) with fixed_from_moving, for convert --transform FILE#/fixed_from_moving");
  add_input_options(*command, c->input);
  command->add_flag("--json", c->json, "Print one JSON object (schema osteon.align/1) instead of text");
  command
      ->add_option("--max-distance-mm", o.max_correspondence_distance_mm,
                   "Pairs farther apart are not correspondences [mm], > 0; must exceed the initial pose's error")
      ->capture_default_str();
  command
      ->add_option("--max-normal-angle-deg", c->max_normal_angle_deg,
                   "Reject pairs whose normals differ by more [deg], in (0, 180]; 180 disables")
      ->capture_default_str();
  command->add_option("--trim-fraction", o.trim_fraction, "Worst share of the pairs dropped, in [0, 0.9]")
      ->capture_default_str();
  command->add_option("--loss", c->loss, "Robust loss: l2, huber or tukey")->capture_default_str();
  command->add_option("--moving-step", o.moving_step, "Use every k-th moving point, >= 1")->capture_default_str();
  command->add_option("--max-iterations", o.max_iterations, "ICP iteration cap, >= 1; reaching it is a failure")
      ->capture_default_str();
  command->add_flag("!--no-symmetric-normals", o.symmetric_normals,
                    "Measure residuals along the fixed normal only, not the symmetric normal sum");
  command->callback([c] { run_align(*c); });
}

}  // namespace osteon::cli
