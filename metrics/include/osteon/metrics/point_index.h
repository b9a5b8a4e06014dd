// osteon::metrics: nearest-neighbour and radius queries on a point cloud (a k-d tree).
//
// Built once, queried many times; const queries are thread-safe. nanoflann stays in
// metrics/src/point_index.cpp (STYLE.md B3, PImpl).
//
// Exactness: every reported distance is computed in double from the stored coordinates as
// sqrt(dx² + dy² + dz²) (summed in that order), so results equal a double-precision brute force
// over the same points with that formula, including which point wins a tie: among points at the
// same squared distance, the lowest index (STYLE.md B8).
#pragma once

#include <Eigen/Core>

#include <cstdint>
#include <memory>
#include <vector>

#include "osteon/core/mesh.h"

namespace osteon::metrics {

/// The nearest stored point to one query.
struct Neighbor {
  std::int32_t index = -1;  ///< row of the nearest point (lowest index among ties)
  double distance_sq_mm2 = 0;
  double distance_mm = 0;
};

/// Nearest stored point of each of #Q queries.
struct NearestPoints {
  Eigen::VectorXi index;        ///< #Q rows of the nearest points (lowest index among ties)
  Eigen::VectorXd distance_mm;  ///< #Q Euclidean distances [mm]
};

class PointIndex {
 public:
  /// Copies `points` (#P×3 mm, finite; #P < 2^31) and builds the tree in O(P log P); the caller's
  /// matrix may die afterwards. An empty set is allowed, but querying it throws.
  /// Throws InvalidInput on a non-finite coordinate (naming its row) or too many points.
  explicit PointIndex(const Eigen::Ref<const Points3>& points);
  ~PointIndex();
  PointIndex(PointIndex&&) noexcept;
  PointIndex& operator=(PointIndex&&) noexcept;
  PointIndex(const PointIndex&) = delete;
  PointIndex& operator=(const PointIndex&) = delete;

  Eigen::Index size() const;
  const Points3& points() const;  ///< the stored copy, #P×3 [mm]

  /// The nearest point to `query_mm`. Throws InvalidInput on an empty index or a non-finite query.
  Neighbor nearest_one(const Eigen::Vector3d& query_mm) const;
  /// (The single-query forms are named *_one: an overload would be ambiguous, since Eigen
  /// converts a Points3 to a Vector3d implicitly.)
  /// The nearest point to each row of `queries_mm` (#Q×3), in parallel; the result does not
  /// depend on the thread count. Throws as the single-query form, naming the bad row.
  NearestPoints nearest(const Eigen::Ref<const Points3>& queries_mm) const;

  /// Number of stored points p with |p - q|² <= radius_mm² (both computed in double, the ball
  /// closed). radius_mm must be finite and >= 0 (InvalidInput otherwise); an empty index gives 0.
  std::int64_t count_within_one(const Eigen::Vector3d& query_mm, double radius_mm) const;
  /// count_within_one for each row of queries_mm, in parallel.
  Eigen::VectorXi count_within(const Eigen::Ref<const Points3>& queries_mm, double radius_mm) const;
  /// The rows of the stored points within radius_mm of query_mm (closed ball as count_within_one),
  /// sorted by (squared distance, index).
  std::vector<std::int32_t> within(const Eigen::Vector3d& query_mm, double radius_mm) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace osteon::metrics
