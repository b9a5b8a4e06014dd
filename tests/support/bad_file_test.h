// The bad-input corpus test shared by every format: each file in fixtures/bad/ must be refused
// with a FileError whose message starts with the path and names the place and the problem.
// Each format's test file lists its files with
//   INSTANTIATE_TEST_SUITE_P(Ply, BadFileTest, ::testing::Values(BadFile{...}, ...), bad_file_test_name);
// the test body lives once, in tests/core/bad_file_test.cpp.
#pragma once

#include <gtest/gtest.h>

#include <string>

namespace osteon::test {

struct BadFile {
  const char* file;      ///< name in fixtures/bad/
  const char* location;  ///< FileError::location(), "" when the problem is the whole file
  const char* problem;   ///< a part of FileError::problem()
};

inline void PrintTo(const BadFile& bad, std::ostream* os) { *os << bad.file; }

class BadFileTest : public ::testing::TestWithParam<BadFile> {};

/// The file's stem ("ply_empty" for ply_empty.ply), a valid test name.
inline std::string bad_file_test_name(const ::testing::TestParamInfo<BadFile>& info) {
  const std::string name = info.param.file;
  return name.substr(0, name.find('.'));
}

}  // namespace osteon::test
