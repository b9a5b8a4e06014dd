// `osteon morpho gpa` and `osteon morpho skeleton`, run as a user would run them.
#include "osteon/core/io.h"
#include "run_command.h"
#include "test_paths.h"

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <string>
#include <vector>

namespace osteon::test {
namespace {

// Three specimens in one TPS file (names from osteon's COMMENT= line) and one in a CSV file
// with the landmarks in another order: the fourth is the first, doubled and shifted.
void write_gpa_inputs(const TempDir& dir) {
  const std::string names = R"(COMMENT=osteon landmark names: ["a","b","c","d"])";
  write_text(dir.file("set.tps"), "LM3=4\n0 0 0\n10 0 0\n0 10 0\n0 0 10\nID=one\n" + names + "\n" +
                                      "LM3=4\n1 1 1\n12 1 1\n1 10 1\n1 1 12\nID=two\n" + names + "\n" +
                                      "LM3=4\n0 0 0\n10 1 0\n0 11 0\n1 0 9\nID=three\n" + names + "\n");
  write_text(dir.file("four.csv"), "name,x,y,z\nd,100,100,120\nc,100,120,100\nb,120,100,100\na,100,100,100\n");
}

TEST(CliMorphoGpa, TpsWithSeveralSpecimensAndCsv) {
  TempDir dir;
  write_gpa_inputs(dir);
  const std::string scores = dir.file("scores.csv");
  const CommandResult r = run_osteon("morpho gpa " + shell_quote(dir.file("set.tps")) + " " + shell_quote(dir.file("four.csv")) +
                                     " --json --out " + shell_quote(scores));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const nlohmann::json j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j["schema"], "osteon.morpho.gpa/1");
  EXPECT_EQ(j["n_specimens"], 4);
  EXPECT_EQ(j["n_landmarks"], 4);
  EXPECT_EQ(j["dimension"], 3);
  EXPECT_TRUE(j["converged"].get<bool>());
  ASSERT_EQ(j["specimens"].size(), 4u);
  EXPECT_EQ(j["specimens"][0]["name"], "one");
  EXPECT_EQ(j["specimens"][3]["name"], "four");
  // "four" is "one" doubled: the same shape, twice the centroid size (sqrt(3·(10²)·... )).
  EXPECT_NEAR(j["specimens"][3]["centroid_size_mm"].get<double>(), 2 * j["specimens"][0]["centroid_size_mm"].get<double>(), 1e-9);
  EXPECT_NEAR(j["specimens"][3]["procrustes_distance_full"].get<double>(),
              j["specimens"][0]["procrustes_distance_full"].get<double>(), 1e-12);
  // 4 specimens: at most 3 PCs (and 3·4 − 7 = 5 shape dimensions).
  EXPECT_LE(j["pca"]["eigenvalues"].size(), 3u);
  EXPECT_GE(j["pca"]["eigenvalues"].size(), 1u);
  double share = 0;
  for (const auto& s : j["pca"]["variance_share"]) share += s.get<double>();
  EXPECT_NEAR(share, 1.0, 1e-12);
  ASSERT_EQ(j["mean_shape"].size(), 4u);
  const std::string csv = slurp(scores);
  EXPECT_EQ(csv.rfind("specimen,file,centroid_size_mm,procrustes_distance_full,procrustes_distance_partial,PC1", 0), 0u) << csv;
  EXPECT_EQ(std::count(csv.begin(), csv.end(), '\n'), 5);
  const CommandResult human = run_osteon("morpho gpa " + shell_quote(dir.file("set.tps")));
  ASSERT_EQ(human.exit_code, 0) << human.err;
  EXPECT_NE(human.out.find("GPA: 3 specimens, 4 landmarks, 3D; converged"), std::string::npos) << human.out;
}

TEST(CliMorphoGpa, MismatchedOrMissingLandmarksAreRefused) {
  TempDir dir;
  write_gpa_inputs(dir);
  write_text(dir.file("other.csv"), "name,x,y,z\na,0,0,0\nb,1,0,0\nc,0,1,0\ne,0,0,1\n");
  const CommandResult names = run_osteon("morpho gpa " + shell_quote(dir.file("set.tps")) + " " + shell_quote(dir.file("other.csv")));
  EXPECT_EQ(names.exit_code, 1);
  EXPECT_NE(names.err.find("other.csv"), std::string::npos) << names.err;
  EXPECT_NE(names.err.find("'d'"), std::string::npos) << names.err;
  write_text(dir.file("gap.tps"), "LM3=3\n0 0 0\n1 0 0\n0 1 0\nID=x\nLM3=3\n0 0 0\n-1 0 0\n0 1 0\nID=y\n");
  const CommandResult missing = run_osteon("morpho gpa " + shell_quote(dir.file("gap.tps")));
  EXPECT_EQ(missing.exit_code, 1);
  EXPECT_NE(missing.err.find("specimen 'y'"), std::string::npos) << missing.err;
  EXPECT_NE(missing.err.find("'2' is missing"), std::string::npos) << missing.err;
  EXPECT_NE(missing.err.find("--tps-read-negative"), std::string::npos) << missing.err;
  EXPECT_EQ(run_osteon("morpho gpa " + shell_quote(dir.file("gap.tps")) + " --tps-read-negative").exit_code, 0);
  const CommandResult one = run_osteon("morpho gpa " + shell_quote(dir.file("four.csv")));
  EXPECT_EQ(one.exit_code, 1);
  EXPECT_NE(one.err.find("at least 2 specimens"), std::string::npos) << one.err;
  const CommandResult overwrite =
      run_osteon("morpho gpa " + shell_quote(dir.file("set.tps")) + " --out " + shell_quote(dir.file("set.tps")));
  EXPECT_EQ(overwrite.exit_code, 1);
}

TEST(CliMorphoSkeleton, VhfLeftLegScene) {
  TempDir dir;
  const std::string obj = dir.file("leg.obj"), table = dir.file("leg.csv"), table_json = dir.file("leg.json");
  const std::string scene = shell_quote(fixture_path("skeleton/vhf_left_leg.json"));
  const CommandResult r =
      run_osteon("morpho skeleton " + scene + " --out " + shell_quote(obj) + " --table " + shell_quote(table) + " --json");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const nlohmann::json j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j["schema"], "osteon.morpho.skeleton/1");
  EXPECT_EQ(j["subject"]["id"], "VHF");
  EXPECT_EQ(j["subject"]["age_at_death"], 59);
  EXPECT_EQ(j["subject"]["sex"], "F");
  EXPECT_EQ(j["subject"]["origin"], "USA");
  EXPECT_EQ(j["min_z_mm"], 0.0);
  ASSERT_EQ(j["bones"].size(), 4u);
  EXPECT_EQ(j["bones"][3]["name"], "talus_L");
  EXPECT_EQ(j["bones"][3]["vertices"], 5539);
  EXPECT_EQ(j["bones"][0]["ground_from_mesh"][0], nlohmann::json::array({-1, 0, 0, 481.5}));
  const std::string text = slurp(obj);
  std::size_t objects = 0;
  for (std::size_t at = text.find("\no "); at != std::string::npos; at = text.find("\no ", at + 1)) ++objects;
  EXPECT_EQ(objects, 4u);
  EXPECT_NE(text.find("# subject: id=VHF age_at_death=59 sex=F"), std::string::npos);
  const std::string csv = slurp(table);
  EXPECT_EQ(std::count(csv.begin(), csv.end(), '\n'), 9);
  const CommandResult t = run_osteon("morpho skeleton " + scene + " --out " + shell_quote(obj) + " --table " + shell_quote(table_json));
  ASSERT_EQ(t.exit_code, 0) << t.err;
  EXPECT_NE(t.out.find("wrote "), std::string::npos);
  EXPECT_NE(t.out.find("(4 objects, 47994 vertices, 95972 faces)"), std::string::npos) << t.out;
  EXPECT_NE(t.out.find("subject VHF (age at death 59, sex F, origin USA)"), std::string::npos) << t.out;
  const nlohmann::json tj = nlohmann::json::parse(slurp(table_json));
  EXPECT_EQ(tj["schema"], "osteon.skeleton.transforms/1");
  EXPECT_EQ(tj["bones"].size(), 4u);
}

TEST(CliMorphoSkeleton, VhfLeftLegSceneAsPly) {
  TempDir dir;
  const std::string ply = dir.file("leg.PLY");  // the extension in any case
  const CommandResult r =
      run_osteon("morpho skeleton " + shell_quote(fixture_path("skeleton/vhf_left_leg.json")) + " --out " + shell_quote(ply));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("wrote " + ply + " (4 bones, 47994 vertices, 95972 faces)"), std::string::npos) << r.out;
  const GeometryData g = read_geometry(ply);
  EXPECT_EQ(g.info.encoding, Encoding::BinaryLittleEndian);
  EXPECT_EQ(g.mesh.n_vertices(), 47994);
  const ScalarField* bone = find_scalar(g.mesh.face_scalars, "bone");
  ASSERT_NE(bone, nullptr);
  std::vector<Eigen::Index> faces(4, 0);
  for (Eigen::Index f = 0; f < bone->values.size(); ++f) ++faces.at(static_cast<std::size_t>(bone->values[f]));
  EXPECT_EQ(faces, (std::vector<Eigen::Index>{59456, 18918, 6524, 11074}));
  std::vector<std::string> bones;
  for (const std::string& c : g.info.comments)
    if (c.rfind("bone ", 0) == 0) bones.push_back(c);
  EXPECT_EQ(bones, (std::vector<std::string>{"bone 0 tibia_L", "bone 1 fibula_L", "bone 2 patella_L", "bone 3 talus_L"}));
}

TEST(CliMorphoSkeleton, BadSceneAndOutputsAreRefused) {
  TempDir dir;
  const std::string bones = fixture_path("bones");
  const std::string scene = dir.file("bad.json");
  write_text(scene, R"({"schema": "osteon.skeleton/1", "bones": [{"name": "talus", "mesh": ")" + bones +
                        R"(/talus_L_VHF.ply", "ground_from_mesh": [[2,0,0,0],[0,1,0,0],[0,0,1,0],[0,0,0,1]]}]})");
  const CommandResult bad = run_osteon("morpho skeleton " + shell_quote(scene) + " --out " + shell_quote(dir.file("s.obj")));
  EXPECT_EQ(bad.exit_code, 1);
  EXPECT_NE(bad.err.find("bad.json"), std::string::npos) << bad.err;
  EXPECT_NE(bad.err.find("/bones/0/ground_from_mesh"), std::string::npos) << bad.err;
  EXPECT_NE(bad.err.find("not orthonormal"), std::string::npos) << bad.err;
  EXPECT_FALSE(std::filesystem::exists(dir.file("s.obj")));
  const std::string example = shell_quote(fixture_path("skeleton/vhf_left_leg.json"));
  // Neither .obj nor .ply: refused naming the flag and both extensions, nothing written.
  const CommandResult stl = run_osteon("morpho skeleton " + example + " --out " + shell_quote(dir.file("s.stl")));
  EXPECT_EQ(stl.exit_code, 1);
  for (const char* needle : {"--out", "s.stl", ".obj", ".ply"}) EXPECT_NE(stl.err.find(needle), std::string::npos) << stl.err;
  EXPECT_FALSE(std::filesystem::exists(dir.file("s.stl")));
  // A manifest named .obj is still an input: never overwritten.
  const std::string odd = dir.file("scene.obj");
  write_text(odd, slurp(fixture_path("skeleton/vhf_left_leg.json")));
  std::filesystem::create_directories(dir.file("bones"));
  for (const char* b : {"tibia", "fibula", "patella", "talus"}) {
    std::filesystem::copy_file(bones + "/" + b + "_L_VHF.ply", dir.file(std::string("bones/") + b + "_L_VHF.ply"));
  }
  std::filesystem::create_directories(dir.file("sub"));
  const std::string moved = dir.file("sub/scene.obj");
  write_text(moved, slurp(odd));
  const std::string before = slurp(moved);
  const CommandResult over = run_osteon("morpho skeleton " + shell_quote(moved) + " --out " + shell_quote(moved));
  EXPECT_EQ(over.exit_code, 1);
  EXPECT_NE(over.err.find("is the scene manifest"), std::string::npos) << over.err;
  EXPECT_EQ(slurp(moved), before);
}

}  // namespace
}  // namespace osteon::test
