// osteon::morpho: labels that outlive a mesh (issue 5): landmarks, regions and lines of one
// bone sample, stored once in a resolution-independent canonical file ("osteon.labels/1") and
// transferred onto any reconstruction of that sample (every level of detail, a Poisson mesh,
// the original point set).
//
// Canonical form (docs/morpho.md, "Labels"): positions in the sample's bone frame (the PCA
// frame of pose.h computed on the highest-resolution surface the labels were anchored on) [mm];
// a landmark is a point on that surface, a region is one or more closed boundary loops on it
// plus an optional interior seed (without a seed: the smaller-area side), a line is an open
// polyline on it. Nothing refers to a vertex or a face index, so any triangulation of the same
// surface receives the same labels: regions are re-cut along their boundary curves, and their
// areas are the exact areas inside the curves, not the sum of the faces that happen to lie
// inside.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>

#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "osteon/core/diagnostic.h"
#include "osteon/core/mesh.h"

namespace osteon::morpho {

inline constexpr const char* kLabelsSchema = "osteon.labels/1";
/// The reserved region name for surface that is not bone as it was (broken, eroded, glued):
/// a region is damaged if it is called `damaged` or has "damaged": true.
inline constexpr const char* kDamagedRegion = "damaged";

enum class LabelKind { Landmark, Region, Line };
/// "landmark", "region", "line".
const char* to_string(LabelKind kind);

struct Label {
  std::string name;  ///< unique in the file, not empty
  LabelKind kind = LabelKind::Landmark;
  std::string parent;  ///< "" = none; else the name of another label (no cycles)
  std::string notes;   ///< free text
  bool damaged = false;  ///< regions only; always true for the region called `damaged`
  Eigen::Vector3d point_bone_mm = Eigen::Vector3d::Zero();  ///< Landmark [mm, bone frame]
  std::vector<Points3> loops_bone_mm;  ///< Region: closed loops (#k x 3 each, k >= 3, last != first)
  std::optional<Eigen::Vector3d> seed_bone_mm;  ///< Region: a point inside [mm, bone frame]
  Points3 polyline_bone_mm;  ///< Line (#k x 3, k >= 2)
};

struct SampleLabels {
  std::string sample_id;
  /// Maps bone coordinates to the sample frame (the frame of the sample's mesh and scan files)
  /// [mm]: the canonical pose of the reference surface.
  Eigen::Isometry3d world_from_bone = Eigen::Isometry3d::Identity();
  std::string reference_surface;  ///< description (file name + sha256 + triangles)
  /// Optional structured identity of the reference surface ("" / 0 if unknown).
  std::string reference_file;
  std::string reference_sha256;
  std::int64_t reference_triangles = 0;
  std::vector<Label> labels;  ///< file order
  const Label* find(const std::string& name) const;
};

/// Reads a labels file. Throws FileError "<path>: <JSON pointer>: <problem>" for invalid JSON, a
/// wrong schema, unknown keys, wrong types, non-finite numbers, repeated or empty names, unknown
/// or cyclic parents, loops with < 3 points, lines with < 2 points, a non-rigid world_from_bone.
SampleLabels read_labels(const std::string& path);
/// The same from text; `name` names the file in messages.
SampleLabels parse_labels(std::string_view text, const std::string& name);
/// The canonical JSON text (numbers in shortest round-trip form: parse(format(x)) == x exactly).
std::string format_labels(const SampleLabels& labels);
/// Writes atomically (core/atomic_file.h). Throws InvalidInput if `labels` breaks a rule above.
void write_labels(const std::string& path, const SampleLabels& labels);
/// Throws InvalidInput ("<what>: <label>: problem") if `labels` breaks a rule of read_labels.
void validate(const SampleLabels& labels, const std::string& what);

enum class Placement {
  SampleFrame,  ///< the mesh is in the sample frame: bone -> mesh by labels.world_from_bone
  TargetPose,   ///< the mesh is anywhere: bone -> mesh by the mesh's own canonical pose (pose.h)
};

struct LabelTransferOptions {
  Placement placement = Placement::SampleFrame;  ///< SampleFrame: use labels.world_from_bone
  std::optional<Eigen::Isometry3d> world_from_bone;  ///< overrides both (e.g. one pose for all LODs)
  /// Boundary loops and lines are resampled at this fraction of the target's median edge length
  /// before projection (well below the edge length, so the curve crosses every face it passes).
  double resample_fraction = 0.25;
  /// Names the target in messages, e.g. "mesh 'lod3.ply'".
  std::string name;
};

struct MeshLandmark {
  std::string name;
  Eigen::Vector3d position_mm = Eigen::Vector3d::Zero();  ///< closest point on the mesh [mm]
  std::int64_t face = -1;  ///< face holding it
  double moved_mm = 0;     ///< distance from the placed canonical point to position_mm [mm]
};

struct MeshRegion {
  std::string name;
  bool damaged = false;
  std::vector<std::int64_t> faces;  ///< ascending; faces with at least half their area inside
  double area_mm2 = 0;              ///< exact area inside the boundary (partial faces clipped)
  /// Per face of the mesh (#F), the fraction of its area inside the region, in [0, 1]
  /// (0 or 1 except on the faces the boundary crosses).
  std::vector<double> face_fraction;
  /// The projected boundary curves on the mesh (closed: last point != first) [mm].
  std::vector<Points3> loops_mm;
  bool seeded = false;  ///< inside chosen by the seed (else: the smaller side)
};

struct MeshLine {
  std::string name;
  Points3 points_mm;                ///< the curve on the surface [mm]
  std::vector<std::int64_t> faces;  ///< face of each point (#points)
  double length_mm = 0;             ///< length of points_mm [mm]
  /// Every pair of consecutive points lies in the same face or in faces that share an edge or a
  /// vertex, so the polyline is a connected curve on the surface.
  bool connected = true;
};

struct MeshLabels {
  std::vector<MeshLandmark> landmarks;
  std::vector<MeshRegion> regions;
  std::vector<MeshLine> lines;
  Eigen::Isometry3d world_from_bone = Eigen::Isometry3d::Identity();  ///< the placement used
  double surface_area_mm2 = 0;  ///< total area of the target mesh
  Diagnostics diagnostics;
  const MeshRegion* find_region(const std::string& name) const;
  const MeshLandmark* find_landmark(const std::string& name) const;
  const MeshLine* find_line(const std::string& name) const;
};

/// Transfers canonical labels onto `mesh` (docs/morpho.md, "Labels"): landmarks to the closest
/// point, region boundaries resampled, projected and cut exactly into the mesh's faces, lines
/// projected as connected curves. Throws InvalidInput for an invalid mesh (no faces, non-finite)
/// or invalid labels; reports labels.region_empty / labels.line_disconnected / ... diagnostics.
MeshLabels transfer_labels(const SampleLabels& labels, const TriMesh& mesh, const LabelTransferOptions& options = {});

/// Per region of `on_surface` (same order), the indices (ascending) of the rows of `points`
/// whose closest face of `surface` (the mesh `on_surface` was transferred onto) is in the
/// region: inside fraction >= 1/2 for boundary faces.
std::vector<std::vector<std::int64_t>> region_points(const MeshLabels& on_surface, const TriMesh& surface,
                                                     const Points3& points);

/// Mesh labels back to canonical form (for the round trip, and to author labels on a mesh):
/// positions mapped to the bone frame by on_mesh.world_from_bone; names, parents, notes, seeds
/// and damaged flags taken from `like` (labels found in on_mesh but not in `like` get none).
/// Region loops are the projected boundary curves of on_mesh (MeshRegion::loops_mm).
SampleLabels anchor_labels(const MeshLabels& on_mesh, const TriMesh& mesh, const SampleLabels& like);

/// Input for make_labels: labels authored in the sample frame (e.g. Slicer markups on a mesh).
struct LabelSource {
  std::string name;
  LabelKind kind = LabelKind::Landmark;
  std::string parent, notes;
  bool damaged = false;
  Eigen::Vector3d point_mm = Eigen::Vector3d::Zero();  ///< Landmark [mm, sample frame]
  std::vector<Points3> loops_mm;                       ///< Region [mm, sample frame]
  std::optional<Eigen::Vector3d> seed_mm;              ///< Region [mm, sample frame]
  Points3 polyline_mm;                                 ///< Line [mm, sample frame]
};

struct MakeLabelsOptions {
  std::string sample_id;
  std::string reference_file;  ///< recorded as the reference surface's name
  std::string reference_sha256;
  /// Densify curves to at most this spacing [mm] before projecting them onto the surface (the
  /// stored points); 0 = a quarter of the median edge length of the surface.
  double max_spacing_mm = 0;
};

/// Anchors labels authored in the sample frame onto `surface` (the highest-resolution surface of
/// the sample): computes its canonical pose, projects landmarks, loops, seeds and lines onto it
/// and stores them in the bone frame. Throws InvalidInput for invalid sources (names, sizes).
SampleLabels make_labels(const std::vector<LabelSource>& sources, const TriMesh& surface,
                         const MakeLabelsOptions& options = {});

/// A curve markup of 3D Slicer (.mrk.json, type "ClosedCurve" or "Curve"): control points in
/// osteon's frame (LPS; RAS files negated in x and y), in file order.
struct SlicerCurve {
  std::string name;
  bool closed = false;
  Points3 points_mm;
};
/// Reads every ClosedCurve / Curve markup of a .mrk.json file. Throws FileError naming the file
/// and the JSON pointer for invalid content, and when the file holds no curve markup.
std::vector<SlicerCurve> read_slicer_curves(const std::string& path);
std::vector<SlicerCurve> parse_slicer_curves(std::string_view text, const std::string& name);

}  // namespace osteon::morpho
