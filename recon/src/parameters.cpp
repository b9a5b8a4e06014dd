// The parameter table of the reconstruction pipeline and its JSON records (parameters.h);
// moved here from app/cmd_recon.cpp so that osteon recon and the sample manifests of osteon run
// share one vocabulary.
#include "osteon/recon/parameters.h"

#include <cmath>
#include <cstdint>
#include <cstdio>
#include <functional>
#include <limits>
#include <nlohmann/json.hpp>
#include <string>
#include <type_traits>
#include <utility>
#include <vector>

#include "osteon/core/error.h"
#include "osteon/core/topology.h"
#include "osteon/core/units.h"

namespace osteon::recon {
namespace {

using ojson = nlohmann::ordered_json;
using json = nlohmann::json;
using Settings = ParameterSettings;
using BadValue = BadParameterValue;
using Kind = ParameterKind;

constexpr double kPi = 3.14159265358979323846;
constexpr double kDegPerRad = 180.0 / kPi;

// One parameter: its description, how to read and write it.
struct Field : ParameterInfo {
  std::function<ojson(const Settings&)> get;
  std::function<void(Settings&, const json&)> set;  // throws BadValue
};

double as_number(const json& v) {
  if (!v.is_number() || !std::isfinite(v.get<double>())) throw BadValue{"a finite number"};
  return v.get<double>();
}
std::int64_t as_integer(const json& v) {
  if (v.is_number_unsigned() && v.get<std::uint64_t>() > static_cast<std::uint64_t>(INT64_MAX)) throw BadValue{"an integer"};
  if (v.is_number_integer()) return v.get<std::int64_t>();
  if (v.is_number_float()) {
    const double x = v.get<double>();
    if (std::isfinite(x) && x == std::floor(x) && std::abs(x) < 9e15) return static_cast<std::int64_t>(x);
  }
  throw BadValue{"an integer"};
}
std::uint64_t as_unsigned(const json& v) {
  if (v.is_number_unsigned()) return v.get<std::uint64_t>();
  if (v.is_number_integer() && v.get<std::int64_t>() >= 0) return static_cast<std::uint64_t>(v.get<std::int64_t>());
  throw BadValue{"an integer in [0, 2^64)"};
}
bool as_bool(const json& v) {
  if (!v.is_boolean()) throw BadValue{"true or false"};
  return v.get<bool>();
}

template <class T>
Kind kind_of() {
  if constexpr (std::is_same_v<T, bool>) return Kind::Bool;
  else if constexpr (std::is_floating_point_v<T>) return Kind::Number;
  else if constexpr (std::is_same_v<T, std::uint64_t>) return Kind::Unsigned;
  else return Kind::Integer;
}

template <class T>
T as(const json& v) {
  if constexpr (std::is_same_v<T, bool>) return as_bool(v);
  else if constexpr (std::is_floating_point_v<T>) return as_number(v);
  else if constexpr (std::is_same_v<T, std::uint64_t>) return as_unsigned(v);
  else {
    const std::int64_t x = as_integer(v);
    if (x < static_cast<std::int64_t>(std::numeric_limits<T>::min()) || x > static_cast<std::int64_t>(std::numeric_limits<T>::max()))
      throw BadValue{"an integer in range"};
    return static_cast<T>(x);
  }
}

// A field of one stage's options struct (o.*sub).*m.
template <class S, class T>
Field stage_field(std::string section, std::string key, std::string flag, std::string help, S recon::PipelineOptions::*sub,
                  T S::*m, std::string member = "") {
  Field f;
  f.section = std::move(section);
  f.key = std::move(key);
  f.flag = std::move(flag);
  f.kind = kind_of<T>();
  f.help = std::move(help);
  f.member = member.empty() ? f.key : member;
  f.get = [sub, m](const Settings& s) { return ojson((s.pipeline.*sub).*m); };
  f.set = [sub, m](Settings& s, const json& v) { (s.pipeline.*sub).*m = as<T>(v); };
  return f;
}

// A field of PipelineOptions itself.
template <class T>
Field top_field(std::string section, std::string key, std::string flag, std::string help, T recon::PipelineOptions::*m,
                std::string member = "") {
  Field f;
  f.section = std::move(section);
  f.key = std::move(key);
  f.flag = std::move(flag);
  f.kind = kind_of<T>();
  f.help = std::move(help);
  f.member = member.empty() ? f.key : member;
  f.get = [m](const Settings& s) { return ojson(s.pipeline.*m); };
  f.set = [m](Settings& s, const json& v) { s.pipeline.*m = as<T>(v); };
  return f;
}

// An angle kept in radians by the library and given in degrees here, in (0, max_deg) or (0, max_deg].
template <class S>
Field angle_field(std::string section, std::string key, std::string flag, std::string help, S recon::PipelineOptions::*sub,
                  double S::*m, std::string member, double max_deg, bool max_included) {
  Field f = stage_field(std::move(section), std::move(key), std::move(flag), std::move(help), sub, m, std::move(member));
  f.get = [sub, m](const Settings& s) { return ojson((s.pipeline.*sub).*m * kDegPerRad); };
  f.set = [sub, m, max_deg, max_included](Settings& s, const json& v) {
    const double deg = as_number(v);
    if (!(deg > 0 && (deg < max_deg || (max_included && deg == max_deg)))) {
      char text[64];
      std::snprintf(text, sizeof text, "an angle in (0, %g%s degrees", max_deg, max_included ? "]" : ")");
      throw BadValue{text};
    }
    (s.pipeline.*sub).*m = (max_included && deg == max_deg && max_deg == 180) ? kPi : deg / kDegPerRad;
  };
  return f;
}

Field bool_flag(Field f, bool flag_sets) {
  f.flag_sets = flag_sets;
  return f;
}

const std::vector<Field>& fields() {
  using PO = recon::PipelineOptions;
  using CO = recon::CleanOptions;
  using IO = recon::IcpOptions;
  using KO = recon::CoarseAlignOptions;
  using OO = recon::OutlierOptions;
  using JO = recon::JointAlignOptions;
  static const std::vector<Field> list = [] {
    std::vector<Field> f;
    // Top level.
    {
      Field unit;
      unit.key = "unit";
      unit.flag = "--unit";
      unit.kind = Kind::Text;
      unit.help = "Length unit of the scans' and landmark files' coordinates: um, mm, cm or m (scaled to mm on read)";
      unit.get = [](const Settings& s) { return ojson(s.unit); };
      unit.set = [](Settings& s, const json& v) {
        if (!v.is_string() || !parse_length_unit(v.get<std::string>())) throw BadValue{"one of um, mm, cm, m"};
        s.unit = v.get<std::string>();
      };
      f.push_back(unit);
    }
    f.push_back(top_field("", "seed", "--seed", "Seed of every randomized stage (RANSAC, coarse alignment, remeshing)",
                          &PO::seed));
    f.push_back(top_field("", "threads", "--threads", "Worker threads, 0: all cores (results do not depend on it)",
                          &PO::threads));
    // Clean.
    f.push_back(bool_flag(top_field("clean", "enabled", "--no-clean", "Take the passes as already clean", &PO::clean), false));
    {
      Field box;
      box.section = "clean";
      box.key = "crop_box_mm";
      box.kind = Kind::Special;
      box.member = "crop_box";
      box.get = [](const Settings& s) {
        const auto& b = s.pipeline.clean_options.crop_box;
        if (!b) return ojson(nullptr);
        return ojson{b->min_mm.x(), b->min_mm.y(), b->min_mm.z(), b->max_mm.x(), b->max_mm.y(), b->max_mm.z()};
      };
      box.set = [](Settings& s, const json& v) {
        if (v.is_null()) {
          s.pipeline.clean_options.crop_box.reset();
          return;
        }
        if (!v.is_array() || v.size() != 6) throw BadValue{"null or [xmin, ymin, zmin, xmax, ymax, zmax] [mm]"};
        recon::CropBox b;
        for (int i = 0; i < 3; ++i) {
          b.min_mm[i] = as_number(v[static_cast<std::size_t>(i)]);
          b.max_mm[i] = as_number(v[static_cast<std::size_t>(i + 3)]);
        }
        s.pipeline.clean_options.crop_box = b;
      };
      f.push_back(box);
    }
    f.push_back(bool_flag(stage_field("clean", "remove_slab", "--no-slab", "Skip the support plane and plasticine rules",
                                      &PO::clean_options, &CO::remove_slab), false));
    f.push_back(stage_field("clean", "plane_threshold_mm", "--plane-threshold-mm", "RANSAC and refinement inlier distance [mm], > 0",
                            &PO::clean_options, &CO::plane_threshold_mm));
    f.push_back(stage_field("clean", "ransac_max_iterations", "--ransac-max-iterations", "RANSAC iteration cap, >= 1",
                            &PO::clean_options, &CO::ransac_max_iterations));
    f.push_back(stage_field("clean", "ransac_probability", "--ransac-probability", "RANSAC confidence, in (0, 1)",
                            &PO::clean_options, &CO::ransac_probability));
    f.push_back(stage_field("clean", "ransac_max_points", "--ransac-max-points", "RANSAC runs on at most this many points, >= 3",
                            &PO::clean_options, &CO::ransac_max_points));
    f.push_back(stage_field("clean", "slab_margin_mm", "--slab-margin-mm", "Points lower than this above the support are slab [mm], >= 0",
                            &PO::clean_options, &CO::slab_margin_mm));
    f.push_back(stage_field("clean", "min_slab_fraction", "--min-slab-fraction", "Least share of the points on the support plane, in [0, 1]",
                            &PO::clean_options, &CO::min_slab_fraction));
    f.push_back(stage_field("clean", "min_footprint_fraction", "--min-footprint-fraction",
                            "Least share of the points off the plane over its inliers, in [0, 1]", &PO::clean_options,
                            &CO::min_footprint_fraction));
    f.push_back(bool_flag(stage_field("clean", "remove_plasticine", "--no-plasticine", "Skip the plasticine rule",
                                      &PO::clean_options, &CO::remove_plasticine), false));
    f.push_back(stage_field("clean", "foot_height_mm", "--foot-height-mm", "Top of the blob-foot band [mm], > --slab-margin-mm",
                            &PO::clean_options, &CO::foot_height_mm));
    f.push_back(stage_field("clean", "min_foot_points", "--min-foot-points", "Least points in a blob foot, >= 1",
                            &PO::clean_options, &CO::min_foot_points));
    f.push_back(stage_field("clean", "growth_radius_mm", "--growth-radius-mm", "Neighbourhood of the plasticine growth [mm], > 0",
                            &PO::clean_options, &CO::growth_radius_mm));
    f.push_back(angle_field("clean", "smooth_angle_deg", "--smooth-angle-deg", "Growth always crosses normals this close [deg]",
                            &PO::clean_options, &CO::smooth_angle_rad, "smooth_angle_rad", 180, false));
    f.push_back(angle_field("clean", "convex_angle_deg", "--convex-angle-deg", "Growth crosses convex bends up to this [deg]",
                            &PO::clean_options, &CO::convex_angle_rad, "convex_angle_rad", 180, false));
    f.push_back(stage_field("clean", "max_plasticine_height_mm", "--max-plasticine-height-mm", "Growth ceiling [mm], > --foot-height-mm",
                            &PO::clean_options, &CO::max_plasticine_height_mm));
    f.push_back(stage_field("clean", "max_blob_fraction", "--max-blob-fraction", "A larger grown region has leaked and is kept, in (0, 1]",
                            &PO::clean_options, &CO::max_blob_fraction));
    f.push_back(stage_field("clean", "cluster_tolerance_mm", "--cluster-tolerance-mm", "Euclidean cluster distance [mm], > 0",
                            &PO::clean_options, &CO::cluster_tolerance_mm));
    f.push_back(stage_field("clean", "min_cluster_fraction", "--min-cluster-fraction",
                            "Clusters smaller than this share of the largest are removed, in [0, 1]", &PO::clean_options,
                            &CO::min_cluster_fraction));
    f.push_back(stage_field("clean", "min_bone_points", "--min-bone-points", "Fail with 'no bone found' below this, >= 1",
                            &PO::clean_options, &CO::min_bone_points));
    // Landmarks.
    f.push_back(stage_field("landmarks", "min_distance_from_line_mm", "", "", &PO::landmark_options,
                            &recon::LandmarkAlignOptions::min_distance_from_line_mm));
    // Coarse alignment (without landmarks or --initial).
    f.push_back(stage_field("coarse", "voxel_mm", "--coarse-voxel-mm", "Coarse alignment voxel [mm], >= 0; 0: automatic",
                            &PO::coarse_options, &KO::voxel_mm));
    f.push_back(stage_field("coarse", "normal_radius_mm", "", "", &PO::coarse_options, &KO::normal_radius_mm));
    f.push_back(stage_field("coarse", "feature_radius_mm", "", "", &PO::coarse_options, &KO::feature_radius_mm));
    f.push_back(stage_field("coarse", "max_iterations", "--coarse-max-iterations", "Coarse alignment RANSAC iterations, >= 1",
                            &PO::coarse_options, &KO::max_iterations));
    f.push_back(stage_field("coarse", "inlier_distance_mm", "", "", &PO::coarse_options, &KO::inlier_distance_mm));
    f.push_back(stage_field("coarse", "target_points", "", "", &PO::coarse_options, &KO::target_points));
    f.push_back(stage_field("coarse", "edge_similarity", "", "", &PO::coarse_options, &KO::edge_similarity));
    f.push_back(stage_field("coarse", "min_overlap_fraction", "", "", &PO::coarse_options, &KO::min_overlap_fraction));
    f.push_back(stage_field("coarse", "ambiguity_ratio", "", "", &PO::coarse_options, &KO::ambiguity_ratio));
    f.push_back(stage_field("coarse", "distinct_rotation_deg", "", "", &PO::coarse_options, &KO::distinct_rotation_deg));
    f.push_back(stage_field("coarse", "distinct_distance_mm", "", "", &PO::coarse_options, &KO::distinct_distance_mm));
    f.push_back(stage_field("coarse", "n_hypotheses", "", "", &PO::coarse_options, &KO::n_hypotheses));
    // ICP.
    f.push_back(stage_field("icp", "max_correspondence_distance_mm", "--max-distance-mm",
                            "ICP: pairs farther apart are not correspondences [mm], > 0", &PO::icp_options,
                            &IO::max_correspondence_distance_mm));
    f.push_back(angle_field("icp", "max_normal_angle_deg", "--max-normal-angle-deg",
                            "ICP: reject pairs whose normals differ by more [deg], in (0, 180]", &PO::icp_options,
                            &IO::max_normal_angle_rad, "max_normal_angle_rad", 180, true));
    f.push_back(stage_field("icp", "max_tangential_distance_mm", "", "", &PO::icp_options, &IO::max_tangential_distance_mm));
    f.push_back(bool_flag(stage_field("icp", "symmetric_normals", "--no-symmetric-normals",
                                      "ICP: residuals along the fixed normal only", &PO::icp_options, &IO::symmetric_normals),
                          false));
    f.push_back(stage_field("icp", "trim_fraction", "--trim-fraction", "ICP: worst share of the pairs dropped, in [0, 0.9]",
                            &PO::icp_options, &IO::trim_fraction));
    {
      Field loss;
      loss.section = "icp";
      loss.key = "loss";
      loss.flag = "--loss";
      loss.kind = Kind::Text;
      loss.help = "ICP robust loss: l2, huber or tukey";
      loss.get = [](const Settings& s) { return ojson(std::string(recon::to_string(s.pipeline.icp_options.loss))); };
      loss.set = [](Settings& s, const json& v) {
        const std::string name = v.is_string() ? v.get<std::string>() : "";
        if (name == "l2") s.pipeline.icp_options.loss = recon::IcpLoss::L2;
        else if (name == "huber") s.pipeline.icp_options.loss = recon::IcpLoss::Huber;
        else if (name == "tukey") s.pipeline.icp_options.loss = recon::IcpLoss::Tukey;
        else throw BadValue{"one of l2, huber, tukey"};
      };
      f.push_back(loss);
    }
    f.push_back(stage_field("icp", "loss_k", "", "", &PO::icp_options, &IO::loss_k));
    f.push_back(stage_field("icp", "min_robust_scale_mm", "", "", &PO::icp_options, &IO::min_robust_scale_mm));
    f.push_back(stage_field("icp", "moving_step", "--moving-step", "ICP: use every k-th moving point, >= 1", &PO::icp_options,
                            &IO::moving_step));
    f.push_back(stage_field("icp", "rotation_tolerance_rad", "", "", &PO::icp_options, &IO::rotation_tolerance_rad));
    f.push_back(stage_field("icp", "translation_tolerance_mm", "", "", &PO::icp_options, &IO::translation_tolerance_mm));
    f.push_back(stage_field("icp", "max_iterations", "--max-iterations", "ICP iteration cap, >= 1; reaching it is a failure",
                            &PO::icp_options, &IO::max_iterations));
    f.push_back(stage_field("icp", "min_overlap_fraction", "", "", &PO::icp_options, &IO::min_overlap_fraction));
    f.push_back(stage_field("icp", "min_inliers", "", "", &PO::icp_options, &IO::min_inliers));
    // Alignment order and the joint refinement of three or more passes.
    {
      Field reference;
      reference.section = "align";
      reference.key = "reference";
      reference.flag = "--align-reference";
      reference.kind = Kind::Text;
      reference.help = "The pass each pass is aligned onto: first (pass 1), previous (a chain) or best (the most overlapping earlier pass)";
      reference.member = "align_reference";
      reference.get = [](const Settings& s) { return ojson(std::string(recon::to_string(s.pipeline.align_reference))); };
      reference.set = [](Settings& s, const json& v) {
        const std::string name = v.is_string() ? v.get<std::string>() : "";
        if (name == "first") s.pipeline.align_reference = recon::AlignReference::First;
        else if (name == "previous") s.pipeline.align_reference = recon::AlignReference::Previous;
        else if (name == "best") s.pipeline.align_reference = recon::AlignReference::Best;
        else throw BadValue{"one of first, previous, best"};
      };
      f.push_back(reference);
    }
    f.push_back(bool_flag(top_field("joint", "enabled", "--no-joint",
                                    "Skip the joint refinement of all poses (three or more passes)", &PO::joint_refinement,
                                    "joint_refinement"),
                          false));
    f.push_back(stage_field("joint", "max_iterations", "--joint-max-iterations",
                            "Joint refinement: outer iterations (correspondences found again), >= 1", &PO::joint_options,
                            &JO::max_iterations));
    f.push_back(stage_field("joint", "max_solver_iterations", "", "", &PO::joint_options, &JO::max_solver_iterations));
    f.push_back(stage_field("joint", "min_pair_overlap_fraction", "--joint-min-overlap",
                            "Joint refinement: least overlap that links two passes, in [0, 1]", &PO::joint_options,
                            &JO::min_pair_overlap_fraction));
    f.push_back(stage_field("joint", "rotation_tolerance_rad", "", "", &PO::joint_options, &JO::rotation_tolerance_rad));
    f.push_back(stage_field("joint", "translation_tolerance_mm", "", "", &PO::joint_options, &JO::translation_tolerance_mm));
    f.push_back(stage_field("joint", "objective_tolerance", "", "", &PO::joint_options, &JO::objective_tolerance));
    // Statistical outlier filter.
    f.push_back(bool_flag(top_field("outliers", "enabled", "--no-outlier-filter", "Skip the statistical outlier filter",
                                    &PO::filter_outliers), false));
    f.push_back(stage_field("outliers", "k", "--outlier-k", "Outlier filter: neighbours per point, >= 1", &PO::outlier_options,
                            &OO::k));
    f.push_back(stage_field("outliers", "alpha", "--outlier-alpha", "Outlier filter: remove beyond mean + alpha SD, >= 0",
                            &PO::outlier_options, &OO::alpha));
    // Smoothing and normals (after the outlier filter, before Poisson).
    {
      Field method;
      method.section = "smooth";
      method.key = "method";
      method.flag = "--smooth";
      method.kind = Kind::Text;
      method.help = "Smoothing before Poisson: none, jet or bilateral (edge-aware, keeps crests)";
      method.get = [](const Settings& s) { return ojson(std::string(recon::to_string(s.pipeline.smooth_options.method))); };
      method.set = [](Settings& s, const json& v) {
        if (!v.is_string() || !recon::parse_smooth_method(v.get<std::string>(), s.pipeline.smooth_options.method))
          throw BadValue{"one of none, jet, bilateral"};
      };
      f.push_back(method);
    }
    f.push_back(stage_field("smooth", "k", "--smooth-k", "Smoothing: neighbours per point, >= 3 (>= 6 for jet)",
                            &PO::smooth_options, &recon::SmoothOptions::k));
    f.push_back(stage_field("smooth", "radius_mm", "--smooth-radius-mm",
                            "Smoothing: neighbours within this radius (at most --smooth-k) [mm]; 0: the k nearest",
                            &PO::smooth_options, &recon::SmoothOptions::radius_mm));
    f.push_back(stage_field("smooth", "jet_degree", "", "", &PO::smooth_options, &recon::SmoothOptions::jet_degree));
    f.push_back(stage_field("smooth", "sharpness_angle_deg", "--sharpness-deg",
                            "Bilateral smoothing: normals this far apart hardly weigh on each other [deg], in (0, 90)",
                            &PO::smooth_options, &recon::SmoothOptions::sharpness_angle_deg));
    f.push_back(stage_field("smooth", "iterations", "--smooth-iterations", "Smoothing: passes, in [1, 100]",
                            &PO::smooth_options, &recon::SmoothOptions::iterations));
    {
      Field method;
      method.section = "normals";
      method.key = "method";
      method.flag = "--normals";
      method.kind = Kind::Text;
      method.help = "Normals Poisson gets: keep (the scanner's, or bilateral's), or re-estimate: jet or pca";
      method.get = [](const Settings& s) { return ojson(std::string(recon::to_string(s.pipeline.normal_options.method))); };
      method.set = [](Settings& s, const json& v) {
        if (!v.is_string() || !recon::parse_normal_method(v.get<std::string>(), s.pipeline.normal_options.method))
          throw BadValue{"one of keep, jet, pca"};
      };
      f.push_back(method);
    }
    f.push_back(stage_field("normals", "k", "--normal-k", "Normal estimation: neighbours per point, >= 3 (>= 6 for jet)",
                            &PO::normal_options, &recon::NormalOptions::k));
    {
      Field orientation;
      orientation.section = "normals";
      orientation.key = "orientation";
      orientation.flag = "--normal-orientation";
      orientation.kind = Kind::Text;
      orientation.help = "Re-estimated normals: auto, existing (agree with the scanner's) or mst (spanning tree)";
      orientation.get = [](const Settings& s) {
        return ojson(std::string(recon::to_string(s.pipeline.normal_options.orientation)));
      };
      orientation.set = [](Settings& s, const json& v) {
        if (!v.is_string() || !recon::parse_normal_orientation(v.get<std::string>(), s.pipeline.normal_options.orientation))
          throw BadValue{"one of auto, existing, mst"};
      };
      f.push_back(orientation);
    }
    f.push_back(stage_field("normals", "outward", "", "", &PO::normal_options, &recon::NormalOptions::outward));
    // Poisson.
    f.push_back(bool_flag(top_field("poisson", "enabled", "--no-poisson",
                                    "Stop after the filter: no Poisson surface, no levels of detail", &PO::reconstruct),
                          false));
    f.push_back(stage_field("poisson", "depth", "--depth", "Poisson octree depth", &PO::poisson_options,
                            &recon::PoissonOptions::depth));
    f.push_back(stage_field("poisson", "scale", "--poisson-scale", "Poisson bounding cube over the cloud's box, > 1",
                            &PO::poisson_options, &recon::PoissonOptions::scale));
    f.push_back(bool_flag(stage_field("poisson", "linear_fit", "--linear-fit", "Poisson: linear interpolation of the iso-surface",
                                      &PO::poisson_options, &recon::PoissonOptions::linear_fit),
                          true));
    f.push_back(stage_field("poisson", "deterministic", "", "", &PO::poisson_options, &recon::PoissonOptions::deterministic));
    f.push_back(stage_field("poisson", "unsupported_distance_mm", "--unsupported-distance-mm",
                            "Surface farther than this from every scan point is flagged unsupported [mm]",
                            &PO::poisson_options, &recon::PoissonOptions::unsupported_distance_mm));
    // Remeshing.
    f.push_back(top_field("remesh", "min_angle_deg", "--min-angle-deg", "Delaunay refinement's least triangle angle [deg]",
                          &PO::remesh_min_angle_deg));
    f.push_back(top_field("remesh", "max_vertices", "", "", &PO::remesh_max_vertices));
    {
      Field levels;
      levels.section = "remesh";
      levels.key = "levels";
      levels.kind = Kind::Special;
      levels.get = [](const Settings& s) {
        ojson all = ojson::array();
        for (const recon::LevelOfDetail& l : s.pipeline.levels_of_detail)
          all.push_back({{"edge_length_mm", l.edge_length_mm}, {"distance_mm", l.distance_mm}});
        return all;
      };
      levels.set = [](Settings& s, const json& v) {
        const BadValue bad{"an array of {\"edge_length_mm\": > 0, \"distance_mm\": > 0}"};
        if (!v.is_array()) throw bad;
        std::vector<recon::LevelOfDetail> given;
        for (const json& e : v) {
          if (!e.is_object() || !e.contains("edge_length_mm") || !e.contains("distance_mm") || e.size() != 2) throw bad;
          recon::LevelOfDetail l;
          l.edge_length_mm = as_number(e["edge_length_mm"]);
          l.distance_mm = as_number(e["distance_mm"]);
          if (!(l.edge_length_mm > 0 && l.distance_mm > 0)) throw bad;
          given.push_back(l);
        }
        s.pipeline.levels_of_detail = given;
      };
      f.push_back(levels);
    }
    return f;
  }();
  return list;
}

Settings default_settings() {
  Settings s;
  s.pipeline.levels_of_detail = {recon::LevelOfDetail{1.0, 0.1}};
  return s;
}

ojson parameters_object(const Settings& s) {
  ojson j;
  for (const Field& f : fields()) {
    if (f.section.empty()) {
      j[f.key] = f.get(s);
    } else {
      j[f.section][f.key] = f.get(s);
    }
  }
  return j;
}

// Sets the parameters that `source` (a JSON object shaped like parameters_json) holds; unknown
// names and bad values are errors naming `origin` (the file) and the parameter.
void apply_parameters(Settings& s, const json& source, const std::string& origin, const std::string& base) {
  // With a pointer base (a manifest), the location is the JSON pointer of the value.
  const bool pointers = !base.empty();
  const auto at = [&](const std::string& name) { return pointers ? base + "/" + name : std::string(); };
  if (!source.is_object()) {
    throw FileError(origin, pointers ? base : "",
                    pointers ? "must be an object (as provenance.json's \"parameters\")"
                             : "parameters must be a JSON object (as provenance.json's \"parameters\")");
  }
  const auto find = [](const std::string& section, const std::string& key) -> const Field* {
    for (const Field& f : fields())
      if (f.section == section && f.key == key) return &f;
    return nullptr;
  };
  const auto set = [&](const Field& f, const json& v) {
    try {
      f.set(s, v);
    } catch (const BadValue& bad) {
      const std::string where = f.section.empty() ? f.key : f.section + "/" + f.key;
      if (pointers) throw FileError(origin, at(where), "must be " + bad.expected + ", got " + v.dump());
      throw FileError(origin, "", "parameter " + f.name() + " must be " + bad.expected + ", got " + v.dump());
    }
  };
  for (const auto& [name, value] : source.items()) {
    if (name == "schema" || name == "comment") continue;
    if (const Field* f = find("", name)) {
      set(*f, value);
      continue;
    }
    bool section_known = false;
    for (const Field& f : fields()) section_known = section_known || f.section == name;
    if (!section_known || !value.is_object()) {
      std::string known;
      for (const Field& f : fields()) {
        const std::string top = f.section.empty() ? f.key : f.section;
        if (known.find(top) == std::string::npos) known += (known.empty() ? "" : ", ") + top;
      }
      if (pointers) {
        throw FileError(origin, at(name), section_known ? "must be an object (a section of parameters)"
                                                        : "unknown parameter; known: " + known);
      }
      throw FileError(origin, "", "unknown parameter '" + name + "'" + (section_known ? " (a section: give an object)" : "") +
                                      "; known: " + known);
    }
    for (const auto& [key, v] : value.items()) {
      const Field* f = find(name, key);
      if (!f) {
        if (pointers) throw FileError(origin, at(name + "/" + key), "unknown parameter (docs/recon.md lists them)");
        throw FileError(origin, "", "unknown parameter '" + name + "." + key + "' (docs/recon.md lists them)");
      }
      set(*f, v);
    }
  }
}

ojson transform_json(const Eigen::Isometry3d& T) {
  ojson rows = ojson::array();
  for (int r = 0; r < 4; ++r) rows.push_back({T(r, 0), T(r, 1), T(r, 2), T(r, 3)});
  return rows;
}


ojson nullable(bool present, ojson value) { return present ? value : ojson(nullptr); }

// One pass's entry in poses.json (deterministic: no timings).
ojson pose_json_value(const recon::PassAlignment& a, std::size_t k, const PassFile& scan) {
  ojson j;
  j["pass"] = k + 1;
  j["scan"] = scan.path;
  j["sha256"] = scan.sha256;
  j["source"] = a.source;
  j["first_from_pass"] = transform_json(a.first_from_pass);
  j["rotation_deg"] = rotation_deg(a.first_from_pass);
  j["translation_mm"] = ojson{a.first_from_pass.translation().x(), a.first_from_pass.translation().y(), a.first_from_pass.translation().z()};
  j["converged"] = a.converged;
  j["initial_pose"] = transform_json(a.initial_pose);
  if (k > 0) {
    j["reference_pass"] = a.reference + 1;
    j["pairwise_first_from_pass"] = transform_json(a.pairwise_pose);
  }
  if (a.landmarks) {
    ojson l;
    l["names"] = a.landmarks->names;
    ojson residuals;
    for (std::size_t i = 0; i < a.landmarks->names.size(); ++i)
      residuals[a.landmarks->names[i]] = a.landmarks->residuals_mm[static_cast<Eigen::Index>(i)];
    l["residuals_mm"] = residuals;
    l["rms_mm"] = a.landmarks->rms_mm;
    l["max_mm"] = a.landmarks->max_mm;
    l["only_in_pass"] = a.landmarks->only_in_moving;
    l["only_in_first"] = a.landmarks->only_in_fixed;
    j["landmarks"] = l;
  } else {
    j["landmarks"] = nullptr;
  }
  if (a.coarse) {
    j["coarse"] = {{"converged", a.coarse->converged},
                   {"inlier_fraction", a.coarse->inlier_fraction},
                   {"rms_mm", a.coarse->rms_mm},
                   {"voxel_mm", a.coarse->voxel_mm},
                   {"second_inlier_fraction", a.coarse->second_inlier_fraction}};
  } else {
    j["coarse"] = nullptr;
  }
  if (a.icp) {
    j["icp"] = {{"converged", a.icp->converged},      {"iterations", a.icp->iterations},
                {"rms_mm", a.icp->rms_mm},            {"overlap_fraction", a.icp->overlap_fraction},
                {"n_inliers", a.icp->n_inliers},      {"n_moving_used", a.icp->n_moving_used},
                {"robust_scale_mm", a.icp->robust_scale_mm}};
  } else {
    j["icp"] = nullptr;
  }
  return j;
}

// The per-stage results (recon.json's and provenance.json's "stages"); timings apart.
ojson stages_json_value(const recon::PipelineOptions& o, const recon::PipelineResult& r, const std::vector<PassFile>& scans) {
  ojson j;
  ojson clean = ojson::array();
  for (std::size_t k = 0; k < r.clean.size(); ++k) {
    const recon::CleanResult& c = r.clean[k];
    ojson by_rule;
    for (int rule = 1; rule < recon::kCleanRuleCount; ++rule)
      by_rule[std::string(recon::to_string(static_cast<recon::CleanRule>(rule)))] = c.n_by_rule[static_cast<std::size_t>(rule)];
    clean.push_back({{"pass", k + 1},
                     {"scan", scans[k].path},
                     {"input", c.n_input},
                     {"kept", c.n_kept},
                     {"removed", c.n_input - c.n_kept},
                     {"removed_by", by_rule},
                     {"slab_found", c.slab_found},
                     {"slab_rms_mm", nullable(c.slab_found, c.slab_rms_mm)},
                     {"blobs", c.blobs.size()},
                     {"clusters", c.n_clusters}});
  }
  j["clean"] = o.clean ? clean : ojson(nullptr);
  ojson align = ojson::array();
  for (std::size_t k = 0; k < r.alignment.size(); ++k) {
    if (k > 0 && r.alignment[k].source.empty()) break;  // not reached (an earlier pass failed)
    align.push_back(pose_json_value(r.alignment[k], k, scans[k]));
  }
  j["align"] = align;
  if (r.joint) {
    const recon::JointAlignResult& jr = *r.joint;
    ojson pairs = ojson::array();
    for (const recon::JointPair& p : jr.pairs) {
      if (!p.linked && p.overlap_before == 0 && p.overlap_after == 0) continue;
      pairs.push_back({{"moving_pass", p.moving + 1},
                       {"fixed_pass", p.fixed + 1},
                       {"linked", p.linked},
                       {"overlap_before", p.overlap_before},
                       {"overlap_after", p.overlap_after},
                       {"rms_before_mm", p.rms_before_mm},
                       {"rms_after_mm", p.rms_after_mm},
                       {"inliers_before", p.inliers_before},
                       {"inliers_after", p.inliers_after}});
    }
    j["joint"] = {{"converged", jr.converged},
                  {"iterations", jr.iterations},
                  {"linked_pairs", jr.n_linked_pairs},
                  {"residuals", jr.n_residuals},
                  {"objective_before", jr.objective_before},
                  {"objective_after", jr.objective_after},
                  {"rotation_change_deg", jr.rotation_change_deg},
                  {"centroid_change_mm", jr.centroid_change_mm},
                  {"pairs", pairs}};
  } else {
    j["joint"] = nullptr;
  }
  j["merge"] = {{"points", r.merged.n_points()}, {"per_pass", r.merged_pass_sizes}};
  if (r.outliers) {
    j["filter"] = {{"input", r.outliers->n_input},
                   {"kept", r.outliers->n_kept},
                   {"removed", r.outliers->n_removed},
                   {"statistic_mean_mm", r.outliers->statistic_mean_mm},
                   {"statistic_sd_mm", r.outliers->statistic_sd_mm},
                   {"threshold_mm", r.outliers->threshold_mm}};
  } else {
    j["filter"] = nullptr;
  }
  if (r.smoothing) {
    j["smooth"] = {{"method", std::string(recon::to_string(o.smooth_options.method))},
                   {"points", r.smoothing->n_input},
                   {"moved", r.smoothing->n_moved},
                   {"mean_displacement_mm", r.smoothing->mean_displacement_mm},
                   {"rms_displacement_mm", r.smoothing->rms_displacement_mm},
                   {"max_displacement_mm", r.smoothing->max_displacement_mm},
                   {"mean_normal_change_deg", r.smoothing->mean_normal_change_deg}};
  } else {
    j["smooth"] = nullptr;
  }
  if (r.normals) {
    j["normals"] = {{"method", std::string(recon::to_string(o.normal_options.method))},
                    {"orientation", std::string(recon::to_string(o.normal_options.orientation))},
                    {"mean_change_deg",
                     std::isfinite(r.normals->mean_change_deg) ? ojson(r.normals->mean_change_deg) : ojson(nullptr)},
                    {"changed_over_30_deg", r.normals->n_changed_over_30_deg},
                    {"unoriented", r.normals->n_unoriented},
                    {"flipped_outward", r.normals->flipped_outward}};
  } else {
    j["normals"] = nullptr;
  }
  const auto mesh_json = [](const TriMesh& mesh) {
    const MeshTopology t = mesh_topology(mesh);
    return ojson{{"vertices", mesh.n_vertices()},
                 {"faces", mesh.n_faces()},
                 {"closed", t.is_closed},
                 {"boundary_edges", t.n_boundary_edges},
                 {"components", t.n_components}};
  };
  if (r.poisson) {
    ojson p = mesh_json(r.poisson->mesh);
    p["unsupported_vertices"] = r.poisson->unsupported_vertices;
    p["unsupported_area_share"] = r.poisson->unsupported_area_share;
    p["unsupported_distance_mm"] = r.poisson->unsupported_distance_mm;
    p["area_mm2"] = r.poisson->area_mm2;
    p["cell_width_mm"] = r.poisson->cell_width_mm;
    p["median_spacing_mm"] = r.poisson->median_spacing_mm;
    p["input_points"] = r.poisson->n_input_points;
    j["poisson"] = p;
  } else {
    j["poisson"] = nullptr;
  }
  ojson levels = ojson::array();
  for (std::size_t i = 0; i < r.levels.size(); ++i) {
    ojson l = {{"level", i + 1},
               {"edge_length_mm", o.levels_of_detail[i].edge_length_mm},
               {"distance_mm", o.levels_of_detail[i].distance_mm}};
    l.update(mesh_json(r.levels[i].mesh));
    const recon::RemeshResult& m = r.levels[i];
    l["ok"] = m.ok;
    l["failure"] = m.ok ? ojson(nullptr) : ojson(m.failure);
    l["engine"] = m.engine;
    l["genus"] = m.genus;
    l["min_angle_deg"] = m.min_angle_deg;
    l["share_angles_at_least_30"] = m.share_angles_at_least_30;
    l["mean_edge_mm"] = m.mean_edge_mm;
    l["max_vertex_distance_mm"] = m.max_vertex_distance_mm;
    l["max_circumcentre_distance_mm"] = m.max_circumcentre_distance_mm;
    l["file"] = recon::level_of_detail_stem(o.levels_of_detail[i]) + ".ply";
    levels.push_back(l);
  }
  j["levels"] = levels;
  return j;
}

}  // namespace

ParameterSettings default_parameter_settings() { return default_settings(); }

const std::vector<ParameterInfo>& parameter_list() {
  static const std::vector<ParameterInfo> list = [] {
    std::vector<ParameterInfo> l;
    for (const Field& f : fields()) l.push_back(f);
    return l;
  }();
  return list;
}

std::string parameter_value_json(const ParameterSettings& settings, std::size_t index) {
  return fields().at(index).get(settings).dump();
}

void set_parameter_json(ParameterSettings& settings, std::size_t index, std::string_view json_value) {
  const json v = json::parse(json_value, nullptr, false);
  if (v.is_discarded()) throw BadValue{"valid JSON"};
  fields().at(index).set(settings, v);
}

std::string parameters_json(const ParameterSettings& settings, int indent) { return parameters_object(settings).dump(indent); }

void apply_parameters_json(ParameterSettings& settings, std::string_view json_object, const std::string& origin,
                           const std::string& pointer_base) {
  const json doc = json::parse(json_object, nullptr, false);
  if (doc.is_discarded()) throw FileError(origin, pointer_base, "is not valid JSON");
  apply_parameters(settings, doc, origin, pointer_base);
}

double rotation_deg(const Eigen::Isometry3d& T) { return Eigen::AngleAxisd(T.linear()).angle() * kDegPerRad; }

std::string pose_json(const PassAlignment& alignment, std::size_t k, const PassFile& scan) {
  return pose_json_value(alignment, k, scan).dump();
}

std::string stages_json(const PipelineOptions& options, const PipelineResult& result, const std::vector<PassFile>& scans) {
  return stages_json_value(options, result, scans).dump();
}

}  // namespace osteon::recon
