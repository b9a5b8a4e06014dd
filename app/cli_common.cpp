#include "cli.h"

#include "osteon/core/error.h"

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <limits>
#include <sstream>

#include <malloc.h>
#include <sys/resource.h>

namespace osteon::cli {

void add_input_options(CLI::App& command, InputOptions& options) {
  command.add_option("--unit", options.unit,
                     "Length unit of the input coordinates: um, mm, cm or m (scaled to mm on read)")
      ->capture_default_str();
  command.add_option("--format", options.format,
                     "Read as this format (ply, obj, stl, off, xyz, pcd) instead of detecting it");
}

ReadOptions to_read_options(const InputOptions& options) {
  ReadOptions read;
  const auto unit = parse_length_unit(options.unit);
  if (!unit) throw InvalidInput("--unit must be one of um, mm, cm, m; got '" + options.unit + "'");
  read.scale_to_mm = mm_per_unit(*unit);
  if (!options.format.empty()) {
    read.format = parse_file_format(options.format);
    if (!read.format) {
      throw InvalidInput("--format must be one of ply, obj, stl, off, xyz, pcd; got '" +
                         options.format + "'");
    }
  }
  return read;
}

Eigen::Isometry3d read_rigid_transform(const std::string& spec, const std::string& flag) {
  const std::size_t hash = spec.find('#');
  const std::string path = spec.substr(0, hash);
  const std::string pointer = hash == std::string::npos ? "" : spec.substr(hash + 1);
  std::ifstream in(path, std::ios::binary);
  if (!in) throw FileError(path, "", "cannot open the " + flag + " file");
  std::stringstream buffer;
  buffer << in.rdbuf();
  const std::string text = buffer.str();
  Eigen::Matrix4d M;
  const nlohmann::json doc = nlohmann::json::parse(text, nullptr, /*allow_exceptions=*/false);
  if (!doc.is_discarded()) {
    nlohmann::json value;
    try {
      value = pointer.empty() ? doc : doc.at(nlohmann::json::json_pointer(pointer));
    } catch (const nlohmann::json::exception&) {
      throw FileError(path, "", "has no JSON value at '" + pointer + "' (a JSON pointer such as /passes/0/mesh_from_pass)");
    }
    bool ok = value.is_array() && value.size() == 4;
    for (int r = 0; ok && r < 4; ++r) {
      ok = value[static_cast<std::size_t>(r)].is_array() && value[static_cast<std::size_t>(r)].size() == 4;
      for (int c = 0; ok && c < 4; ++c) {
        const nlohmann::json& x = value[static_cast<std::size_t>(r)][static_cast<std::size_t>(c)];
        ok = x.is_number();
        if (ok) M(r, c) = x.get<double>();
      }
    }
    if (!ok) throw FileError(path, pointer.empty() ? "" : pointer, "is not a 4x4 array of numbers (row-major)");
  } else {
    if (!pointer.empty()) throw FileError(path, "", "is not JSON, so '#" + pointer + "' cannot select a value in it");
    std::string numbers = text;
    for (char& ch : numbers) {
      if (ch == ',' || ch == ';') ch = ' ';
    }
    std::istringstream stream(numbers);
    int n = 0;
    double x = 0;
    while (n < 16 && stream >> x) {
      M(n / 4, n % 4) = x;
      ++n;
    }
    std::string rest;
    if (n < 16 || (stream >> rest)) {
      throw FileError(path, "", "must hold exactly 16 numbers (a 4x4 row-major matrix) or a JSON 4x4 array");
    }
  }
  if (!M.allFinite()) throw FileError(path, pointer, "transform holds a NaN or infinite entry");
  const Eigen::Matrix3d R = M.topLeftCorner<3, 3>();
  const double orthogonality = (R.transpose() * R - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff();
  if (M(3, 0) != 0 || M(3, 1) != 0 || M(3, 2) != 0 || M(3, 3) != 1 || orthogonality > 1e-9 || R.determinant() < 0) {
    throw FileError(path, pointer,
                    "is not a rigid transform (rotation and translation: last row 0 0 0 1, orthonormal "
                    "rotation with determinant +1, to 1e-9)");
  }
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.matrix() = M;
  return T;
}

void print_warning(const std::string& message) { std::cerr << "osteon: warning: " << message << '\n'; }

void keep_freed_memory() {
  // Every block from the main heap (brk), which is never trimmed below 2 GiB of free top.
  // Threads' own arenas still map blocks larger than their 64 MiB heaps (glibc's fallback).
  mallopt(M_MMAP_MAX, 0);
  mallopt(M_TRIM_THRESHOLD, std::numeric_limits<int>::max());
}

double process_cpu_s() {
  rusage usage{};
  getrusage(RUSAGE_SELF, &usage);
  auto seconds = [](const timeval& t) { return static_cast<double>(t.tv_sec) + 1e-6 * static_cast<double>(t.tv_usec); };
  return seconds(usage.ru_utime) + seconds(usage.ru_stime);
}

double seconds_since(Clock::time_point start) { return std::chrono::duration<double>(Clock::now() - start).count(); }

std::string fixed(double value, int decimals) {
  char text[64];
  std::snprintf(text, sizeof text, "%.*f", decimals, value);
  return text;
}

bool same_file(const std::string& a, const std::string& b) {
  std::error_code ec;
  if (a == b) return true;
  if (std::filesystem::exists(a, ec) && std::filesystem::exists(b, ec)) return std::filesystem::equivalent(a, b, ec);
  return std::filesystem::weakly_canonical(a, ec) == std::filesystem::weakly_canonical(b, ec);
}

namespace {
bool is_word_char(char c) {
  return (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') || c == '_';
}
}  // namespace

std::string in_flag_terms(std::string message, std::initializer_list<std::string_view> prefixes,
                          const std::vector<std::pair<std::string, std::string>>& flags) {
  for (const std::string_view prefix : prefixes) {
    for (std::size_t at; (at = message.find(prefix)) != std::string::npos;) message.erase(at, prefix.size());
  }
  for (const auto& [field, flag] : flags) {
    if (field.empty()) continue;  // an empty name matches everywhere: the search would never advance
    std::size_t at = 0;
    while ((at = message.find(field, at)) != std::string::npos) {
      const std::size_t end = at + field.size();
      if ((at == 0 || !is_word_char(message[at - 1])) &&
          (end >= message.size() || !is_word_char(message[end]))) {
        message.replace(at, field.size(), flag);
        at += flag.size();
      } else {
        at = end;
      }
    }
  }
  return message;
}

}  // namespace osteon::cli
