// `osteon run` as a user runs it: a bad manifest (exit 1, one stderr line naming the file and
// the JSON pointer), and the bundled demo sample end to end.
#include <gtest/gtest.h>

#include <filesystem>
#include <nlohmann/json.hpp>
#include <string>

#include "osteon/core/atomic_file.h"
#include "run_command.h"
#include "test_paths.h"

namespace osteon {
namespace {

using json = nlohmann::json;
using test::run_osteon;
using test::shell_quote;

TEST(CliRun, BadManifestExitsOneNamingFileAndPointer) {
  test::TempDir dir;
  test::write_text(dir.file("p1.ply"), "x");
  test::write_text(dir.file("sample.json"),
                   R"({"schema": "osteon.sample/1", "id": "S", "bone": {"name": "tibia", "side": "left"},
                                                "scans": ["p1.ply"]})");
  const auto r =
      run_osteon("run " + shell_quote(dir.file("sample.json")) + " --out " + shell_quote(dir.file("out")));
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_EQ(r.err, "osteon: error: " + dir.file("sample.json") + ": /bone/side: must be 'L' or 'R'\n");
}

// The demo sample (fixtures/samples/tibia_demo) takes about 2 minutes on 2 cores, over the
// suite's budget: run it by hand with --gtest_also_run_disabled_tests (scripts/demo runs the
// same job).
TEST(CliRun, DISABLED_DemoSampleWritesEveryOutput) {
  test::TempDir dir;
  const auto r = run_osteon("run " + shell_quote(test::fixture_path("samples/tibia_demo/sample.json")) +
                            " --out " + shell_quote(dir.file("out")) + " --quiet");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const json report = json::parse(read_file(dir.file("out/report.json")));
  EXPECT_EQ(report["status"], "ok");
  EXPECT_EQ(report["levels"].size(), 3u);
  for (const auto& c : report["checks"]) EXPECT_TRUE(c["pass"].get<bool>()) << c.dump();
  EXPECT_TRUE(report["morphometrics"].contains("agreement"));
  for (const char* f :
       {"report.html", "provenance.json", "poisson.ply", "error_map.ply", "levels.csv", "agreement.csv"})
    EXPECT_TRUE(std::filesystem::exists(dir.file(std::string("out/") + f))) << f;
}

}  // namespace
}  // namespace osteon
