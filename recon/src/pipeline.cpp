#include "osteon/recon/pipeline.h"

#include <tbb/global_control.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <memory>
#include <string>
#include <utility>

#include "detail/icp_pairs.h"
#include "osteon/core/error.h"

namespace osteon::recon {
namespace {

using Clock = std::chrono::steady_clock;

double seconds_since(Clock::time_point start) {
  return std::chrono::duration<double>(Clock::now() - start).count();
}

std::string number(double value) {
  char text[32];
  std::snprintf(text, sizeof text, "%g", value);
  return text;
}

std::string pass_label(const PipelineOptions& o, std::size_t k) {
  std::string label = "pass " + std::to_string(k + 1);
  if (k < o.pass_names.size() && !o.pass_names[k].empty()) label += " ('" + o.pass_names[k] + "')";
  return label;
}

// The library's message without its "recon::function: " prefix (the pipeline names the pass).
std::string without_prefix(std::string message) {
  if (message.rfind("recon::", 0) == 0) {
    const std::size_t colon = message.find(": ");
    if (colon != std::string::npos) message.erase(0, colon + 2);
  }
  return message;
}

bool is_rigid(const Eigen::Isometry3d& T) {
  const Eigen::Matrix4d& M = T.matrix();
  if (!M.allFinite()) return false;
  const Eigen::Matrix3d R = T.linear();
  return (R.transpose() * R - Eigen::Matrix3d::Identity()).norm() < 1e-6 && std::abs(R.determinant() - 1.0) < 1e-6 &&
         M(3, 0) == 0 && M(3, 1) == 0 && M(3, 2) == 0 && M(3, 3) == 1;
}

// x' = T x for every row (X' = X Rᵀ + tᵀ); normals turn with R only.
PointCloud transformed(const PointCloud& c, const Eigen::Isometry3d& T) {
  PointCloud out;
  const Eigen::Matrix3d R = T.linear();
  out.P = (c.P * R.transpose()).rowwise() + T.translation().transpose();
  if (c.has_normals()) out.N = c.N * R.transpose();
  out.C = c.C;
  return out;
}

std::string why(const Diagnostics& diagnostics) {
  std::string text;
  for (const Diagnostic& d : diagnostics) text += (text.empty() ? "" : "; ") + d.message + " (" + d.code + ")";
  return text.empty() ? "no reason given" : text;
}

// Counts the steps (every pass's clean and alignment, merge, filter, Poisson, every level) so
// that progress is a fraction of the whole run.
class Steps {
 public:
  Steps(const ProgressCallback& progress, int total) : progress_(progress), total_(total) {}
  void start(const std::string& stage) {
    if (progress_) progress_(stage, static_cast<double>(done_) / total_);
  }
  void finish() { ++done_; }
  void all_done() {
    if (progress_) progress_("done", 1.0);
  }

 private:
  const ProgressCallback& progress_;
  int total_;
  int done_ = 0;
};

RemeshOptions remesh_options(const PipelineOptions& o, std::size_t level) {
  RemeshOptions ro;
  ro.edge_length_mm = o.levels_of_detail[level].edge_length_mm;
  ro.distance_mm = o.levels_of_detail[level].distance_mm;
  ro.min_angle_deg = o.remesh_min_angle_deg;
  ro.max_vertices = o.remesh_max_vertices;
  ro.seed = o.seed;
  return ro;
}

}  // namespace

std::string_view to_string(AlignReference reference) {
  switch (reference) {
    case AlignReference::First: return "first";
    case AlignReference::Previous: return "previous";
    case AlignReference::Best: return "best";
  }
  return "unknown";
}

void check_options(const PipelineOptions& o, std::size_t n_passes) {
  if (n_passes == 0) throw InvalidInput("recon::run_pipeline: no scan passes given (at least 1)");
  if (o.clean) {
    CleanOptions c = o.clean_options;
    c.seed = o.seed;
    check_options(c);
  }
  if (!o.landmarks.empty() && o.landmarks.size() != n_passes) {
    throw InvalidInput("PipelineOptions::landmarks must hold one landmark set per pass (" + std::to_string(n_passes) +
                       "), got " + std::to_string(o.landmarks.size()));
  }
  if (!o.initial_poses.empty()) {
    if (!o.landmarks.empty()) {
      throw InvalidInput("PipelineOptions::initial_poses and PipelineOptions::landmarks are exclusive (give one source of initial poses)");
    }
    if (o.initial_poses.size() != n_passes) {
      throw InvalidInput("PipelineOptions::initial_poses must hold one pose per pass (" + std::to_string(n_passes) +
                         ", the first the identity), got " + std::to_string(o.initial_poses.size()));
    }
    if (!o.initial_poses[0].matrix().isIdentity(0)) {
      throw InvalidInput("PipelineOptions::initial_poses[0] must be the identity: pass 1 is the frame of every output");
    }
    for (std::size_t k = 0; k < n_passes; ++k) {
      if (!is_rigid(o.initial_poses[k])) {
        throw InvalidInput("PipelineOptions::initial_poses[" + std::to_string(k) + "] (" + pass_label(o, k) +
                           ") is not a finite rigid motion (rotation with det +1, last row 0 0 0 1)");
      }
    }
  }
  if (n_passes > 1) {
    check_options(o.icp_options);
    if (n_passes >= 3 && o.joint_refinement) {
      JointAlignOptions j = o.joint_options;
      j.correspondence = o.icp_options;
      check_options(j);
    }
    if (o.landmarks.empty() && o.initial_poses.empty()) {
      CoarseAlignOptions c = o.coarse_options;
      c.seed = o.seed;
      check_options(c);
    }
  }
  if (o.filter_outliers) check_options(o.outlier_options);
  check_options(o.smooth_options);
  check_options(o.normal_options);
  if (o.threads < 0) throw InvalidInput("PipelineOptions::threads must be an integer >= 0, got " + std::to_string(o.threads));
  if (o.reconstruct) {
    PoissonOptions po = o.poisson_options;
    po.threads = o.threads;
    check_options(po);
    for (std::size_t i = 0; i < o.levels_of_detail.size(); ++i) {
      const LevelOfDetail& l = o.levels_of_detail[i];
      if (!(std::isfinite(l.edge_length_mm) && l.edge_length_mm > 0 && std::isfinite(l.distance_mm) && l.distance_mm > 0)) {
        throw InvalidInput("PipelineOptions::levels_of_detail[" + std::to_string(i) +
                           "] needs an edge length and a distance error > 0 [mm], got " + number(l.edge_length_mm) +
                           ":" + number(l.distance_mm));
      }
      check_options(remesh_options(o, i));
    }
  } else if (!o.levels_of_detail.empty()) {
    throw InvalidInput("PipelineOptions::levels_of_detail needs reconstruct = true (levels are remeshed Poisson surfaces)");
  }
}

PipelineResult run_pipeline(const std::vector<PointCloud>& passes, const PipelineOptions& options,
                            const ProgressCallback& progress, const StageCallback& on_stage) {
  const auto start = Clock::now();
  const std::size_t n = passes.size();
  check_options(options, n);
  for (std::size_t k = 0; k < n; ++k) {
    const PointCloud& p = passes[k];
    if (p.n_points() == 0) throw InvalidInput("recon::run_pipeline: " + pass_label(options, k) + " holds no points");
    if (!p.has_normals()) {
      throw InvalidInput("recon::run_pipeline: " + pass_label(options, k) + " has no normals (" +
                         std::to_string(p.n_points()) +
                         " points); cleaning, ICP and Poisson need the scanner's normals, which the pipeline "
                         "does not estimate");
    }
    if (p.N.rows() != p.n_points() || !p.P.allFinite() || !p.N.allFinite()) {
      throw InvalidInput("recon::run_pipeline: " + pass_label(options, k) +
                         " has non-finite coordinates or normals, or a normal array of the wrong size");
    }
  }
  // The stages read the global TBB limit; a scoped one keeps the caller's setting afterwards.
  std::unique_ptr<tbb::global_control> limit;
  if (options.threads > 0) {
    limit = std::make_unique<tbb::global_control>(tbb::global_control::max_allowed_parallelism,
                                                  static_cast<std::size_t>(options.threads));
  }

  const bool smooth = options.smooth_options.method != SmoothMethod::None ||
                      options.normal_options.method != NormalMethod::Keep;
  const int total = static_cast<int>((options.clean ? n : 0) + (n - 1) + (n >= 3 && options.joint_refinement ? 1 : 0) +
                                     1 + (options.filter_outliers ? 1 : 0) +
                                     (smooth ? 1 : 0) +
                                     (options.reconstruct ? 1 + options.levels_of_detail.size() : 0));
  Steps steps(progress, total);
  PipelineResult result;
  const auto stage_done = [&](std::string_view stage) {
    if (on_stage) on_stage(stage, result);
  };
  const auto add_diagnostics = [&](const std::string& who, const Diagnostics& list) {
    for (const Diagnostic& d : list) result.diagnostics.push_back({d.code, who + ": " + d.message});
  };

  // 1. Clean every pass (in its own frame).
  std::vector<const PointCloud*> clean(n);
  if (options.clean) {
    CleanOptions co = options.clean_options;
    co.seed = options.seed;
    result.clean.reserve(n);
    for (std::size_t k = 0; k < n; ++k) {
      const std::string stage = "clean pass " + std::to_string(k + 1);
      steps.start(stage);
      const auto t = Clock::now();
      try {
        result.clean.push_back(clean_scan(passes[k], co));
      } catch (const InvalidInput& e) {
        throw InvalidInput("recon::run_pipeline: " + pass_label(options, k) + ": " + without_prefix(e.what()));
      }
      result.timings.push_back({stage, seconds_since(t)});
      add_diagnostics(pass_label(options, k), result.clean.back().diagnostics);
      steps.finish();
    }
    for (std::size_t k = 0; k < n; ++k) clean[k] = &result.clean[k].cloud;
    stage_done("clean");
  } else {
    for (std::size_t k = 0; k < n; ++k) clean[k] = &passes[k];
  }

  // 2. Align every pass onto pass 1 (directly, or onto the previous pass and composed), then,
  // for three or more passes, refine all poses together.
  result.alignment.resize(n);
  result.alignment[0].source = "reference";
  result.alignment[0].converged = true;
  std::vector<LandmarkAlignResult> marks;
  for (std::size_t k = 1; k < n; ++k) {
    const std::string stage = "align pass " + std::to_string(k + 1);
    steps.start(stage);
    const auto t = Clock::now();
    PassAlignment& a = result.alignment[k];
    const std::string who = pass_label(options, k);
    // The pass this one is aligned onto: pass 1, the previous pass, or (best) the aligned pass
    // it overlaps most (coarse: the largest inlier fraction; else the largest share of pairs
    // under the initial pose).
    std::size_t ref = options.align_reference == AlignReference::Previous ? k - 1 : 0;
    const bool best = options.align_reference == AlignReference::Best && k > 1;
    if (!options.landmarks.empty()) {
      a.source = "landmarks";
      try {
        const auto name = [&](std::size_t i) {
          return i < options.landmark_names.size() && !options.landmark_names[i].empty()
                     ? options.landmark_names[i]
                     : "the landmarks of " + pass_label(options, i);
        };
        a.landmarks = align_landmarks(options.landmarks[k], options.landmarks[0], options.landmark_options, name(k),
                                      name(0));
      } catch (const InvalidInput& e) {
        throw InvalidInput("recon::run_pipeline: " + without_prefix(e.what()));
      }
      add_diagnostics(who, a.landmarks->diagnostics);
      a.initial_pose = a.landmarks->fixed_from_moving;
    } else if (!options.initial_poses.empty()) {
      a.source = "initial";
      a.initial_pose = options.initial_poses[k];
    } else {
      a.source = "coarse";
      CoarseAlignOptions co = options.coarse_options;
      co.seed = options.seed;
      std::string tried;
      const std::size_t first = best ? 0 : ref, last = best ? k - 1 : ref;
      for (std::size_t j = first; j <= last; ++j) {
        CoarseAlignResult c;
        try {
          c = align_coarse(*clean[k], *clean[j], co);
        } catch (const InvalidInput& e) {
          throw InvalidInput("recon::run_pipeline: " + who + ": " + without_prefix(e.what()));
        }
        if (c.converged && (!a.coarse || !a.coarse->converged || c.inlier_fraction > a.coarse->inlier_fraction)) {
          a.coarse = std::move(c);
          ref = j;
        } else if (!c.converged) {
          tried += (tried.empty() ? "" : "; ") + pass_label(options, j) + ": " + why(c.diagnostics);
          if (!a.coarse) a.coarse = std::move(c);
        }
      }
      if (!a.coarse->converged) {
        a.seconds = seconds_since(t);
        result.timings.push_back({stage, a.seconds});
        result.failed_stage = "align";
        result.failure = who + ": automatic coarse alignment onto " +
                         (best ? std::string("every earlier pass") : pass_label(options, ref)) +
                         " found no reliable pose: " + tried + "; give landmarks or initial poses";
        result.total_seconds = seconds_since(start);
        return result;
      }
    }
    if (best && a.source != "coarse") {
      // The aligned pass with the largest share of k's samples paired under the initial pose.
      const Points3 moving_N = detail::checked_unit_normals(*clean[k], "recon::run_pipeline", "moving", false);
      double best_overlap = -1;
      for (std::size_t j = 0; j < k; ++j) {
        const Points3 fixed_N = detail::checked_unit_normals(*clean[j], "recon::run_pipeline", "fixed", true);
        const detail::IcpMatcher matcher(*clean[k], moving_N, *clean[j], fixed_N, options.icp_options);
        detail::IcpPairs pairs;
        matcher.match(result.alignment[j].first_from_pass.inverse() * a.initial_pose, pairs);
        const double overlap = static_cast<double>(pairs.n_pairs) / static_cast<double>(matcher.n_samples());
        if (overlap > best_overlap) {
          best_overlap = overlap;
          ref = j;
        }
      }
    }
    a.reference = static_cast<int>(ref);
    // x_pass1 = first_from_ref * x_ref (the identity for pass 1).
    const Eigen::Isometry3d first_from_ref = result.alignment[ref].first_from_pass;
    if (a.source == "coarse") a.initial_pose = first_from_ref * a.coarse->fixed_from_moving;
    try {
      a.icp = refine_icp(*clean[k], *clean[ref], first_from_ref.inverse() * a.initial_pose, options.icp_options);
    } catch (const InvalidInput& e) {
      throw InvalidInput("recon::run_pipeline: " + who + " onto " + pass_label(options, ref) + ": " +
                         without_prefix(e.what()));
    }
    a.seconds = seconds_since(t);
    result.timings.push_back({stage, a.seconds});
    if (!a.icp->converged) {
      result.failed_stage = "align";
      result.failure = who + ": ICP onto " + pass_label(options, ref) + " failed after " +
                       std::to_string(a.icp->iterations) + " iterations (initial pose from " + a.source +
                       "): " + why(a.icp->diagnostics);
      result.total_seconds = seconds_since(start);
      return result;
    }
    a.first_from_pass = a.icp->pose;
    if (ref != 0) {
      a.first_from_pass = first_from_ref * a.icp->pose;
      a.first_from_pass.linear() = Eigen::Quaterniond(a.first_from_pass.linear()).normalized().toRotationMatrix();
    }
    a.pairwise_pose = a.first_from_pass;
    a.converged = true;
    steps.finish();
  }
  if (n >= 3 && options.joint_refinement) {
    steps.start("joint alignment");
    const auto t = Clock::now();
    JointAlignOptions jo = options.joint_options;
    jo.correspondence = options.icp_options;
    std::vector<Eigen::Isometry3d> poses(n);
    for (std::size_t k = 0; k < n; ++k) poses[k] = result.alignment[k].first_from_pass;
    result.joint = refine_joint(clean, poses, jo);
    result.timings.push_back({"joint alignment", seconds_since(t)});
    if (result.joint->converged) {
      for (std::size_t k = 1; k < n; ++k) result.alignment[k].first_from_pass = result.joint->first_from_pass[k];
    } else {
      // The pairwise poses converged: keep them, and say why the joint refinement did not help.
      add_diagnostics("joint alignment (the pairwise poses are kept)", result.joint->diagnostics);
    }
    steps.finish();
  }
  stage_done("align");

  // 3. Merge in pass order, in the frame of pass 1.
  {
    steps.start("merge");
    const auto t = Clock::now();
    Eigen::Index rows = 0;
    bool colors = true;
    for (std::size_t k = 0; k < n; ++k) {
      rows += clean[k]->n_points();
      colors = colors && clean[k]->has_colors();
    }
    result.merged.P.resize(rows, 3);
    result.merged.N.resize(rows, 3);
    if (colors) result.merged.C.resize(rows, 3);
    Eigen::Index at = 0;
    for (std::size_t k = 0; k < n; ++k) {
      const PointCloud moved = transformed(*clean[k], result.alignment[k].first_from_pass);
      const Eigen::Index m = moved.n_points();
      result.merged.P.middleRows(at, m) = moved.P;
      result.merged.N.middleRows(at, m) = moved.N;
      if (colors) result.merged.C.middleRows(at, m) = moved.C;
      result.merged_pass_sizes.push_back(m);
      at += m;
    }
    result.timings.push_back({"merge", seconds_since(t)});
    steps.finish();
    stage_done("merge");
  }

  // 4. Statistical outlier removal on the merged cloud (outliers of one pass are judged
  // against the points of every pass).
  if (options.filter_outliers) {
    steps.start("filter");
    const auto t = Clock::now();
    try {
      result.outliers = remove_statistical_outliers(result.merged, options.outlier_options);
    } catch (const InvalidInput& e) {
      throw InvalidInput("recon::run_pipeline: the merged cloud: " + without_prefix(e.what()));
    }
    result.cloud = result.outliers->cloud;
    result.timings.push_back({"filter", seconds_since(t)});
    steps.finish();
  } else {
    result.cloud = result.merged;
  }
  stage_done("filter");

  // 4b. Smoothing, then the normals Poisson gets (re-estimated on the smoothed positions, or
  // kept: the scanner's, or bilateral's updated ones), oriented outward.
  if (smooth) {
    steps.start("smooth");
    const auto t = Clock::now();
    try {
      if (options.smooth_options.method != SmoothMethod::None) {
        result.smoothing = smooth_point_cloud(result.cloud, options.smooth_options);
        result.cloud = result.smoothing->cloud;
      }
      result.normals = estimate_normals(result.cloud, options.normal_options);
    } catch (const InvalidInput& e) {
      throw InvalidInput("recon::run_pipeline: the filtered cloud: " + without_prefix(e.what()));
    }
    result.cloud = result.normals->cloud;
    add_diagnostics("normals", result.normals->diagnostics);
    result.timings.push_back({"smooth", seconds_since(t)});
    steps.finish();
    stage_done("smooth");
  }

  if (options.reconstruct) {
    // 5. Poisson.
    steps.start("poisson");
    auto t = Clock::now();
    PoissonOptions po = options.poisson_options;
    po.threads = options.threads;
    try {
      result.poisson = reconstruct_poisson(result.cloud, po);
    } catch (const InvalidInput& e) {
      throw InvalidInput("recon::run_pipeline: Poisson reconstruction of the merged cloud: " + without_prefix(e.what()));
    }
    add_diagnostics("poisson", result.poisson->diagnostics);
    result.timings.push_back({"poisson", seconds_since(t)});
    steps.finish();
    stage_done("poisson");

    // 6. One Delaunay remeshing per level of detail, each from the Poisson surface.
    for (std::size_t i = 0; i < options.levels_of_detail.size(); ++i) {
      const std::string stage = "remesh " + std::to_string(i + 1);
      steps.start(stage);
      t = Clock::now();
      result.levels.push_back(remesh_delaunay(result.poisson->mesh, remesh_options(options, i)));
      add_diagnostics("level " + std::to_string(i + 1), result.levels.back().diagnostics);
      result.timings.push_back({stage, seconds_since(t)});
      if (!result.levels.back().ok) {
        const LevelOfDetail& l = options.levels_of_detail[i];
        result.failed_stage = stage;
        result.failure = "level of detail " + std::to_string(i + 1) + " (" + number(l.edge_length_mm) + ":" +
                         number(l.distance_mm) + "): remeshing gave no closed manifold surface: " +
                         result.levels.back().failure;
        result.total_seconds = seconds_since(start);
        return result;
      }
      steps.finish();
      stage_done(stage);
    }
  }
  result.total_seconds = seconds_since(start);
  steps.all_done();
  return result;
}

}  // namespace osteon::recon
