// osteon: validation and morphometrics of bone surface reconstructions.
// main() only wires subcommands and maps exceptions to exit codes:
// 0 success, 1 bad input or usage (one line on stderr), 2 internal failure.
#include "build_info.h"
#include "cli.h"

#include "osteon/core/error.h"

#include <CLI/CLI.hpp>

#include <exception>
#include <iostream>

int main(int argc, char** argv) {
  CLI::App app{"osteon: validated scan-to-remesh reconstruction and morphometrics of human bones.\n"
               "All lengths are millimetres. Run 'osteon <command> --help' for one command.",
               "osteon"};
  app.set_version_flag("--version",
                       std::string("osteon " OSTEON_VERSION_STRING " (" OSTEON_BUILD_TYPE ")\n"
                                   "built with:\n  ") +
                           [] {
                             std::string deps = OSTEON_DEPENDENCY_VERSIONS, out;
                             for (char c : deps) out += (c == '\n') ? std::string("\n  ") : std::string(1, c);
                             return out;
                           }());
  app.require_subcommand(1);
  osteon::cli::add_info(app);
  osteon::cli::add_convert(app);
  osteon::cli::add_distance(app);
  osteon::cli::add_scan_sim(app);
  osteon::cli::add_measure(app);
  osteon::cli::add_deviation(app);
  osteon::cli::add_clean(app);
  osteon::cli::add_align(app);
  osteon::cli::add_poisson(app);
  osteon::cli::add_recon(app);
  osteon::cli::add_remesh(app);
  osteon::cli::add_report(app);
  osteon::cli::add_run(app);
  osteon::cli::add_morpho_agree(app);
  osteon::cli::add_morpho_landmarks(app);
  osteon::cli::add_morpho_labels(app);
  osteon::cli::add_morpho_pose(app);
  osteon::cli::add_morpho_measure(app);
  osteon::cli::add_morpho_gpa(app);
  osteon::cli::add_morpho_skeleton(app);
  try {
    app.parse(argc, argv);
  } catch (const CLI::CallForHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForVersion& e) {
    return app.exit(e);
  } catch (const CLI::ParseError& e) {
    std::cerr << "osteon: usage error: " << e.what() << " (see 'osteon --help')\n";
    return 1;
  } catch (const osteon::Error& e) {
    std::cerr << "osteon: error: " << e.what() << '\n';
    return 1;
  } catch (const std::exception& e) {
    std::cerr << "osteon: internal error: " << e.what() << '\n';
    return 2;
  }
  return 0;
}
