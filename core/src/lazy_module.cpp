// The loader of osteon's heavy modules (osteon/core/lazy_module.h).
//
// RTLD_NOW: every symbol of the module and of PCL / Open3D below it is bound inside dlopen, so a
// missing or mismatched library fails here with dlerror()'s message, never later as a crash in
// the middle of a computation. RTLD_LOCAL: the module's symbols (and PCL's, Open3D's) stay out
// of the global scope, so they cannot interpose on anything the executable or another module
// binds. The handle is never closed: PCL and Open3D register static state and atexit handlers.
#include "osteon/core/lazy_module.h"

#include <dlfcn.h>
#include <unistd.h>

#include <climits>
#include <string>
#include <utility>
#include <vector>

#include "osteon/core/error.h"

namespace osteon {
namespace {

// The directory of the running executable, with its trailing '/', or "" when unknown.
std::string executable_dir() {
  char buffer[PATH_MAX];
  const ssize_t n = ::readlink("/proc/self/exe", buffer, sizeof buffer - 1);
  if (n <= 0) return {};
  const std::string path(buffer, static_cast<std::size_t>(n));
  const std::size_t slash = path.rfind('/');
  return slash == std::string::npos ? std::string() : path.substr(0, slash + 1);
}

}  // namespace

LazyModule::LazyModule(std::string file_name, std::string built_path, std::string entry_symbol,
                       std::string needed_for)
    : file_name_(std::move(file_name)),
      built_path_(std::move(built_path)),
      entry_symbol_(std::move(entry_symbol)),
      needed_for_(std::move(needed_for)) {}

void LazyModule::load() const {
  std::vector<std::string> candidates;
  const std::string beside = executable_dir();
  if (!beside.empty()) candidates.push_back(beside + file_name_);
  if (!built_path_.empty() && (candidates.empty() || candidates.front() != built_path_)) {
    candidates.push_back(built_path_);
  }
  std::string tried;
  for (const std::string& path : candidates) {
    if (::access(path.c_str(), F_OK) != 0) {
      tried += (tried.empty() ? "" : "; ") + path + ": no such file";
      continue;
    }
    // From here on a failure is final: a module that is there but does not load is broken, and
    // silently taking another copy would hide that.
    void* handle = ::dlopen(path.c_str(), RTLD_NOW | RTLD_LOCAL);
    if (!handle) {
      const char* reason = ::dlerror();
      error_ = "cannot load " + path + " (needed for " + needed_for_ + "): " + (reason ? reason : "dlopen failed");
      return;
    }
    ::dlerror();
    void* entry = ::dlsym(handle, entry_symbol_.c_str());
    if (!entry) {
      const char* reason = ::dlerror();
      error_ = path + " (needed for " + needed_for_ + ") has no entry point " + entry_symbol_ + ": " +
               (reason ? reason : "dlsym returned null");
      return;
    }
    entry_ = entry;
    loaded_path_ = path;
    return;
  }
  error_ = "cannot find the module " + file_name_ + " (needed for " + needed_for_ + "; it is built with osteon): " +
           (tried.empty() ? std::string("no location known") : tried);
}

void* LazyModule::entry() const {
  std::call_once(once_, [this] { load(); });
  if (!entry_) throw DependencyError(error_);
  return entry_;
}

void LazyModule::throw_mismatch(std::uint32_t abi, std::uint32_t expected_abi) const {
  throw DependencyError(loaded_path_ + " (needed for " + needed_for_ + ") does not belong to this build of osteon: " +
                        "its table is version " + std::to_string(abi) + ", expected " + std::to_string(expected_abi) +
                        " (rebuild osteon)");
}

}  // namespace osteon
