// osteon::recon: the reconstruction pipeline, every stage of issue 4 chained (osteon recon).
//
// clean every pass -> align every pass into the frame of pass 1 (landmarks, given initial
// poses, or automatic coarse alignment; then ICP) -> merge -> statistical outlier filter ->
// Poisson reconstruction -> Delaunay remeshing at every level of detail. Each stage is the
// library function of its own header, run with the options given here; the pipeline adds the
// order, the frame bookkeeping, the checks between stages and progress reporting. It never
// prints: progress goes to a callback, and a second callback sees the result after every stage
// so that a caller can write each stage's outputs as soon as they exist (and keep them when a
// later stage fails). docs/recon.md "The pipeline" describes every number.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>

#include <cstdint>
#include <functional>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "osteon/core/diagnostic.h"
#include "osteon/core/landmarks.h"
#include "osteon/core/mesh.h"
#include "osteon/recon/align.h"
#include "osteon/recon/clean.h"
#include "osteon/recon/coarse_align.h"
#include "osteon/recon/filter.h"
#include "osteon/recon/icp.h"
#include "osteon/recon/joint_align.h"
#include "osteon/recon/poisson.h"
#include "osteon/recon/remesh.h"
#include "osteon/recon/smooth.h"

namespace osteon::recon {

/// Which earlier pass a pass is aligned onto (PipelineOptions::align_reference).
enum class AlignReference : std::uint8_t { First = 0, Previous = 1, Best = 2 };
/// "first", "previous", "best".
std::string_view to_string(AlignReference reference);

/// Every parameter of run_pipeline(). Per-pass inputs (landmarks, initial poses) are indexed
/// like the passes.
struct PipelineOptions {
  /// Names of the passes in messages (e.g. their file paths); empty: "pass 1", "pass 2", ...
  std::vector<std::string> pass_names;

  bool clean = true;  ///< false: the passes are taken as already clean
  CleanOptions clean_options;

  /// Initial poses, in this order of precedence (one source for every pass):
  /// landmarks: empty, or one set per pass (homologous names); each pass k > 1 starts from
  /// align_landmarks(landmarks[k], landmarks[0]).
  std::vector<LandmarkSet> landmarks;
  /// Names of the landmark sets in messages (e.g. their files); empty: "the landmarks of pass k".
  std::vector<std::string> landmark_names;
  LandmarkAlignOptions landmark_options;
  /// initial_poses: empty, or one per pass: first_from_pass (x_pass1 = T x_pass_k) [mm];
  /// entry 0 must be the identity (pass 1 is the frame).
  std::vector<Eigen::Isometry3d> initial_poses;
  /// Neither given: align_coarse(pass k, pass 1) finds the initial pose from the shapes alone.
  CoarseAlignOptions coarse_options;
  /// ICP refinement of every initial pose (pass k onto its reference pass, see
  /// align_reference; needs the reference pass's normals).
  IcpOptions icp_options;
  /// The pass each pass k > 1 is aligned onto (coarse, then ICP; its pose is known by then):
  /// First (default) pass 1 directly; Previous pass k - 1, for passes taken in order around
  /// the object, where neighbours overlap much more than pass 1 and a far pass; Best the
  /// earlier pass it overlaps most (coarse: the converged coarse alignment with the largest
  /// inlier fraction, trying every earlier pass; landmarks or initial poses: the largest share of
  /// its samples with an ICP pair under the initial pose). The pose is then composed, x_pass1 =
  /// first_from_pass[ref] * T x_pass_k, and errors add up along such chains, which the joint
  /// refinement takes out. Landmark and initial poses stay relative to pass 1.
  AlignReference align_reference = AlignReference::First;
  /// With three or more passes, refine_joint() refines all poses together after the pairwise
  /// ICP (joint_options.correspondence is replaced by icp_options). A joint refinement that
  /// fails keeps the pairwise poses with a warning diagnostic (recon.joint.*): they converged.
  bool joint_refinement = true;
  JointAlignOptions joint_options;

  bool filter_outliers = true;  ///< statistical outlier removal on the merged cloud
  /// k 8, alpha 6 rather than the filter's (PCL's) k 16, alpha 3: on cleaned tibia passes the
  /// latter removed 2.4-2.8% of the bone, this 0.3% (docs/recon.md, "Filter").
  OutlierOptions outlier_options{8, 6.0};

  /// Smoothing of the filtered cloud before Poisson (smooth_point_cloud). Default none: on the
  /// simulated tibia at 35 um noise (0.5 mm spacing, depth 10) jet lowered Poisson's mean error
  /// against the truth only from 0.0065 to 0.0059 mm for +60 s on 1.15 M points (docs/recon.md,
  /// "Filter: smoothing and normals"); give SmoothMethod::Jet for that last 10 %.
  SmoothOptions smooth_options;
  /// Normals of the cloud Poisson gets (estimate_normals, after the smoothing). Default keep:
  /// the scanner's (or bilateral's updated ones), made outward for a closed surface.
  NormalOptions normal_options;

  bool reconstruct = true;  ///< false: stop after the filter (no Poisson, no remeshing)
  PoissonOptions poisson_options;
  /// One Delaunay remeshing of the Poisson mesh per entry (edge length, distance error).
  std::vector<LevelOfDetail> levels_of_detail;
  double remesh_min_angle_deg = 30;  ///< RemeshOptions::min_angle_deg of every level
  std::int64_t remesh_max_vertices = 20'000'000;  ///< RemeshOptions::max_vertices of every level

  /// The seed of every randomized stage: it replaces clean_options.seed, coarse_options.seed
  /// and every level's RemeshOptions::seed (one seed reproduces the whole run).
  std::uint64_t seed = 0;
  /// Worker threads of the parallel stages (poisson_options.threads is set from it); 0: all
  /// cores. The results do not depend on it.
  int threads = 0;
};

/// Throws InvalidInput naming the first option out of range (the stages' own check_options
/// messages, and the pipeline's: landmark/initial counts, levels of detail).
void check_options(const PipelineOptions& options, std::size_t n_passes);

/// How one pass was put into the frame of pass 1.
struct PassAlignment {
  /// "reference" (pass 1 itself), "landmarks", "initial" or "coarse".
  std::string source;
  Eigen::Isometry3d initial_pose = Eigen::Isometry3d::Identity();  ///< first_from_pass before ICP
  /// The pass ICP aligned this one onto (0-based, see PipelineOptions::align_reference; -1 for pass 1).
  int reference = -1;
  /// first_from_pass after the pairwise ICP, before the joint refinement (equal to
  /// first_from_pass when there was none).
  Eigen::Isometry3d pairwise_pose = Eigen::Isometry3d::Identity();
  /// x_pass1 = first_from_pass * x_pass; the ICP result, or the joint refinement's when it ran
  /// and converged (identity for pass 1). Meaningful only when converged.
  Eigen::Isometry3d first_from_pass = Eigen::Isometry3d::Identity();
  bool converged = false;  ///< pass 1: true; else coarse (if used) and ICP both converged
  std::optional<LandmarkAlignResult> landmarks;
  std::optional<CoarseAlignResult> coarse;
  std::optional<IcpResult> icp;
  double seconds = 0;  ///< wall clock of this pass's alignment [s]
};

/// Wall-clock time of one stage [s] (not deterministic; everything else is).
struct StageTiming {
  std::string stage;  ///< "clean pass 1", "align pass 2", "joint alignment", "merge", "filter", "poisson", "remesh 1", ...
  double seconds = 0;
};

struct PipelineResult {
  std::vector<CleanResult> clean;          ///< one per pass (empty when options.clean is false)
  std::vector<PassAlignment> alignment;    ///< one per pass once the align stage ran
  /// Set when the joint refinement ran (three or more passes, joint_refinement on).
  std::optional<JointAlignResult> joint;
  /// The aligned passes concatenated in pass order, in the frame of pass 1 (positions moved,
  /// normals rotated; colours kept only when every pass has them, scalar fields dropped).
  PointCloud merged;
  std::vector<std::int64_t> merged_pass_sizes;  ///< points each pass contributed to merged
  std::optional<OutlierResult> outliers;   ///< set when options.filter_outliers
  /// Set when smooth_options.method is not none (its cloud: before the normals step).
  std::optional<SmoothResult> smoothing;
  /// Set when normal_options.method is not keep, or after smoothing (the normals Poisson gets).
  std::optional<NormalResult> normals;
  /// The cloud the surface is reconstructed from: outliers->cloud (or merged without the
  /// filter), then smoothed and re-normalled when those steps run.
  PointCloud cloud;
  std::optional<PoissonResult> poisson;    ///< set when options.reconstruct
  std::vector<RemeshResult> levels;        ///< one per levels_of_detail entry
  std::vector<StageTiming> timings;        ///< in the order the stages ran
  double total_seconds = 0;
  /// Empty on success. Otherwise the stage that stopped the run ("align" or "remesh N") and why;
  /// the stages before it are complete, nothing after it ran. Alignment failures (coarse or ICP
  /// not converged) are reported this way, never as a pose, and so is a level of detail that
  /// remesh_delaunay could not make closed and manifold (RemeshResult::ok false; that level's
  /// result is kept in `levels` for diagnosis).
  std::string failed_stage;
  std::string failure;
  Diagnostics diagnostics;  ///< every stage's diagnostics, prefixed with the pass they concern
};

/// Progress: `stage` is the step starting ("clean pass 1", "poisson", ..., "done"), `fraction`
/// the share of the run's steps finished, in [0, 1].
using ProgressCallback = std::function<void(std::string_view stage, double fraction)>;
/// Called after every finished stage ("clean", "align", "merge", "filter", "smooth" (only when
/// smoothing or normal estimation runs), "poisson", "remesh 1", ...) with the result so far.
using StageCallback = std::function<void(std::string_view stage, const PipelineResult& partial)>;

/// Runs the pipeline on `passes` (#P_k×3 positions [mm] with scanner normals, each in its own
/// frame). Every output is in the frame of passes[0].
///
/// One pass is allowed: no alignment (its pose is the identity). Throws InvalidInput naming the
/// pass for: no passes, an empty pass, a pass without normals (cleaning, ICP and Poisson need
/// the scanner's; they are not re-estimated), a pass that cleaning leaves without a bone (e.g.
/// all slab), landmark sets that do not match (fewer than 3 common names), and bad options.
/// Alignment that does not converge and a failed remeshing are not thrown: the result comes back
/// with failed_stage set and the reason. Exceptions of the Poisson and remeshing stages propagate; the stage
/// callback has seen every stage before.
/// Deterministic: same passes, same options (seed included), same result, whatever the thread
/// count (timings aside).
PipelineResult run_pipeline(const std::vector<PointCloud>& passes, const PipelineOptions& options,
                            const ProgressCallback& progress = {}, const StageCallback& on_stage = {});

}  // namespace osteon::recon
