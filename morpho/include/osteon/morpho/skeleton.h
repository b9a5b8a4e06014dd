// osteon::morpho: a subject's bones placed in one fixed ground-plane frame from their recorded
// poses and assembled into one skeleton scene (docs/morpho.md, "Skeleton scene").
//
// Frames (all in millimetres):
//   mesh   the numbers of a bone's mesh file;
//   bone   the bone's canonical frame, as morpho::mesh_pose finds it for that mesh (origin at the
//          centroid, axes the principal axes, pose.h); mesh_from_bone = PoseResult::world_from_bone;
//   ground the scene's fixed frame: the ground plane is z = 0, z points up (superior for a
//          subject standing in the anatomical position), x to the subject's left and y posterior
//          (LPS axes, like osteon's landmark frame), origin a chosen point on the ground plane.
// A scene manifest (JSON, schema "osteon.skeleton/1") records per bone either ground_from_mesh
// or ground_from_bone (4×4, row-major, rigid); ground_from_mesh = ground_from_bone · bone_from_mesh.
#pragma once

#include <Eigen/Core>

#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "osteon/core/diagnostic.h"
#include "osteon/core/mesh.h"
#include "osteon/morpho/pose.h"

namespace osteon::morpho {

/// Who the bones belong to (the keys and ranges of the sample manifest's "subject").
struct Subject {
  std::string id;                      ///< "" if not recorded
  std::optional<double> age_at_death;  ///< years, in [0, 130]
  std::string sex;                     ///< "F", "M", "U" or "" (not recorded)
  std::string origin;                  ///< geographic origin, free text, "" if not recorded
};

/// Which frame a bone's recorded pose maps into the ground frame.
enum class RecordedPose {
  GroundFromMesh,  ///< the mesh file's numbers → ground
  GroundFromBone,  ///< the bone's canonical frame (mesh_pose of its mesh) → ground
};
/// "ground_from_mesh", "ground_from_bone".
const char* to_string(RecordedPose pose);

struct SkeletonBoneEntry {
  std::string name;       ///< unique in the scene, no whitespace (the OBJ object name)
  std::string side;       ///< "L", "R", "M" (midline) or "" (not recorded)
  std::string mesh;       ///< as written in the manifest
  std::string mesh_path;  ///< resolved against the manifest's folder (what is opened)
  RecordedPose recorded = RecordedPose::GroundFromMesh;
  Eigen::Matrix4d pose = Eigen::Matrix4d::Identity();  ///< the recorded matrix, rigid
  std::string notes;
};

struct SkeletonScene {
  std::string path;  ///< the manifest file ("" when parsed from memory without one)
  Subject subject;
  std::string description;
  std::vector<SkeletonBoneEntry> bones;  ///< at least one, manifest order
};

/// Largest |RᵀR − I| and |det R − 1| accepted for a rigid matrix, and exactly 0 0 0 1 as its
/// last row. Matrices written with 17 significant digits (as osteon writes them) pass; a
/// rotation typed with 6 decimals does not, on purpose: it would scale the bone.
inline constexpr double kDefaultRigidTolerance = 1e-9;

/// Throws InvalidInput "<what>: ..." unless `m` is a rigid motion: finite, last row 0 0 0 1,
/// rotation block orthonormal and det +1 to `tolerance` (the message gives the measured error).
void check_rigid(const Eigen::Matrix4d& m, const std::string& what, double tolerance = kDefaultRigidTolerance);

/// Reads a scene manifest. Throws FileError naming the manifest and the JSON pointer of the
/// problem: invalid JSON, wrong schema, unknown key, wrong type, a matrix that is not 4×4 or
/// not rigid (with the measured error), both or neither pose key, a repeated bone name, a mesh
/// file that does not exist (named by its resolved path).
SkeletonScene read_skeleton_scene(const std::string& path, double rigid_tolerance = kDefaultRigidTolerance);
/// The same from text; `path` names the manifest and resolves relative mesh paths.
SkeletonScene parse_skeleton_scene(std::string_view text, const std::string& path,
                                   double rigid_tolerance = kDefaultRigidTolerance);

struct PlacedBone {
  SkeletonBoneEntry entry;
  TriMesh mesh;                      ///< vertices in the ground frame (faces, normals rotated)
  Eigen::Index source_vertices = 0;  ///< vertex and face counts of the mesh file
  Eigen::Index source_faces = 0;
  Eigen::Matrix4d ground_from_mesh = Eigen::Matrix4d::Identity();  ///< what moved the vertices
  Eigen::Matrix4d ground_from_bone = Eigen::Matrix4d::Identity();  ///< the canonical frame in ground
  PoseMethod pose_method = PoseMethod::VolumeMoments;              ///< how the bone frame was found
};

struct SkeletonResult {
  Subject subject;
  std::string scene_path;
  std::vector<PlacedBone> bones;
  double min_z_mm = 0;  ///< lowest vertex of the scene (the ground plane is z = 0)
  /// skeleton.below_ground (a vertex below z = 0 by more than 1e-6 mm), skeleton.not_closed
  /// (a bone frame from surface moments), the meshes' own read diagnostics.
  Diagnostics diagnostics;
};

/// Reads every bone's mesh (millimetres), finds its canonical frame with mesh_pose, and places
/// it in the ground frame. Throws FileError naming the mesh for one that cannot be read or has
/// no faces; InvalidInput naming the bone for a pose that cannot be computed.
SkeletonResult assemble_skeleton(const SkeletonScene& scene);

/// The scene as one Wavefront OBJ: header comments (schema, subject, frame, one line per bone
/// with its ground_from_mesh), then per bone `o <name>`, its `v` lines (shortest round-trip
/// decimals) and `f` lines (1-based, global indices).
std::string skeleton_obj_text(const SkeletonResult& result);
/// The per-bone transform table, CSV: bone,side,mesh,transform,m00,...,m33 with two rows per
/// bone (transform = ground_from_mesh, then ground_from_bone), row-major.
std::string skeleton_table_csv(const SkeletonResult& result);
/// Writes the OBJ (skeleton_obj_text) atomically; throws FileError naming `path`.
void write_skeleton_obj(const std::string& path, const SkeletonResult& result);

/// The scene as one binary little-endian PLY: header comments as the OBJ's (schema, scene,
/// subject, origin, frame) plus one `comment bone <index> <name>` per bone (index into
/// result.bones); element vertex: double x y z (ground frame, exact), int bone; element face:
/// list uchar int vertex_indices (0-based, global), int bone. The bones' vertices follow one
/// another in scene order, so a bone's faces index only its own block. Throws InvalidInput when
/// the scene has more vertices or faces than a PLY int holds.
std::string skeleton_ply_bytes(const SkeletonResult& result);
/// Writes the PLY (skeleton_ply_bytes) atomically; throws FileError naming `path`.
void write_skeleton_ply(const std::string& path, const SkeletonResult& result);

}  // namespace osteon::morpho
