// osteon recon --scan P1 --scan P2 ... --out DIR: the whole reconstruction pipeline
// (osteon/recon/pipeline.h) from raw scan passes to the merged cloud, the Poisson surface and one
// remeshed model per level of detail, with poses.json, provenance.json and recon.json beside
// them; docs/recon.md "The pipeline".
//
// Parameters come, in increasing precedence, from the defaults, the parameters recorded in
// --from PROVENANCE.json, a --config FILE.json and the flags given on the command line. Every
// parameter has one JSON name ("section.key", e.g. clean.plane_threshold_mm) used by --config,
// provenance.json and the error messages, and most have a flag (the names osteon clean and
// osteon align use).
//
// Exit code 1 for bad input, a flag or parameter out of range, an input that changed since
// --from's provenance was written, and a stage that fails (a pass cleaned to nothing, alignment
// not converged): outputs of the stages before it are kept, no poses.json is written unless
// every pass converged.
#include <CLI/CLI.hpp>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cerrno>
#include <cstdint>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <functional>
#include <iostream>
#include <limits>
#include <memory>
#include <nlohmann/json.hpp>
#include <optional>
#include <sstream>
#include <string>
#include <string_view>
#include <type_traits>
#include <unistd.h>
#include <utility>
#include <vector>

#include "build_info.h"
#include "cli.h"
#include "cli_provenance.h"
#include "json_fields.h"
#include "osteon/core/atomic_file.h"
#include "osteon/core/error.h"
#include "osteon/core/hash.h"
#include "osteon/core/io.h"
#include "osteon/core/range_grid.h"
#include "osteon/core/landmarks.h"
#include "osteon/core/topology.h"
#include "osteon/recon/parameters.h"
#include "osteon/recon/pipeline.h"

namespace osteon::cli {
namespace {

namespace fs = std::filesystem;
using ojson = nlohmann::ordered_json;
using json = nlohmann::json;

// The parameter table lives in the recon library (osteon/recon/parameters.h), shared with the
// sample manifests of osteon run; these names keep this file's vocabulary.
using Settings = recon::ParameterSettings;
using Field = recon::ParameterInfo;
using Kind = recon::ParameterKind;
using BadValue = recon::BadParameterValue;
using recon::rotation_deg;

const std::vector<Field>& fields() { return recon::parameter_list(); }
Settings default_settings() { return recon::default_parameter_settings(); }
ojson parameters_object(const Settings& s) { return ojson::parse(recon::parameters_json(s)); }
void apply_parameters(Settings& s, const json& source, const std::string& origin) {
  recon::apply_parameters_json(s, source.dump(), origin);
}

std::string number_text(double value) {
  char text[32];
  std::snprintf(text, sizeof text, "%g", value);
  return text;
}

// "EDGE:DISTANCE" [mm] (e.g. 0.5:0.05).
recon::LevelOfDetail parse_lod(const std::string& spec) {
  try {
    return recon::parse_level_of_detail(spec);
  } catch (const InvalidInput& e) {
    throw InvalidInput("--lod: " + std::string(e.what()));
  }
}


// A flag's text as the JSON value of its field; throws InvalidInput naming the flag.
json flag_value(const Field& f, const std::string& text) {
  const auto bad = [&](const std::string& expected) {
    return InvalidInput(f.flag + " must be " + expected + ", got '" + text + "'");
  };
  char* end = nullptr;
  switch (f.kind) {
    case Kind::Number: {
      const double x = std::strtod(text.c_str(), &end);
      if (text.empty() || *end != 0 || !std::isfinite(x)) throw bad("a number");
      return x;
    }
    case Kind::Integer: {
      errno = 0;
      const long long x = std::strtoll(text.c_str(), &end, 10);
      if (text.empty() || *end != 0 || errno != 0) throw bad("an integer");
      return static_cast<std::int64_t>(x);
    }
    case Kind::Unsigned: {
      errno = 0;
      if (text.empty() || text.find_first_not_of("0123456789") != std::string::npos) throw bad("an integer in [0, 2^64)");
      const unsigned long long x = std::strtoull(text.c_str(), &end, 10);
      if (*end != 0 || errno != 0) throw bad("an integer in [0, 2^64)");
      return static_cast<std::uint64_t>(x);
    }
    case Kind::Text:
      return text;
    default:
      return nullptr;
  }
}

struct ReconCommand {
  std::vector<std::string> scans, landmarks, initial;
  std::string out_dir, config_path, from_path;
  bool quiet = false, json_out = false;
  // Flag values as typed (applied only when given): field index -> text, and the bool flags.
  std::vector<std::string> flag_text;
  std::vector<CLI::Option*> flag_option;
  std::vector<double> crop_box;
  std::vector<std::string> lods;
  CLI::Option* crop_box_option = nullptr;
  CLI::Option* lod_option = nullptr;
};

// An input file as recorded in provenance.json.
struct InputFile {
  std::string role;  // "scan", "landmarks", "initial"
  std::string path;  // as given (the name in every output)
  std::string open;  // the path to read: as given, or --from's absolute_path
  std::string spec;  // "initial": the full SPEC (FILE#/pointer)
  std::string sha256;
  std::uintmax_t bytes = 0;
};

ojson inputs_json(const std::vector<InputFile>& inputs, const std::string& role) {
  ojson list = ojson::array();
  for (const InputFile& in : inputs) {
    if (in.role != role) continue;
    ojson j;
    j["path"] = in.path;
    std::error_code ec;
    j["absolute_path"] = fs::absolute(in.open, ec).lexically_normal().string();
    if (role == "initial") j["spec"] = in.spec;
    j["sha256"] = in.sha256;
    j["bytes"] = in.bytes;
    list.push_back(j);
  }
  return list;
}

ojson pose_json(const recon::PassAlignment& a, std::size_t k, const InputFile& scan) {
  return ojson::parse(recon::pose_json(a, k, {scan.path, scan.sha256}));
}

ojson stages_json(const recon::PipelineOptions& o, const recon::PipelineResult& r, const std::vector<InputFile>& scans) {
  std::vector<recon::PassFile> files;
  for (const InputFile& s : scans) files.push_back({s.path, s.sha256});
  return ojson::parse(recon::stages_json(o, r, files));
}

std::string sha_of(const std::string& path) { return sha256_file_hex(path); }

void run_recon(ReconCommand& c) {
  const auto start = Clock::now();
  if (c.out_dir.empty()) throw InvalidInput("--out DIR is required (the folder for every output)");

  // Inputs and parameters, in increasing precedence: defaults, --from, --config, flags.
  Settings settings = default_settings();
  std::vector<InputFile> inputs;
  std::optional<json> from;
  if (!c.from_path.empty()) {
    if (!c.scans.empty() || !c.landmarks.empty() || !c.initial.empty()) {
      throw InvalidInput("--from '" + c.from_path + "' re-runs the inputs it records: --scan, --landmarks and --initial cannot be given with it");
    }
    const std::string text = read_file(c.from_path);
    json doc = json::parse(text, nullptr, false);
    if (doc.is_discarded() || !doc.is_object() || doc.value("schema", "") != "osteon.provenance/1") {
      throw FileError(c.from_path, "", "is not an osteon recon provenance file (schema osteon.provenance/1)");
    }
    from = doc;
    try {
      for (const char* role : {"scan", "landmarks", "initial"}) {
        const std::string key = std::string(role) == "scan" ? "scans" : role;
        for (const json& e : doc.at("inputs").at(key)) {
          InputFile in;
          in.role = role;
          in.path = e.at("path").get<std::string>();
          in.open = e.at("absolute_path").get<std::string>();
          if (in.role == "initial") in.spec = e.at("spec").get<std::string>();
          in.sha256 = e.at("sha256").get<std::string>();
          inputs.push_back(in);
        }
      }
    } catch (const json::exception& e) {
      throw FileError(c.from_path, "", std::string("inputs: ") + e.what());
    }
    // Verify before anything runs: a changed input would not reproduce the recorded outputs.
    for (const InputFile& in : inputs) {
      std::string now;
      try {
        now = sha_of(in.open);
      } catch (const FileError&) {
        throw FileError(in.open, "", "recorded as " + in.role + " input in '" + c.from_path + "' but cannot be read");
      }
      if (now != in.sha256) {
        throw FileError(in.open, "", "has changed since '" + c.from_path + "' was written (SHA-256 " + now +
                                         ", recorded " + in.sha256 + "); nothing was run");
      }
    }
    if (!doc.contains("parameters")) throw FileError(c.from_path, "", "has no \"parameters\"");
    apply_parameters(settings, doc["parameters"], c.from_path);
  } else {
    if (c.scans.empty()) throw InvalidInput("give the scan passes with --scan P1 --scan P2 ... (or --from PROVENANCE.json)");
    for (const std::string& s : c.scans) inputs.push_back({"scan", s, s, "", "", 0});
    for (const std::string& s : c.landmarks) inputs.push_back({"landmarks", s, s, "", "", 0});
    for (const std::string& s : c.initial) inputs.push_back({"initial", s.substr(0, s.find('#')), s.substr(0, s.find('#')), s, "", 0});
  }
  if (!c.config_path.empty()) {
    const std::string text = read_file(c.config_path);
    const json doc = json::parse(text, nullptr, false);
    if (doc.is_discarded()) throw FileError(c.config_path, "", "is not valid JSON");
    // A provenance.json is a config too: its "parameters".
    apply_parameters(settings, doc.is_object() && doc.contains("parameters") ? doc["parameters"] : doc, c.config_path);
  }
  for (std::size_t i = 0; i < fields().size(); ++i) {
    const Field& f = fields()[i];
    CLI::Option* option = c.flag_option[i];
    if (!option || option->count() == 0) continue;
    const json value = f.kind == Kind::Bool ? json(f.flag_sets) : flag_value(f, c.flag_text[i]);
    try {
      recon::set_parameter_json(settings, i, value.dump());
    } catch (const BadValue& bad) {
      throw InvalidInput(f.flag + " must be " + bad.expected + ", got '" + c.flag_text[i] + "'");
    }
  }
  if (c.crop_box_option && c.crop_box_option->count() > 0) {
    recon::CropBox box;
    box.min_mm = Eigen::Vector3d(c.crop_box[0], c.crop_box[1], c.crop_box[2]);
    box.max_mm = Eigen::Vector3d(c.crop_box[3], c.crop_box[4], c.crop_box[5]);
    settings.pipeline.clean_options.crop_box = box;
  }
  if (c.lod_option && c.lod_option->count() > 0) {
    settings.pipeline.levels_of_detail.clear();
    for (const std::string& spec : c.lods) settings.pipeline.levels_of_detail.push_back(parse_lod(spec));
  }
  recon::PipelineOptions& options = settings.pipeline;
  if (!options.reconstruct) options.levels_of_detail.clear();

  std::vector<InputFile*> scans, marks, initial;
  for (InputFile& in : inputs) (in.role == "scan" ? scans : in.role == "landmarks" ? marks : initial).push_back(&in);
  const std::size_t n = scans.size();
  if (!marks.empty() && marks.size() != n) {
    throw InvalidInput("--landmarks must be given once per --scan, in the same order (" + std::to_string(n) + "), got " +
                       std::to_string(marks.size()));
  }
  if (!initial.empty() && initial.size() + 1 != n) {
    throw InvalidInput("--initial must be given once per pass after the first (" + std::to_string(n - 1) +
                       ", each mapping that pass into pass 1), got " + std::to_string(initial.size()));
  }
  if (!marks.empty() && !initial.empty()) throw InvalidInput("--landmarks and --initial are exclusive (one source of initial poses)");
  const ReadOptions read = to_read_options(InputOptions{settings.unit, ""});

  // Library option messages in the user's terms: the flag where there is one, else the JSON
  // name. Option names repeat across stages (max_iterations: coarse and ICP), so the stage is
  // taken from the message's "XxxOptions::" prefix, else from `section` (e.g. a diagnostic's
  // code), else only the names that are unique across stages are replaced.
  const auto user_terms = [](const std::string& message, std::string section = "") {
    static const std::vector<std::pair<std::string, std::string>> prefixes = {
        {"CleanOptions::", "clean"},       {"IcpOptions::", "icp"},         {"CoarseAlignOptions::", "coarse"},
        {"OutlierOptions::", "outliers"},  {"PoissonOptions::", "poisson"}, {"RemeshOptions::", "remesh"},
        {"LandmarkAlignOptions::", "landmarks"}, {"SmoothOptions::", "smooth"}, {"NormalOptions::", "normals"},
        {"JointAlignOptions::", "joint"}};
    for (const auto& [prefix, name] : prefixes)
      if (message.find(prefix) != std::string::npos) section = name;
    std::vector<std::pair<std::string, std::string>> names;
    for (const Field& f : fields()) {
      if (!section.empty() && f.section != section) continue;
      if (section.empty()) {
        int uses = 0;
        for (const Field& g : fields()) uses += g.member == f.member;
        if (uses > 1) continue;
      }
      names.emplace_back(f.member, f.flag.empty() ? f.name() : f.flag);
    }
    return in_flag_terms(message,
                         {"CleanOptions::", "IcpOptions::", "OutlierOptions::", "CoarseAlignOptions::", "PoissonOptions::",
                          "RemeshOptions::", "LandmarkAlignOptions::", "SmoothOptions::", "NormalOptions::",
                          "JointAlignOptions::", "PipelineOptions::",
                          "recon::run_pipeline: "},
                         names);
  };
  // The stage a diagnostic code ("recon.icp.no_overlap") belongs to.
  const auto section_of = [](const std::string& code) -> std::string {
    for (const char* s : {"clean", "icp", "coarse", "poisson", "remesh"})
      if (code.find(std::string(".") + s + ".") != std::string::npos || code.rfind(std::string(s) + ".", 0) == 0) return s;
    return "";
  };
  std::vector<std::string> names;
  for (const InputFile* s : scans) names.push_back(s->path);
  options.pass_names = names;
  try {
    recon::check_options(options, n);
  } catch (const InvalidInput& e) {
    throw InvalidInput(user_terms(e.what()));
  }

  // Outputs: never over an input; stale outputs of an earlier run in DIR are removed first, so
  // that no poses.json from another run can pass for this one's.
  std::error_code ec;
  fs::create_directories(c.out_dir, ec);
  if (!fs::is_directory(c.out_dir)) throw FileError(c.out_dir, "", "--out must be a folder (cannot create it)");
  const auto out = [&](const std::string& name) { return (fs::path(c.out_dir) / name).string(); };
  std::vector<std::string> output_names = {"cloud.ply", "poisson.ply", "poses.json", "provenance.json", "recon.json"};
  for (const recon::LevelOfDetail& l : options.levels_of_detail) output_names.push_back(recon::level_of_detail_stem(l) + ".ply");
  for (const std::string& name : output_names) {
    for (const InputFile& in : inputs) {
      if (same_file(out(name), in.open)) {
        throw InvalidInput("--out '" + c.out_dir + "' would overwrite the input '" + in.path + "' (" + name +
                           "); choose another folder");
      }
    }
  }
  for (const fs::directory_entry& e : fs::directory_iterator(c.out_dir, ec)) {
    const std::string name = e.path().filename().string();
    const bool lod = name.rfind("lod_", 0) == 0 && name.size() > 8 && name.substr(name.size() - 4) == ".ply" &&
                     name.find_first_not_of("0123456789._", 4) == name.size() - 4;
    if (lod || name == "cloud.ply" || name == "poisson.ply" || name == "poses.json" || name == "recon.json" ||
        name == "provenance.json") {
      fs::remove(e.path(), ec);
    }
  }

  // Read and hash the inputs (hashes from the bytes actually read, before any stage runs).
  auto phase = Clock::now();
  std::vector<PointCloud> passes;
  Diagnostics diagnostics;
  for (InputFile* in : scans) {
    in->sha256 = sha_of(in->open);
    in->bytes = fs::file_size(in->open, ec);
    GeometryData data = read_geometry(in->open, read);
    for (Diagnostic& d : data.diagnostics) diagnostics.push_back({d.code, in->path + ": " + d.message});
    if (data.mesh.n_faces() > 0) {
      diagnostics.push_back({"recon.faces_ignored", "'" + in->path + "' holds " + std::to_string(data.mesh.n_faces()) +
                                                        " triangles: only its vertices are used"});
    }
    // A Stanford range image without normals: the normals of its grid triangulation, facing the
    // scanner, as osteon align takes them (osteon/core/range_grid.h).
    if (data.mesh.N.rows() == 0 && data.range_grid && data.mesh.n_faces() == 0) {
      try {
        data.mesh.N = triangulate_range_grid(data.mesh.V, *data.range_grid).N;
      } catch (const InvalidInput& e) {
        throw FileError(in->path, "range_grid", e.what());
      }
      diagnostics.push_back({"recon.range_grid_normals", "'" + in->path +
                                                             "' has no normals: using those of its range grid "
                                                             "triangulation, facing the scanner (+z)"});
    }
    PointCloud cloud;
    cloud.P = std::move(data.mesh.V);
    cloud.N = std::move(data.mesh.N);
    cloud.C = std::move(data.mesh.C);
    if (cloud.n_points() == 0) throw FileError(in->path, "", "holds no points; osteon recon needs a scan pass");
    if (!cloud.has_normals()) {
      throw FileError(in->path, "", "has no normals (" + std::to_string(cloud.n_points()) +
                                        " points); osteon recon needs the scanner's normals (cleaning, ICP and Poisson "
                                        "use them) and does not estimate them");
    }
    passes.push_back(std::move(cloud));
  }
  std::vector<std::string> landmark_names;
  for (InputFile* in : marks) {
    in->sha256 = sha_of(in->open);
    in->bytes = fs::file_size(in->open, ec);
    options.landmarks.push_back(read_landmarks_csv(in->open, read.scale_to_mm));
    landmark_names.push_back(in->path);
  }
  options.landmark_names = landmark_names;
  if (!initial.empty()) {
    options.initial_poses.push_back(Eigen::Isometry3d::Identity());
    for (InputFile* in : initial) {
      in->sha256 = sha_of(in->open);
      in->bytes = fs::file_size(in->open, ec);
      const std::string spec = in->open + (in->spec.find('#') == std::string::npos ? "" : in->spec.substr(in->spec.find('#')));
      options.initial_poses.push_back(read_rigid_transform(spec, "--initial"));
    }
  }
  const double load_s = seconds_since(phase);

  std::vector<InputFile> scan_files;
  for (const InputFile* s : scans) scan_files.push_back(*s);
  ojson outputs = ojson::object();
  const auto record = [&](const std::string& key, const std::string& name) {
    outputs[key] = {{"path", out(name)}, {"sha256", sha_of(out(name))}};
  };
  const std::string frame_note = "x, y, z in mm in the frame of pass 1 ('" + scans[0]->path + "')";
  // The pipeline's smooth stage runs (and cloud.ply is written after it) when either step is on.
  const bool smoothing = options.smooth_options.method != recon::SmoothMethod::None ||
                         options.normal_options.method != recon::NormalMethod::Keep;
  const auto on_stage = [&](std::string_view stage, const recon::PipelineResult& r) {
    WriteOptions write;
    write.format = FileFormat::Ply;
    if (stage == "align") {
      ojson p;
      p["schema"] = "osteon.poses/1";
      p["unit"] = "mm";
      p["frame"] = scans[0]->path;
      p["convention"] = "x_pass1 = first_from_pass * x_pass (4x4 row-major)";
      ojson list = ojson::array();
      for (std::size_t k = 0; k < r.alignment.size(); ++k) list.push_back(pose_json(r.alignment[k], k, *scans[k]));
      p["passes"] = list;
      write_file_atomically(out("poses.json"), p.dump(2) + "\n");
      record("poses", "poses.json");
    } else if ((stage == "filter" && !smoothing) || stage == "smooth") {
      write.comments = {smoothing ? "osteon recon: the cleaned passes aligned into pass 1, merged, filtered, smoothed (" +
                                        std::string(recon::to_string(options.smooth_options.method)) + ", normals " +
                                        std::string(recon::to_string(options.normal_options.method)) + ") (the Poisson input)"
                                  : "osteon recon: the cleaned passes aligned into pass 1, merged and filtered (the Poisson input)",
                        frame_note};
      write_point_cloud(out("cloud.ply"), r.cloud, write);
      record("cloud", "cloud.ply");
    } else if (stage == "poisson") {
      write.comments = {"osteon recon: Poisson surface of cloud.ply, depth " + std::to_string(options.poisson_options.depth),
                        frame_note};
      write_mesh(out("poisson.ply"), r.poisson->mesh, write);
      record("poisson", "poisson.ply");
    } else if (stage.rfind("remesh ", 0) == 0) {
      const std::size_t i = r.levels.size() - 1;
      const recon::LevelOfDetail& l = options.levels_of_detail[i];
      write.comments = {"osteon recon: level of detail " + std::to_string(i + 1) + ": Delaunay remeshing of poisson.ply, edge " +
                            number_text(l.edge_length_mm) + " mm, distance " + number_text(l.distance_mm) + " mm",
                        frame_note};
      const std::string name = recon::level_of_detail_stem(l) + ".ply";
      write_mesh(out(name), r.levels[i].mesh, write);
      record(recon::level_of_detail_stem(l), name);
    }
  };

  Progress progress(c.quiet, "osteon recon");
  recon::PipelineResult result;
  std::string failure, failed_stage = "clean";
  // What the finished stages gave, for the reports when a later stage throws (the results
  // themselves are not copied: they hold every cloud).
  ojson stages;
  std::vector<recon::StageTiming> stage_timings;
  const auto observe = [&](std::string_view stage, const recon::PipelineResult& r) {
    on_stage(stage, r);
    stages = stages_json(options, r, scan_files);
    stage_timings = r.timings;
    failed_stage = stage == "clean"  ? "align"
                   : stage == "align" ? "merge"
                   : stage == "merge" ? "filter"
                   : stage == "filter" ? (smoothing ? "smooth" : "poisson")
                   : stage == "smooth" ? "poisson"
                                       : "remesh";
  };
  try {
    result = recon::run_pipeline(passes, options, std::ref(progress), observe);
    failed_stage = result.failed_stage;
    failure = result.failed_stage == "align"
                  ? user_terms(result.failure, result.failure.find("coarse alignment") != std::string::npos ? "coarse" : "icp")
                  : result.failure;
    stages = stages_json(options, result, scan_files);
    stage_timings = result.timings;
  } catch (const FileError&) {
    progress.interrupt();
    throw;
  } catch (const Error& e) {
    failure = user_terms(e.what());
  }
  if (!failure.empty()) progress.interrupt();
  if (stages.is_null()) stages = stages_json(options, recon::PipelineResult{}, scan_files);
  const double total_s = seconds_since(start);

  // Reports: recon.json (summary) and provenance.json, also after a failure (status "failed").
  ojson timings;
  timings["load"] = load_s;
  for (const recon::StageTiming& t : stage_timings) timings[t.stage] = t.seconds;
  timings["total"] = total_s;
  ojson diag = ojson::array();
  for (const Diagnostic& d : diagnostics) diag.push_back({{"code", d.code}, {"message", d.message}});
  for (const Diagnostic& d : result.diagnostics) diag.push_back({{"code", d.code}, {"message", user_terms(d.message, section_of(d.code))}});

  ojson summary;
  summary["schema"] = "osteon.recon/1";
  summary["status"] = failure.empty() ? "ok" : "failed";
  summary["failed_stage"] = failure.empty() ? ojson(nullptr) : ojson(failed_stage);
  summary["failure"] = failure.empty() ? ojson(nullptr) : ojson(failure);
  summary["unit"] = "mm";
  summary["frame"] = scans[0]->path;
  summary["stages"] = stages;
  summary["timings_s"] = timings;
  summary["outputs"] = outputs;
  summary["diagnostics"] = diag;
  write_file_atomically(out("recon.json"), summary.dump(2) + "\n");

  ojson prov;
  prov["schema"] = "osteon.provenance/1";
  prov["osteon"] = {{"version", OSTEON_VERSION_STRING}, {"build_type", OSTEON_BUILD_TYPE}};
  prov["libraries"] = library_versions();
  const std::vector<std::string> args = command_line();
  prov["command_line"] = args;
  prov["command"] = shell_quoted(args);
  prov["working_directory"] = fs::current_path(ec).string();
  if (from) prov["from"] = c.from_path;
  prov["inputs"] = {{"scans", inputs_json(inputs, "scan")},
                    {"landmarks", inputs_json(inputs, "landmarks")},
                    {"initial", inputs_json(inputs, "initial")}};
  prov["parameters"] = parameters_object(settings);
  prov["seed"] = options.seed;
  prov["threads"] = options.threads;
  prov["status"] = summary["status"];
  prov["failed_stage"] = summary["failed_stage"];
  prov["failure"] = summary["failure"];
  prov["stages"] = stages;
  prov["timings_s"] = timings;
  prov["outputs"] = outputs;
  write_file_atomically(out("provenance.json"), prov.dump(2) + "\n");

  if (!failure.empty()) {
    // Scripts asked for recon.json on stdout: they get it after a failure too (status "failed").
    if (c.json_out) std::cout << summary.dump(2) << '\n';
    std::string kept;
    for (const auto& [key, value] : outputs.items()) kept += (kept.empty() ? "" : ", ") + fs::path(value["path"].get<std::string>()).filename().string();
    throw InvalidInput(failure + " (stage " + failed_stage + "; kept in '" + c.out_dir + "': " +
                       (kept.empty() ? "nothing but" : kept + ",") + " recon.json, provenance.json)");
  }

  if (c.json_out) {
    std::cout << summary.dump(2) << '\n';
    return;
  }
  // The per-stage summary.
  std::cout << "osteon recon: " << n << (n == 1 ? " pass" : " passes") << " into the frame of " << scans[0]->path << '\n';
  for (std::size_t k = 0; k < result.clean.size(); ++k) {
    const recon::CleanResult& r = result.clean[k];
    std::cout << "  clean    pass " << k + 1 << ": " << r.n_input << " points, " << r.n_input - r.n_kept << " removed (";
    for (int rule = 1; rule < recon::kCleanRuleCount; ++rule)
      std::cout << (rule > 1 ? ", " : "") << recon::to_string(static_cast<recon::CleanRule>(rule)) << ' '
                << r.n_by_rule[static_cast<std::size_t>(rule)];
    std::cout << "), " << r.n_kept << " kept\n";
  }
  for (std::size_t k = 1; k < result.alignment.size(); ++k) {
    const recon::PassAlignment& a = result.alignment[k];
    std::cout << "  align    pass " << k + 1 << ": from " << a.source;
    if (a.landmarks) std::cout << " (" << a.landmarks->names.size() << " matched, RMS " << fixed(a.landmarks->rms_mm, 3) << " mm)";
    if (a.coarse) std::cout << " (inliers " << fixed(a.coarse->inlier_fraction, 3) << ")";
    if (a.reference > 0) std::cout << ", onto pass " << a.reference + 1;
    std::cout << ", ICP " << a.icp->iterations << " iterations, RMS " << fixed(a.icp->rms_mm, 4) << " mm, overlap "
              << fixed(a.icp->overlap_fraction, 3) << "; rotation " << fixed(rotation_deg(a.first_from_pass), 4) << " deg\n";
  }
  if (result.joint) {
    const recon::JointAlignResult& j = *result.joint;
    double max_rotation = 0, max_move = 0;
    for (std::size_t k = 0; k < j.rotation_change_deg.size(); ++k) {
      max_rotation = std::max(max_rotation, j.rotation_change_deg[k]);
      max_move = std::max(max_move, j.centroid_change_mm[k]);
    }
    std::cout << "  joint    " << (j.converged ? "converged" : "not converged (pairwise poses kept)") << " in "
              << j.iterations << " iterations, " << j.n_linked_pairs << " linked pairs; moved passes by up to "
              << fixed(max_rotation, 4) << " deg, " << fixed(max_move, 4) << " mm\n";
  }
  std::cout << "  merge    " << result.merged.n_points() << " points\n";
  if (result.outliers) {
    std::cout << "  filter   " << result.outliers->n_removed << " outliers removed (mean neighbour distance > "
              << fixed(result.outliers->threshold_mm, 4) << " mm), " << result.outliers->n_kept << " kept\n";
  }
  if (result.smoothing) {
    std::cout << "  smooth   " << recon::to_string(options.smooth_options.method) << ", " << result.smoothing->n_moved
              << " points moved, mean " << fixed(result.smoothing->mean_displacement_mm, 4) << " mm, max "
              << fixed(result.smoothing->max_displacement_mm, 4) << " mm\n";
  }
  if (result.normals && options.normal_options.method != recon::NormalMethod::Keep) {
    std::cout << "  normals  " << recon::to_string(options.normal_options.method) << " (k " << options.normal_options.k
              << "), oriented " << recon::to_string(options.normal_options.orientation);
    if (std::isfinite(result.normals->mean_change_deg))
      std::cout << ", mean change " << fixed(result.normals->mean_change_deg, 2) << " deg, "
                << result.normals->n_changed_over_30_deg << " over 30 deg";
    std::cout << (result.normals->flipped_outward ? ", all flipped outward" : "") << "\n";
  }
  if (result.poisson) {
    const MeshTopology t = mesh_topology(result.poisson->mesh);
    std::cout << "  poisson  depth " << options.poisson_options.depth << ": " << result.poisson->mesh.n_vertices()
              << " vertices, " << result.poisson->mesh.n_faces() << " faces, " << (t.is_closed ? "closed" : "NOT closed")
              << ", " << result.poisson->unsupported_vertices << " vertices unsupported (farther than "
              << fixed(result.poisson->unsupported_distance_mm, 3) << " mm from the scan, "
              << fixed(100 * result.poisson->unsupported_area_share, 2) << "% of the area)\n";
  }
  for (std::size_t i = 0; i < result.levels.size(); ++i) {
    const recon::LevelOfDetail& l = options.levels_of_detail[i];
    const MeshTopology t = mesh_topology(result.levels[i].mesh);
    std::cout << "  lod" << i + 1 << "     edge " << number_text(l.edge_length_mm) << " mm, distance "
              << number_text(l.distance_mm) << " mm: " << result.levels[i].mesh.n_vertices() << " vertices, "
              << result.levels[i].mesh.n_faces() << " faces, " << (t.is_closed ? "closed" : "NOT closed") << ", "
              << fixed(100 * result.levels[i].share_angles_at_least_30, 2) << "% of the angles >= 30 deg, max distance "
              << fixed(result.levels[i].max_circumcentre_distance_mm, 4) << " mm -> " << recon::level_of_detail_stem(l) << ".ply\n";
  }
  std::cout << "  time     load " << fixed(load_s, 2) << " s";
  for (const recon::StageTiming& t : result.timings) std::cout << ", " << t.stage << ' ' << fixed(t.seconds, 2) << " s";
  std::cout << ", total " << fixed(total_s, 2) << " s\n";
  std::cout << "  outputs  " << c.out_dir << ": ";
  bool first = true;
  for (const auto& [key, value] : outputs.items()) {
    std::cout << (first ? "" : ", ") << fs::path(value["path"].get<std::string>()).filename().string();
    first = false;
  }
  std::cout << ", recon.json, provenance.json\n";
  for (const auto& d : diag) print_warning(d["message"].get<std::string>());
}

}  // namespace

void add_recon(CLI::App& app) {
  auto c = std::make_shared<ReconCommand>();
  CLI::App* command = app.add_subcommand(
      "recon",
      "The reconstruction pipeline: clean every scan pass, align them into the frame of pass 1 (landmarks, "
      "--initial or automatic; then ICP), merge, filter outliers, Poisson, Delaunay remesh every --lod; writes "
      "poses.json and provenance.json beside the models; see docs/recon.md");
  command->add_option("--scan", c->scans, "A scan pass with scanner normals (repeat; the first is the frame of every output)")
      ->check(CLI::ExistingFile);
  command
      ->add_option("--landmarks", c->landmarks,
                   "Landmark CSV (name,x,y,z) of each pass, one per --scan in the same order, matched by name")
      ->check(CLI::ExistingFile);
  command->add_option("--initial", c->initial,
                      "Initial pose of each pass after the first, mapping it into pass 1: FILE or FILE#/json/pointer "
                      "(as osteon align --initial)");
  command->add_option("--out", c->out_dir, "Folder for every output (created)");
  command->add_option("--config", c->config_path, "JSON file of parameters (as provenance.json's \"parameters\"); flags override it")
      ->check(CLI::ExistingFile);
  command->add_option("--from", c->from_path,
                      "Re-run a provenance.json: the same inputs (their SHA-256 checked first) and parameters; "
                      "--config and flags override its parameters")
      ->check(CLI::ExistingFile);
  command->add_flag("--quiet", c->quiet, "No progress on stderr");
  command->add_flag("--json", c->json_out, "Print recon.json (schema osteon.recon/1) instead of the summary, also after a failure (status \"failed\", exit 1)");
  c->crop_box_option = command
                           ->add_option("--crop-box", c->crop_box,
                                        "Clean: keep only points inside XMIN YMIN ZMIN XMAX YMAX ZMAX [mm], each pass's frame")
                           ->expected(6);
  c->lod_option = command->add_option("--lod", c->lods,
                                      "A level of detail EDGE_MM:DISTANCE_MM (repeat; default 1:0.1), e.g. --lod 0.5:0.05 --lod 2:0.2");
  const Settings defaults = default_settings();
  c->flag_text.resize(fields().size());
  c->flag_option.assign(fields().size(), nullptr);
  for (std::size_t i = 0; i < fields().size(); ++i) {
    const Field& f = fields()[i];
    if (f.flag.empty()) continue;
    if (f.kind == Kind::Bool) {
      c->flag_option[i] = command->add_flag(f.flag, f.help);
    } else {
      const std::string shown = f.kind == Kind::Text ? json::parse(recon::parameter_value_json(defaults, i)).get<std::string>()
                                                     : recon::parameter_value_json(defaults, i);
      c->flag_option[i] = command->add_option(f.flag, c->flag_text[i], f.help + " (default " + shown + ")");
    }
  }
  command->callback([c] { run_recon(*c); });
}

}  // namespace osteon::cli
