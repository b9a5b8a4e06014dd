// `osteon morpho measure --bone ... --reference ...`, run as a user would run it.
#include "run_command.h"
#include "test_paths.h"

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <cmath>
#include <string>

namespace osteon::test {
namespace {

std::string tibia() { return shell_quote(fixture_path("bones/tibia_L_VHF.ply")); }

TEST(CliMorphoCatalog, TibiaJsonWithSmallReference) {
  TempDir dir;
  const std::string csv = dir.file("ref.csv");
  // Left TML 330, 350, 370 (mean 350, SD 20); TPB 70, 74, 78 (mean 74, SD 4).
  write_text(csv, "Sex,LTML,LTPB\n1,330,70\n1,350,74\n0,370,78\n");
  const CommandResult r =
      run_osteon("morpho measure " + tibia() + " --bone tibia --side L --reference " + shell_quote(csv) + " --json");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const nlohmann::json j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j["schema"], "osteon.morpho.measure/1");
  EXPECT_TRUE(j.contains("maximum_length_mm"));  // the pre-catalog keys are kept
  const nlohmann::json& c = j["catalog"];
  EXPECT_EQ(c["bone"], "tibia");
  EXPECT_EQ(c["side"], "left");
  EXPECT_TRUE(c["frame"]["proximal_decided"].get<bool>());
  bool found_length = false;
  for (const nlohmann::json& m : c["measurements"]) {
    ASSERT_TRUE(m.contains("id") && m.contains("value_mm") && m.contains("unit") && m.contains("method") &&
                m.contains("definition") && m.contains("reason"));
    if (m["id"] == "tibia.maximum_length") {
      found_length = true;
      const double v = m["value_mm"].get<double>();
      EXPECT_DOUBLE_EQ(v, j["maximum_length_mm"].get<double>());
      EXPECT_EQ(m["goldman_column"], "LTML");
      EXPECT_EQ(m["reference"]["n"], 3);
      EXPECT_NEAR(m["reference"]["z"].get<double>(), (v - 350) / 20, 1e-9);
      const double below = (v > 330) + (v > 350) + (v > 370);
      EXPECT_NEAR(m["reference"]["percentile"].get<double>(), 100 * below / 3, 1e-9);
    }
    if (m["id"] == "tibia.midshaft_circumference") {
      EXPECT_TRUE(m["reference"].is_null());
    }
  }
  EXPECT_TRUE(found_length);
  // With --sex M only one value is left (no SD): no reference, with a reason.
  const CommandResult male = run_osteon("morpho measure " + tibia() + " --bone tibia --side L --sex M --reference " +
                                        shell_quote(csv) + " --json");
  ASSERT_EQ(male.exit_code, 0) << male.err;
  const nlohmann::json mj = nlohmann::json::parse(male.out);
  EXPECT_TRUE(mj["catalog"]["measurements"][0]["reference"].is_null());
  EXPECT_NE(mj["catalog"]["measurements"][0]["reference_reason"].get<std::string>().find("fewer than 2"),
            std::string::npos);
  const CommandResult human = run_osteon("morpho measure " + tibia() + " --bone tibia --side L");
  ASSERT_EQ(human.exit_code, 0) << human.err;
  EXPECT_NE(human.out.find("tibia.proximal_breadth"), std::string::npos) << human.out;
}

TEST(CliMorphoCatalog, BadOptionsNameTheProblem) {
  const CommandResult bone = run_osteon("morpho measure " + tibia() + " --bone ulna");
  EXPECT_EQ(bone.exit_code, 1);
  EXPECT_NE(bone.err.find("ulna"), std::string::npos) << bone.err;
  const CommandResult side = run_osteon("morpho measure " + tibia() + " --side L");
  EXPECT_EQ(side.exit_code, 1);
  EXPECT_NE(side.err.find("--bone"), std::string::npos) << side.err;
  TempDir dir;
  const CommandResult missing =
      run_osteon("morpho measure " + tibia() + " --bone tibia --reference " + shell_quote(dir.file("nope.csv")));
  EXPECT_EQ(missing.exit_code, 1);
  EXPECT_NE(missing.err.find("nope.csv"), std::string::npos) << missing.err;
  const std::string bad = dir.file("bad.csv");
  write_text(bad, "Sex,LTML\n0,350\n1,abc\n");
  const CommandResult parse = run_osteon("morpho measure " + tibia() + " --bone tibia --reference " + shell_quote(bad));
  EXPECT_EQ(parse.exit_code, 1);
  EXPECT_NE(parse.err.find("bad.csv: line 3"), std::string::npos) << parse.err;
}

}  // namespace
}  // namespace osteon::test
