// The nanoflann bridge of osteon_recon: a k-d tree over a subset of a cloud's points, with
// closed-ball radius queries (no nanoflann include here).
#pragma once

#include <cstdint>
#include <memory>
#include <vector>

#include "osteon/core/mesh.h"

namespace osteon::recon::detail {

class RadiusIndex {
 public:
  /// Indexes the rows `rows` of P (P must outlive the index; rows are copied).
  RadiusIndex(const Points3& P, std::vector<std::int64_t> rows);
  ~RadiusIndex();
  RadiusIndex(const RadiusIndex&) = delete;
  RadiusIndex& operator=(const RadiusIndex&) = delete;

  /// Positions (into `rows`, not into P) of the indexed points within radius_mm of q, closed
  /// ball, in the tree's (deterministic) order. Thread-safe.
  void within(const Eigen::Vector3d& q, double radius_mm, std::vector<std::uint32_t>& found) const;

  /// The indexed point nearest to q (position into `rows`) and its squared distance [mm^2];
  /// false when the index is empty. Ties go to the point the tree visits first
  /// (deterministic). Thread-safe.
  bool nearest(const Eigen::Vector3d& q, std::uint32_t& position, double& distance_sq) const;

  /// The k indexed points nearest to q (positions into `rows`, nearest first) with their squared
  /// distances [mm^2]; fewer when the index holds fewer. Thread-safe.
  void nearest_k(const Eigen::Vector3d& q, std::size_t k, std::vector<std::uint32_t>& positions,
                 std::vector<double>& distances_sq) const;

  std::size_t size() const;
  std::int64_t row(std::uint32_t position) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace osteon::recon::detail
