// See cli_provenance.h.
#include "cli_provenance.h"

#include <fstream>
#include <sstream>

#include "build_info.h"

namespace osteon::cli {

using ojson = nlohmann::ordered_json;

ojson library_versions() {
  ojson j;
  std::istringstream lines(OSTEON_DEPENDENCY_VERSIONS);
  for (std::string line; std::getline(lines, line);) {
    const std::size_t space = line.find(' ');
    if (space == std::string::npos) continue;
    j[line.substr(0, space)] = line.substr(space + 1);
  }
  return j;
}

std::vector<std::string> command_line() {
  std::ifstream in("/proc/self/cmdline", std::ios::binary);
  std::vector<std::string> args;
  for (std::string arg; std::getline(in, arg, '\0');) args.push_back(arg);
  return args;
}

std::string shell_quoted(const std::vector<std::string>& args) {
  std::string out;
  for (const std::string& a : args) {
    const bool plain = !a.empty() && a.find_first_not_of("abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ0123456789_-./:=,+@%") == std::string::npos;
    std::string q = plain ? a : "'";
    if (!plain) {
      for (char c : a) q += c == '\'' ? std::string("'\\''") : std::string(1, c);
      q += "'";
    }
    out += (out.empty() ? "" : " ") + q;
  }
  return out;
}

}  // namespace osteon::cli
