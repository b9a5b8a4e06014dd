// Skeleton scene on the Visible Human Female left leg (tibia, fibula, patella, talus: one
// subject, one body frame): every bone moved into its canonical frame (mesh_pose), its
// world_from_bone recorded as the pose, and the scene assembled from the canonical-frame meshes
// must give back the original vertices. Plus the OBJ and PLY layouts and the refusals.
#include "osteon/morpho/skeleton.h"

#include "test_paths.h"

#include "osteon/core/error.h"
#include "osteon/core/io.h"
#include "osteon/morpho/pose.h"

#include <Eigen/Geometry>
#include <Eigen/LU>
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <algorithm>
#include <cmath>
#include <filesystem>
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

// The PLY: two bones (one pose recorded as ground_from_mesh, one as ground_from_bone) written and
// read back with osteon's PLY reader. Expected positions are computed here, independently of
// assemble_skeleton: the recorded matrix applied to the mesh file's vertices, or the recorded
// ground_from_bone times the general inverse of mesh_pose's world_from_bone.
TEST(Skeleton, PlyKeepsEachBoneAsAFaceAndVertexProperty) {
  test::TempDir dir;
  const TriMesh patella = read_mesh(test::fixture_path("bones/patella_L_VHF.ply"));
  const TriMesh talus = read_mesh(test::fixture_path("bones/talus_L_VHF.ply"));
  Eigen::Matrix4d patella_pose = Eigen::Matrix4d::Identity(), talus_pose = Eigen::Matrix4d::Identity();
  patella_pose.topLeftCorner<3, 3>() = Eigen::AngleAxisd(0.7, Eigen::Vector3d(1, 2, 3).normalized()).toRotationMatrix();
  patella_pose.topRightCorner<3, 1>() << -120.25, 33.5, 410.0;
  talus_pose.topLeftCorner<3, 3>() = Eigen::AngleAxisd(-2.1, Eigen::Vector3d(0, 1, 0.5).normalized()).toRotationMatrix();
  talus_pose.topRightCorner<3, 1>() << 15.0, -8.0, 40.0;
  nlohmann::json scene;
  scene["schema"] = "osteon.skeleton/1";
  scene["subject"] = {{"id", "VHF"}, {"age_at_death", 59}, {"sex", "F"}, {"origin", "USA"}};
  scene["bones"] = {{{"name", "patella_L"}, {"side", "L"}, {"mesh", test::fixture_path("bones/patella_L_VHF.ply")},
                     {"ground_from_mesh", matrix_json(patella_pose)}},
                    {{"name", "talus_L"}, {"side", "L"}, {"mesh", test::fixture_path("bones/talus_L_VHF.ply")},
                     {"ground_from_bone", matrix_json(talus_pose)}}};
  test::write_text(dir.file("scene.json"), scene.dump(1));
  const SkeletonResult r = assemble_skeleton(read_skeleton_scene(dir.file("scene.json")));
  write_skeleton_ply(dir.file("scene.ply"), r);

  const GeometryData back = read_geometry(dir.file("scene.ply"));
  EXPECT_EQ(back.info.format, FileFormat::Ply);
  EXPECT_EQ(back.info.encoding, Encoding::BinaryLittleEndian);
  const std::vector<std::string>& comments = back.info.comments;
  const auto has = [&comments](const std::string& c) {
    return std::find(comments.begin(), comments.end(), c) != comments.end();
  };
  EXPECT_TRUE(has("bone 0 patella_L")) << ::testing::PrintToString(comments);
  EXPECT_TRUE(has("bone 1 talus_L"));
  EXPECT_TRUE(has("subject: id=VHF age_at_death=59 sex=F"));
  EXPECT_TRUE(has("origin: USA"));
  // The face and vertex property is an int, not a measurement.
  for (const ElementInfo& e : back.info.elements) {
    const bool bone = std::any_of(e.properties.begin(), e.properties.end(),
                                  [](const PropertyInfo& p) { return p.name == "bone" && p.type == "int"; });
    EXPECT_TRUE(bone) << e.name;
  }

  const TriMesh& m = back.mesh;
  const std::vector<const TriMesh*> sources = {&patella, &talus};
  const PoseResult talus_frame = mesh_pose(talus);
  const std::vector<Eigen::Matrix4d> ground_from_mesh = {patella_pose,
                                                         talus_pose * talus_frame.world_from_bone.inverse()};
  ASSERT_EQ(m.n_vertices(), patella.n_vertices() + talus.n_vertices());
  ASSERT_EQ(m.n_faces(), patella.n_faces() + talus.n_faces());
  const ScalarField* face_bone = find_scalar(m.face_scalars, "bone");
  const ScalarField* vertex_bone = find_scalar(m.scalars, "bone");
  ASSERT_NE(face_bone, nullptr);
  ASSERT_NE(vertex_bone, nullptr);
  Eigen::Index v0 = 0, f0 = 0;
  for (std::size_t k = 0; k < 2; ++k) {
    const TriMesh& src = *sources[k];
    const Eigen::Matrix3d R = ground_from_mesh[k].topLeftCorner<3, 3>();
    const Eigen::Vector3d t = ground_from_mesh[k].topRightCorner<3, 1>();
    double worst = 0;
    for (Eigen::Index i = 0; i < src.n_vertices(); ++i) {
      const Eigen::Vector3d expected = R * src.V.row(i).transpose() + t;
      worst = std::max(worst, (m.V.row(v0 + i).transpose() - expected).cwiseAbs().maxCoeff());
      ASSERT_EQ(vertex_bone->values[v0 + i], static_cast<double>(k));
    }
    EXPECT_LT(worst, 1e-9) << r.bones[k].entry.name;
    // The PLY holds the assembled vertices bit for bit (doubles).
    EXPECT_EQ(m.V.middleRows(v0, src.n_vertices()), r.bones[k].mesh.V) << r.bones[k].entry.name;
    Eigen::Index faces = 0;
    for (Eigen::Index f = 0; f < m.n_faces(); ++f) faces += face_bone->values[f] == static_cast<double>(k) ? 1 : 0;
    EXPECT_EQ(faces, src.n_faces()) << r.bones[k].entry.name;
    // Bone k's faces are its mesh's faces, indexing its own vertex block.
    for (Eigen::Index f = 0; f < src.n_faces(); ++f) {
      ASSERT_EQ(face_bone->values[f0 + f], static_cast<double>(k));
      const Eigen::RowVector3i expected_face = src.F.row(f).array() + static_cast<int>(v0);
      ASSERT_EQ(Eigen::RowVector3i(m.F.row(f0 + f)), expected_face) << f;
    }
    v0 += src.n_vertices();
    f0 += src.n_faces();
  }
  // No temporary file is left beside the output (written atomically).
  std::size_t files = 0;
  for (const auto& e : std::filesystem::directory_iterator(dir.path())) files += e.is_regular_file() ? 1 : 0;
  EXPECT_EQ(files, 2u);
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
