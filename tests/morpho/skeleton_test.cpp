// Skeleton scene on the Visible Human Female left leg (tibia, fibula, patella, talus: one
// subject, one body frame): every bone moved into its canonical frame (mesh_pose), its
// world_from_bone recorded as the pose, and the scene assembled from the canonical-frame meshes
// must give back the original vertices. Plus the OBJ layout and the refusals.
#include "osteon/morpho/skeleton.h"

#include "test_paths.h"

#include "osteon/core/error.h"
#include "osteon/core/io.h"
#include "osteon/morpho/pose.h"

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <cmath>
#include <cstdio>
#include <sstream>
#include <string>
#include <vector>

namespace osteon::morpho {
namespace {

const std::vector<std::string> kBones = {"tibia", "fibula", "patella", "talus"};

nlohmann::json matrix_json(const Eigen::Matrix4d& m) {
  nlohmann::json rows = nlohmann::json::array();
  for (int r = 0; r < 4; ++r) rows.push_back({m(r, 0), m(r, 1), m(r, 2), m(r, 3)});
  return rows;
}

struct Leg {
  std::vector<TriMesh> original;
  std::vector<Eigen::Matrix4d> world_from_bone;
  std::string scene_text;  // canonical meshes, ground_from_<key> = world_from_bone
};

// Writes the canonical-frame meshes into `dir` and a scene recording `key` for each.
Leg canonical_leg(const test::TempDir& dir, const std::string& key) {
  Leg leg;
  nlohmann::json scene;
  scene["schema"] = "osteon.skeleton/1";
  scene["subject"] = {{"id", "VHF"}, {"age_at_death", 59}, {"sex", "F"}, {"origin", "USA"}};
  scene["bones"] = nlohmann::json::array();
  for (const std::string& b : kBones) {
    TriMesh mesh = read_mesh(test::fixture_path("bones/" + b + "_L_VHF.ply"));
    const PoseResult pose = mesh_pose(mesh);
    TriMesh canonical = mesh;
    for (Eigen::Index i = 0; i < mesh.V.rows(); ++i) {
      canonical.V.row(i) = to_bone(pose, mesh.V.row(i).transpose()).transpose();
    }
    write_mesh(dir.file(b + "_canonical.ply"), canonical);  // binary double: exact
    leg.original.push_back(std::move(mesh));
    leg.world_from_bone.push_back(pose.world_from_bone);
    scene["bones"].push_back({{"name", b + "_L"}, {"side", "L"}, {"mesh", b + "_canonical.ply"},
                              {key, matrix_json(pose.world_from_bone)}});
  }
  leg.scene_text = scene.dump(1);
  return leg;
}

double max_coordinate(const TriMesh& m) { return m.V.cwiseAbs().maxCoeff(); }

TEST(Skeleton, CanonicalMeshesWithRecordedPosesReproduceTheLeg) {
  test::TempDir dir;
  for (const std::string key : {"ground_from_mesh", "ground_from_bone"}) {
    const Leg leg = canonical_leg(dir, key);
    const std::string scene_path = dir.file("leg_" + key + ".json");
    test::write_text(scene_path, leg.scene_text);
    const SkeletonScene scene = read_skeleton_scene(scene_path);
    ASSERT_EQ(scene.bones.size(), 4u);
    EXPECT_EQ(scene.subject.id, "VHF");
    EXPECT_EQ(*scene.subject.age_at_death, 59);
    const SkeletonResult r = assemble_skeleton(scene);
    ASSERT_EQ(r.bones.size(), 4u);
    for (std::size_t i = 0; i < 4; ++i) {
      const TriMesh& placed = r.bones[i].mesh;
      const TriMesh& original = leg.original[i];
      ASSERT_EQ(placed.n_vertices(), original.n_vertices());
      ASSERT_EQ(placed.F, original.F);
      const double error = (placed.V - original.V).cwiseAbs().maxCoeff();
      // Coordinates are 100-540 mm from the origin: 1e-12 relative is a few hundred ulps.
      EXPECT_LT(error, 1e-12 * max_coordinate(original)) << kBones[i] << " " << key << ": " << error << " mm";
      std::printf("  %s via %s: largest vertex error %.3g mm (%.3g of the coordinates)\n", kBones[i].c_str(),
                  key.c_str(), error, error / max_coordinate(original));
      EXPECT_EQ(r.bones[i].pose_method, PoseMethod::VolumeMoments);
      // The bone frame in the ground frame is the recorded world_from_bone either way.
      EXPECT_LT((r.bones[i].ground_from_bone - leg.world_from_bone[i]).cwiseAbs().maxCoeff(), 1e-9) << kBones[i];
      if (key == "ground_from_mesh") {
        EXPECT_EQ(r.bones[i].ground_from_mesh, leg.world_from_bone[i]);
      } else {
        EXPECT_EQ(r.bones[i].ground_from_bone, leg.world_from_bone[i]);
      }
    }
  }
}

TEST(Skeleton, ObjHasOneObjectPerBoneAndTheSubject) {
  const SkeletonScene scene = read_skeleton_scene(test::fixture_path("skeleton/vhf_left_leg.json"));
  const SkeletonResult r = assemble_skeleton(scene);
  // The example places the talus's lowest vertex on the ground plane exactly.
  EXPECT_EQ(r.min_z_mm, 0.0);
  for (const Diagnostic& d : r.diagnostics) EXPECT_NE(d.code, "skeleton.below_ground") << d.message;
  const std::string obj = skeleton_obj_text(r);
  EXPECT_NE(obj.find("# subject: id=VHF age_at_death=59 sex=F"), std::string::npos);
  EXPECT_NE(obj.find("# origin: USA"), std::string::npos);
  // Parse back: objects, per-object vertex counts, faces in range, vertices bit-exact.
  std::istringstream in(obj);
  std::string line;
  std::vector<std::string> objects;
  std::vector<Eigen::Index> vertices, faces;
  std::vector<Eigen::Vector3d> v;
  while (std::getline(in, line)) {
    if (line.rfind("o ", 0) == 0) {
      objects.push_back(line.substr(2));
      vertices.push_back(0);
      faces.push_back(0);
    } else if (line.rfind("v ", 0) == 0) {
      ASSERT_FALSE(objects.empty());
      ++vertices.back();
      std::istringstream s(line.substr(2));
      Eigen::Vector3d p;
      s >> p.x() >> p.y() >> p.z();
      v.push_back(p);
    } else if (line.rfind("f ", 0) == 0) {
      ++faces.back();
      std::istringstream s(line.substr(2));
      long a, b, c;
      s >> a >> b >> c;
      ASSERT_TRUE(a >= 1 && b >= 1 && c >= 1 && a <= static_cast<long>(v.size()) && c <= static_cast<long>(v.size()));
    }
  }
  ASSERT_EQ(objects, (std::vector<std::string>{"tibia_L", "fibula_L", "patella_L", "talus_L"}));
  const std::vector<Eigen::Index> expected_vertices = {29730, 9461, 3264, 5539}, expected_faces = {59456, 18918, 6524, 11074};
  EXPECT_EQ(vertices, expected_vertices);
  EXPECT_EQ(faces, expected_faces);
  std::size_t at = 0;
  for (const PlacedBone& b : r.bones) {
    for (Eigen::Index i = 0; i < b.mesh.n_vertices(); ++i, ++at) {
      ASSERT_EQ(v[at], Eigen::Vector3d(b.mesh.V.row(i).transpose())) << "shortest round-trip decimals";
    }
  }
  // The half turn about z: a mesh point x goes to (481.5 − x, 450.3 − y, z − z_min).
  const TriMesh tibia = read_mesh(test::fixture_path("bones/tibia_L_VHF.ply"));
  EXPECT_EQ(r.bones[0].mesh.V(0, 0), 481.5 - tibia.V(0, 0));
  EXPECT_EQ(r.bones[0].mesh.V(0, 2), tibia.V(0, 2) - 119.98930358886719);
  // Table: header + 2 rows per bone.
  const std::string csv = skeleton_table_csv(r);
  EXPECT_EQ(std::count(csv.begin(), csv.end(), '\n'), 9);
  EXPECT_EQ(csv.rfind("bone,side,mesh,transform,m00,", 0), 0u);
  EXPECT_NE(csv.find("tibia_L,L,../bones/tibia_L_VHF.ply,ground_from_mesh,-1,0,0,481.5,0,-1,0,450.3,"), std::string::npos) << csv;
}

// The scene text with bone 0's pose replaced.
std::string scene_with(const std::string& pose_key, const std::string& pose) {
  return R"({"schema": "osteon.skeleton/1", "bones": [{"name": "talus", "mesh": "../bones/talus_L_VHF.ply", ")" +
         pose_key + R"(": )" + pose + "}]}";
}

void expect_refused(const std::string& text, const std::string& needle) {
  const std::string path = test::fixture_path("skeleton/virtual.json");  // resolves ../bones/
  try {
    parse_skeleton_scene(text, path);
    ADD_FAILURE() << "accepted: " << text;
  } catch (const FileError& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find(needle), std::string::npos) << m;
    EXPECT_NE(m.find(".json"), std::string::npos) << m;
  }
}

TEST(Skeleton, BadScenesAreRefusedNamingTheProblem) {
  const std::string identity = "[[1,0,0,0],[0,1,0,0],[0,0,1,0],[0,0,0,1]]";
  EXPECT_NO_THROW(parse_skeleton_scene(scene_with("ground_from_mesh", identity), test::fixture_path("skeleton/v.json")));
  expect_refused(scene_with("ground_from_mesh", "[[1.01,0,0,0],[0,1,0,0],[0,0,1,0],[0,0,0,1]]"), "not orthonormal");
  expect_refused(scene_with("ground_from_mesh", "[[-1,0,0,0],[0,1,0,0],[0,0,1,0],[0,0,0,1]]"), "reflection");
  expect_refused(scene_with("ground_from_bone", "[[1,0,0,0],[0,1,0,0],[0,0,1,0],[0,0,1,1]]"), "last row");
  expect_refused(scene_with("ground_from_mesh", "[[1,0,0],[0,1,0],[0,0,1]]"), "4x4");
  expect_refused(scene_with("ground_from_mesh", "[[1,0,0,0],[0,1,0,0],[0,0,1,0],[0,0,0,\"1\"]]"), "4x4");
  expect_refused(scene_with("ground_from_mesh", identity).replace(0, 1, "{\"extra\": 1, "), "unknown key");
  expect_refused(scene_with("ground_from_mesh", identity).replace(11, 19, "\"osteon.skeleton/2\""), "/schema");
  expect_refused(scene_with("pose", identity), "/bones/0/pose");
  expect_refused(R"({"schema": "osteon.skeleton/1", "bones": [{"name": "talus", "mesh": "../bones/talus_L_VHF.ply"}]})",
                 "needs a recorded pose");
  expect_refused(R"({"schema": "osteon.skeleton/1", "subject": {"sex": "X"}, "bones": []})", "/subject/sex");
  expect_refused(R"({"schema": "osteon.skeleton/1", "subject": {"age_at_death": 200}, "bones": []})", "/subject/age_at_death");
  expect_refused(R"({"schema": "osteon.skeleton/1", "bones": [{"name": "a b", "mesh": "x.ply", "ground_from_mesh": 1}]})",
                 "whitespace");
  expect_refused("{\"schema\": \"osteon.skeleton/1\", \"bones\": [", "not valid JSON");
  const std::string two = R"({"schema": "osteon.skeleton/1", "bones": [
      {"name": "t", "mesh": "../bones/talus_L_VHF.ply", "ground_from_mesh": )" + identity + R"(},
      {"name": "t", "mesh": "../bones/talus_L_VHF.ply", "ground_from_mesh": )" + identity + "}]}";
  expect_refused(two, "repeats the bone name");
  // A missing mesh: the error names the resolved mesh path and where the manifest gave it.
  try {
    parse_skeleton_scene(R"({"schema": "osteon.skeleton/1", "bones": [{"name": "t", "mesh": "../bones/nope.ply",
                          "ground_from_mesh": )" + identity + "}]}",
                         test::fixture_path("skeleton/v.json"));
    ADD_FAILURE();
  } catch (const FileError& e) {
    EXPECT_NE(std::string(e.what()).find("bones/nope.ply"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("/bones/0/mesh"), std::string::npos) << e.what();
  }
  // NaN cannot be written in JSON; the matrix check itself refuses it.
  Eigen::Matrix4d m = Eigen::Matrix4d::Identity();
  m(0, 3) = std::nan("");
  EXPECT_THROW(check_rigid(m, "pose"), InvalidInput);
  // A rotation typed with 6 decimals is not rigid to 1e-9, but is to 1e-6.
  const double c = 0.707107;
  m = Eigen::Matrix4d::Identity();
  m.topLeftCorner<2, 2>() << c, -c, c, c;
  EXPECT_THROW(check_rigid(m, "pose"), InvalidInput);
  EXPECT_NO_THROW(check_rigid(m, "pose", 1e-6));
}

}  // namespace
}  // namespace osteon::morpho
