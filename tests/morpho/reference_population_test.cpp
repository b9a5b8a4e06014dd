// The reference population: statistics equal a hand computation on a small CSV, bad CSVs name
// file, line and column, and the Goldman file gives the summary its SOURCES.md states.
#include "osteon/morpho/reference_population.h"

#include "test_paths.h"

#include "osteon/core/error.h"

#include <gtest/gtest.h>

#include <cmath>
#include <string>

namespace osteon::morpho {
namespace {

// Five individuals (quoted text with a comma, empty cells, an uncertain sex "1?", text in Age).
const char* kSmall =
    "Inst,ID,Sex,Age,NOTE,LFML,RFML\n"
    "A,1,0,40-50,\"Point Hope, AK\",400,402\n"
    "A,2,1,50+,,380,\n"
    "A,3,0,,\"say \"\"hi\"\"\",420,418\n"
    "A,4,1?,30-40,,390,391\n"
    "A,5,1,,,360,362\n";

std::string write(const test::TempDir& dir, const std::string& name, const std::string& text) {
  const std::string path = dir.file(name);
  test::write_text(path, text);
  return path;
}

TEST(ReferencePopulation, HandComputedStatistics) {
  test::TempDir dir;
  const ReferencePopulation pop = ReferencePopulation::read_csv(write(dir, "small.csv", kSmall));
  EXPECT_EQ(pop.n_rows(), 5);
  EXPECT_TRUE(pop.has_column("FML"));
  EXPECT_FALSE(pop.has_column("TML"));
  // Left, both sexes: 400 380 420 390 360: mean 390, SD sqrt((100+100+900+0+900)/4) = sqrt(500).
  const ReferenceStats all = pop.stats("FML", Sex::Unknown, Side::Left);
  EXPECT_EQ(all.n, 5);
  EXPECT_DOUBLE_EQ(all.mean_mm, 390);
  EXPECT_NEAR(all.sd_mm, std::sqrt(500.0), 1e-12);
  EXPECT_EQ(all.min_mm, 360);
  EXPECT_EQ(all.max_mm, 420);
  // Left males: 400, 420: mean 410, SD sqrt(200). Left females: 380, 360 (the "1?" row is not
  // counted): mean 370.
  const ReferenceStats male = pop.stats("FML", Sex::Male, Side::Left);
  EXPECT_EQ(male.n, 2);
  EXPECT_DOUBLE_EQ(male.mean_mm, 410);
  EXPECT_NEAR(male.sd_mm, std::sqrt(200.0), 1e-12);
  EXPECT_DOUBLE_EQ(pop.stats("FML", Sex::Female, Side::Left).mean_mm, 370);
  // Right: 402 391 418 362 (an empty cell is missing); pooled males: 400 402 420 418: mean 410,
  // SD sqrt((100+64+100+64)/3).
  EXPECT_EQ(pop.stats("FML", Sex::Unknown, Side::Right).n, 4);
  const ReferenceStats pooled = pop.stats("FML", Sex::Male, Side::Unknown);
  EXPECT_EQ(pooled.n, 4);
  EXPECT_NEAR(pooled.sd_mm, std::sqrt(328.0 / 3), 1e-12);

  // z = (405 - 390) / sqrt(500) = 0.67082; percentile: 4 of 5 below = 80.
  auto c = pop.compare("FML", Sex::Unknown, Side::Left, 405);
  ASSERT_TRUE(c);
  EXPECT_NEAR(c->z, 15 / std::sqrt(500.0), 1e-12);
  EXPECT_DOUBLE_EQ(c->percentile, 80);
  EXPECT_FALSE(c->implausible);
  // A tie counts half: 400 has 3 below and 1 equal: (3 + 0.5) / 5 = 70.
  EXPECT_DOUBLE_EQ(pop.compare("FML", Sex::Unknown, Side::Left, 400)->percentile, 70);
  // 4.05 (a femur in dm instead of mm): z = (4.05 - 390) / sqrt(500) = -17.3: implausible.
  c = pop.compare("FML", Sex::Unknown, Side::Left, 4.05);
  EXPECT_TRUE(c->implausible);
  EXPECT_DOUBLE_EQ(c->percentile, 0);
  EXPECT_NEAR(c->z, (4.05 - 390) / std::sqrt(500.0), 1e-12);
  EXPECT_THROW(pop.stats("TML", Sex::Unknown, Side::Left), InvalidInput);
  EXPECT_THROW(pop.compare("FML", Sex::Unknown, Side::Left, NAN), InvalidInput);
}

TEST(ReferencePopulation, ClassicMacAndWindowsLineEnds) {
  test::TempDir dir;
  std::string cr = kSmall, crlf;
  for (char& ch : cr)
    if (ch == '\n') ch = '\r';
  for (char ch : std::string(kSmall)) crlf += ch == '\n' ? std::string("\r\n") : std::string(1, ch);
  for (const std::string& text : {cr, crlf}) {
    const ReferencePopulation pop = ReferencePopulation::read_csv(write(dir, "e.csv", text));
    EXPECT_EQ(pop.n_rows(), 5);
    EXPECT_NEAR(pop.stats("FML", Sex::Unknown, Side::Left).sd_mm, std::sqrt(500.0), 1e-12);
  }
  // Line numbers still count with CR line ends.
  std::string bad = "Sex,LFML\r0,400\r1,x\r";
  try {
    ReferencePopulation::read_csv(write(dir, "bad_cr.csv", bad));
    FAIL() << "no error";
  } catch (const FileError& e) {
    EXPECT_EQ(e.location(), "line 3") << e.what();
  }
}

struct BadCsv {
  const char* name;
  const char* text;
  const char* location;  // expected FileError location ("" = the whole file)
  const char* words;     // expected in the message
};

class ReferencePopulationBad : public ::testing::TestWithParam<BadCsv> {};

TEST_P(ReferencePopulationBad, NamesFileLineAndColumn) {
  const BadCsv b = GetParam();
  test::TempDir dir;
  const std::string path = write(dir, std::string(b.name) + ".csv", b.text);
  try {
    ReferencePopulation::read_csv(path);
    FAIL() << b.name << ": no error";
  } catch (const FileError& e) {
    EXPECT_EQ(e.path(), path);
    EXPECT_EQ(e.location(), b.location) << e.what();
    EXPECT_NE(std::string(e.what()).find(b.words), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find(b.name), std::string::npos) << e.what();
  }
}

INSTANTIATE_TEST_SUITE_P(
    Files, ReferencePopulationBad,
    ::testing::Values(BadCsv{"empty", "", "", "empty"},
                      BadCsv{"no_sex", "ID,LFML\n1,400\n", "line 1", "'Sex'"},
                      BadCsv{"no_measure", "ID,Sex,Age\n1,0,40\n", "line 1", "measurement column"},
                      BadCsv{"repeated", "Sex,LFML,LFML\n0,1,2\n", "line 1", "twice"},
                      BadCsv{"short_row", "Sex,LFML,RFML\n0,400,401\n1,380\n", "line 3", "2 fields"},
                      BadCsv{"text_value", "Sex,Age,LFML\n0,40-50,400\n\n1,50+,4OO\n", "line 4", "column 'LFML'"},
                      BadCsv{"negative", "Sex,LFML\n0,-400\n", "line 2", "> 0"},
                      BadCsv{"nan", "Sex,LFML\n0,nan\n", "line 2", "not a number"},
                      BadCsv{"bad_sex", "Sex,LFML\n0,400\n2,380\n", "line 3", "column 'Sex'"},
                      BadCsv{"open_quote", "Sex,NOTE,LFML\n0,\"ok\",400\n1,\"broken,380\n", "line 3", "unterminated"}),
    [](const ::testing::TestParamInfo<BadCsv>& p) { return std::string(p.param.name); });

TEST(ReferencePopulation, MissingFileSaysSo) {
  try {
    ReferencePopulation::read_csv("/nonexistent/Goldman.csv");
    FAIL();
  } catch (const FileError& e) {
    EXPECT_NE(std::string(e.what()).find("/nonexistent/Goldman.csv"), std::string::npos);
    EXPECT_NE(std::string(e.what()).find("does not exist"), std::string::npos);
  }
}

// SOURCES.md's summary (computed by the data's curator, independently of this code): left femur
// maximum length n 1421, mean 427.1, SD 31.5; left head diameter n 1421, mean 43.4, SD 4.0;
// left tibia maximum length n 1403, mean 353.1; left humerus maximum length n 1376, mean 303.8.
TEST(ReferencePopulation, GoldmanMatchesItsSourcesSummary) {
  OSTEON_REQUIRE_SHARED_DATA(path, "osteometry/Goldman.csv");
  const ReferencePopulation pop = ReferencePopulation::read_csv(path);
  EXPECT_EQ(pop.n_rows(), 1538);
  const ReferenceStats fml = pop.stats("FML", Sex::Unknown, Side::Left);
  EXPECT_EQ(fml.n, 1421);
  EXPECT_NEAR(fml.mean_mm, 427.1, 0.05);
  EXPECT_NEAR(fml.sd_mm, 31.5, 0.05);
  EXPECT_EQ(fml.min_mm, 345);
  EXPECT_EQ(fml.max_mm, 531);
  EXPECT_EQ(pop.stats("FML", Sex::Unknown, Side::Right).n, 1426);
  EXPECT_NEAR(pop.stats("FML", Sex::Unknown, Side::Right).mean_mm, 425.7, 0.05);
  const ReferenceStats fhd = pop.stats("FHD", Sex::Unknown, Side::Left);
  EXPECT_EQ(fhd.n, 1421);
  EXPECT_NEAR(fhd.mean_mm, 43.4, 0.05);
  EXPECT_NEAR(fhd.sd_mm, 4.0, 0.05);
  EXPECT_EQ(pop.stats("TML", Sex::Unknown, Side::Left).n, 1403);
  EXPECT_NEAR(pop.stats("TML", Sex::Unknown, Side::Left).mean_mm, 353.1, 0.05);
  EXPECT_EQ(pop.stats("HML", Sex::Unknown, Side::Left).n, 1376);
  EXPECT_NEAR(pop.stats("HML", Sex::Unknown, Side::Left).mean_mm, 303.8, 0.05);
  // Males are longer than females; a 4.3 mm "femur" (cm read as mm) is implausible.
  EXPECT_GT(pop.stats("FML", Sex::Male, Side::Left).mean_mm, pop.stats("FML", Sex::Female, Side::Left).mean_mm + 20);
  EXPECT_TRUE(pop.compare("FML", Sex::Unknown, Side::Left, 42.71)->implausible);
  // The mean itself sits at z 0 and near the 50th percentile.
  const auto c = pop.compare("FML", Sex::Unknown, Side::Left, fml.mean_mm);
  EXPECT_NEAR(c->z, 0, 1e-12);
  EXPECT_NEAR(c->percentile, 50, 5);
}

}  // namespace
}  // namespace osteon::morpho
