#include "osteon/metrics/distance.h"

#include "osteon/core/error.h"

#include <chrono>
#include <cmath>
#include <string>

namespace osteon::metrics {
namespace {

using Clock = std::chrono::steady_clock;

double seconds_since(Clock::time_point start) {
  return std::chrono::duration<double>(Clock::now() - start).count();
}

const char* status_code(SignStatus status) {
  switch (status) {
    case SignStatus::Defined:
      return "defined";
    case SignStatus::Boundary:
      return "boundary";
    case SignStatus::NonManifold:
      return "non_manifold";
    case SignStatus::Inconsistent:
      return "inconsistent_orientation";
    case SignStatus::Degenerate:
      return "degenerate";
  }
  return "unknown";
}

const char* status_reason(SignStatus status) {
  switch (status) {
    case SignStatus::Boundary:
      return "closest feature on the boundary of an open mesh";
    case SignStatus::NonManifold:
      return "closest feature on a non-manifold edge or pinched vertex";
    case SignStatus::Inconsistent:
      return "closest feature between inconsistently oriented faces";
    case SignStatus::Degenerate:
      return "closest feature next to a zero-area triangle";
    case SignStatus::Defined:
      break;
  }
  return "";
}

}  // namespace

PointToSurfaceResult point_to_surface(const Eigen::Ref<const Points3>& points, const TriMesh& mesh,
                                      const PointToSurfaceOptions& options) {
  const auto start = Clock::now();
  const SurfaceIndex index(mesh);
  const double build_s = seconds_since(start);
  PointToSurfaceResult result = point_to_surface(points, index, options);
  result.timings.index_build_s = build_s;
  return result;
}

PointToSurfaceResult point_to_surface(const Eigen::Ref<const Points3>& points, const SurfaceIndex& index,
                                      const PointToSurfaceOptions& options) {
  PointToSurfaceResult result;
  const std::int64_t n_p = points.rows();
  // Selections are checked before the (long) queries, so that a typo fails at once.
  const std::vector<bool> point_mask = selection_mask(options.points, n_p, "metrics::point_to_surface: PointToSurfaceOptions::points");
  const std::vector<bool> face_mask = selection_mask(options.faces, index.n_faces(), "metrics::point_to_surface: PointToSurfaceOptions::faces");

  auto phase = Clock::now();
  result.mesh_closed = index.is_closed();  // prepares the edge analysis (shared with the signs)
  result.timings.sign_setup_s = seconds_since(phase);
  result.signed_computed = options.sign == SignMode::Always || (options.sign == SignMode::Auto && result.mesh_closed);
  if (!result.mesh_closed) {
    result.diagnostics.push_back(
        {"distance.open_mesh", result.signed_computed
                                   ? "mesh is open or non-manifold: signed distances are NaN where the sign is undefined"
                                   : "mesh is open or non-manifold: signed distances not computed (SignMode::Always, `osteon distance --signed`, gives them where defined)"});
  }
  if (index.n_degenerate_faces() > 0) {
    result.diagnostics.push_back({"distance.degenerate_faces", std::to_string(index.n_degenerate_faces()) +
                                                                   " zero-area or repeated-vertex triangles, "
                                                                   "treated as segments or points"});
  }

  phase = Clock::now();
  ClosestQueryOptions query;
  query.barycentrics = options.keep_barycentrics;
  query.closest_points = options.keep_closest_points;
  query.signed_distance = result.signed_computed;
  ClosestPoints closest = index.closest(points, query);
  result.timings.query_s = seconds_since(phase);

  phase = Clock::now();
  result.distance_mm = std::move(closest.distance_mm);
  result.signed_distance_mm = std::move(closest.signed_distance_mm);
  result.sign_status = std::move(closest.sign_status);
  result.face = std::move(closest.face);
  result.barycentric = std::move(closest.barycentric);
  result.feature = std::move(closest.feature);
  result.closest_mm = std::move(closest.closest_mm);
  result.n_sign_undefined = closest.n_sign_undefined;
  if (result.signed_computed && index.is_inward()) {
    // The faces' side is the inside: flip, so that positive stays outside the enclosed volume
    // (a closed mesh has one; 0 and NaN are left as they are).
    for (Eigen::Index i = 0; i < result.signed_distance_mm.size(); ++i) {
      double& s = result.signed_distance_mm[i];
      if (s != 0 && !std::isnan(s)) s = -s;
    }
    result.diagnostics.push_back({"distance.inward_orientation",
                                  "mesh faces point into the volume they enclose (negative signed volume): signs "
                                  "taken relative to that volume, positive outside"});
  }

  if (result.signed_computed && result.n_sign_undefined > 0) {
    std::int64_t by_status[5] = {0, 0, 0, 0, 0};
    for (const SignStatus s : result.sign_status) ++by_status[static_cast<int>(s)];
    for (int s = 1; s < 5; ++s) {
      if (by_status[s] == 0) continue;
      const auto status = static_cast<SignStatus>(s);
      result.diagnostics.push_back({std::string("distance.sign_undefined.") + status_code(status),
                                    "sign undefined for " + std::to_string(by_status[s]) + " of " +
                                        std::to_string(n_p) + " points: " + status_reason(status)});
    }
  }

  result.included.assign(static_cast<std::size_t>(n_p), true);
  const bool all = selects_everything(options.points) && selects_everything(options.faces);
  if (!all) {
    for (std::int64_t i = 0; i < n_p; ++i) {
      if (!point_mask[static_cast<std::size_t>(i)]) {
        result.included[static_cast<std::size_t>(i)] = false;
        ++result.n_deselected_points;
      } else if (!face_mask[static_cast<std::size_t>(result.face[i])]) {
        result.included[static_cast<std::size_t>(i)] = false;
        ++result.n_deselected_by_face;
      }
    }
  }
  const Eigen::VectorXd* signed_values = result.signed_computed ? &result.signed_distance_mm : nullptr;
  if (all) {
    result.statistics = distance_statistics(result.distance_mm, signed_values, nullptr, options.statistics);
  } else {
    const std::int64_t n_in = n_p - result.n_deselected_points - result.n_deselected_by_face;
    Eigen::VectorXd d(n_in), s(signed_values ? n_in : 0);
    std::int64_t j = 0;
    for (std::int64_t i = 0; i < n_p; ++i) {
      if (!result.included[static_cast<std::size_t>(i)]) continue;
      d[j] = result.distance_mm[i];
      if (signed_values) s[j] = result.signed_distance_mm[i];
      ++j;
    }
    result.statistics = distance_statistics(d, signed_values ? &s : nullptr, nullptr, options.statistics);
    if (result.n_deselected_points + result.n_deselected_by_face > 0) {
      result.diagnostics.push_back({"distance.deselected", std::to_string(result.n_deselected_points) +
                                                               " points left out by the point selection, " +
                                                               std::to_string(result.n_deselected_by_face) +
                                                               " by the face selection"});
    }
  }
  if (result.statistics.n_excluded > 0 && result.statistics.max_distance_mm) {
    result.diagnostics.push_back({"distance.cut_off", std::to_string(result.statistics.n_excluded) +
                                                          " points farther than " +
                                                          std::to_string(*result.statistics.max_distance_mm) +
                                                          " mm left out of the statistics"});
  }
  result.timings.statistics_s = seconds_since(phase);
  return result;
}

}  // namespace osteon::metrics
