// Runs a shell command and captures its exit code, stdout and stderr (for CLI tests).
#pragma once

#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <sstream>
#include <string>
#include <sys/wait.h>
#include <unistd.h>

namespace osteon::test {

struct CommandResult {
  int exit_code = -1;
  std::string out, err;
};

inline std::string slurp(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::stringstream buffer;
  buffer << in.rdbuf();
  return buffer.str();
}

/// `command` is passed to /bin/sh; arguments must already be quoted.
inline CommandResult run_command(const std::string& command) {
  static int counter = 0;
  const std::string base = "/tmp/osteon_cmd_" + std::to_string(::getpid()) + "_" + std::to_string(counter++);
  const std::string full = command + " >" + base + ".out 2>" + base + ".err";
  const int status = std::system(full.c_str());
  CommandResult result;
  result.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
  result.out = slurp(base + ".out");
  result.err = slurp(base + ".err");
  std::remove((base + ".out").c_str());
  std::remove((base + ".err").c_str());
  return result;
}

inline std::string shell_quote(const std::string& text) {
  std::string out = "'";
  for (char c : text) out += (c == '\'') ? std::string("'\\''") : std::string(1, c);
  return out + "'";
}

/// The osteon executable followed by `args` (already quoted).
inline CommandResult run_osteon(const std::string& args) {
  return run_command(shell_quote(OSTEON_CLI_PATH) + " " + args);
}

}  // namespace osteon::test
