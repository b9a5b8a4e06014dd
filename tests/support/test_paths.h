// Paths and temporary folders for tests.
#pragma once

#include <gtest/gtest.h>

#include <atomic>
#include <filesystem>
#include <fstream>
#include <string>
#include <unistd.h>

namespace osteon::test {

inline std::string fixture_path(const std::string& relative) {
  return std::string(OSTEON_FIXTURES_DIR) + "/" + relative;
}

/// A file under ../shared/data, or "" when that folder is absent (callers GTEST_SKIP()).
inline std::string shared_data_path(const std::string& relative) {
  const std::string path = std::string(OSTEON_SHARED_DATA_DIR) + "/" + relative;
  return std::filesystem::exists(path) ? path : std::string();
}

#define OSTEON_REQUIRE_SHARED_DATA(var, relative)                                          \
  const std::string var = ::osteon::test::shared_data_path(relative);                       \
  if (var.empty()) GTEST_SKIP() << "shared data file " << (relative)                        \
                                << " not found beside the project (../shared/data): skipped"

/// A fresh folder removed at the end of the test.
class TempDir {
 public:
  TempDir() {
    static std::atomic<int> counter{0};
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    std::string name = "osteon_test_";
    if (info) name += std::string(info->test_suite_name()) + "_" + info->name() + "_";
    name += std::to_string(::getpid()) + "_" + std::to_string(counter++);
    path_ = std::filesystem::temp_directory_path() / name;
    std::filesystem::remove_all(path_);
    std::filesystem::create_directories(path_);
  }
  ~TempDir() {
    std::error_code ec;
    std::filesystem::remove_all(path_, ec);
  }
  TempDir(const TempDir&) = delete;
  TempDir& operator=(const TempDir&) = delete;

  std::string file(const std::string& name) const { return (path_ / name).string(); }
  const std::filesystem::path& path() const { return path_; }

 private:
  std::filesystem::path path_;
};

inline void write_text(const std::string& path, const std::string& bytes) {
  std::ofstream out(path, std::ios::binary);
  out << bytes;
}

}  // namespace osteon::test
