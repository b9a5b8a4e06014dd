#include "osteon/core/atomic_file.h"

#include "detail/file_bytes.h"
#include "osteon/core/error.h"
#include "osteon/core/memory.h"

#include <atomic>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <fcntl.h>
#include <filesystem>
#include <string>
#include <sys/stat.h>
#include <unistd.h>

namespace osteon {
namespace {

std::string errno_text() { return std::strerror(errno); }

}  // namespace

// In the target's folder, so that the final rename is atomic.
std::string unique_temporary_sibling(const std::string& path, const std::string& suffix) {
  static std::atomic<unsigned> counter{0};
  return path + ".tmp." + std::to_string(::getpid()) + "." + std::to_string(counter++) + suffix;
}

void write_file_atomically(const std::string& path, std::string_view bytes) {
  const std::string temp = unique_temporary_sibling(path);
  const int fd = ::open(temp.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC, 0644);
  if (fd < 0) {
    const std::string reason = errno_text();
    const std::filesystem::path folder = std::filesystem::path(path).parent_path();
    std::error_code ec;
    if (!folder.empty() && !std::filesystem::is_directory(folder, ec)) {
      throw FileError(path, "", "cannot create output file: folder '" + folder.string() + "' does not exist");
    }
    throw FileError(path, "", "cannot create output file: " + reason);
  }
  std::size_t written = 0;
  while (written < bytes.size()) {
    const ssize_t n = ::write(fd, bytes.data() + written, bytes.size() - written);
    if (n < 0) {
      if (errno == EINTR) continue;
      const std::string reason = errno_text();
      ::close(fd);
      ::unlink(temp.c_str());
      throw FileError(path, "", "write failed: " + reason);
    }
    written += static_cast<std::size_t>(n);
  }
  if (::close(fd) != 0) {
    const std::string reason = errno_text();
    ::unlink(temp.c_str());
    throw FileError(path, "", "write failed on close: " + reason);
  }
  if (std::rename(temp.c_str(), path.c_str()) != 0) {
    const std::string reason = errno_text();
    ::unlink(temp.c_str());
    throw FileError(path, "", "cannot move the finished file into place: " + reason);
  }
}

std::string read_file(const std::string& path) {
  const detail::FileBytes bytes = detail::FileBytes::load(path);
  return std::string(bytes.view());
}

namespace detail {

FileBytes FileBytes::load(const std::string& path) {
  std::error_code ec;
  const auto status = std::filesystem::status(path, ec);
  if (ec || !std::filesystem::exists(status)) throw FileError(path, "", "no such file");
  if (std::filesystem::is_directory(status)) throw FileError(path, "", "is a directory, not a file");
  const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0) throw FileError(path, "", "cannot open: " + errno_text());
  struct stat info {};
  if (::fstat(fd, &info) != 0) {
    ::close(fd);
    throw FileError(path, "", "cannot stat: " + errno_text());
  }
  FileBytes out;
  const auto size = static_cast<std::size_t>(info.st_size);
  out.data_.reset(new char[size > 0 ? size : 1]);  // deliberately uninitialised
  prepare_for_writing(out.data_.get(), size);
  std::size_t done = 0;
  while (done < size) {
    const ssize_t n = ::read(fd, out.data_.get() + done, size - done);
    if (n < 0 && errno == EINTR) continue;
    if (n < 0) {
      const std::string reason = errno_text();
      ::close(fd);
      throw FileError(path, "", "read failed: " + reason);
    }
    if (n == 0) break;  // file shrank while reading: keep what is there
    done += static_cast<std::size_t>(n);
  }
  ::close(fd);
  out.size_ = done;
  return out;
}

}  // namespace detail
}  // namespace osteon
