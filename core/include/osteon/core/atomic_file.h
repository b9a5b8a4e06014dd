// osteon: atomic output files.
#pragma once

#include <string>
#include <string_view>

namespace osteon {

/// Writes `bytes` to `path` through a temporary file in the same folder and a rename, so that
/// the file is either the old one or the complete new one. Throws FileError on failure.
void write_file_atomically(const std::string& path, std::string_view bytes);

/// A path in the folder of `path` that no other call of this process returns (pid + counter),
/// ending with `suffix`; for writers that must hand a path to a library (PCL) before renaming.
std::string unique_temporary_sibling(const std::string& path, const std::string& suffix = "");

/// Reads a whole file. Throws FileError if it is missing, a directory, or unreadable.
std::string read_file(const std::string& path);

}  // namespace osteon
