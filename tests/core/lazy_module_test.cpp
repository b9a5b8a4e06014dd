// The loader of the modules dlopen'ed on first use (osteon/core/lazy_module.h). The real modules
// are exercised by every PCD, FPFH, RANSAC and Poisson test; here: the failures and the once.
#include "osteon/core/lazy_module.h"

#include <dlfcn.h>
#include <gtest/gtest.h>

#include <cstdio>
#include <exception>
#include <fstream>
#include <string>
#include <thread>
#include <vector>

#include "osteon/core/error.h"

namespace osteon {
namespace {

std::string message_of(const LazyModule& module) {
  try {
    module.entry();
  } catch (const DependencyError& e) {
    return e.what();
  }
  return "";
}

bool contains(const std::string& text, const std::string& part) { return text.find(part) != std::string::npos; }

// libstdc++'s own file, a shared library that is surely there.
std::string libstdcxx_path() {
  Dl_info info{};
  if (::dladdr(reinterpret_cast<void*>(&std::terminate), &info) == 0 || !info.dli_fname) return "";
  return info.dli_fname;
}

TEST(LazyModule, MissingFileNamesEveryPathTriedAndWhatNeedsIt) {
  const LazyModule module("osteon_no_such_module.so", "/nonexistent/build/osteon_no_such_module.so", "entry",
                          "testing the loader");
  const std::string message = message_of(module);
  EXPECT_TRUE(contains(message, "/nonexistent/build/osteon_no_such_module.so: no such file")) << message;
  EXPECT_TRUE(contains(message, "osteon_no_such_module.so")) << message;
  EXPECT_TRUE(contains(message, "testing the loader")) << message;
  // The directory of this test binary was tried first.
  EXPECT_LT(message.find("/osteon_no_such_module.so: no such file"), message.find("/nonexistent/")) << message;
  EXPECT_EQ(message_of(module), message);  // the same error again, not a retry or a crash
}

TEST(LazyModule, FileThatIsNoLibraryGivesDlerror) {
  const std::string path = ::testing::TempDir() + "osteon_lazy_module_garbage.so";
  std::ofstream(path) << "not an ELF file\n";
  const LazyModule module("osteon_lazy_module_garbage.so", path, "entry", "testing the loader");
  const std::string message = message_of(module);
  std::remove(path.c_str());
  EXPECT_TRUE(contains(message, "cannot load " + path + " (needed for testing the loader): ")) << message;
  EXPECT_TRUE(contains(message, "too short") || contains(message, "invalid ELF header")) << message;
}

TEST(LazyModule, LibraryWithoutTheEntryPoint) {
  const std::string path = libstdcxx_path();
  ASSERT_FALSE(path.empty());
  const LazyModule module("osteon_not_beside_the_test.so", path, "osteon_no_such_entry", "testing the loader");
  const std::string message = message_of(module);
  EXPECT_TRUE(contains(message, path + " (needed for testing the loader) has no entry point osteon_no_such_entry"))
      << message;
}

TEST(LazyModule, LoadsOnceFromManyThreads) {
  const std::string path = libstdcxx_path();
  ASSERT_FALSE(path.empty());
  const LazyModule module("osteon_not_beside_the_test.so", path, "__cxa_throw", "testing the loader");
  std::vector<void*> seen(8, nullptr);
  std::vector<std::thread> threads;
  for (std::size_t t = 0; t < seen.size(); ++t) threads.emplace_back([&, t] { seen[t] = module.entry(); });
  for (std::thread& t : threads) t.join();
  EXPECT_NE(seen[0], nullptr);
  for (void* p : seen) EXPECT_EQ(p, seen[0]);
  void* const handle = ::dlopen(path.c_str(), RTLD_LAZY | RTLD_NOLOAD);  // already loaded: no new load
  ASSERT_NE(handle, nullptr);
  EXPECT_EQ(seen[0], ::dlsym(handle, "__cxa_throw"));
  EXPECT_EQ(module.loaded_path(), path);
}

}  // namespace
}  // namespace osteon
