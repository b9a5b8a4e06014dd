// Format detection, dispatch, atomic writes and unit guessing (each format has its own test file).
#include "osteon/core/io.h"

#include "osteon/core/atomic_file.h"
#include "osteon/core/error.h"
#include "osteon/core/units.h"
#include "test_paths.h"

#include <gtest/gtest.h>

#include <filesystem>

namespace osteon {
namespace {

TEST(SniffFormat, RecognisesEachFormatFromContent) {
  EXPECT_EQ(sniff_format("ply\nformat ascii 1.0\n"), FileFormat::Ply);
  EXPECT_EQ(sniff_format("solid x\n facet normal 0 0 1\n"), FileFormat::Stl);
  EXPECT_EQ(sniff_format("OFF\n3 1 0\n"), FileFormat::Off);
  EXPECT_EQ(sniff_format("# comment\nNOFF\n"), FileFormat::Off);
  EXPECT_EQ(sniff_format("# .PCD v0.7\nVERSION 0.7\nFIELDS x y z\n"), FileFormat::Pcd);
  EXPECT_EQ(sniff_format("# made by hand\nv 1 2 3\n"), FileFormat::Obj);
  EXPECT_EQ(sniff_format("// scanner export\n1.0, 2.0, 3.0\n"), FileFormat::Xyz);
  EXPECT_EQ(sniff_format("1 2 3 0 0 1\n"), FileFormat::Xyz);
  EXPECT_EQ(sniff_format("hello world\n"), std::nullopt);
}

TEST(SniffFormat, BinaryStlWhoseHeaderSaysSolid) {
  std::string bytes(84 + 50, '\0');
  bytes.replace(0, 5, "solid");
  bytes[80] = 1;  // one facet: size matches 84 + 50
  EXPECT_EQ(sniff_format(bytes), FileFormat::Stl);
}

TEST(FormatFromExtension, CaseInsensitive) {
  EXPECT_EQ(format_from_extension("a/B.PLY"), FileFormat::Ply);
  EXPECT_EQ(format_from_extension("scan.asc"), FileFormat::Xyz);
  EXPECT_EQ(format_from_extension("scan.pts"), FileFormat::Xyz);
  EXPECT_EQ(format_from_extension("noext"), std::nullopt);
}

TEST(DetectFormat, MissingEmptyAndUnknownFilesAreClearErrors) {
  test::TempDir dir;
  EXPECT_THROW(
      {
        try {
          detect_format(dir.file("absent.ply"));
        } catch (const FileError& e) {
          EXPECT_EQ(e.problem(), "no such file");
          throw;
        }
      },
      FileError);
  test::write_text(dir.file("empty.ply"), "");
  try {
    read_geometry(dir.file("empty.ply"));
    FAIL() << "empty file accepted";
  } catch (const FileError& e) {
    EXPECT_EQ(e.problem(), "file is empty");
  }
  test::write_text(dir.file("mystery.bin"), "hello world\n");
  try {
    detect_format(dir.file("mystery.bin"));
    FAIL() << "unknown format accepted";
  } catch (const FileError& e) {
    EXPECT_NE(e.problem().find("unknown file format"), std::string::npos);
  }
  EXPECT_THROW(detect_format(dir.path().string()), FileError);  // a directory
}

TEST(ReadOptions, RejectsNonPositiveScale) {
  ReadOptions options;
  options.scale_to_mm = 0;
  EXPECT_THROW(read_geometry_from_memory("1 2 3\n", "x.xyz", options), InvalidInput);
}

TEST(AtomicFile, WritesCompletelyAndLeavesNoTemporaries) {
  test::TempDir dir;
  const std::string path = dir.file("out.txt");
  write_file_atomically(path, "first");
  write_file_atomically(path, "second version");
  EXPECT_EQ(read_file(path), "second version");
  int entries = 0;
  for (const auto& entry : std::filesystem::directory_iterator(dir.path())) {
    (void)entry;
    ++entries;
  }
  EXPECT_EQ(entries, 1);
}

TEST(AtomicFile, FailureNamesTheFileAndKeepsNothing) {
  test::TempDir dir;
  const std::string path = dir.file("no_such_folder/out.txt");
  try {
    write_file_atomically(path, "x");
    FAIL() << "write into a missing folder succeeded";
  } catch (const FileError& e) {
    EXPECT_EQ(e.path(), path);
    EXPECT_NE(e.problem().find("cannot create"), std::string::npos);
  }
}

TEST(Units, GuessesMetresForSubUnitExtent) {
  BoundingBox box;
  box.min_mm = {0, 0, 0};
  box.max_mm = {0.155, 0.152, 0.117};  // the Stanford bunny, in metres
  const UnitGuess guess = guess_unit(box);
  EXPECT_EQ(guess.unit, LengthUnit::Metre);
  EXPECT_FALSE(guess.plausible_as_mm);
  ASSERT_TRUE(unit_diagnostic(box, "bun000.ply"));
  EXPECT_NE(unit_diagnostic(box, "bun000.ply")->message.find("--unit m"), std::string::npos);
  box.max_mm = {481.8, 88.4, 176.6};  // a femur in mm
  EXPECT_TRUE(guess_unit(box).plausible_as_mm);
  EXPECT_FALSE(unit_diagnostic(box, "femur.ply"));
}

TEST(Units, ParseAndScale) {
  EXPECT_EQ(parse_length_unit("M"), LengthUnit::Metre);
  EXPECT_EQ(parse_length_unit("micron"), LengthUnit::Micrometre);
  EXPECT_EQ(parse_length_unit("furlong"), std::nullopt);
  EXPECT_DOUBLE_EQ(mm_per_unit(LengthUnit::Metre), 1000.0);
  EXPECT_DOUBLE_EQ(mm_per_unit(LengthUnit::Micrometre), 0.001);
}

}  // namespace
}  // namespace osteon
