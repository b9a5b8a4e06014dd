// The sample manifest (osteon/sample/manifest.h): a full manifest read back, and every error
// naming the manifest file and the JSON pointer of the bad value (or the missing file).
#include "osteon/sample/manifest.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "osteon/core/atomic_file.h"
#include "osteon/core/error.h"
#include "test_paths.h"

namespace osteon::sample {
namespace {

using json = nlohmann::json;

class ManifestTest : public ::testing::Test {
 protected:
  void SetUp() override {
    for (const char* f : {"p1.ply", "p2.ply", "m1.csv", "m2.csv", "caliper.csv", "labels.json"})
      test::write_text(dir_.file(f), "x");
  }
  json full() const {
    return json::parse(R"({
      "schema": "osteon.sample/1", "id": "S1",
      "subject": {"id": "VHF", "age_at_death": 59, "sex": "F", "origin": "USA"},
      "bone": {"name": "tibia", "side": "L"},
      "scans": ["p1.ply", "p2.ply"], "landmarks": ["m1.csv", "m2.csv"], "caliper": "caliper.csv",
      "parameters": {"seed": 3, "poisson": {"depth": 7}, "icp": {"trim_fraction": 0.2}},
      "levels_of_detail": ["2:0.2", "1:0.1"],
      "tolerances": {"mean_error_mm": 0.05, "p95_error_mm": 0.1, "max_unsupported_share": 0.1,
                     "max_lod_deviation_p95_mm": 0.2, "min_coverage": 0.9},
      "metrics": {"coverage_radii_mm": [0.5, 2], "sample_spacing_mm": 0.5, "cut_off_mm": 3, "histogram_bins": 20}
    })");
  }
  std::string path() const { return dir_.file("sample.json"); }
  // The FileError message of parsing `doc`, or "" when it parses.
  std::string error_of(const json& doc) const {
    try {
      parse_manifest(doc.dump(), path());
    } catch (const FileError& e) {
      return e.what();
    }
    return "";
  }
  test::TempDir dir_;
};

TEST_F(ManifestTest, FullManifestReadsBack) {
  const Manifest m = parse_manifest(full().dump(), path());
  EXPECT_EQ(m.id, "S1");
  EXPECT_EQ(*m.subject.id, "VHF");
  EXPECT_EQ(*m.subject.age_at_death, 59);
  EXPECT_EQ(*m.subject.sex, "F");
  EXPECT_EQ(*m.subject.origin, "USA");
  EXPECT_EQ(m.bone.name, "tibia");
  EXPECT_EQ(m.bone.side, "L");
  ASSERT_EQ(m.scans.size(), 2u);
  EXPECT_EQ(m.scans[1].path, "p2.ply");
  EXPECT_EQ(m.scans[1].open, dir_.file("p2.ply"));  // relative to the manifest's folder
  ASSERT_EQ(m.landmarks.size(), 2u);
  ASSERT_TRUE(m.caliper.has_value());
  EXPECT_EQ(m.parameters.pipeline.seed, 3u);
  EXPECT_EQ(m.parameters.pipeline.poisson_options.depth, 7);
  EXPECT_EQ(m.parameters.pipeline.icp_options.trim_fraction, 0.2);
  ASSERT_EQ(m.parameters.pipeline.levels_of_detail.size(), 2u);
  EXPECT_EQ(m.parameters.pipeline.levels_of_detail[0].edge_length_mm, 2.0);
  EXPECT_EQ(m.parameters.pipeline.levels_of_detail[1].distance_mm, 0.1);
  EXPECT_EQ(*m.tolerances.mean_error_mm, 0.05);
  EXPECT_EQ(*m.tolerances.min_coverage, 0.9);
  EXPECT_EQ(m.metrics.coverage_radii_mm, (std::vector<double>{0.5, 2}));
  EXPECT_EQ(*m.metrics.cut_off_mm, 3);
  EXPECT_EQ(m.metrics.histogram_bins, 20);
  EXPECT_EQ(m.sha256.size(), 64u);
}

TEST_F(ManifestTest, DefaultsForEverythingOptional) {
  const Manifest m =
      parse_manifest(R"({"schema": "osteon.sample/1", "id": "S", "bone": {"name": "femur", "side": "R"},
                                        "scans": ["p1.ply"]})",
                     path());
  EXPECT_FALSE(m.subject.id.has_value());
  EXPECT_TRUE(m.landmarks.empty());
  EXPECT_FALSE(m.caliper.has_value());
  EXPECT_EQ(m.parameters.pipeline.poisson_options.depth,
            recon::default_parameter_settings().pipeline.poisson_options.depth);
  EXPECT_EQ(m.levels_of_detail, (std::vector<std::string>{"1:0.1"}));
}

struct BadCase {
  const char* what;
  const char* pointer;   // JSON pointer to set (or "" for the raw document)
  const char* value;     // JSON text put there; "DELETE" removes the key
  const char* expected;  // substring of the message after "sample.json: "
};

TEST_F(ManifestTest, EveryErrorNamesTheFileAndThePointer) {
  const BadCase cases[] = {
      {"side", "/bone/side", R"("left")", "/bone/side: must be 'L' or 'R'"},
      {"unknown top key", "/colour", R"("red")", "/colour: unknown key"},
      {"unknown subject key", "/subject/height", "170", "/subject/height: unknown key"},
      {"schema", "/schema", R"("osteon.sample/2")", "/schema: must be \"osteon.sample/1\""},
      {"no id", "/id", "DELETE", "/id: is missing"},
      {"id type", "/id", "12", "/id: must be a string"},
      {"age", "/subject/age_at_death", "-3", "/subject/age_at_death: must be an age"},
      {"sex", "/subject/sex", R"("female")", "/subject/sex: must be 'F', 'M' or 'U'"},
      {"scans type", "/scans", R"("p1.ply")", "/scans: must be an array"},
      {"scans empty", "/scans", "[]", "/scans: must list at least one"},
      {"landmark count", "/landmarks", R"(["m1.csv"])",
       "/landmarks: must list one file per scan pass (2), got 1"},
      {"parameter type", "/parameters/icp/trim_fraction", R"("a lot")",
       "/parameters/icp/trim_fraction: must be a finite number"},
      {"parameter unknown", "/parameters/icp/speed", "1", "/parameters/icp/speed: unknown parameter"},
      {"parameter section", "/parameters/bogus", "{}", "/parameters/bogus: unknown parameter"},
      {"lod syntax", "/levels_of_detail/1", R"("fine")", "/levels_of_detail/1: "},
      {"lod twice", "/parameters/remesh", R"({"levels": []})",
       "/parameters/remesh/levels: cannot be given with /levels_of_detail"},
      {"tolerance", "/tolerances/mean_error_mm", "0", "/tolerances/mean_error_mm: must be > 0"},
      {"share", "/tolerances/max_unsupported_share", "1.5",
       "/tolerances/max_unsupported_share: must be a share in [0, 1]"},
      {"tolerance key", "/tolerances/max_error", "1", "/tolerances/max_error: unknown key"},
      {"bins", "/metrics/histogram_bins", "1", "/metrics/histogram_bins: must be an integer in [2, 1000]"},
      {"pose shape", "/initial_poses", "[[1, 0]]", "/initial_poses/0: must be a 4x4"},
  };
  for (const BadCase& c : cases) {
    json doc = full();
    const json::json_pointer ptr(c.pointer);
    if (std::string(c.value) == "DELETE") {
      doc[ptr.parent_pointer()].erase(ptr.back());
    } else {
      if (std::string(c.what) == "pose shape") doc.erase("landmarks");
      doc[ptr] = json::parse(c.value);
    }
    const std::string message = error_of(doc);
    EXPECT_EQ(message.rfind(path() + ": ", 0), 0u) << c.what << ": " << message;
    EXPECT_NE(message.find(c.expected), std::string::npos) << c.what << ": " << message;
  }
}

TEST_F(ManifestTest, NotJsonAndMissingFilesAreNamed) {
  try {
    parse_manifest("{not json", path());
    FAIL();
  } catch (const FileError& e) {
    EXPECT_EQ(std::string(e.what()), path() + ": is not valid JSON");
  }
  json doc = full();
  doc["scans"][1] = "gone.ply";
  try {
    parse_manifest(doc.dump(), path());
    FAIL();
  } catch (const FileError& e) {
    EXPECT_EQ(e.path(), dir_.file("gone.ply"));
    EXPECT_NE(std::string(e.what()).find("does not exist"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("/scans/1"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find(path()), std::string::npos) << e.what();
  }
  EXPECT_THROW(read_manifest(dir_.file("nothing.json")), FileError);
}

TEST_F(ManifestTest, InitialPosesMustBeRigid) {
  json doc = full();
  doc.erase("landmarks");
  doc["initial_poses"] = json::parse("[[[1,0,0,5],[0,1,0,0],[0,0,1,0],[0,0,0,1]]]");
  const Manifest m = parse_manifest(doc.dump(), path());
  ASSERT_EQ(m.initial_poses.size(), 1u);
  EXPECT_EQ(m.initial_poses[0].translation().x(), 5);
  doc["initial_poses"] = json::parse("[[[2,0,0,5],[0,1,0,0],[0,0,1,0],[0,0,0,1]]]");
  EXPECT_NE(error_of(doc).find("/initial_poses/0: is not a rigid motion"), std::string::npos)
      << error_of(doc);
  doc["landmarks"] = json::parse(R"(["m1.csv", "m2.csv"])");
  doc["initial_poses"] = json::parse("[[[1,0,0,5],[0,1,0,0],[0,0,1,0],[0,0,0,1]]]");
  EXPECT_NE(error_of(doc).find("/initial_poses: cannot be given with /landmarks"), std::string::npos)
      << error_of(doc);
}

TEST_F(ManifestTest, LabelsFileAndPlacement) {
  json doc = full();
  EXPECT_FALSE(parse_manifest(doc.dump(), path()).labels.has_value());
  doc["labels"] = "labels.json";
  const Manifest m = parse_manifest(doc.dump(), path());
  ASSERT_TRUE(m.labels.has_value());
  EXPECT_EQ(m.labels->path, "labels.json");
  EXPECT_EQ(m.labels->open, dir_.file("labels.json"));
  EXPECT_EQ(m.labels_placement, "target_pose");
  doc["labels_placement"] = "sample_frame";
  EXPECT_EQ(parse_manifest(doc.dump(), path()).labels_placement, "sample_frame");
  doc["labels_placement"] = "mirror";
  EXPECT_NE(error_of(doc).find("/labels_placement: must be \"target_pose\" or \"sample_frame\""), std::string::npos)
      << error_of(doc);
  // A labels path that does not exist: the error names the file and where the manifest lists it.
  doc.erase("labels_placement");
  doc["labels"] = "no_such_labels.json";
  const std::string e = error_of(doc);
  EXPECT_NE(e.find("no_such_labels.json"), std::string::npos) << e;
  EXPECT_NE(e.find("/labels"), std::string::npos) << e;
  doc.erase("labels");
  doc["labels_placement"] = "target_pose";
  EXPECT_NE(error_of(doc).find("/labels_placement: is given without /labels"), std::string::npos) << error_of(doc);
}

TEST(Manifest, SchemaFileDeclaresExactlyTheKeysTheReaderTakes) {
  const json schema =
      json::parse(read_file(std::string(OSTEON_FIXTURES_DIR) + "/../docs/sample.schema.json"));
  std::vector<std::string> declared;
  for (const auto& [k, v] : schema["properties"].items()) declared.push_back(k);
  std::vector<std::string> taken = manifest_keys();
  std::sort(declared.begin(), declared.end());
  std::sort(taken.begin(), taken.end());
  EXPECT_EQ(declared, taken);
}

TEST(Manifest, DemoSampleParses) {
  const Manifest m = read_manifest(test::fixture_path("samples/tibia_demo/sample.json"));
  EXPECT_EQ(m.id, "VHF-tibia-L-demo");
  EXPECT_EQ(m.scans.size(), 2u);
  EXPECT_EQ(m.landmarks.size(), 2u);
  EXPECT_TRUE(m.caliper.has_value());
  ASSERT_TRUE(m.labels.has_value());
  EXPECT_EQ(m.labels->path, "labels.json");
  EXPECT_EQ(m.labels_placement, "target_pose");
  EXPECT_EQ(m.parameters.pipeline.poisson_options.depth, 9);
  EXPECT_EQ(m.parameters.pipeline.levels_of_detail.size(), 2u);
}

}  // namespace
}  // namespace osteon::sample
