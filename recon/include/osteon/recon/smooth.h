// osteon::recon: noise reduction and normals, the second step of the filter stage of the
// reconstruction pipeline (issue 4, stage 3), between the statistical outlier filter and Poisson.
//
// Smoothing (smooth_point_cloud):
// - jet: every point is projected onto the degree-2 polynomial height field (jet, Cazals &
//   Pouget 2005) fitted by least squares to its neighbours in their PCA frame; CGAL's
//   jet_smooth_point_set. Removes noise, rounds crests whose radius is under the neighbourhood.
// - bilateral: edge-aware projection of Huang, Wu, Gong, Cohen-Or, Ascher & Zhang 2013 ("Edge-aware
//   point set resampling", ACM TOG 32(1), EAR's denoising step); CGAL's bilateral_smooth_point_set.
//   Each point moves along the bilateral average of its neighbours' normals, by the weighted mean
//   of its offsets to their tangent planes; a neighbour weighs exp(-4 d^2 / r^2) (distance) times
//   exp(-((1 - n_i . n_j) / (1 - cos sharpness))^2) (normals), so that neighbours on the other
//   side of a crest hardly count. Positions and normals are both updated. Needs oriented normals.
// Normals (estimate_normals): kept, or re-estimated (jet or PCA over k neighbours; CGAL) and then
// oriented toward the normals already present, or by a minimum spanning tree (Hoppe et al. 1992;
// CGAL's mst_orient_normals), and finally made outward for a closed surface.
// docs/recon.md ("Filter: smoothing and normals") gives the defaults and what was measured.
#pragma once

#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include "osteon/core/diagnostic.h"
#include "osteon/core/mesh.h"

namespace osteon::recon {

enum class SmoothMethod {
  None,       ///< positions unchanged (the default of the pipeline: docs/recon.md says why)
  Jet,        ///< CGAL jet_smooth_point_set: polynomial (MLS-type) projection, not edge-aware
  Bilateral,  ///< CGAL bilateral_smooth_point_set: Huang et al. 2013, keeps crests
};
std::string_view to_string(SmoothMethod method);
/// "none", "jet", "bilateral" (exact, lower case); false for anything else.
bool parse_smooth_method(std::string_view text, SmoothMethod& method);

/// Every parameter of smooth_point_cloud(); check_options() enforces the ranges.
struct SmoothOptions {
  SmoothMethod method = SmoothMethod::None;
  /// Neighbours per point (the point itself included, as CGAL counts); an integer >= 3, and
  /// >= the jet's coefficient count ((d + 1)(d + 2) / 2, 6 for degree 2) for jet. With
  /// radius_mm > 0, at most k neighbours within the radius (k = 0 there: no limit).
  int k = 24;
  /// 0: the k nearest neighbours; > 0: the neighbours within this radius [mm] (closed ball,
  /// at least 3 by CGAL's fallback to the 3 nearest when the ball is empty); finite, >= 0.
  double radius_mm = 0;
  /// Jet: degree of the fitted polynomial, in [1, 4]; and of the Monge form, in [1, degree].
  int jet_degree = 2;
  /// Bilateral: normals further apart than about this angle hardly weigh on each other [deg];
  /// in (0, 90). Smaller keeps sharper crests and smooths less across them.
  double sharpness_angle_deg = 25;
  /// Times the method is applied (each pass from the previous one's output); an integer >= 1.
  /// CGAL's example applies bilateral 3 times; jet once.
  int iterations = 1;
};

/// Throws InvalidInput naming the first option out of range, e.g.
/// "SmoothOptions::k must be an integer >= 3, got 2".
void check_options(const SmoothOptions& options);

/// What smooth_point_cloud() did.
struct SmoothResult {
  /// The smoothed points, in input order: positions moved; normals: bilateral's updated ones
  /// (unit, their orientation kept), else the input's unchanged; colours and scalar fields kept.
  PointCloud cloud;
  /// #n_input: |p_out - p_in| per point [mm].
  Eigen::VectorXd displacement_mm;
  std::int64_t n_input = 0;
  std::int64_t n_moved = 0;      ///< points with displacement > 1e-9 mm
  double mean_displacement_mm = 0;
  double rms_displacement_mm = 0;
  double max_displacement_mm = 0;
  /// Bilateral: CGAL's mean squared movement of each iteration [mm^2] (its convergence
  /// measure); empty for the other methods.
  std::vector<double> iteration_mean_sq_move_mm2;
  /// Bilateral: mean angle between input and output normals [deg]; 0 otherwise.
  double mean_normal_change_deg = 0;
  double time_s = 0;  ///< wall clock [s] (the only non-deterministic field)
};

/// Smooths a cloud. method None returns it unchanged (with zero displacements).
///
/// @param cloud #P×3 positions [mm]; bilateral needs its normals (#P×3, any non-zero length,
///        consistently oriented: a neighbour whose normal points the other way gets no weight).
/// Deterministic and identical for any thread count: CGAL computes every point's new position
/// from the previous iteration's positions only, from k-d tree queries that do not depend on
/// the thread, and writes them after the parallel loop (tested, 1 vs 2 vs 4 threads).
/// Throws InvalidInput for an empty cloud, too few points (< k, or < 3), non-finite
/// coordinates or normals, missing or zero normals for bilateral, and bad options.
/// Complexity: O(n log n) for the tree, O(n k) fits per iteration (jet: a k×6 least squares).
SmoothResult smooth_point_cloud(const PointCloud& cloud, const SmoothOptions& options);

enum class NormalMethod {
  Keep,  ///< the cloud's normals as they are (they must exist)
  Jet,   ///< CGAL jet_estimate_normals: normal of the fitted degree-2 jet
  Pca,   ///< CGAL pca_estimate_normals: smallest principal axis of the neighbours
};
std::string_view to_string(NormalMethod method);
/// "keep", "jet", "pca"; false for anything else.
bool parse_normal_method(std::string_view text, NormalMethod& method);

enum class NormalOrientation {
  Auto,      ///< Existing when the cloud has normals, else Mst
  Existing,  ///< flip each new normal to agree with the cloud's old one (scanner normals)
  Mst,       ///< minimum spanning tree propagation (CGAL mst_orient_normals, k neighbours)
};
std::string_view to_string(NormalOrientation orientation);
/// "auto", "existing", "mst"; false for anything else.
bool parse_normal_orientation(std::string_view text, NormalOrientation& orientation);

/// Every parameter of estimate_normals(); check_options() enforces the ranges.
struct NormalOptions {
  NormalMethod method = NormalMethod::Keep;
  /// Neighbours of the fit (and of the MST's Riemannian graph); an integer >= 3 (>= 6 for jet).
  int k = 18;
  NormalOrientation orientation = NormalOrientation::Auto;
  /// After orienting: flip every normal when the flux sum_i n_i . (p_i - c) (c the centroid)
  /// is negative. For a closed surface sampled evenly this sum is about 3 V / (area per
  /// point) > 0 with outward normals (divergence theorem), so this makes a closed bone outward.
  bool outward = true;
};

/// Throws InvalidInput naming the first option out of range.
void check_options(const NormalOptions& options);

struct NormalResult {
  /// The cloud with unit normals (positions, colours, scalar fields unchanged, input order).
  PointCloud cloud;
  std::int64_t n_input = 0;
  /// Re-estimated normals more than 30 degrees from the old ones, sign ignored (0 without old
  /// normals): where the fit and the scanner disagree (crests, thin parts, noise).
  std::int64_t n_changed_over_30_deg = 0;
  /// Mst: points the tree did not reach (their normals are PCA/jet's, unoriented); 0 otherwise.
  std::int64_t n_unoriented = 0;
  bool flipped_outward = false;  ///< the outward rule flipped every normal
  /// Mean angle between the old and the new normals, sign ignored [deg]; NaN without old ones.
  double mean_change_deg = 0;
  double time_s = 0;  ///< wall clock [s]
  /// recon.normals.unoriented (the MST left points unoriented).
  Diagnostics diagnostics;
};

/// Keeps or re-estimates the normals of a cloud and orients them.
///
/// Keep: the normals must exist; they are normalised (and, with `outward`, flipped as a whole
/// when the flux is negative). Jet / Pca: estimated over k neighbours, then oriented.
/// Deterministic and identical for any thread count (per-point fits written after the loop;
/// the MST is serial). Throws InvalidInput for an empty cloud, fewer than k points, non-finite
/// values, Keep or Existing without normals, and bad options.
NormalResult estimate_normals(const PointCloud& cloud, const NormalOptions& options);

}  // namespace osteon::recon
