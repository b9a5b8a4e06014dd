// The osteon CLI's subcommands. Each cmd_<name>.cpp registers one with add_<name>(); the
// callbacks throw osteon::Error on bad input and main() turns that into exit code 1.
#pragma once

#include "osteon/core/io.h"
#include "osteon/core/units.h"

#include <optional>
#include <string>

namespace CLI {
class App;
}

namespace osteon::cli {

void add_clean(CLI::App& app);
void add_convert(CLI::App& app);
void add_deviation(CLI::App& app);
void add_distance(CLI::App& app);
void add_info(CLI::App& app);
void add_measure(CLI::App& app);
void add_scan_sim(CLI::App& app);

/// Options every subcommand that reads geometry shares: `--unit` and `--format`.
struct InputOptions {
  std::string unit = "mm";  ///< unit of the input file's coordinates
  std::string format;       ///< empty: detect from content and extension
};
void add_input_options(CLI::App& command, InputOptions& options);
/// ReadOptions from the flags; throws InvalidInput naming the flag on a bad value.
ReadOptions to_read_options(const InputOptions& options);

/// Prints a diagnostic as "osteon: warning: ..." on stderr (the CLI is the only place that prints).
void print_warning(const std::string& message);

/// CPU time of the whole process, all threads [s]: on a shared machine wall time says how long a
/// user waited, CPU time how much work was done.
double process_cpu_s();

}  // namespace osteon::cli
