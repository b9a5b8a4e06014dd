#include "cli.h"

#include "osteon/core/error.h"

#include <CLI/CLI.hpp>

#include <iostream>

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

void print_warning(const std::string& message) { std::cerr << "osteon: warning: " << message << '\n'; }

double process_cpu_s() {
  rusage usage{};
  getrusage(RUSAGE_SELF, &usage);
  auto seconds = [](const timeval& t) { return static_cast<double>(t.tv_sec) + 1e-6 * static_cast<double>(t.tv_usec); };
  return seconds(usage.ru_utime) + seconds(usage.ru_stime);
}

}  // namespace osteon::cli
