// osteon::metrics: deviation between two triangle meshes by the Metro method (Cignoni,
// Rocchini, Scopigno 1998): sample one surface (surface_sampling.h), take the exact distance of
// every sample to the other surface (SurfaceIndex, double precision), summarise with the sample
// areas as weights; then the other way round. This is the level-of-detail deviation: a remeshed
// model against the full-resolution one. Definitions in docs/metrics.md, "Surface sampling,
// coverage and mesh deviation".
#pragma once

#include <Eigen/Core>

#include <cstdint>
#include <vector>

#include "osteon/core/diagnostic.h"
#include "osteon/core/mesh.h"
#include "osteon/metrics/selection.h"
#include "osteon/metrics/statistics.h"
#include "osteon/metrics/surface_index.h"
#include "osteon/metrics/surface_sampling.h"

namespace osteon::metrics {

struct MeshDeviationOptions {
  /// Sampling of each surface (default spacing 0.25 mm). For a level of detail whose faces are
  /// much larger than the spacing, the samples resolve the deviation inside each face, which is
  /// where remeshing error lives.
  SurfaceSamplingOptions sampling;
  /// Also compute signed distances: positive where a sample of one mesh lies outside the other
  /// mesh (angle-weighted pseudo-normals, SurfaceIndex). Where the other mesh is open or
  /// defective near the closest point the sign is undefined (NaN, counted in n_sign_undefined,
  /// reported as a diagnostic); the unsigned values are unaffected.
  bool signed_distance = false;
  /// Tolerances, cut-off and histogram of the area-weighted statistics (statistics.h). A cut-off
  /// applies to the statistics only; max_mm and the Hausdorff distance always use every sample.
  DistanceStatisticsOptions statistics;
  /// Region masks (selection.h), one per mesh. Direction a -> b counts the samples of a that lie
  /// on selected faces of a (with the weight those faces give them: the deviation of that
  /// region of a, as if its faces were sampled alone) and whose closest face of b is selected;
  /// direction b -> a the other way round. So a region of the reference `a` with b_faces unset
  /// gives, a -> b, the deviation of that region and, b -> a, the deviation of the part of b
  /// that lies nearest to it. The surfaces are not cut: distances are always to the whole
  /// other mesh. In surface_deviation(source, target), a_faces selects faces of the source and
  /// b_faces faces of the target.
  IndexSelection a_faces;
  IndexSelection b_faces;
};

/// From the samples of one mesh ("source") to another mesh ("target").
/// With d_s the exact distance from sample s to the target surface and w_s its area:
struct SurfaceDeviation {
  /// Area-weighted statistics of d_s (weights w_s), with the signed bias when signs were asked.
  DistanceStatistics statistics;
  /// max_s d_s over every (included) sample [mm]: the sampled one-sided Hausdorff distance. The true one,
  /// max over the whole source surface, lies in [max_mm, max_upper_bound_mm], the upper bound
  /// being max_mm + samples.covering_radius_mm (d is 1-Lipschitz).
  double max_mm = 0;
  double max_upper_bound_mm = 0;
  std::int32_t farthest_sample = -1;  ///< row of samples.P where max_mm is reached (lowest row)
  /// Area of the source surface, or of its selected faces under a region mask [mm^2].
  double area_mm2 = 0;
  /// #S: the sample is counted in statistics, max_mm and farthest_sample (on a selected source
  /// face, closest to a selected target face); all true without a region mask.
  std::vector<bool> included;
  std::int64_t n_included = 0;
  /// "deviation.empty_selection" when the region masks leave no sample: then statistics has
  /// count 0, max_mm and max_upper_bound_mm are NaN and farthest_sample is -1.
  Diagnostics diagnostics;
  SurfaceSamples samples;             ///< of the source mesh
  Eigen::VectorXd distance_mm;        ///< #S d_s [mm]
  /// #S signed distances [mm] (positive outside the target, NaN where undefined); empty unless
  /// MeshDeviationOptions::signed_distance.
  Eigen::VectorXd signed_distance_mm;
  std::int64_t n_sign_undefined = 0;
  /// The target is closed with its faces pointing inward (SurfaceIndex::is_inward): signs were
  /// flipped so that positive stays outside the volume it encloses.
  bool target_inward = false;
  FaceIndices closest_face;              ///< #S closest face of the target (lowest on ties)
  Eigen::VectorXd vertex_distance_mm;    ///< #V of the source: d at each vertex, NaN if unreferenced
  Eigen::VectorXd face_max_distance_mm;  ///< #F of the source: max of d over the face's nodes
  Eigen::VectorXd face_mean_distance_mm; ///< #F of the source: area mean of d over the face
};

struct MeshDeviationResult {
  SurfaceDeviation a_to_b;  ///< samples of a, distances to b
  SurfaceDeviation b_to_a;  ///< samples of b, distances to a
  /// Symmetric Hausdorff distance, sampled: max(a_to_b.max_mm, b_to_a.max_mm) [mm]; the true one
  /// is at most hausdorff_upper_bound_mm = max of the two upper bounds.
  double hausdorff_mm = 0;
  double hausdorff_upper_bound_mm = 0;
  /// Mean and RMS over both surfaces together, each sample weighted by its area:
  /// mean = (W_a mean_ab + W_b mean_ba) / (W_a + W_b), rms = sqrt((W_a rms_ab² + W_b rms_ba²) / (W_a + W_b)),
  /// W the included weight of each side (the areas, without a cut-off) [mm].
  double mean_mm = 0;
  double rms_mm = 0;
  Diagnostics diagnostics;  ///< e.g. "deviation.sign_undefined", "deviation.inward_orientation"
};

/// One direction: samples of `source` against an index of the target.
/// Throws InvalidInput for an invalid or face-less source or bad options (a region-mask index
/// out of range names MeshDeviationOptions::a_faces or ::b_faces).
SurfaceDeviation surface_deviation(const TriMesh& source, const SurfaceIndex& target,
                                   const MeshDeviationOptions& options = {});

/// Both directions between `a` and `b` (each #V×3 mm, #F×3, at least one face).
/// Throws InvalidInput for an invalid or face-less mesh or bad options; DependencyError when
/// Embree fails. Deterministic for any thread count.
MeshDeviationResult mesh_deviation(const TriMesh& a, const TriMesh& b, const MeshDeviationOptions& options = {});

}  // namespace osteon::metrics
