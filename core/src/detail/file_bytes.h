// osteon (private): whole-file input buffers for the readers.
#pragma once

#include <cstddef>
#include <memory>
#include <string>
#include <string_view>

namespace osteon::detail {

/// The bytes of a file, read in one go into an uninitialised buffer (no zero-fill: large
/// scans are bandwidth-bound and a 160 MB memset is measurable).
class FileBytes {
 public:
  /// Throws FileError if the file is missing, a directory or unreadable.
  static FileBytes load(const std::string& path);
  std::string_view view() const { return {data_.get(), size_}; }

 private:
  std::unique_ptr<char[]> data_;
  std::size_t size_ = 0;
};

}  // namespace osteon::detail
