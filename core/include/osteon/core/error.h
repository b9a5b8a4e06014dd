// osteon: error types shared by every module.
//
// Policy (docs/core.md): throw for malformed input, invalid options, unreadable files and
// dependency failures; report "not defined for this input" inside result structs instead.
#pragma once

#include <cstdint>
#include <stdexcept>
#include <string>

namespace osteon {

/// Base of every exception osteon throws on purpose.
class Error : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// In-memory input or option that breaks a documented contract (NaN, bad index, wrong shape).
class InvalidInput : public Error {
 public:
  using Error::Error;
};

/// A third-party library reported a failure (Embree device error, PCL reader failure...).
class DependencyError : public Error {
 public:
  using Error::Error;
};

/// A file that cannot be read, parsed or written.
/// what() reads "<path>: <location>: <problem>", or "<path>: <problem>" without a location,
/// so that a user sees at once which file, where in it, and what is wrong.
class FileError : public Error {
 public:
  /// @param location e.g. "line 12", "byte 4096", or "" when the place is the whole file.
  FileError(std::string path, std::string location, std::string problem);

  static FileError at_line(const std::string& path, std::int64_t line, const std::string& problem);
  static FileError at_byte(const std::string& path, std::int64_t offset, const std::string& problem);

  const std::string& path() const { return path_; }
  const std::string& location() const { return location_; }
  const std::string& problem() const { return problem_; }

 private:
  std::string path_, location_, problem_;
};

}  // namespace osteon
