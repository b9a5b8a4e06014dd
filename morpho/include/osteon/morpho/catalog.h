// osteon::morpho: the catalog of standard long-bone measurements (femur, tibia, humerus) computed
// from a bone surface in its canonical frame (docs/morpho.md, "Catalog"). Each entry names its
// published definition (Martin & Saller 1957 "M#", Moore-Jansen, Ousley & Jantz 1994 /
// Buikstra & Ubelaker 1994 "MJ#") and the Goldman Osteometric Data Set column it maps to.
//
// Anatomical directions. The pose (pose.h) gives the long axis, but its sign comes from a third
// moment, which knows nothing of anatomy. So the catalog decides them from the shape, and says
// how (CatalogFrame):
//  - proximal end: femur and humerus: the end carrying a head (a sphere fitted to the end's cap
//    grows, over the mesh, to cover a large part of a sphere; the other end's does not); tibia:
//    the wider end (the plateau). Or a landmark `head` (femur, humerus) / `proximal` (any bone).
//  - mediolateral (ML) axis: the direction of the largest breadth of the epiphysis that defines
//    it (femur, humerus: the distal end, the epicondyles; tibia: the proximal end, the
//    condyles), or the line through landmarks `medial_epicondyle` and `lateral_epicondyle`
//    (femur, humerus) / `medial_condyle` and `lateral_condyle` (tibia). AP = long axis × ML.
//  - Every catalog value is an extent or a diameter, so it needs the ML *axis* but never the
//    sign of ML or AP. The side (left/right, which mirrors the bone) is not used for any value;
//    it only picks the Goldman column (L... or R...).
// A measurement whose end or axis cannot be decided (a symmetric shape, two ends alike, no
// dominant breadth) has no value and a reason: it is never computed with a guessed direction.
#pragma once

#include <Eigen/Core>

#include <optional>
#include <string>
#include <vector>

#include "osteon/core/diagnostic.h"
#include "osteon/core/mesh.h"
#include "osteon/morpho/landmark.h"
#include "osteon/morpho/measurements.h"
#include "osteon/morpho/pose.h"

namespace osteon::morpho {

enum class Bone { Femur, Tibia, Humerus };
/// "femur", "tibia", "humerus".
const char* to_string(Bone bone);
/// From "femur" / "tibia" / "humerus" (case-insensitive); nullopt otherwise.
std::optional<Bone> parse_bone(const std::string& text);

enum class Side { Unknown, Left, Right };
/// "unknown", "left", "right".
const char* to_string(Side side);
/// From "L", "R", "left", "right" (case-insensitive); nullopt otherwise.
std::optional<Side> parse_side(const std::string& text);

/// One measurement of the catalog (static: what it is, not its value on a bone).
struct CatalogEntry {
  std::string id;          ///< e.g. "femur.maximum_length"
  Bone bone = Bone::Femur;
  std::string name;        ///< e.g. "Maximum length"
  std::string definition;  ///< the published definition, in our words
  std::string citation;    ///< e.g. "Moore-Jansen et al. 1994 #60; Martin & Saller 1957 M1"
  /// Goldman column without the side letter (e.g. "FML": LFML / RFML), "" when Goldman has none.
  std::string goldman_column;
  std::string goldman_note;  ///< where our definition and Goldman's differ ("" when they agree)
  std::string method;        ///< how osteon computes it from the surface
  std::string unit = "mm";
  bool needs_proximal_end = false;  ///< needs to know which end is proximal
  bool needs_ml_axis = false;       ///< needs the mediolateral axis
};

/// Every entry, femur, then tibia, then humerus, in a fixed order.
const std::vector<CatalogEntry>& catalog_entries();
/// The entries of one bone, in catalog order.
std::vector<CatalogEntry> catalog_entries(Bone bone);
/// The Goldman column of `entry` for `side` ("LFML"), or "" (no column, or side Unknown).
std::string goldman_column(const CatalogEntry& entry, Side side);

struct CatalogOptions {
  Bone bone = Bone::Femur;
  Side side = Side::Unknown;  ///< picks the Goldman column only (see the header comment)
  /// Landmarks in the mesh's frame [mm]; recognised names: head, proximal, medial_epicondyle,
  /// lateral_epicondyle, medial_condyle, lateral_condyle (others are ignored). Missing ones are
  /// ignored.
  std::optional<LandmarkList> landmarks;
  /// Turning allowed on the board when maximising the maximum length [deg] (BoardLengthOptions).
  double max_tilt_deg = 10;
  /// Names the input in messages, e.g. "mesh 'femur.ply'".
  std::string name;
};

/// One measurement of one bone.
struct CatalogMeasurement {
  std::string id;    ///< CatalogEntry::id
  std::string name;  ///< CatalogEntry::name
  std::optional<double> value_mm;
  std::string unit = "mm";
  std::string method;      ///< CatalogEntry::method, plus how the directions were decided
  std::string definition;  ///< CatalogEntry::citation + ": " + definition
  std::string goldman_column;  ///< with the side letter ("LFML"); base name ("FML") when side is unknown; "" if none
  std::string reason;          ///< why value_mm is empty ("" when it has a value)
};

/// How the anatomical directions were decided.
struct CatalogFrame {
  PoseResult pose;
  /// Unit long axis pointing proximally (world), when the proximal end was decided; else pose
  /// axis 1 (sign from the third moment) and proximal_decided = false.
  Eigen::Vector3d long_axis = Eigen::Vector3d::UnitZ();
  bool proximal_decided = false;
  std::string proximal_rule;  ///< "head_sphere", "wider_end", "landmark 'head'", ... or why undecided
  /// Unit ML axis ⊥ long_axis (world; sign arbitrary), when decided.
  std::optional<Eigen::Vector3d> ml_axis;
  std::string ml_rule;  ///< "widest_breadth_distal", "landmarks", ... or why undecided
  double axial_length_mm = 0;  ///< extent along pose axis 1 (the 50% level is from it)
  /// The head sphere (femur, humerus) when one was found at the proximal end.
  std::optional<SphereFitResult> head;
  double head_coverage = 0;  ///< fraction of the head sphere's solid angle its region covers
};

struct CatalogResult {
  CatalogFrame frame;
  std::vector<CatalogMeasurement> measurements;  ///< catalog_entries(bone) order
  Diagnostics diagnostics;  ///< pose and section diagnostics, catalog.* decisions
};

/// The catalog of `options.bone` measured on `bone` (a mesh in mm, closed or not). Values not
/// defined for this input (undecidable direction, no closed midshaft section, no head found)
/// have no value and a reason. Throws InvalidInput for an invalid mesh (mesh_pose) or options.
std::vector<CatalogMeasurement> measure_catalog(const TriMesh& bone, const CatalogOptions& options);

/// The same, with the frame decisions and diagnostics.
CatalogResult measure_catalog_detailed(const TriMesh& bone, const CatalogOptions& options);

}  // namespace osteon::morpho
