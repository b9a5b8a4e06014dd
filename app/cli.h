// The osteon CLI's subcommands. Each cmd_<name>.cpp registers one with add_<name>(); the
// callbacks throw osteon::Error on bad input and main() turns that into exit code 1.
#pragma once

#include "osteon/core/io.h"
#include "osteon/core/units.h"

#include <Eigen/Geometry>

#include <chrono>
#include <initializer_list>
#include <optional>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

namespace CLI {
class App;
}

namespace osteon::cli {

void add_align(CLI::App& app);
void add_clean(CLI::App& app);
void add_convert(CLI::App& app);
void add_deviation(CLI::App& app);
void add_distance(CLI::App& app);
void add_info(CLI::App& app);
void add_measure(CLI::App& app);
void add_poisson(CLI::App& app);
void add_recon(CLI::App& app);
void add_remesh(CLI::App& app);
/// `osteon report`: rebuild a run's report.html, or a collection report (cmd_report.cpp).
void add_report(CLI::App& app);
/// `osteon run`: the end-to-end job on one sample manifest (cmd_run.cpp).
void add_run(CLI::App& app);
void add_scan_sim(CLI::App& app);

/// The `morpho` subcommand group of `app`, created on first use; morpho subcommands attach to it.
CLI::App& morpho_group(CLI::App& app);
/// `osteon morpho agree`: agreement statistics between measurement methods (cmd_morpho_agree.cpp).
void add_morpho_agree(CLI::App& app);
/// `osteon morpho landmarks convert|show`: landmark files (cmd_morpho_landmarks.cpp).
void add_morpho_landmarks(CLI::App& app);
/// `osteon morpho labels make|transfer|check`: the canonical labels file (cmd_morpho_labels.cpp).
void add_morpho_labels(CLI::App& app);
/// `osteon morpho pose`: canonical frame of a bone (cmd_morpho_pose.cpp).
void add_morpho_pose(CLI::App& app);
/// `osteon morpho measure`: osteometric measurements of a long bone (cmd_morpho_measure.cpp).
void add_morpho_measure(CLI::App& app);
/// `osteon morpho gpa`: generalized Procrustes analysis and shape PCA (cmd_morpho_gpa.cpp).
void add_morpho_gpa(CLI::App& app);
/// `osteon morpho skeleton`: a subject's bones in one ground-frame scene (cmd_morpho_skeleton.cpp).
void add_morpho_skeleton(CLI::App& app);

/// Options every subcommand that reads geometry shares: `--unit` and `--format`.
struct InputOptions {
  std::string unit = "mm";  ///< unit of the input file's coordinates
  std::string format;       ///< empty: detect from content and extension
};
void add_input_options(CLI::App& command, InputOptions& options);
/// ReadOptions from the flags; throws InvalidInput naming the flag on a bad value.
ReadOptions to_read_options(const InputOptions& options);

/// A 4x4 row-major rigid transform [mm] from SPEC: "FILE" holding 16 numbers (text, any
/// whitespace or commas) or a JSON 4x4 array, or "FILE#/json/pointer" for a matrix inside a
/// JSON document (e.g. truth.json#/passes/0/mesh_from_pass, as scan-sim writes them, or
/// POSE.json#/fixed_from_moving, as align writes them). Throws FileError naming the file (and
/// `flag`, the option that gave SPEC, when it cannot be opened) for anything but a rigid motion.
Eigen::Isometry3d read_rigid_transform(const std::string& spec, const std::string& flag = "--transform");

/// Prints a diagnostic as "osteon: warning: ..." on stderr (the CLI is the only place that prints).
void print_warning(const std::string& message);

/// For the rest of this process, memory freed by osteon stays with the process and serves later
/// allocations, instead of going back to the system and being faulted in afresh (glibc maps each
/// block above 32 MiB on its own and unmaps it when freed). On the virtual machines this project
/// runs on, fresh memory costs 0.2-3 s per GiB to fault in (osteon/core/memory.h), and a
/// 6.7M-point distance job frees and re-allocates about 0.5 GiB between its phases. For
/// commands that end with the job; peak memory is unchanged.
void keep_freed_memory();

/// CPU time of the whole process, all threads [s]: on a shared machine wall time says how long a
/// user waited, CPU time how much work was done.
double process_cpu_s();

using Clock = std::chrono::steady_clock;
/// Wall time since `start` [s].
double seconds_since(Clock::time_point start);

/// `value` with `decimals` digits after the point ("%.*f"), for the human summaries.
std::string fixed(double value, int decimals);

/// Whether two paths name the same file: equal strings, the same existing file (hard links,
/// symlinks), or the same normalised path for files not yet written.
bool same_file(const std::string& a, const std::string& b);

/// A library message in command-line terms: every `prefixes` entry (e.g. "IcpOptions::")
/// dropped, and every option field of `flags` ({field, flag}) replaced, as a whole word, by the
/// flag that sets it.
std::string in_flag_terms(std::string message, std::initializer_list<std::string_view> prefixes,
                          const std::vector<std::pair<std::string, std::string>>& flags);

}  // namespace osteon::cli
