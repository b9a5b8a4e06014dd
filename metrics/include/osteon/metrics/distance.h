// osteon::metrics: point-to-surface error, from every point of a scan to a triangle mesh.
//
// The per-point values come from SurfaceIndex (exact closest point in double, deterministic
// ties); the summary from distance_statistics (statistics.h), so that every number here is
// defined once in docs/metrics.md ("Point-to-surface distance").
#pragma once

#include "osteon/core/diagnostic.h"
#include "osteon/core/mesh.h"
#include "osteon/metrics/selection.h"
#include "osteon/metrics/statistics.h"
#include "osteon/metrics/surface_index.h"

#include <Eigen/Core>

#include <cstdint>
#include <optional>
#include <vector>

namespace osteon::metrics {

enum class SignMode {
  Auto,    ///< signed distances when the mesh is closed (SurfaceIndex::is_closed), else none
  Always,  ///< signed distances even on an open mesh: NaN where the sign is undefined
  Never,   ///< unsigned only
};

struct PointToSurfaceOptions {
  SignMode sign = SignMode::Auto;
  /// Tolerances for "share within", the max-distance cut-off and the histogram; see statistics.h.
  DistanceStatisticsOptions statistics;
  /// Points counted in the statistics. Unselected points still get per-point values.
  IndexSelection points;
  /// Faces whose points are counted: a point whose closest face (over the whole mesh) is not
  /// selected is left out of the statistics. The surface itself is not cut: a point next to an
  /// excluded region is still measured to its true closest triangle, so excluding a damaged
  /// region never makes the remaining points look farther away than they are.
  IndexSelection faces;
  bool keep_barycentrics = true;     ///< fill PointToSurfaceResult::barycentric (#P×3)
  bool keep_closest_points = false;  ///< fill PointToSurfaceResult::closest_mm (#P×3)
};

/// Wall-clock time of each phase [s].
struct PointToSurfaceTimings {
  double index_build_s = 0;  ///< SurfaceIndex construction (0 when an index was passed in)
  double sign_setup_s = 0;   ///< edge analysis for closedness and pseudo-normals, if the index had not done it (it does it while it builds)
  double query_s = 0;        ///< closest-point queries
  double statistics_s = 0;   ///< selection and distance_statistics
};

struct PointToSurfaceResult {
  Eigen::VectorXd distance_mm;         ///< #P unsigned distances [mm], every point
  /// #P signed distances [mm] (positive outside, NaN where undefined), or empty when no signs
  /// were computed (SignMode::Never, or Auto on an open mesh).
  Eigen::VectorXd signed_distance_mm;
  std::vector<SignStatus> sign_status; ///< #P when signed, else empty
  FaceIndices face;                    ///< #P closest faces (lowest index on ties)
  Barycentrics barycentric;            ///< #P×3 weights of face corners 0, 1, 2 (0 rows unless kept)
  std::vector<ClosestFeature> feature; ///< #P
  Points3 closest_mm;                  ///< #P×3 when keep_closest_points, else 0 rows
  /// #P: counted in the statistics before the cut-off (selected by points and faces). Points
  /// above statistics.max_distance_mm are then dropped by distance_statistics and counted in
  /// statistics.n_excluded.
  std::vector<bool> included;
  std::int64_t n_deselected_points = 0;  ///< left out by the point selection
  std::int64_t n_deselected_by_face = 0; ///< selected points left out because of their face
  /// Statistics of the included points (signed ones when signs were computed).
  DistanceStatistics statistics;
  bool mesh_closed = false;
  bool signed_computed = false;
  std::int64_t n_sign_undefined = 0;     ///< over all points (not only included ones)
  PointToSurfaceTimings timings;
  /// e.g. {"distance.open_mesh", "mesh is open: sign undefined for 1234 points"}.
  Diagnostics diagnostics;
};

/// Distance from each point (#P×3 [mm], finite) to the mesh: exact closest point on the
/// triangles, signed with angle-weighted pseudo-normals (positive outside), summarised with
/// distance_statistics. Throws InvalidInput on a non-finite point, an invalid or face-less
/// mesh, or a selection index out of range; DependencyError on an Embree failure.
PointToSurfaceResult point_to_surface(const Eigen::Ref<const Points3>& points, const TriMesh& mesh,
                                      const PointToSurfaceOptions& options = {});

/// \overload with an index built once (e.g. several scan passes against one reconstruction).
PointToSurfaceResult point_to_surface(const Eigen::Ref<const Points3>& points, const SurfaceIndex& index,
                                      const PointToSurfaceOptions& options = {});

}  // namespace osteon::metrics
