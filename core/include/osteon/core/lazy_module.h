// osteon: parts of a library that are loaded only when first used.
//
// Why: PCL and Open3D bring about 160 shared libraries; the dynamic loader spent about 0.2 s
// binding them at the start of every osteon process (perf: two thirds of `osteon --version`),
// although only PCD files, FPFH / RANSAC and Poisson use them. The code that includes them is
// built as CMake MODULE libraries (osteon_core_pcd, osteon_recon_pcl, osteon_recon_open3d), each
// exporting one C entry point that returns a table of functions, and dlopen'ed by the library
// that owns it on first use (docs/core.md "Modules loaded on first use").
#pragma once

#include <cstdint>
#include <mutex>
#include <string>

namespace osteon {

/// One dlopen'ed module, loaded at most once per process (RTLD_NOW | RTLD_LOCAL, on the first
/// call of entry(), thread-safe) and never unloaded. It is looked for first beside the running
/// executable (/proc/self/exe's directory: a copied or installed tree), then at the path the
/// build configured (its build-tree location, so that test binaries elsewhere find it too).
/// Meant as a function-local static of the one .cpp file that calls into the module.
class LazyModule {
 public:
  /// @param file_name the module's file name, e.g. "osteon_core_pcd.so".
  /// @param built_path where the build put it (an absolute path; may be empty).
  /// @param entry_symbol the extern "C" function it exports.
  /// @param needed_for what fails without it, for the error message, e.g. "reading and writing PCD files".
  LazyModule(std::string file_name, std::string built_path, std::string entry_symbol, std::string needed_for);

  /// The address of the entry point. Throws DependencyError naming every path tried and
  /// dlerror()'s reason when the module cannot be loaded (the same error on every call).
  void* entry() const;

  /// The module's table of functions: the entry point called as `const Api* ()`, checked against
  /// this build (Api's first members: std::uint32_t abi, table_size). Throws DependencyError for
  /// a module that cannot be loaded or whose table is another version (a stale file from
  /// another build).
  template <typename Api>
  const Api& table(std::uint32_t expected_abi) const {
    const Api* api = reinterpret_cast<const Api* (*)()>(entry())();
    if (api->abi != expected_abi || api->table_size != sizeof(Api)) throw_mismatch(api->abi, expected_abi);
    return *api;
  }

  /// The file that was loaded (after a successful entry()).
  const std::string& loaded_path() const { return loaded_path_; }

 private:
  void load() const;
  [[noreturn]] void throw_mismatch(std::uint32_t abi, std::uint32_t expected_abi) const;

  std::string file_name_, built_path_, entry_symbol_, needed_for_;
  mutable std::once_flag once_;
  mutable void* entry_ = nullptr;
  mutable std::string loaded_path_, error_;
};

}  // namespace osteon
