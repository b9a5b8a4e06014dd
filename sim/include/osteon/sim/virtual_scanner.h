// osteon::sim: a deterministic virtual laser scanner that turns a bone mesh into realistic
// multi-pass scans with known truth (docs/sim.md describes the model and every parameter).
//
// Scene (table frame, mm): the support slab is the plane z = 0 (a finite rectangle), the bone
// rests with its long axis along x and its lowest point gap_mm above the slab, held by
// plasticine blobs (squashed spheroids touching both). Pass k turns the bone by k * 360/N
// degrees about its long axis (N = 2: 0 and 180 degrees, the source paper's protocol) and
// re-rests it. Each pass is seen from viewpoints on a hemisphere above the table; every
// viewpoint casts a regular grid of rays (Embree, first hit wins: that is the line-of-sight
// occlusion), drops grazing hits, adds Gaussian noise along the beam and a few outliers, and
// reports the points in the pass's own frame, an unknown random rigid pose as real passes have.
//
// Determinism: ray r (a global id over passes, views and grid cells) draws from
// rng_for(seed, r) only, and points are kept in ray-id order, so the output is bit-identical
// for any thread count.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <array>
#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include "osteon/core/diagnostic.h"
#include "osteon/core/landmarks.h"
#include "osteon/core/mesh.h"

namespace osteon::sim {

/// What a scan point is (PassTruth::label). An outlier keeps the surface its beam hit in
/// PassTruth::surface.
enum class ScanLabel : std::uint8_t { Bone = 0, Slab = 1, Plasticine = 2, Outlier = 3 };
inline constexpr int kScanLabelCount = 4;
/// "bone", "slab", "plasticine", "outlier".
std::string_view to_string(ScanLabel label);

/// Every parameter of the simulation. Angles in radians (the CLI takes degrees).
/// check_options() documents and enforces each range.
struct ScanSimOptions {
  std::uint64_t seed = 0;  ///< same seed, same output (bit for bit)
  int n_passes = 2;        ///< [1, 64]; pass k is turned by k * 2 pi / n_passes about the long axis

  // The sensor.
  /// Ray spacing [mm] on each viewpoint's target plane (the plane through the scene centre
  /// facing the viewpoint), so about the point spacing on the bone for that view; > 0.
  /// The density knob: halving it gives four times the points.
  double spacing_mm = 0.5;
  /// Standard deviation of the range noise along the beam [mm]; >= 0. 0.035 mm is the FARO
  /// ScanArm's stated precision (the source paper's scanner).
  double noise_sigma_mm = 0.035;
  /// The along-beam noise is a normal truncated at +- this many sigmas (by rejection), so that
  /// no non-outlier point is farther than noise_truncation_sigmas * noise_sigma_mm from the
  /// surface; >= 1, +infinity for an untruncated normal. At 4 the standard deviation is
  /// 0.9995 * noise_sigma_mm.
  double noise_truncation_sigmas = 4.0;
  /// Probability that a ray's point is an outlier [0, 1]: pushed along the beam by a distance
  /// uniform in [outlier_min_offset_mm, outlier_max_offset_mm], toward or away from the
  /// scanner with probability 1/2 each (multi-path and edge returns), on top of the noise.
  double outlier_fraction = 0.001;
  double outlier_min_offset_mm = 1.0;   ///< > 0
  double outlier_max_offset_mm = 10.0;  ///< >= outlier_min_offset_mm
  /// Hits whose angle between the beam and the surface normal exceeds this are dropped (no
  /// return at grazing incidence) [rad]; in (0, pi/2). Default 80 degrees.
  double max_incidence_rad = 80.0 * 3.14159265358979323846 / 180.0;

  // The viewpoints.
  /// Distance [mm] from the scene's bounding sphere (bone, blobs and slab margin) to every
  /// viewpoint; > 0. Measured from the sphere, not the centre, so that every viewpoint sees the
  /// whole scene whatever the bone's size.
  double standoff_mm = 200.0;
  /// Elevations of the viewpoint rings above the table [rad], each in (0, pi/2]; pi/2 is a
  /// single viewpoint straight above the scene centre.
  std::vector<double> view_elevations_rad = {35.0 * 3.14159265358979323846 / 180.0,
                                             65.0 * 3.14159265358979323846 / 180.0,
                                             90.0 * 3.14159265358979323846 / 180.0};
  /// Viewpoints per ring below pi/2, equally spaced in azimuth; ring i is rotated by
  /// i * pi / azimuths_per_elevation so that rings interleave; [1, 360].
  int azimuths_per_elevation = 6;

  // The support.
  double gap_mm = 4.0;  ///< height of the bone's lowest point above the slab [mm]; > 0
  int n_blobs = 3;      ///< plasticine blobs under the bone; [0, 16] (0: the bone floats)
  /// Horizontal semi-axis of each blob [mm]; > 0. A blob under a high part of the bone is
  /// widened to its half height, so that no blob is taller than wide.
  double blob_radius_mm = 6.0;
  /// How deep each blob is pressed into the bone and into the slab [mm], so that it touches
  /// both; [0, gap_mm).
  double blob_embed_mm = 0.5;
  /// Width of the band of support scanned around bone and blobs [mm]; >= 0. Each viewpoint
  /// casts rays only through the image of bone and blobs on its target plane grown by this
  /// (as an operator sweeps the bone, not the whole table), so slab points form a band around
  /// the bone's outline, wider behind it where the rays pass over the bone.
  double slab_margin_mm = 8.0;

  // The pass frames.
  /// Each pass is reported in its own frame, pass_from_table = a seeded random rigid motion
  /// (uniform random rotation, translation uniform in a cube of half side
  /// max_pass_translation_mm). false: pass frame = table frame.
  bool randomize_pass_frames = true;
  double max_pass_translation_mm = 300.0;  ///< [mm]; >= 0

  /// Refuse a run that would cast more rays than this in one pass (spacing_mm far too small
  /// for the scene); > 0.
  std::int64_t max_rays_per_pass = 400'000'000;
};

/// Throws InvalidInput naming the first option that is out of range, with its value, e.g.
/// "ScanSimOptions::spacing_mm must be > 0, got -1".
void check_options(const ScanSimOptions& options);

/// Per-point truth of one pass, kept apart from the scan (a real scan has no labels). Every
/// array has one entry per point of ScanPass::cloud, in the same order.
struct PassTruth {
  std::vector<std::uint8_t> label;        ///< ScanLabel value
  std::vector<std::uint8_t> surface;      ///< surface the beam hit: 0 bone, 1 slab, 2 plasticine
  std::vector<std::int32_t> view;         ///< viewpoint index (row of ScanPass::viewpoints_pass_mm)
  std::vector<std::int32_t> source_face;  ///< hit bone triangle (row of the input F), or -1
  std::vector<std::uint64_t> ray_id;      ///< global ray id, the RNG stream of the point
  Points3 P_true;                         ///< #P×3 noise-free hit on the scene meshes, pass frame [mm]
  /// #P signed displacement along the unit beam direction d [mm]: P = P_true + offset * d
  /// (positive: away from the scanner); noise plus the outlier push.
  Eigen::VectorXd beam_offset_mm;
};

/// One plasticine blob: an oblate spheroid (or a sphere) with a vertical polar axis.
struct Blob {
  Eigen::Vector3d centre_table_mm = Eigen::Vector3d::Zero();
  Eigen::Vector3d semi_axes_mm = Eigen::Vector3d::Zero();  ///< (a, a, c), table axes
  TriMesh mesh_pass;                                       ///< the scanned mesh, in the pass frame
};

/// One scan pass with its truth.
struct ScanPass {
  int index = 0;                            ///< 0-based (files are named from 1)
  double rotation_about_long_axis_rad = 0;  ///< index * 2 pi / n_passes
  /// The scan: P (#P×3) and unit normals N, in the pass frame [mm]. Normals are the true
  /// surface normals at the noise-free hit, on the scanner's side of the hit triangle (the
  /// outward normal for a closed mesh); interpolated vertex normals can lean a few degrees past
  /// perpendicular to the beam near silhouettes (docs/sim.md). No scalars.
  PointCloud cloud;
  PassTruth truth;

  Eigen::Isometry3d table_from_mesh = Eigen::Isometry3d::Identity();
  Eigen::Isometry3d pass_from_table = Eigen::Isometry3d::Identity();
  Eigen::Isometry3d pass_from_mesh = Eigen::Isometry3d::Identity();  ///< maps the input mesh onto the scan
  Eigen::Isometry3d mesh_from_pass = Eigen::Isometry3d::Identity();  ///< undoes the pose: scan -> mesh frame

  /// The slab plane in the pass frame: points x with slab_normal_pass . x = slab_offset_mm;
  /// the unit normal points up, toward the bone.
  Eigen::Vector3d slab_normal_pass = Eigen::Vector3d::UnitZ();
  double slab_offset_mm = 0;
  TriMesh slab_pass;  ///< the slab rectangle (2 triangles), pass frame
  std::vector<Blob> blobs;

  Points3 viewpoints_pass_mm;  ///< #views×3 beam origins, pass frame
  Points3 landmarks_pass_mm;   ///< #L×3 the input landmarks in the pass frame (rows as given)

  std::array<std::int64_t, kScanLabelCount> n_points_by_label{};  ///< indexed by ScanLabel
  std::int64_t n_rays = 0;                                        ///< rays cast
  std::int64_t n_rays_missed = 0;                                 ///< rays that hit nothing
  std::int64_t n_rays_grazing = 0;                                ///< hits dropped by max_incidence_rad
};

struct ScanSimResult {
  std::vector<ScanPass> passes;
  /// Area-weighted surface centroid of the input mesh [mm] and its principal axes (columns,
  /// descending variance; signs by positive third moment, det = +1). Column 0 is the long axis.
  Eigen::Vector3d centroid_mesh_mm = Eigen::Vector3d::Zero();
  Eigen::Matrix3d principal_axes_mesh = Eigen::Matrix3d::Identity();
  std::int64_t n_boundary_edges = 0;      ///< of the input mesh (0 for a closed mesh)
  std::int64_t n_non_manifold_edges = 0;  ///< of the input mesh
  /// E.g. "sim.open_mesh" (the mesh was scanned anyway), "sim.unit" (implausible extent).
  Diagnostics diagnostics;
};

/// Simulates options.n_passes scan passes of `bone` (#V×3 mm, #F×3 CCW from outside).
///
/// An open or non-manifold mesh is scanned all the same (a scanner only needs first hits), with
/// a "sim.open_mesh" diagnostic giving the boundary and non-manifold edge counts: its back faces
/// can be seen through the holes and "inside" is undefined, so metrics that need a closed
/// surface must refuse it downstream.
/// Throws InvalidInput for an invalid mesh (validate()), no faces, zero area, bad options or
/// landmarks with a wrong shape; DependencyError when Embree fails.
/// Complexity: O(rays) per pass with rays ~ views * (scanned area / spacing_mm^2).
ScanSimResult simulate_scan(const TriMesh& bone, const ScanSimOptions& options = {},
                            const LandmarkSet& landmarks = {});

}  // namespace osteon::sim
