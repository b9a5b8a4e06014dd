#include "osteon/core/error.h"

namespace osteon {
namespace {
std::string compose(const std::string& path, const std::string& location, const std::string& problem) {
  std::string out = path.empty() ? std::string("<memory>") : path;
  if (!location.empty()) out += ": " + location;
  out += ": " + problem;
  return out;
}
}  // namespace

FileError::FileError(std::string path, std::string location, std::string problem)
    : Error(compose(path, location, problem)),
      path_(std::move(path)),
      location_(std::move(location)),
      problem_(std::move(problem)) {}

FileError FileError::at_line(const std::string& path, std::int64_t line, const std::string& problem) {
  return FileError(path, "line " + std::to_string(line), problem);
}

FileError FileError::at_byte(const std::string& path, std::int64_t offset, const std::string& problem) {
  return FileError(path, "byte " + std::to_string(offset), problem);
}

}  // namespace osteon
