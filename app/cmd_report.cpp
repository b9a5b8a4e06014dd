// osteon report DIR [--out FILE]: rebuilds DIR/report.html from DIR/report.json (and the
// images from DIR/error_map.ply when it is there), e.g. after an osteon upgrade or to restyle.
// osteon report collect DIR... --out OUTDIR: one table and one page for several samples
// (OUTDIR/collection.html, OUTDIR/collection.csv). docs/report.md, "Sample page".
//
// Exit code 1 for a missing, unreadable or malformed report.json or one with another schema;
// the message names the file.
#include "cli.h"

#include "osteon/core/error.h"
#include "osteon/report/sample_page.h"

#include <CLI/CLI.hpp>

#include <filesystem>
#include <iostream>
#include <memory>
#include <string>
#include <vector>

namespace osteon::cli {
namespace {

namespace fs = std::filesystem;

struct ReportOptions {
  std::string dir, out;
  int width_px = 640;
  std::vector<std::string> dirs;
  std::string collect_out;
};

// DIR/report.json, or the file itself when a .json file is given.
std::string report_json_of(const std::string& dir) {
  if (fs::is_regular_file(dir) && fs::path(dir).extension() == ".json") return dir;
  return (fs::path(dir) / "report.json").string();
}

void run_report(const ReportOptions& o) {
  if (o.dir.empty()) throw InvalidInput("osteon report: give the output folder of a run (DIR) or 'collect DIR...'");
  const std::string json = report_json_of(o.dir);
  if (!fs::exists(json)) throw FileError(json, "", "not found: DIR must hold the report.json that osteon run writes");
  const fs::path folder = fs::path(json).parent_path();
  const std::string mesh = (folder / "error_map.ply").string();
  const std::string out = o.out.empty() ? (folder / "report.html").string() : o.out;
  report::SamplePageOptions options;
  options.image_width_px = o.width_px;
  options.image_height_px = o.width_px * 3 / 4;
  report::write_sample_page(json, fs::exists(mesh) ? mesh : std::string(), out, options);
  std::cout << out << '\n';
}

void run_collect(const ReportOptions& o) {
  std::vector<std::string> jsons;
  for (const std::string& d : o.dirs) {
    const std::string json = report_json_of(d);
    if (!fs::exists(json)) throw FileError(json, "", "not found: each DIR must hold the report.json of a run");
    jsons.push_back(json);
  }
  report::write_collection(jsons, o.collect_out);
  std::cout << (fs::path(o.collect_out) / "collection.html").string() << '\n'
            << (fs::path(o.collect_out) / "collection.csv").string() << '\n';
}

}  // namespace

void add_report(CLI::App& app) {
  auto o = std::make_shared<ReportOptions>();
  CLI::App* cmd = app.add_subcommand(
      "report",
      "Rebuild DIR/report.html from DIR/report.json (+ DIR/error_map.ply for the images);\n"
      "'osteon report collect DIR... --out OUTDIR' combines several runs into one table and page.");
  cmd->add_option("DIR", o->dir, "output folder of 'osteon run' (or its report.json)");
  cmd->add_option("--out", o->out, "page to write (default DIR/report.html)");
  cmd->add_option("--image-size", o->width_px, "width of each rendered view [px]; height is 3/4 of it")
      ->check(CLI::Range(16, 2048));
  CLI::App* collect = cmd->add_subcommand(
      "collect", "One table (CSV) and one page for several runs: a row per sample, summary rows across the set.");
  collect->add_option("DIR", o->dirs, "output folders of 'osteon run' (or their report.json files)")->required();
  collect->add_option("--out", o->collect_out, "folder for collection.html and collection.csv")->required();
  collect->callback([o] { run_collect(*o); });
  cmd->callback([o, collect] {
    if (collect->parsed()) return;
    run_report(*o);
  });
}

}  // namespace osteon::cli
