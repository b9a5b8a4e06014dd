// `osteon report DIR` and `osteon report collect DIR... --out OUTDIR` as a user runs them.
#include "osteon/core/atomic_file.h"
#include "osteon/core/io.h"
#include "osteon/sim/analytic_shapes.h"
#include "run_command.h"
#include "test_paths.h"

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <regex>
#include <string>

namespace osteon {
namespace {

using test::run_osteon;
using test::shell_quote;

std::size_t occurrences(const std::string& s, const std::string& what) {
  std::size_t n = 0;
  for (auto p = s.find(what); p != std::string::npos; p = s.find(what, p + 1)) ++n;
  return n;
}

TEST(CliReport, RebuildsThePageFromTheRunFolder) {
  test::TempDir dir;
  std::filesystem::create_directories(dir.file("run"));
  write_file_atomically(dir.file("run/report.json"), read_file(test::fixture_path("report/report_ok.json")));
  TriMesh m = sim::make_icosphere(20.0, 2);
  Eigen::VectorXd e = 0.004 * m.V.col(2);
  e[0] = std::nan("");
  m.scalars.push_back({"signed_error_mm", e});
  write_mesh(dir.file("run/error_map.ply"), m);

  const auto r = run_osteon("report " + shell_quote(dir.file("run")) + " --image-size 64");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_EQ(r.out, dir.file("run/report.html") + "\n");
  const std::string html = read_file(dir.file("run/report.html"));
  EXPECT_EQ(occurrences(html, "src=\"data:image/png;base64,"), 12u);
  // --image-size 64: 64 × 48 renders, cropped to the bone, so no image is larger.
  const std::regex size("<img src=\"data:image/png;base64,[^\"]*\" width=\"([0-9]+)\" height=\"([0-9]+)\"");
  int n_images = 0;
  for (auto it = std::sregex_iterator(html.begin(), html.end(), size); it != std::sregex_iterator(); ++it, ++n_images) {
    EXPECT_LE(std::stoi((*it)[1].str()), 64);
    EXPECT_LE(std::stoi((*it)[2].str()), 48);
  }
  EXPECT_EQ(n_images, 12);

  // --out elsewhere; without error_map.ply the page has no images.
  std::filesystem::remove(dir.file("run/error_map.ply"));
  const auto r2 = run_osteon("report " + shell_quote(dir.file("run")) + " --out " + shell_quote(dir.file("x.html")));
  ASSERT_EQ(r2.exit_code, 0) << r2.err;
  EXPECT_EQ(occurrences(read_file(dir.file("x.html")), "data:image/png"), 0u);
}

TEST(CliReport, CollectWritesTheTableAndThePage) {
  test::TempDir dir;
  for (const char* name : {"a", "b"}) std::filesystem::create_directories(dir.file(name));
  write_file_atomically(dir.file("a/report.json"), read_file(test::fixture_path("report/report_ok.json")));
  write_file_atomically(dir.file("b/report.json"), read_file(test::fixture_path("report/report_failed.json")));
  const auto r = run_osteon("report collect " + shell_quote(dir.file("a")) + " " + shell_quote(dir.file("b")) +
                            " --out " + shell_quote(dir.file("all")));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_EQ(r.out, dir.file("all/collection.html") + "\n" + dir.file("all/collection.csv") + "\n");
  const std::string csv = read_file(dir.file("all/collection.csv"));
  EXPECT_EQ(occurrences(csv, "\n"), 1u + 2u + 5u);
  EXPECT_NE(csv.find(dir.file("b/report.json") + ",VHF-tibia-L-failed"), std::string::npos);
  // The subject's metadata in the collection table (header and each row).
  EXPECT_EQ(csv.rfind("name,sample,subject,age at death [years],sex,origin,bone,side,status,", 0), 0u) << csv;
  EXPECT_NE(csv.find(dir.file("a/report.json") + ",VHF-tibia-L-demo,VHF,59,F,USA,tibia,L,ok,"), std::string::npos) << csv;
}

TEST(CliReport, ErrorsNameTheFile) {
  test::TempDir dir;
  const auto missing = run_osteon("report " + shell_quote(dir.file("nowhere")));
  EXPECT_EQ(missing.exit_code, 1);
  EXPECT_NE(missing.err.find(dir.file("nowhere/report.json") + ": not found"), std::string::npos) << missing.err;

  test::write_text(dir.file("report.json"), "{\"schema\": \"osteon.measure/1\"}");
  const auto wrong = run_osteon("report " + shell_quote(dir.path().string()));
  EXPECT_EQ(wrong.exit_code, 1);
  EXPECT_NE(wrong.err.find(dir.file("report.json") + ": /schema: is \"osteon.measure/1\""), std::string::npos)
      << wrong.err;

  test::write_text(dir.file("report.json"), "{\"schema\": ");
  const auto bad = run_osteon("report collect " + shell_quote(dir.path().string()) + " --out " +
                              shell_quote(dir.file("o")));
  EXPECT_EQ(bad.exit_code, 1);
  EXPECT_NE(bad.err.find(dir.file("report.json") + ": byte "), std::string::npos) << bad.err;
  EXPECT_NE(bad.err.find("not valid JSON"), std::string::npos) << bad.err;

  const auto no_out = run_osteon("report collect " + shell_quote(dir.path().string()));
  EXPECT_EQ(no_out.exit_code, 1);
  EXPECT_NE(no_out.err.find("--out"), std::string::npos) << no_out.err;
}

}  // namespace
}  // namespace osteon
