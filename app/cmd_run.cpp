// osteon run SAMPLE.json --out DIR: the end-to-end job on one bone sample (osteon/sample/run.h):
// the reconstruction pipeline, the metrics of every level, morphometrics and caliper agreement,
// written as report.json (docs/report.schema.json), CSV tables, the meshes, error_map.ply,
// provenance.json and report.html; docs/sample.md.
//
// Exit code 1 for a bad manifest (the message names the file and the JSON pointer) and for a
// stage that fails: report.json then says which (status "failed") and the outputs of the stages
// before it are kept.
#include <CLI/CLI.hpp>
#include <filesystem>
#include <iostream>
#include <memory>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>

#include "build_info.h"
#include "cli.h"
#include "cli_provenance.h"
#include "osteon/core/atomic_file.h"
#include "osteon/core/error.h"
#include "osteon/sample/manifest.h"
#include "osteon/sample/run.h"

namespace osteon::cli {
namespace {

namespace fs = std::filesystem;

struct RunCommand {
  std::string manifest, out_dir;
  bool quiet = false, json_out = false, no_html = false, force = false;
};

void run_run(const RunCommand& c) {
  if (c.out_dir.empty()) throw InvalidInput("--out DIR is required (the folder for every output)");
  const sample::Manifest manifest = sample::read_manifest(c.manifest);
  sample::RunOptions options;
  options.out_dir = c.out_dir;
  options.osteon_version = OSTEON_VERSION_STRING;
  const nlohmann::ordered_json versions = library_versions();
  for (const auto& [name, version] : versions.items())
    options.library_versions.emplace_back(name, version.get<std::string>());
  options.command_line = command_line();
  options.command = shell_quoted(options.command_line);
  options.write_html = !c.no_html;
  options.force = c.force;
  Progress progress(c.quiet, "osteon run");
  options.progress = std::ref(progress);
  const sample::RunSummary s = sample::run_sample(manifest, options);
  if (s.status != "ok") {
    progress.interrupt();
    std::string kept;
    for (const std::string& f : s.outputs) kept += (kept.empty() ? "" : ", ") + f;
    throw InvalidInput(s.error + " (report.json says so; kept in '" + c.out_dir + "': " + kept + ")");
  }
  const std::string text = read_file(s.report_json_path);
  if (c.json_out) {
    std::cout << text;
    return;
  }
  const nlohmann::json r = nlohmann::json::parse(text);
  std::cout << "osteon run: sample " << r["sample"]["id"].get<std::string>() << " ("
            << r["sample"]["bone"]["name"].get<std::string>() << ", "
            << r["sample"]["bone"]["side"].get<std::string>() << "), " << manifest.scans.size()
            << " passes\n";
  for (const auto& a : r["alignment"]) {
    if (a["pass"] == 1) continue;
    std::cout << "  align    pass " << a["pass"] << " (" << a["file"].get<std::string>()
              << "): " << a["method"].get<std::string>() << ", RMS " << fixed(a["rms_mm"].get<double>(), 4)
              << " mm, overlap " << fixed(a["overlap"].get<double>(), 3) << '\n';
  }
  const auto& p = r["poisson"];
  std::cout << "  poisson  depth " << p["depth"] << ": " << p["triangles"] << " triangles, unsupported "
            << fixed(100 * p["unsupported_area_share"].get<double>(), 2) << "% of the area\n";
  std::cout << "  level                      triangles  scan->surface mean/P95/max mm   bias mm  coverage  "
               "deviation P95 mm  volume mm3\n";
  for (const auto& l : r["levels"]) {
    const auto& e = l["scan_to_surface_mm"];
    char line[256];
    std::snprintf(line, sizeof line, "  %-24s %10lld   %7.4f %7.4f %8.4f   %+8.4f    %6.4f   %14s  %10.1f\n",
                  l["name"].get<std::string>().c_str(),
                  static_cast<long long>(l["triangles"].get<std::int64_t>()), e.value("mean", 0.0),
                  e.value("p95", 0.0), e.value("max", 0.0), e.value("mean_signed", 0.0),
                  l["coverage"].empty() ? 0.0 : l["coverage"][0]["share"].get<double>(),
                  l.contains("deviation_from_full_mm")
                      ? fixed(l["deviation_from_full_mm"]["p95"].get<double>(), 4).c_str()
                      : "-",
                  l.value("volume_mm3", 0.0));
    std::cout << line;
  }
  // Regions of the labels on the finest level (regions.csv has every level).
  if (!r["levels"].empty() && r["levels"][0].contains("regions")) {
    const auto& l = r["levels"][0];
    const auto region_line = [](const std::string& name, const nlohmann::json& part, const nlohmann::json* area) {
      char line[256];
      const nlohmann::json e = part.value("scan_to_surface_mm", nlohmann::json::object());
      std::snprintf(line, sizeof line, "  region   %-32s %8lld points   %7.4f %7.4f %8.4f   %+8.4f   %s\n",
                    name.c_str(), static_cast<long long>(part["scan_points"].get<std::int64_t>()),
                    e.value("mean", 0.0), e.value("p95", 0.0), e.value("max", 0.0), e.value("mean_signed", 0.0),
                    area ? (fixed(area->get<double>(), 1) + " mm2").c_str() : "");
      return std::string(line);
    };
    for (const auto& g : l["regions"])
      std::cout << region_line(g["name"].get<std::string>() + (g.value("damaged", false) ? " (damaged)" : ""), g,
                               &g["area_mm2"]);
    std::cout << region_line("(excluding damaged)", l["excluding_damaged"], nullptr);
  }
  if (r.contains("morphometrics")) {
    for (const auto& m : r["morphometrics"]["measurements"]) {
      // The catalog's are in measurements.csv, except the two headline ones.
      if (m.contains("id")) {
        const std::string id = m["id"].get<std::string>();
        const auto ends = [&](const std::string& tail) {
          return id.size() >= tail.size() && id.compare(id.size() - tail.size(), tail.size(), tail) == 0;
        };
        if (!ends(".maximum_length") && !ends(".midshaft_circumference")) continue;
      }
      std::cout << "  measure  " << m["name"].get<std::string>() << ": " << fixed(m["value"].get<double>(), 2)
                << " mm\n";
    }
    if (r["morphometrics"].contains("agreement") &&
        r["morphometrics"]["agreement"].contains("bland_altman")) {
      const auto& a = r["morphometrics"]["agreement"];
      const auto& b = a["bland_altman"];
      std::cout << "  caliper  " << b["n"] << " pairs: bias " << fixed(b.value("bias", 0.0), 3)
                << " mm, limits of agreement " << fixed(b.value("loa_low", 0.0), 3) << " to "
                << fixed(b.value("loa_high", 0.0), 3) << " mm, TEM " << fixed(a.value("tem", 0.0), 3)
                << " mm\n";
    }
  }
  int passed = 0, total = 0;
  for (const auto& k : r["checks"]) {
    ++total;
    passed += k["pass"].get<bool>();
    std::cout << "  check    " << (k["pass"].get<bool>() ? "pass" : "FAIL") << "  "
              << k["name"].get<std::string>() << ": " << fixed(k["value"].get<double>(), 4)
              << (k["pass"].get<bool>() ? " within " : " beyond ") << k["limit"] << ' '
              << k["unit"].get<std::string>() << '\n';
  }
  std::cout << "  checks   " << passed << " of " << total << " passed\n";
  if (s.reused_reconstruction)
    std::cout << "  resumed  the reconstruction in " << c.out_dir << " was reused (same manifest, inputs and parameters; --force redoes it)\n";
  std::cout << "  time     " << fixed(s.seconds, 1) << " s\n";
  std::cout << "  outputs  " << c.out_dir << ": ";
  for (std::size_t i = 0; i < s.outputs.size(); ++i) std::cout << (i ? ", " : "") << s.outputs[i];
  std::cout << '\n';
  for (const std::string& w : s.warnings) print_warning(w);
  if (!s.html_path.empty()) std::cout << "  report   " << s.html_path << '\n';
}

}  // namespace

void add_run(CLI::App& app) {
  auto c = std::make_shared<RunCommand>();
  CLI::App* command = app.add_subcommand(
      "run",
      "The end-to-end job on one bone sample: reconstruct its scan passes, measure every level of detail "
      "against the scan "
      "and the full-resolution surface, take its morphometrics and caliper agreement; writes report.json, "
      "CSV tables, the "
      "meshes, error_map.ply, provenance.json and report.html into --out; see docs/sample.md");
  command
      ->add_option("manifest", c->manifest, "Sample manifest (JSON, schema osteon.sample/1; docs/sample.md)")
      ->required()
      ->check(CLI::ExistingFile);
  command
      ->add_option("--out", c->out_dir,
                   "Folder for every output (created; earlier outputs there are replaced)")
      ->required();
  command->add_flag("--quiet", c->quiet, "No progress on stderr");
  command->add_flag("--json", c->json_out, "Print report.json instead of the summary");
  command->add_flag("--no-html", c->no_html, "Do not write report.html");
  command->add_flag("--force", c->force,
                    "Redo the reconstruction even when --out holds one of the same manifest, inputs and parameters");
  command->callback([c] { run_run(*c); });
}

}  // namespace osteon::cli
