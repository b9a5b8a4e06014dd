// Pieces of provenance and progress shared by the subcommands that run the pipeline (osteon
// recon, osteon run): library versions, the command line, and the progress bar on stderr.
#pragma once

#include <nlohmann/json.hpp>
#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <iostream>
#include <string>
#include <string_view>
#include <vector>

#include "cli.h"

namespace osteon::cli {

/// "Eigen 3.4.0\nPCL 1.13.0..." (the build's dependency list) as {"Eigen": "3.4.0", ...}.
nlohmann::ordered_json library_versions();
/// This process's command line, from /proc (a subcommand does not see main's argv).
std::vector<std::string> command_line();
/// The arguments as one POSIX shell command (single quotes where needed).
std::string shell_quoted(const std::vector<std::string>& args);

// Progress on stderr: a one-line bar on a terminal, plain log lines otherwise.
class Progress {
 public:
  Progress(bool quiet, std::string command) : quiet_(quiet), tty_(::isatty(2) == 1), command_(std::move(command)), start_(Clock::now()) {}
  void operator()(std::string_view stage, double fraction) {
    if (quiet_) return;
    const int percent = static_cast<int>(std::floor(100.0 * fraction + 1e-9));
    if (tty_) {
      const int width = 30, filled = static_cast<int>(fraction * width);
      std::cerr << "\r[" << std::string(static_cast<std::size_t>(filled), '#')
                << std::string(static_cast<std::size_t>(width - filled), '.') << "] " << (percent < 100 ? " " : "")
                << (percent < 10 ? " " : "") << percent << "% " << stage << "  (" << fixed(seconds_since(start_), 1)
                << " s)\033[K" << (stage == "done" ? "\n" : "") << std::flush;
    } else {
      char head[32];
      std::snprintf(head, sizeof head, "[%3d%%] ", percent);
      std::cerr << command_ << ": " << head << stage << " (" << fixed(seconds_since(start_), 1) << " s)\n";
    }
  }
  // A failure ends the bar's line before the error message.
  void interrupt() {
    if (!quiet_ && tty_) std::cerr << '\n';
  }

 private:
  bool quiet_, tty_;
  std::string command_;
  Clock::time_point start_;
};

}  // namespace osteon::cli
