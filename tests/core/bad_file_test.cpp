#include "bad_file_test.h"

#include "osteon/core/error.h"
#include "osteon/core/io.h"
#include "test_paths.h"

#include <filesystem>

namespace osteon::test {

TEST_P(BadFileTest, NamesTheFileThePlaceAndTheProblem) {
  const BadFile& bad = GetParam();
  const std::string path = fixture_path(std::string("bad/") + bad.file);
  ASSERT_TRUE(std::filesystem::exists(path)) << path;
  try {
    read_geometry(path);
    FAIL() << bad.file << " was accepted";
  } catch (const FileError& e) {
    EXPECT_EQ(e.path(), path);
    EXPECT_EQ(std::string(e.what()).rfind(path, 0), 0u) << "message must start with the path: " << e.what();
    EXPECT_EQ(e.location(), bad.location) << e.what();
    EXPECT_NE(e.problem().find(bad.problem), std::string::npos) << e.what();
  }
}

}  // namespace osteon::test
