// The `osteon morpho` command group: morphometrics (issue 5). Each morpho subcommand lives in
// its own cmd_morpho_<name>.cpp and attaches itself to this group through morpho_group().
#include "cli.h"

#include <CLI/CLI.hpp>

namespace osteon::cli {

CLI::App& morpho_group(CLI::App& app) {
  const auto named_morpho = [](CLI::App* command) { return command->get_name() == "morpho"; };
  if (auto existing = app.get_subcommands(named_morpho); !existing.empty()) return *existing.front();
  CLI::App* morpho = app.add_subcommand(
      "morpho", "Morphometrics: landmark files, osteometric measurements, agreement statistics, poses, Procrustes "
      "analysis, skeleton scenes.");
  morpho->require_subcommand(1);
  return *morpho;
}

}  // namespace osteon::cli
