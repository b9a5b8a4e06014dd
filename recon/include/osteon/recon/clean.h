// osteon::recon: the clean stage of the reconstruction pipeline (issue 4, stage 1).
//
// A raw scan pass holds the bone, the support slab it rests on, the plasticine blobs that hold
// it up, and a few outliers. clean_scan() removes, in this order and each by one named rule:
//   1. crop:          points outside an optional axis-aligned box;
//   2. slab:          the support plane, found by RANSAC (Fischler & Bolles 1981; PCL's
//                     RandomSampleConsensus with a seeded plane model) and refined by least
//                     squares, with every point closer than slab_margin_mm to it or beyond it;
//   3. plasticine:    surfaces grown from the foot of each blob (points just above the slab)
//                     across smooth or convex connections only, so that growth stops at the
//                     concave crease where plasticine meets bone;
//   4. small cluster: Euclidean clusters (Rusu 2009) smaller than a fraction of the largest,
//                     the bone (stray outliers, plasticine crumbs).
// docs/recon.md gives the model, every option and every reported number.
#pragma once

#include <Eigen/Core>

#include <array>
#include <cstdint>
#include <optional>
#include <string_view>
#include <vector>

#include "osteon/core/diagnostic.h"
#include "osteon/core/mesh.h"

namespace osteon::recon {

/// The rule that removed a point (CleanResult::removed_by), in the order the rules run.
enum class CleanRule : std::uint8_t {
  Kept = 0,
  Crop = 1,          ///< outside the crop box
  SlabBand = 2,      ///< within slab_margin_mm of the support plane
  BelowSlab = 3,     ///< on the far side of the support plane from the bone
  Plasticine = 4,    ///< grown from a blob foot on the slab
  SmallCluster = 5,  ///< in a Euclidean cluster smaller than min_cluster_fraction of the largest
};
inline constexpr int kCleanRuleCount = 6;
/// "kept", "crop", "slab_band", "below_slab", "plasticine", "small_cluster".
std::string_view to_string(CleanRule rule);

/// An axis-aligned box in the cloud's frame [mm]; points on its faces are inside.
struct CropBox {
  Eigen::Vector3d min_mm = Eigen::Vector3d::Zero();
  Eigen::Vector3d max_mm = Eigen::Vector3d::Zero();
};

/// Every parameter of clean_scan(). Defaults suit a laser scan of a bone at 0.2-1 mm point
/// spacing resting on plasticine a few mm above a flat support; check_options() enforces the
/// ranges.
struct CleanOptions {
  /// Keep only points inside this box (applied first). Unset: no crop.
  std::optional<CropBox> crop_box;

  // The support slab.
  /// Remove the support plane; false skips the slab and plasticine rules.
  bool remove_slab = true;
  /// RANSAC inlier distance to a candidate plane [mm]; > 0. A few times the scanner's noise
  /// (the virtual scanner's noise is truncated at 0.14 mm).
  double plane_threshold_mm = 0.25;
  /// RANSAC iteration cap; >= 1. PCL's RANSAC stops earlier once a plane with the inlier
  /// fraction found so far would have been drawn with ransac_probability.
  int ransac_max_iterations = 1000;
  double ransac_probability = 0.999;  ///< in (0, 1)
  /// The RANSAC search runs on every k-th point, k = ceil(n / ransac_max_points) (a
  /// deterministic subsample); the least-squares refinement uses every point; >= 3.
  std::int64_t ransac_max_points = 200000;
  /// Seed of the RANSAC sample draws: same seed, same plane (PCL's generator is seeded from it;
  /// the search is single-threaded).
  std::uint64_t seed = 0;
  /// A point whose height above the support plane is below this is removed as slab (and every
  /// point beyond the plane) [mm]; >= 0. Must stay below the bone's lowest point above the slab.
  double slab_margin_mm = 0.5;
  /// The best plane is taken as the support only if at least this fraction of the (cropped)
  /// points lie within plane_threshold_mm of it; otherwise a "recon.clean.no_slab" diagnostic
  /// is reported and the slab and plasticine rules are skipped (a cloud already cleaned);
  /// in [0, 1].
  double min_slab_fraction = 0.05;
  /// ... and only if at least this fraction of the points off the plane (beyond slab_margin_mm)
  /// project into the extent of its inliers (a box on their principal axes in the plane): a
  /// support reaches under the whole bone, a flat face of the bone does not; in [0, 1].
  double min_footprint_fraction = 0.6;

  // The plasticine blobs.
  /// Remove the plasticine blobs (needs normals, oriented toward the scanner as scanners give
  /// them); false skips the rule.
  bool remove_plasticine = true;
  /// Blob feet: points whose height above the support is in [slab_margin_mm, foot_height_mm]
  /// [mm]; > slab_margin_mm. Precondition: the bone's lowest point is higher than this (the
  /// bone rests on plasticine, not on the slab).
  double foot_height_mm = 2.5;
  /// A foot needs at least this many points connected within growth_radius_mm (isolated
  /// outliers near the slab are not feet); >= 1.
  int min_foot_points = 10;
  /// Neighbourhood of the region growing [mm]; > 0. About 2-4 times the point spacing.
  double growth_radius_mm = 1.5;
  /// Growth crosses from p to a neighbour q when their normals differ by at most
  /// smooth_angle_rad (either way), or when the connection is convex, (n_p - n_q)·(p - q) > 0,
  /// and they differ by at most convex_angle_rad. The concave crease where plasticine meets the
  /// underside of the bone (normals more than 90 degrees apart) stops it. Radians, in (0, pi).
  double smooth_angle_rad = 15.0 * 3.14159265358979323846 / 180.0;
  double convex_angle_rad = 75.0 * 3.14159265358979323846 / 180.0;
  /// Growth never reaches points higher than this above the support [mm]; > foot_height_mm.
  double max_plasticine_height_mm = 60.0;
  /// A grown blob with more than this fraction of the points above the slab has leaked into
  /// the bone: it is given back (kept) with a "recon.clean.plasticine_leak" diagnostic; (0, 1].
  double max_blob_fraction = 0.25;

  // The clusters.
  /// Euclidean cluster tolerance [mm]; > 0. Points closer than this are in one cluster.
  double cluster_tolerance_mm = 1.5;
  /// Clusters with fewer points than this fraction of the largest are removed; [0, 1].
  /// The largest cluster is always kept.
  double min_cluster_fraction = 0.05;
  /// Throw InvalidInput ("no bone found") when the largest cluster left has fewer points; >= 1.
  std::int64_t min_bone_points = 200;
};

/// Throws InvalidInput naming the first option out of range, e.g.
/// "CleanOptions::growth_radius_mm must be a finite number > 0, got 0".
void check_options(const CleanOptions& options);

/// One plasticine blob removed (or given back as a leak).
struct CleanBlob {
  std::int64_t n_foot_points = 0;  ///< points of its foot on the slab
  std::int64_t n_points = 0;       ///< points grown from the foot, foot included
  double max_height_mm = 0;        ///< highest point above the support plane [mm]
  bool leaked = false;             ///< true: more than max_blob_fraction, given back (kept)
};

/// What clean_scan() did. Every count is a number of points; the rule counts are disjoint and
/// sum to n_input together with n_kept.
struct CleanResult {
  /// #n_input: the rule that removed each input point, CleanRule::Kept for the kept ones.
  std::vector<std::uint8_t> removed_by;
  /// Indices of the kept input points, ascending (to compare with per-point truth).
  std::vector<std::int64_t> kept;
  /// The kept points (positions, normals, colours and scalar fields of the input, same order).
  PointCloud cloud;

  std::int64_t n_input = 0;
  std::int64_t n_kept = 0;
  /// Points removed by each rule, indexed by CleanRule (index 0: the kept count).
  std::array<std::int64_t, kCleanRuleCount> n_by_rule{};

  // The support plane (valid when slab_found).
  bool slab_found = false;
  /// The support plane in the cloud's frame: points x with slab_normal · x = slab_offset_mm;
  /// unit normal pointing toward the bone (the side holding most points off the plane).
  Eigen::Vector3d slab_normal = Eigen::Vector3d::UnitZ();
  double slab_offset_mm = 0;
  /// Points within plane_threshold_mm of the refined best plane (also set when it was refused).
  std::int64_t n_slab_inliers = 0;
  double slab_rms_mm = 0;           ///< RMS distance of those inliers to the plane [mm]
  /// Share of the points off the best plane that project into its inliers' extent (also set
  /// when that plane was refused as a support).
  double slab_footprint_fraction = 0;
  int ransac_iterations = 0;        ///< iterations PCL's RANSAC ran
  std::int64_t n_ransac_points = 0; ///< points in the RANSAC subsample

  // The plasticine.
  std::vector<CleanBlob> blobs;  ///< in order of their lowest foot point index

  // The clusters (after the plasticine rule).
  int n_clusters = 0;                  ///< Euclidean clusters among the points left
  std::int64_t n_bone_cluster_points = 0;  ///< points of the largest cluster

  // Wall-clock timings [s] (not deterministic; everything else is).
  double crop_s = 0, slab_s = 0, plasticine_s = 0, cluster_s = 0, total_s = 0;

  Diagnostics diagnostics;  ///< e.g. "recon.clean.no_slab", "recon.clean.plasticine_leak"
};

/// Removes the support slab, the plasticine blobs and stray clusters from one scan pass.
///
/// @param cloud #P×3 positions [mm], with #P×3 unit normals facing the scanner unless
///              options.remove_plasticine is false; any frame (the slab is found, not assumed).
/// Deterministic: same cloud, same options, same result (timings aside), whatever the thread
/// count. Throws InvalidInput for an empty cloud, non-finite coordinates or normals, bad options,
/// missing normals when plasticine is to be removed, and "no bone found" when no point is left
/// above the support plane or the largest cluster has fewer than min_bone_points points.
/// Complexity: O(n log n) (k-d tree) plus O(n k) radius queries, k points per neighbourhood.
CleanResult clean_scan(const PointCloud& cloud, const CleanOptions& options = {});

}  // namespace osteon::recon
