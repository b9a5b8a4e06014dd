#include "osteon/core/error.h"

#include <gtest/gtest.h>

namespace osteon {
namespace {

TEST(FileError, MessageNamesFileLocationAndProblem) {
  const FileError e = FileError::at_line("scan.ply", 12, "expected a number for x, found 'abc'");
  EXPECT_STREQ(e.what(), "scan.ply: line 12: expected a number for x, found 'abc'");
  EXPECT_EQ(e.path(), "scan.ply");
  EXPECT_EQ(e.location(), "line 12");
  EXPECT_EQ(e.problem(), "expected a number for x, found 'abc'");
}

TEST(FileError, ByteOffsetAndNoLocation) {
  EXPECT_STREQ(FileError::at_byte("a.stl", 84, "truncated").what(), "a.stl: byte 84: truncated");
  EXPECT_STREQ(FileError("a.stl", "", "no such file").what(), "a.stl: no such file");
}

TEST(FileError, IsAnOsteonError) {
  try {
    throw FileError::at_line("x.obj", 3, "bad");
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("x.obj"), std::string::npos);
    return;
  }
  FAIL() << "FileError was not caught as osteon::Error";
}

}  // namespace
}  // namespace osteon
