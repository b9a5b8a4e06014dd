// Skeleton scene: manifest reader, assembly in the ground frame, OBJ / PLY and transform table
// (skeleton.h; docs/morpho.md, "Skeleton scene").
#include "osteon/morpho/skeleton.h"

#include <Eigen/Geometry>
#include <Eigen/LU>
#include <nlohmann/json.hpp>

#include <algorithm>
#include <cctype>
#include <charconv>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <limits>
#include <set>
#include <string>
#include <vector>

#include "osteon/core/atomic_file.h"
#include "osteon/core/error.h"
#include "osteon/core/io.h"

namespace osteon::morpho {
namespace {

namespace fs = std::filesystem;
using json = nlohmann::json;

// Shortest decimal that reads back to the same double.
std::string number(double x) {
  char buffer[64];
  const auto result = std::to_chars(buffer, buffer + sizeof buffer, x);
  return std::string(buffer, result.ptr);
}

std::string matrix_numbers(const Eigen::Matrix4d& m, const char* separator) {
  std::string s;
  for (int r = 0; r < 4; ++r) {
    for (int c = 0; c < 4; ++c) s += (r + c == 0 ? "" : separator) + number(m(r, c));
  }
  return s;
}

class Reader {
 public:
  Reader(std::string path, double tolerance) : path_(std::move(path)), tolerance_(tolerance) {
    const fs::path folder = fs::path(path_).parent_path();
    folder_ = folder.empty() ? fs::path(".") : folder;
  }

  [[noreturn]] void fail(const std::string& pointer, const std::string& problem) const {
    throw FileError(path_.empty() ? std::string("skeleton scene") : path_, pointer, problem);
  }

  void keys(const json& object, const std::string& pointer, const std::vector<std::string>& allowed) const {
    if (!object.is_object()) fail(pointer.empty() ? "/" : pointer, "must be an object");
    for (const auto& [key, value] : object.items()) {
      if (std::find(allowed.begin(), allowed.end(), key) != allowed.end()) continue;
      std::string list;
      for (const std::string& a : allowed) list += (list.empty() ? "" : ", ") + a;
      fail(pointer + "/" + key, "unknown key (allowed here: " + list + ")");
    }
  }

  std::string text(const json& v, const std::string& pointer, bool allow_empty = false) const {
    if (!v.is_string()) fail(pointer, "must be a string, got " + v.dump());
    if (!allow_empty && v.get<std::string>().empty()) fail(pointer, "must not be empty");
    return v.get<std::string>();
  }

  Eigen::Matrix4d matrix(const json& v, const std::string& pointer) const {
    Eigen::Matrix4d m;
    bool ok = v.is_array() && v.size() == 4;
    for (std::size_t r = 0; ok && r < 4; ++r) {
      ok = v[r].is_array() && v[r].size() == 4;
      for (std::size_t c = 0; ok && c < 4; ++c) {
        ok = v[r][c].is_number();
        if (ok) m(static_cast<int>(r), static_cast<int>(c)) = v[r][c].get<double>();
      }
    }
    if (!ok) fail(pointer, "must be a 4x4 matrix: an array of 4 rows of 4 numbers (row-major)");
    try {
      check_rigid(m, "matrix", tolerance_);
    } catch (const InvalidInput& e) {
      fail(pointer, std::string(e.what()).substr(std::string("matrix: ").size()));
    }
    return m;
  }

  SkeletonScene scene(std::string_view text_in) const {
    const json doc = json::parse(text_in, nullptr, /*allow_exceptions=*/false);
    if (doc.is_discarded()) fail("", "is not valid JSON");
    keys(doc, "", {"schema", "description", "subject", "bones"});
    if (!doc.contains("schema")) fail("/schema", "missing (expected \"osteon.skeleton/1\")");
    if (doc["schema"] != "osteon.skeleton/1") fail("/schema", "must be \"osteon.skeleton/1\", got " + doc["schema"].dump());
    SkeletonScene s;
    s.path = path_;
    if (doc.contains("description")) s.description = text(doc["description"], "/description", true);
    if (doc.contains("subject")) {
      const json& j = doc["subject"];
      keys(j, "/subject", {"id", "age_at_death", "sex", "origin"});
      if (j.contains("id")) s.subject.id = text(j["id"], "/subject/id");
      if (j.contains("age_at_death")) {
        const json& a = j["age_at_death"];
        if (!a.is_number() || !(a.get<double>() >= 0 && a.get<double>() <= 130)) {
          fail("/subject/age_at_death", "must be an age in years in [0, 130], got " + a.dump());
        }
        s.subject.age_at_death = a.get<double>();
      }
      if (j.contains("sex")) {
        s.subject.sex = text(j["sex"], "/subject/sex");
        if (s.subject.sex != "F" && s.subject.sex != "M" && s.subject.sex != "U") {
          fail("/subject/sex", "must be \"F\", \"M\" or \"U\", got " + j["sex"].dump());
        }
      }
      if (j.contains("origin")) s.subject.origin = text(j["origin"], "/subject/origin");
    }
    if (!doc.contains("bones")) fail("/bones", "missing (an array of bones)");
    if (!doc["bones"].is_array() || doc["bones"].empty()) fail("/bones", "must be a non-empty array of bones");
    std::set<std::string> names;
    for (std::size_t i = 0; i < doc["bones"].size(); ++i) {
      const std::string at = "/bones/" + std::to_string(i);
      const json& b = doc["bones"][i];
      keys(b, at, {"name", "side", "mesh", "ground_from_mesh", "ground_from_bone", "notes"});
      SkeletonBoneEntry e;
      if (!b.contains("name")) fail(at + "/name", "missing");
      e.name = text(b["name"], at + "/name");
      if (std::any_of(e.name.begin(), e.name.end(), [](unsigned char ch) { return std::isspace(ch) || ch < 32; })) {
        fail(at + "/name", "must not contain whitespace (it is the OBJ object name), got " + b["name"].dump());
      }
      if (!names.insert(e.name).second) fail(at + "/name", "repeats the bone name '" + e.name + "'");
      if (b.contains("side")) {
        e.side = text(b["side"], at + "/side");
        if (e.side != "L" && e.side != "R" && e.side != "M") {
          fail(at + "/side", "must be \"L\", \"R\" or \"M\" (midline), got " + b["side"].dump());
        }
      }
      if (b.contains("notes")) e.notes = text(b["notes"], at + "/notes", true);
      if (!b.contains("mesh")) fail(at + "/mesh", "missing (the bone's mesh file)");
      e.mesh = text(b["mesh"], at + "/mesh");
      const fs::path p(e.mesh);
      e.mesh_path = (p.is_absolute() ? p : folder_ / p).lexically_normal().string();
      std::error_code ec;
      if (!fs::is_regular_file(e.mesh_path, ec)) {
        throw FileError(e.mesh_path, "", "bone mesh not found (" + at + "/mesh of " + path_ + ")");
      }
      const bool has_mesh_pose = b.contains("ground_from_mesh"), has_bone_pose = b.contains("ground_from_bone");
      if (has_mesh_pose == has_bone_pose) {
        fail(at, has_mesh_pose ? "gives both ground_from_mesh and ground_from_bone; give one"
                               : "needs a recorded pose: ground_from_mesh or ground_from_bone (4x4, row-major)");
      }
      e.recorded = has_mesh_pose ? RecordedPose::GroundFromMesh : RecordedPose::GroundFromBone;
      const char* key = has_mesh_pose ? "ground_from_mesh" : "ground_from_bone";
      e.pose = matrix(b[key], at + "/" + key);
      s.bones.push_back(std::move(e));
    }
    return s;
  }

 private:
  std::string path_;
  fs::path folder_;
  double tolerance_;
};

}  // namespace

const char* to_string(RecordedPose pose) {
  return pose == RecordedPose::GroundFromMesh ? "ground_from_mesh" : "ground_from_bone";
}

void check_rigid(const Eigen::Matrix4d& m, const std::string& what, double tolerance) {
  if (!m.allFinite()) throw InvalidInput(what + ": holds a NaN or infinite entry");
  if (m(3, 0) != 0 || m(3, 1) != 0 || m(3, 2) != 0 || m(3, 3) != 1) {
    throw InvalidInput(what + ": last row must be exactly 0 0 0 1 (a rigid motion), got " + number(m(3, 0)) + " " +
                       number(m(3, 1)) + " " + number(m(3, 2)) + " " + number(m(3, 3)));
  }
  const Eigen::Matrix3d R = m.topLeftCorner<3, 3>();
  const double orthonormality = (R.transpose() * R - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff();
  if (orthonormality > tolerance) {
    throw InvalidInput(what + ": the rotation block is not orthonormal (max |RᵀR − I| = " + number(orthonormality) +
                       ", tolerance " + number(tolerance) + "): not a rigid motion (scaling or shear?)");
  }
  const double det = R.determinant();
  if (det < 0) throw InvalidInput(what + ": the rotation block has determinant " + number(det) + ": a reflection, not a rigid motion");
  if (std::abs(det - 1) > tolerance) {
    throw InvalidInput(what + ": the rotation block has determinant " + number(det) + ", not +1 to " + number(tolerance));
  }
}

SkeletonScene read_skeleton_scene(const std::string& path, double rigid_tolerance) {
  return parse_skeleton_scene(read_file(path), path, rigid_tolerance);
}

SkeletonScene parse_skeleton_scene(std::string_view text, const std::string& path, double rigid_tolerance) {
  if (!(rigid_tolerance > 0 && rigid_tolerance < 0.1)) throw InvalidInput("rigid tolerance must be in (0, 0.1)");
  return Reader(path, rigid_tolerance).scene(text);
}

SkeletonResult assemble_skeleton(const SkeletonScene& scene) {
  if (scene.bones.empty()) throw InvalidInput("skeleton scene '" + scene.path + "' has no bone");
  SkeletonResult result;
  result.subject = scene.subject;
  result.scene_path = scene.path;
  result.min_z_mm = std::numeric_limits<double>::infinity();
  for (const SkeletonBoneEntry& entry : scene.bones) {
    const std::string what = "bone '" + entry.name + "'";
    check_rigid(entry.pose, what + " " + to_string(entry.recorded));
    GeometryData data = read_geometry(entry.mesh_path);
    if (data.mesh.n_faces() == 0) throw FileError(entry.mesh_path, "", "holds points only; a skeleton bone needs a mesh");
    for (const Diagnostic& d : data.diagnostics) result.diagnostics.push_back({d.code, entry.mesh_path + ": " + d.message});
    PoseOptions pose_options;
    pose_options.name = what + " ('" + entry.mesh_path + "')";
    const PoseResult pose = mesh_pose(data.mesh, pose_options);
    if (pose.method != PoseMethod::VolumeMoments) {
      result.diagnostics.push_back({"skeleton.not_closed", what + ": the mesh bounds no volume; its bone frame is "
                                                                   "from surface moments"});
    }
    PlacedBone placed;
    placed.entry = entry;
    placed.pose_method = pose.method;
    placed.source_vertices = data.mesh.n_vertices();
    placed.source_faces = data.mesh.n_faces();
    // mesh_from_bone = pose.world_from_bone (pose.h: "world" there is the mesh file's frame).
    if (entry.recorded == RecordedPose::GroundFromMesh) {
      placed.ground_from_mesh = entry.pose;
      placed.ground_from_bone = entry.pose * pose.world_from_bone;
    } else {
      placed.ground_from_bone = entry.pose;
      // bone_from_mesh = [A | −A c]: the exact inverse of a rigid motion, no general inversion.
      Eigen::Matrix4d bone_from_mesh = Eigen::Matrix4d::Identity();
      bone_from_mesh.topLeftCorner<3, 3>() = pose.axes;
      bone_from_mesh.topRightCorner<3, 1>() = -pose.axes * pose.centroid_mm;
      placed.ground_from_mesh = entry.pose * bone_from_mesh;
      placed.ground_from_mesh.row(3) << 0, 0, 0, 1;
    }
    const Eigen::Matrix3d R = placed.ground_from_mesh.topLeftCorner<3, 3>();
    const Eigen::Vector3d t = placed.ground_from_mesh.topRightCorner<3, 1>();
    placed.mesh = std::move(data.mesh);
    for (Eigen::Index i = 0; i < placed.mesh.V.rows(); ++i) {
      const Eigen::Vector3d v = R * placed.mesh.V.row(i).transpose() + t;
      placed.mesh.V.row(i) = v.transpose();
      result.min_z_mm = std::min(result.min_z_mm, v.z());
    }
    for (Eigen::Index i = 0; i < placed.mesh.N.rows(); ++i) {
      placed.mesh.N.row(i) = (R * placed.mesh.N.row(i).transpose()).transpose();
    }
    result.bones.push_back(std::move(placed));
  }
  if (result.min_z_mm < -1e-6) {
    result.diagnostics.push_back({"skeleton.below_ground", "the scene reaches " + number(-result.min_z_mm) +
                                                               " mm below the ground plane z = 0 (check the poses)"});
  }
  return result;
}

std::string skeleton_obj_text(const SkeletonResult& result) {
  std::string s;
  s += "# osteon skeleton scene (osteon.skeleton/1)\n";
  if (!result.scene_path.empty()) s += "# scene: " + result.scene_path + "\n";
  const Subject& subject = result.subject;
  s += "# subject: id=" + (subject.id.empty() ? std::string("-") : subject.id) +
       " age_at_death=" + (subject.age_at_death ? number(*subject.age_at_death) : std::string("-")) +
       " sex=" + (subject.sex.empty() ? std::string("-") : subject.sex) + "\n";
  s += "# origin: " + (subject.origin.empty() ? std::string("-") : subject.origin) + "\n";
  s += "# frame: ground (mm; ground plane z = 0, z up, x subject's left, y posterior)\n";
  s += "# bones: " + std::to_string(result.bones.size()) + "\n";
  for (const PlacedBone& b : result.bones) {
    s += "# bone " + b.entry.name + " side=" + (b.entry.side.empty() ? std::string("-") : b.entry.side) +
         " vertices=" + std::to_string(b.mesh.n_vertices()) + " faces=" + std::to_string(b.mesh.n_faces()) +
         " mesh=" + b.entry.mesh + "\n";
    s += "#   ground_from_mesh (row-major) " + matrix_numbers(b.ground_from_mesh, " ") + "\n";
  }
  Eigen::Index offset = 1;
  for (const PlacedBone& b : result.bones) {
    s += "o " + b.entry.name + "\n";
    for (Eigen::Index i = 0; i < b.mesh.V.rows(); ++i) {
      s += "v " + number(b.mesh.V(i, 0)) + " " + number(b.mesh.V(i, 1)) + " " + number(b.mesh.V(i, 2)) + "\n";
    }
    for (Eigen::Index f = 0; f < b.mesh.F.rows(); ++f) {
      s += "f " + std::to_string(b.mesh.F(f, 0) + offset) + " " + std::to_string(b.mesh.F(f, 1) + offset) + " " +
           std::to_string(b.mesh.F(f, 2) + offset) + "\n";
    }
    offset += b.mesh.V.rows();
  }
  return s;
}

std::string skeleton_table_csv(const SkeletonResult& result) {
  std::string s = "bone,side,mesh,transform";
  for (int r = 0; r < 4; ++r) {
    for (int c = 0; c < 4; ++c) s += ",m" + std::to_string(r) + std::to_string(c);
  }
  s += "\n";
  auto quoted = [](const std::string& x) {
    if (x.find_first_of(",\"\n") == std::string::npos) return x;
    std::string q = "\"";
    for (char ch : x) q += ch == '"' ? std::string("\"\"") : std::string(1, ch);
    return q + "\"";
  };
  for (const PlacedBone& b : result.bones) {
    const std::string head = quoted(b.entry.name) + "," + b.entry.side + "," + quoted(b.entry.mesh) + ",";
    s += head + "ground_from_mesh," + matrix_numbers(b.ground_from_mesh, ",") + "\n";
    s += head + "ground_from_bone," + matrix_numbers(b.ground_from_bone, ",") + "\n";
  }
  return s;
}

void write_skeleton_obj(const std::string& path, const SkeletonResult& result) {
  write_file_atomically(path, skeleton_obj_text(result));
}

namespace {

// Little-endian bytes whatever the host's order (shifts, not memcpy of the value).
void put_le(std::string& out, std::uint64_t bits, int bytes) {
  for (int i = 0; i < bytes; ++i) out.push_back(static_cast<char>((bits >> (8 * i)) & 0xffu));
}
void put_double(std::string& out, double x) {
  std::uint64_t bits;
  std::memcpy(&bits, &x, sizeof bits);
  put_le(out, bits, 8);
}
void put_int32(std::string& out, std::int64_t x) {
  put_le(out, static_cast<std::uint32_t>(static_cast<std::int32_t>(x)), 4);
}

// A header comment is one line.
std::string one_line(std::string s) {
  for (char& c : s) {
    if (c == '\n' || c == '\r') c = ' ';
  }
  return s;
}

}  // namespace

// Not core's write_mesh: it writes every scalar field as double, and the bone index is an int
// property here so that tools and scripts see a label, not a measurement.
std::string skeleton_ply_bytes(const SkeletonResult& result) {
  std::int64_t n_vertices = 0, n_faces = 0;
  for (const PlacedBone& b : result.bones) {
    n_vertices += b.mesh.n_vertices();
    n_faces += b.mesh.n_faces();
  }
  if (n_vertices > std::numeric_limits<std::int32_t>::max() || n_faces > std::numeric_limits<std::int32_t>::max()) {
    throw InvalidInput("skeleton PLY: " + std::to_string(n_vertices) + " vertices and " + std::to_string(n_faces) +
                       " faces do not fit PLY int indices");
  }
  const Subject& subject = result.subject;
  std::string h = "ply\nformat binary_little_endian 1.0\n";
  h += "comment osteon skeleton scene (osteon.skeleton/1)\n";
  if (!result.scene_path.empty()) h += "comment scene: " + one_line(result.scene_path) + "\n";
  h += "comment subject: id=" + (subject.id.empty() ? std::string("-") : one_line(subject.id)) +
       " age_at_death=" + (subject.age_at_death ? number(*subject.age_at_death) : std::string("-")) +
       " sex=" + (subject.sex.empty() ? std::string("-") : subject.sex) + "\n";
  h += "comment origin: " + (subject.origin.empty() ? std::string("-") : one_line(subject.origin)) + "\n";
  h += "comment frame: ground (mm; ground plane z = 0, z up, x subject's left, y posterior)\n";
  h += "comment bones: " + std::to_string(result.bones.size()) + " (vertex and face property bone = index below)\n";
  for (std::size_t i = 0; i < result.bones.size(); ++i) {
    // Bone names hold no whitespace (read_skeleton_scene refuses it): "bone <index> <name>" splits on blanks.
    h += "comment bone " + std::to_string(i) + " " + one_line(result.bones[i].entry.name) + "\n";
  }
  h += "element vertex " + std::to_string(n_vertices) + "\n";
  h += "property double x\nproperty double y\nproperty double z\nproperty int bone\n";
  h += "element face " + std::to_string(n_faces) + "\n";
  h += "property list uchar int vertex_indices\nproperty int bone\n";
  h += "end_header\n";
  std::string out = std::move(h);
  out.reserve(out.size() + static_cast<std::size_t>(n_vertices) * 28 + static_cast<std::size_t>(n_faces) * 17);
  for (std::size_t i = 0; i < result.bones.size(); ++i) {
    const TriMesh& m = result.bones[i].mesh;
    for (Eigen::Index v = 0; v < m.V.rows(); ++v) {
      for (int k = 0; k < 3; ++k) put_double(out, m.V(v, k));
      put_int32(out, static_cast<std::int64_t>(i));
    }
  }
  std::int64_t offset = 0;
  for (std::size_t i = 0; i < result.bones.size(); ++i) {
    const TriMesh& m = result.bones[i].mesh;
    for (Eigen::Index f = 0; f < m.F.rows(); ++f) {
      out.push_back(3);
      for (int k = 0; k < 3; ++k) put_int32(out, offset + m.F(f, k));
      put_int32(out, static_cast<std::int64_t>(i));
    }
    offset += m.V.rows();
  }
  return out;
}

void write_skeleton_ply(const std::string& path, const SkeletonResult& result) {
  write_file_atomically(path, skeleton_ply_bytes(result));
}

}  // namespace osteon::morpho
