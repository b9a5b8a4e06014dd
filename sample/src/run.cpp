// run_sample (run.h): the pipeline, the metrics of every level, the morphometrics and every
// output file of `osteon run`. docs/sample.md describes each number.
#include "osteon/sample/run.h"

#include <algorithm>
#include <cctype>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <optional>
#include <sstream>
#include <string>
#include <vector>

#include "osteon/agreement/agreement.h"
#include "osteon/agreement/statistics.h"
#include "osteon/core/atomic_file.h"
#include "osteon/core/csv.h"
#include "osteon/core/error.h"
#include "osteon/core/hash.h"
#include "osteon/core/io.h"
#include "osteon/core/topology.h"
#include "osteon/core/units.h"
#include "osteon/metrics/coverage.h"
#include "osteon/metrics/distance.h"
#include "osteon/metrics/mass_properties.h"
#include "osteon/metrics/mesh_deviation.h"
#include "osteon/metrics/mesh_quality.h"
#include "osteon/metrics/point_index.h"
#include "osteon/metrics/selection.h"
#include "osteon/metrics/surface_index.h"
#include "osteon/metrics/surface_sampling.h"
#include "osteon/morpho/catalog.h"
#include "osteon/morpho/labels.h"
#include "osteon/morpho/reference_population.h"
#include "osteon/morpho/landmark_files.h"
#include "osteon/morpho/measurements.h"
#include "osteon/morpho/pose.h"
#include "osteon/recon/parameters.h"
#include "osteon/recon/pipeline.h"
#include "osteon/report/render.h"
#include "osteon/report/sample_page.h"

namespace osteon::sample {
namespace {

namespace fs = std::filesystem;
using ojson = nlohmann::ordered_json;
using json = nlohmann::json;
using Clock = std::chrono::steady_clock;

double seconds_since(Clock::time_point t) {
  return std::chrono::duration<double>(Clock::now() - t).count();
}

// A number as JSON, or nothing when it is not finite (JSON has no NaN: the key is left out).
void put(ojson& j, const char* key, double v) {
  if (std::isfinite(v)) j[key] = v;
}

ojson vec3(const Eigen::Vector3d& v) {
  return ojson{v.x(), v.y(), v.z()};
}

std::string g17(double v) {
  if (!std::isfinite(v)) return "";
  char t[40];
  std::snprintf(t, sizeof t, "%.17g", v);
  return t;
}

std::string csv_field(const std::string& s) {
  if (s.find_first_of(",\"\n") == std::string::npos) return s;
  std::string q = "\"";
  for (char c : s) q += c == '"' ? std::string("\"\"") : std::string(1, c);
  return q + "\"";
}

// One row of a CSV table from JSON values (numbers with 17 significant digits, so that a
// reader gets the very doubles of report.json).
std::string csv_row(const std::vector<ojson>& cells) {
  std::string line;
  for (std::size_t i = 0; i < cells.size(); ++i) {
    const ojson& c = cells[i];
    std::string s;
    if (c.is_null())
      s = "";
    else if (c.is_boolean())
      s = c.get<bool>() ? "true" : "false";
    else if (c.is_number_integer() || c.is_number_unsigned())
      s = c.dump();
    else if (c.is_number())
      s = g17(c.get<double>());
    else if (c.is_string())
      s = csv_field(c.get<std::string>());
    else
      s = csv_field(c.dump());
    line += (i ? "," : "") + s;
  }
  return line + "\n";
}

ojson get_or_null(const ojson& j, const std::vector<std::string>& path) {
  const ojson* p = &j;
  for (const std::string& k : path) {
    if (!p->is_object() || !p->contains(k)) return nullptr;
    p = &(*p)[k];
  }
  return *p;
}

ojson stats_json(const Stats& s) {
  ojson j;
  j["count"] = s.count;
  put(j, "mean", s.mean);
  put(j, "rms", s.rms);
  put(j, "sd", s.sd);
  put(j, "median", s.median);
  put(j, "p90", s.p90);
  put(j, "p95", s.p95);
  put(j, "p99", s.p99);
  put(j, "max", s.max);
  if (s.mean_signed) put(j, "mean_signed", *s.mean_signed);
  if (s.cut_off_mm) {
    j["cut_off_mm"] = *s.cut_off_mm;
    j["cut_off_count"] = s.cut_off_count;
  }
  ojson within = ojson::array();
  for (std::size_t i = 0; i < s.within_mm.size(); ++i)
    within.push_back({{"tolerance_mm", s.within_mm[i]}, {"share", s.within_share[i]}});
  j["within"] = within;
  j["histogram"] = {{"edges_mm", s.histogram_edges_mm}, {"counts", s.histogram_counts}};
  j["quantiles"] = {{"p", s.quantile_p}, {"value_mm", s.quantile_value_mm}};
  return j;
}

// A stage failure: the report's failed_stage and the file it concerns.
struct StageFailure {
  std::string stage, file, message;
};

class Runner {
 public:
  Runner(const Manifest& m, const RunOptions& o) : m_(m), o_(o), dir_(o.out_dir) {}

  RunSummary run();

 private:
  std::string out(const std::string& name) const { return (dir_ / name).string(); }

  void record(const std::string& key, const std::string& name) {
    if (std::find(summary_.outputs.begin(), summary_.outputs.end(), name) == summary_.outputs.end())
      summary_.outputs.push_back(name);
    outputs_[key] = {{"path", out(name)}, {"sha256", sha256_file_hex(out(name))}};
  }
  void write_text(const std::string& key, const std::string& name, const std::string& text) {
    write_file_atomically(out(name), text);
    record(key, name);
  }
  // Meshes and clouds: written beside their final name, then renamed over it (atomic).
  void write_geometry(const std::string& key, const std::string& name, const TriMesh* mesh,
                      const PointCloud* cloud, const std::vector<std::string>& comments) {
    WriteOptions w;
    w.format = FileFormat::Ply;
    w.comments = comments;
    const std::string tmp = unique_temporary_sibling(out(name), ".ply");
    try {
      if (mesh)
        write_mesh(tmp, *mesh, w);
      else
        write_point_cloud(tmp, *cloud, w);
      fs::rename(tmp, out(name));
    } catch (...) {
      std::error_code ec;
      fs::remove(tmp, ec);
      throw;
    }
    record(key, name);
  }
  void progress(std::string_view stage, double f) {
    if (o_.progress) o_.progress(stage, f);
  }

  void load_inputs();
  void build_options();
  bool find_reusable();
  void load_reconstruction();
  void run_pipeline();
  void summarise(const recon::PipelineResult& r);
  void level_metrics();
  void level_regions(std::size_t li, const TriMesh& mesh, const metrics::PointToSurfaceResult& ps,
                     const metrics::SurfaceToScanResult& sc, const StatsOptions& so, ojson& j);
  ojson masked_metrics(const std::vector<bool>& face_mask, const metrics::PointToSurfaceResult& ps,
                       const metrics::SurfaceToScanResult& sc, const StatsOptions& so, const std::string& what) const;
  ojson labels_morphometrics() const;
  void morphometrics();
  void checks();
  void write_tables();
  void write_reports(bool ok);

  const Manifest& m_;
  const RunOptions& o_;
  fs::path dir_;
  RunSummary summary_;
  Clock::time_point start_ = Clock::now();
  std::string stage_ = "clean", stage_file_;
  ojson report_, outputs_ = ojson::object(), timings_ = ojson::object(), inputs_ = ojson::object(),
                 diagnostics_ = ojson::array();
  ojson stages_;
  std::vector<PointCloud> passes_;
  recon::PipelineOptions options_;
  recon::PipelineResult result_;
  bool have_result_ = false;
  bool reuse_ = false;
  ojson reuse_report_, reuse_stages_;
  std::vector<recon::PassFile> pass_files_;
  std::vector<morpho::LandmarkList> landmark_lists_;
  // The levels: 0 = Poisson, then each LOD.
  struct Level {
    std::string name, file;
    const TriMesh* mesh = nullptr;
    std::optional<recon::LevelOfDetail> lod;
    // Filled by level_metrics(), read again by morphometrics() instead of recomputed.
    bool closed = false;
    std::optional<metrics::MassProperties> mass;
  };
  std::vector<Level> levels_;
  ojson levels_json_ = ojson::array();
  ojson error_map_, morpho_, checks_;
  // The labels (manifest "labels") and their transfer onto each level (same order as levels_).
  std::optional<morpho::SampleLabels> labels_;
  std::vector<morpho::MeshLabels> level_labels_;

  void write_sample_page_html() {
    // The page is the report helper's (osteon/report/sample_page.h); a page that cannot be drawn
    // is a warning, never a failed run: report.json holds every number.
    try {
      report::write_sample_page(out("report.json"), summary_.error_map_path, out("report.html"));
      summary_.html_path = out("report.html");
      summary_.outputs.push_back("report.html");
    } catch (const Error& e) {
      summary_.warnings.push_back(std::string("report.html not written: ") + e.what());
    }
  }
};

void Runner::load_inputs() {
  stage_ = "clean";
  const std::optional<LengthUnit> unit = parse_length_unit(m_.parameters.unit);
  ReadOptions read;
  read.scale_to_mm = unit ? mm_per_unit(*unit) : 1.0;
  const auto input = [&](const ManifestFile& f) {
    std::error_code ec;
    return ojson{{"path", f.path},
                 {"absolute_path", fs::absolute(f.open, ec).lexically_normal().string()},
                 {"sha256", sha256_file_hex(f.open)},
                 {"bytes", fs::file_size(f.open, ec)}};
  };
  ojson scans = ojson::array(), marks = ojson::array();
  for (const ManifestFile& f : m_.scans) {
    stage_file_ = f.path;
    const ojson in = input(f);
    scans.push_back(in);
    pass_files_.push_back({f.path, in["sha256"].get<std::string>()});
    if (reuse_) continue;  // the reconstruction is reused: the scans themselves are not needed
    GeometryData data = read_geometry(f.open, read);
    for (const Diagnostic& d : data.diagnostics)
      diagnostics_.push_back({{"code", d.code}, {"message", f.path + ": " + d.message}});
    PointCloud cloud;
    cloud.P = std::move(data.mesh.V);
    cloud.N = std::move(data.mesh.N);
    if (cloud.n_points() == 0) throw FileError(f.path, "", "holds no points; a scan pass is needed");
    if (!cloud.has_normals())
      throw FileError(
          f.path, "",
          "has no normals; osteon run needs the scanner's normals (cleaning, ICP and Poisson use them)");
    passes_.push_back(std::move(cloud));
  }
  for (const ManifestFile& f : m_.landmarks) {
    stage_file_ = f.path;
    marks.push_back(input(f));
    morpho::LandmarkFile file = morpho::read_landmark_file(f.open);
    morpho::LandmarkList list = morpho::select_specimen(file, f.path, std::nullopt);
    for (morpho::Landmark& l : list.landmarks)
      if (l.position_mm) *l.position_mm *= read.scale_to_mm;
    landmark_lists_.push_back(list);
  }
  ojson caliper = ojson::array();
  if (m_.caliper) caliper.push_back(input(*m_.caliper));
  ojson reference = ojson::array();
  if (m_.reference_population) reference.push_back(input(*m_.reference_population));
  ojson labels = ojson::array();
  if (m_.labels) labels.push_back(input(*m_.labels));
  inputs_ = {{"manifest", {{"path", m_.path}, {"sha256", m_.sha256}}},
             {"scans", scans},
             {"landmarks", marks},
             {"caliper", caliper},
             {"reference_population", reference},
             {"labels", labels}};
  stage_file_.clear();
}

// The pipeline options from the manifest, checked before anything runs (a bad parameter is an
// error of the manifest, not of a stage).
void Runner::build_options() {
  options_ = m_.parameters.pipeline;
  std::vector<std::string> names;
  for (const ManifestFile& f : m_.scans) names.push_back(f.path);
  options_.pass_names = names;
  std::vector<std::string> mark_names;
  for (const ManifestFile& f : m_.landmarks) mark_names.push_back(f.path);
  options_.landmark_names = mark_names;
  if (!m_.initial_poses.empty()) {
    options_.initial_poses.push_back(Eigen::Isometry3d::Identity());
    for (const Eigen::Isometry3d& T : m_.initial_poses) options_.initial_poses.push_back(T);
  }
  try {
    recon::check_options(options_, m_.scans.size());
  } catch (const InvalidInput& e) {
    throw FileError(m_.path, "/parameters", e.what());
  }
}

void Runner::run_pipeline() {
  for (const morpho::LandmarkList& l : landmark_lists_)
    options_.landmarks.push_back(morpho::defined_landmarks(l));
  const std::string frame_note = "x, y, z in mm in the frame of pass 1 ('" + m_.scans[0].path + "')";
  // The smooth stage runs (and cloud.ply, the Poisson input, is written after it) when either of
  // its steps is on.
  const bool smoothing = options_.smooth_options.method != recon::SmoothMethod::None ||
                         options_.normal_options.method != recon::NormalMethod::Keep;
  const auto on_stage = [&](std::string_view stage, const recon::PipelineResult& r) {
    stages_ = ojson::parse(recon::stages_json(options_, r, pass_files_));
    summarise(r);
    if (stage == "clean") {
      stage_ = "align";
    } else if (stage == "align") {
      stage_ = "outliers";
    } else if ((stage == "filter" && !smoothing) || stage == "smooth") {
      write_geometry(
          "cloud", "cloud.ply", nullptr, &r.cloud,
          {"osteon run: the cleaned passes of sample " + m_.id + " aligned into pass 1, merged and filtered",
           frame_note});
      stage_ = "poisson";
      stage_file_ = "cloud.ply";
    } else if (stage == "poisson") {
      write_geometry("poisson", "poisson.ply", &r.poisson->mesh, nullptr,
                     {"osteon run: Poisson surface of cloud.ply, depth " +
                          std::to_string(options_.poisson_options.depth),
                      frame_note});
      stage_ = "remesh";
      stage_file_ = "poisson.ply";
    } else if (stage.rfind("remesh ", 0) == 0) {
      const std::size_t i = r.levels.size() - 1;
      const recon::LevelOfDetail& l = options_.levels_of_detail[i];
      const std::string stem = recon::level_of_detail_stem(l);
      write_geometry(
          stem, stem + ".ply", &r.levels[i].mesh, nullptr,
          {"osteon run: level of detail " + std::to_string(i + 1) + " (Delaunay remeshing of poisson.ply)",
           frame_note});
    }
  };
  const auto phase = Clock::now();
  result_ = recon::run_pipeline(
      passes_, options_,
      [&](std::string_view stage, double f) { progress(stage == "done" ? "reconstructed" : stage, 0.8 * f); },
      on_stage);
  have_result_ = true;
  stages_ = ojson::parse(recon::stages_json(options_, result_, pass_files_));
  summarise(result_);
  for (const recon::StageTiming& t : result_.timings) timings_[t.stage] = t.seconds;
  timings_["pipeline"] = seconds_since(phase);
  for (const Diagnostic& d : result_.diagnostics)
    diagnostics_.push_back({{"code", d.code}, {"message", d.message}});
  if (!result_.failed_stage.empty()) {
    StageFailure f;
    f.stage = result_.failed_stage.rfind("remesh", 0) == 0 ? "remesh" : result_.failed_stage;
    f.file = "poisson.ply";
    if (f.stage == "align") {
      f.file = m_.scans.back().path;
      for (std::size_t k = 1; k < result_.alignment.size() && k < m_.scans.size(); ++k) {
        if (!result_.alignment[k].converged) {
          f.file = m_.scans[k].path;
          break;
        }
      }
    }
    f.message = result_.failure;
    throw f;
  }
}

// The cleaning, alignment, outlier and Poisson summaries of report.json from the result so far
// (called after every stage, so that a failure keeps what the stages before it did).
void Runner::summarise(const recon::PipelineResult& r) {
  ojson cleaning = ojson::array();
  for (std::size_t k = 0; k < r.clean.size(); ++k) {
    const recon::CleanResult& c = r.clean[k];
    const auto n = [&](recon::CleanRule rule) { return c.n_by_rule[static_cast<std::size_t>(rule)]; };
    // slab: the support band and what lies below it; other: small clusters.
    ojson removed = {{"crop", n(recon::CleanRule::Crop)},
                     {"slab", n(recon::CleanRule::SlabBand) + n(recon::CleanRule::BelowSlab)},
                     {"plasticine", n(recon::CleanRule::Plasticine)},
                     {"other", n(recon::CleanRule::SmallCluster)}};
    cleaning.push_back({{"pass", k + 1},
                        {"file", m_.scans[k].path},
                        {"points_in", c.n_input},
                        {"points_kept", c.n_kept},
                        {"removed", removed}});
  }
  report_["cleaning"] = cleaning;
  ojson alignment = ojson::array();
  for (std::size_t k = 0; k < r.alignment.size(); ++k) {
    const recon::PassAlignment& a = r.alignment[k];
    if (k > 0 && a.source.empty()) break;
    ojson e;
    e["pass"] = k + 1;
    e["file"] = m_.scans[k].path;
    e["method"] = a.source == "reference" ? "reference" : a.source + "+icp";
    if (a.icp) {
      e["rms_mm"] = a.icp->rms_mm;
      e["overlap"] = a.icp->overlap_fraction;
      e["iterations"] = a.icp->iterations;
    }
    if (a.landmarks) e["landmark_rms_mm"] = a.landmarks->rms_mm;
    e["converged"] = a.converged;
    e["rotation_deg"] = recon::rotation_deg(a.first_from_pass);
    ojson T = ojson::array();
    for (int row = 0; row < 4; ++row)
      T.push_back({a.first_from_pass(row, 0), a.first_from_pass(row, 1), a.first_from_pass(row, 2),
                   a.first_from_pass(row, 3)});
    e["transform"] = T;
    alignment.push_back(e);
  }
  report_["alignment"] = alignment;
  if (r.outliers) {
    report_["outliers"] = {{"points_in", r.outliers->n_input},
                           {"points_removed", r.outliers->n_removed},
                           {"k", options_.outlier_options.k},
                           {"alpha", options_.outlier_options.alpha},
                           {"threshold_mm", r.outliers->threshold_mm}};
  }
  if (r.poisson) {
    const recon::PoissonResult& p = *r.poisson;
    report_["poisson"] = {{"depth", p.depth_used},
                          {"vertices", p.mesh.n_vertices()},
                          {"triangles", p.mesh.n_faces()},
                          {"unsupported_area_share", p.unsupported_area_share},
                          {"unsupported_distance_mm", p.unsupported_distance_mm},
                          {"cell_width_mm", p.cell_width_mm},
                          {"seconds", p.seconds}};
  }
}

// Whether out_dir holds the reconstruction of a run of the same manifest, inputs and
// parameters, intact (RunOptions::force).
bool Runner::find_reusable() {
  if (o_.force) return false;
  try {
    if (!fs::exists(out("provenance.json")) || !fs::exists(out("report.json"))) return false;
    const ojson prov = ojson::parse(read_file(out("provenance.json")));
    const ojson prev = ojson::parse(read_file(out("report.json")));
    if (prov.value("schema", "") != "osteon.provenance/1" || prev.value("schema", "") != kReportSchema) return false;
    if (prov["inputs"]["manifest"]["sha256"] != m_.sha256) return false;
    if (prov["parameters"] != ojson::parse(recon::parameters_json(m_.parameters))) return false;
    const auto same = [&](const char* role, const std::vector<ManifestFile>& files) {
      const ojson& list = prov["inputs"][role];
      if (!list.is_array() || list.size() != files.size()) return false;
      for (std::size_t i = 0; i < files.size(); ++i)
        if (list[i]["sha256"] != sha256_file_hex(files[i].open)) return false;
      return true;
    };
    std::vector<ManifestFile> caliper;
    if (m_.caliper) caliper.push_back(*m_.caliper);
    if (!same("scans", m_.scans) || !same("landmarks", m_.landmarks) || !same("caliper", caliper)) return false;
    if (!prev.contains("cleaning") || !prev.contains("alignment") || !prev.contains("poisson")) return false;
    std::vector<std::pair<std::string, std::string>> files = {{"cloud", "cloud.ply"}, {"poisson", "poisson.ply"}};
    for (const recon::LevelOfDetail& l : options_.levels_of_detail)
      files.emplace_back(recon::level_of_detail_stem(l), recon::level_of_detail_stem(l) + ".ply");
    for (const auto& [key, name] : files) {
      const ojson& o = prov["outputs"];
      if (!o.contains(key) || !fs::exists(out(name)) || o[key]["sha256"] != sha256_file_hex(out(name))) return false;
    }
    reuse_report_ = prev;
    reuse_stages_ = prov["stages"];
    return true;
  } catch (const std::exception&) {
    return false;  // anything unreadable: run afresh
  }
}

// The reconstruction of the earlier run: its files and its stage summaries.
void Runner::load_reconstruction() {
  stage_ = "poisson";
  stage_file_ = "cloud.ply";
  result_.cloud = read_point_cloud(out("cloud.ply"));
  record("cloud", "cloud.ply");
  stage_file_ = "poisson.ply";
  recon::PoissonResult p;
  p.mesh = read_mesh(out("poisson.ply"));
  p.unsupported_area_share = reuse_report_["poisson"].value("unsupported_area_share", 0.0);
  result_.poisson = std::move(p);
  record("poisson", "poisson.ply");
  stage_ = "remesh";
  for (const recon::LevelOfDetail& l : options_.levels_of_detail) {
    const std::string stem = recon::level_of_detail_stem(l);
    stage_file_ = stem + ".ply";
    recon::RemeshResult r;
    r.mesh = read_mesh(out(stem + ".ply"));
    result_.levels.push_back(std::move(r));
    record(stem, stem + ".ply");
  }
  for (const char* key : {"cleaning", "alignment", "outliers", "poisson"})
    if (reuse_report_.contains(key)) report_[key] = reuse_report_[key];
  stages_ = reuse_stages_;
  have_result_ = true;
  summary_.reused_reconstruction = true;
  progress("reused the reconstruction", 0.8);
  stage_file_.clear();
}

void Runner::level_metrics() {
  stage_ = "metrics";
  levels_.push_back({"poisson", "poisson.ply", &result_.poisson->mesh, std::nullopt, false, std::nullopt});
  for (std::size_t i = 0; i < result_.levels.size(); ++i) {
    const recon::LevelOfDetail& l = options_.levels_of_detail[i];
    levels_.push_back({recon::level_of_detail_stem(l), recon::level_of_detail_stem(l) + ".ply",
                       &result_.levels[i].mesh, l, false, std::nullopt});
  }
  StatsOptions so;
  so.within_mm = m_.metrics.within_mm;
  so.cut_off_mm = m_.metrics.cut_off_mm;
  so.histogram_bins = m_.metrics.histogram_bins;
  const Points3& scan = result_.cloud.P;
  const metrics::PointIndex scan_index(scan);
  const metrics::SurfaceIndex full_index(result_.poisson->mesh);
  double full_area = 0, full_volume = 0;
  bool full_volume_defined = false;
  const auto phase = Clock::now();
  for (std::size_t li = 0; li < levels_.size(); ++li) {
    Level& L = levels_[li];
    stage_file_ = L.file;
    progress("metrics " + L.name, 0.8 + 0.15 * static_cast<double>(li) / static_cast<double>(levels_.size()));
    const TriMesh& mesh = *L.mesh;
    ojson j;
    j["name"] = L.name;
    j["file"] = L.file;
    std::error_code ec;
    j["file_bytes"] = fs::file_size(out(L.file), ec);
    if (L.lod) {
      j["target_edge_mm"] = L.lod->edge_length_mm;
      j["distance_error_mm"] = L.lod->distance_mm;
    }
    j["vertices"] = mesh.n_vertices();
    j["triangles"] = mesh.n_faces();
    metrics::MeshQualityOptions qo;
    qo.check_self_intersections =
        false;  // CGAL's exact test is minutes on a Poisson mesh; not a report number
    qo.name = "'" + L.file + "'";
    const metrics::MeshQuality q = metrics::mesh_quality(mesh, qo);
    j["closed"] = q.topology.is_closed;
    j["manifold"] = q.topology.is_manifold;
    j["edge_length_mm"] = {
        {"mean", q.edge_length_mm.mean}, {"min", q.edge_length_mm.min}, {"max", q.edge_length_mm.max}};
    j["min_angle_deg"] = q.min_angle_deg.min;
    j["slivers"] = q.n_slivers;
    metrics::MassPropertiesOptions mo;
    mo.name = "'" + L.file + "'";
    const metrics::MassProperties& mp = L.mass.emplace(metrics::mass_properties(mesh, mo));
    L.closed = q.topology.is_closed;
    j["area_mm2"] = mp.area_mm2;
    if (mp.volume) j["volume_mm3"] = mp.volume->volume_mm3;
    if (li == 0) {
      full_area = mp.area_mm2;
      full_volume_defined = mp.volume.has_value();
      if (mp.volume) full_volume = mp.volume->volume_mm3;
    }
    j["area_change"] = full_area > 0 ? mp.area_mm2 / full_area - 1 : 0.0;
    if (mp.volume && full_volume_defined && full_volume > 0)
      j["volume_change"] = mp.volume->volume_mm3 / full_volume - 1;
    std::optional<metrics::SurfaceIndex> level_index;
    if (li > 0) level_index.emplace(mesh);
    const metrics::SurfaceIndex& index = li == 0 ? full_index : *level_index;
    if (li > 0) {
      // Metro deviation against the Poisson mesh, both directions pooled with their areas.
      metrics::MeshDeviationOptions dopt;
      dopt.sampling.sample_spacing_mm = m_.metrics.sample_spacing_mm;
      const metrics::SurfaceDeviation ab = metrics::surface_deviation(mesh, full_index, dopt);
      const metrics::SurfaceDeviation ba = metrics::surface_deviation(result_.poisson->mesh, index, dopt);
      Eigen::VectorXd d(ab.distance_mm.size() + ba.distance_mm.size()), w(d.size());
      d << ab.distance_mm, ba.distance_mm;
      w << ab.samples.weight_mm2, ba.samples.weight_mm2;
      j["deviation_from_full_mm"] = stats_json(make_stats(d, nullptr, &w, so));
    }
    // Every kept, aligned scan point to this surface (signed: + outside).
    metrics::PointToSurfaceOptions po;
    po.sign = metrics::SignMode::Always;
    po.keep_barycentrics = li == 0;
    const metrics::PointToSurfaceResult ps = metrics::point_to_surface(scan, index, po);
    j["scan_to_surface_mm"] = stats_json(make_stats(ps.distance_mm, &ps.signed_distance_mm, nullptr, so));
    // Area-uniform samples of this surface to the nearest scan point, and coverage.
    metrics::SurfaceToScanOptions co;
    co.sampling.sample_spacing_mm = m_.metrics.sample_spacing_mm;
    co.coverage_radii_mm = m_.metrics.coverage_radii_mm;
    const metrics::SurfaceToScanResult sc = metrics::surface_to_scan(mesh, scan_index, co);
    j["surface_to_scan_mm"] =
        stats_json(make_stats(sc.sample_distance_mm, nullptr, &sc.samples.weight_mm2, so));
    ojson cov = ojson::array();
    for (const metrics::Coverage& c : sc.coverage)
      cov.push_back({{"radius_mm", c.radius_mm}, {"share", c.covered_fraction}});
    j["coverage"] = cov;
    if (labels_) level_regions(li, mesh, ps, sc, so, j);
    levels_json_.push_back(j);

    if (li == 0) {
      // The error map: per vertex, the barycentric-weighted mean signed error of the scan
      // points whose closest triangle touches it; NaN (no data) where none does.
      const Eigen::Index nv = mesh.n_vertices();
      Eigen::VectorXd sum = Eigen::VectorXd::Zero(nv), weight = Eigen::VectorXd::Zero(nv);
      for (Eigen::Index p = 0; p < ps.signed_distance_mm.size(); ++p) {
        const double s = ps.signed_distance_mm[p];
        if (!std::isfinite(s) || (m_.metrics.cut_off_mm && std::abs(s) > *m_.metrics.cut_off_mm)) continue;
        const auto f = ps.face[p];
        for (int c = 0; c < 3; ++c) {
          const double b = ps.barycentric(p, c);
          const Eigen::Index v = mesh.F(f, c);
          sum[v] += b * s;
          weight[v] += b;
        }
      }
      TriMesh map = mesh;
      Eigen::VectorXd value(nv);
      std::int64_t with_data = 0;
      std::vector<double> finite;
      for (Eigen::Index v = 0; v < nv; ++v) {
        value[v] = weight[v] > 0 ? sum[v] / weight[v] : std::numeric_limits<double>::quiet_NaN();
        if (weight[v] > 0) {
          ++with_data;
          finite.push_back(std::abs(value[v]));
        }
      }
      // Colour range: +-P99 of |value| over the vertices with data (one stray vertex must not
      // wash out the map); values beyond are clamped to the end colours.
      double range = 0;
      if (!finite.empty()) {
        std::sort(finite.begin(), finite.end());
        range =
            finite[std::min(finite.size() - 1,
                            static_cast<std::size_t>(std::floor(0.99 * static_cast<double>(finite.size()))))];
      }
      if (!(range > 0)) range = 1e-3;
      const report::ColorRange cr{-range, range};
      map.C.resize(nv, 3);
      for (Eigen::Index v = 0; v < nv; ++v) {
        const std::array<std::uint8_t, 3> c =
            std::isfinite(value[v]) ? report::value_color(report::ColorMapKind::Diverging, cr, value[v])
                                    : report::kNoDataColor;
        map.C.row(v) << c[0], c[1], c[2];
      }
      map.scalars = {{"signed_error_mm", value}};
      write_geometry("error_map", "error_map.ply", &map, nullptr,
                     {"osteon run: signed scan-to-surface error of sample " + m_.id + " on " + L.file +
                          " (vertex signed_error_mm [mm], + outside, NaN = no data)",
                      "colours: ColorBrewer RdBu, blue -" + g17(range) + " mm to red +" + g17(range) +
                          " mm, grey = no data"});
      error_map_ = {{"file", "error_map.ply"},          {"level", L.name},
                    {"scalar", "signed_error_mm"},      {"vertices", nv},
                    {"vertices_with_data", with_data},  {"color_map", "RdBu"},
                    {"color_range_mm", {-range, range}}};
      summary_.error_map_path = out("error_map.ply");
    }
  }
  timings_["metrics"] = seconds_since(phase);
  stage_file_.clear();
}

// Statistics of the part of a level's surface that `face_mask` selects: the scan points whose
// closest face (over the whole mesh, ps.face) is selected, and the surface samples of the selected
// faces with the weight those faces give them (metrics::sample_subset), as the region masks of
// osteon::metrics define them (docs/metrics.md, "Region masks"). A part without scan points or
// samples gets no Stats (absent, not zeros).
ojson Runner::masked_metrics(const std::vector<bool>& face_mask, const metrics::PointToSurfaceResult& ps,
                             const metrics::SurfaceToScanResult& sc, const StatsOptions& so,
                             const std::string& what) const {
  ojson e;
  std::vector<Eigen::Index> rows;
  for (Eigen::Index p = 0; p < ps.face.size(); ++p)
    if (face_mask[static_cast<std::size_t>(ps.face[p])]) rows.push_back(p);
  e["scan_points"] = static_cast<std::int64_t>(rows.size());
  if (!rows.empty()) {
    Eigen::VectorXd d(static_cast<Eigen::Index>(rows.size())), s(d.size());
    for (std::size_t k = 0; k < rows.size(); ++k) {
      d[static_cast<Eigen::Index>(k)] = ps.distance_mm[rows[k]];
      s[static_cast<Eigen::Index>(k)] = ps.signed_distance_mm[rows[k]];
    }
    e["scan_to_surface_mm"] = stats_json(make_stats(d, &s, nullptr, so));
  }
  metrics::IndexSelection selection;
  selection.restrict_to.emplace();
  for (std::size_t f = 0; f < face_mask.size(); ++f)
    if (face_mask[f]) selection.restrict_to->push_back(static_cast<std::int64_t>(f));
  const metrics::SampleSubset subset = metrics::sample_subset(sc.samples, selection, what);
  e["faces"] = subset.n_faces;
  e["faces_area_mm2"] = subset.area_mm2;
  if (subset.n_selected > 0 && subset.area_mm2 > 0) {
    const Eigen::VectorXd d = metrics::selected_values(subset, sc.sample_distance_mm);
    const Eigen::VectorXd w = metrics::selected_values(subset, subset.weight_mm2);
    e["surface_to_scan_mm"] = stats_json(make_stats(d, nullptr, &w, so));
    ojson cov = ojson::array();
    for (const double r : m_.metrics.coverage_radii_mm) {
      double covered = 0, total = 0;
      for (Eigen::Index k = 0; k < d.size(); ++k) {
        total += w[k];
        if (d[k] <= r) covered += w[k];
      }
      cov.push_back({{"radius_mm", r}, {"share", covered / total}});
    }
    e["coverage"] = cov;
  }
  return e;
}

// The labels on one level: transferred (one placement for every level: the Poisson mesh's),
// then per region the statistics of masked_metrics, and the headline statistics with the damaged
// regions left out.
void Runner::level_regions(std::size_t li, const TriMesh& mesh, const metrics::PointToSurfaceResult& ps,
                           const metrics::SurfaceToScanResult& sc, const StatsOptions& so, ojson& j) {
  const Level& L = levels_[li];
  morpho::LabelTransferOptions to;
  to.name = "'" + L.file + "'";
  if (li == 0) {
    to.placement =
        m_.labels_placement == "sample_frame" ? morpho::Placement::SampleFrame : morpho::Placement::TargetPose;
  } else {
    to.world_from_bone = level_labels_[0].world_from_bone;
  }
  // A failed transfer names the labels file as the stage's file and the level in the message.
  morpho::MeshLabels ml;
  try {
    ml = morpho::transfer_labels(*labels_, mesh, to);
  } catch (const Error& e) {
    throw StageFailure{stage_, m_.labels->path, "transfer onto " + L.file + ": " + e.what()};
  }
  stage_file_ = L.file;
  for (const Diagnostic& d : ml.diagnostics)
    diagnostics_.push_back({{"code", d.code}, {"message", m_.labels->path + " on " + L.file + ": " + d.message}});
  const std::size_t n_f = static_cast<std::size_t>(mesh.n_faces());
  std::vector<bool> damaged(n_f, false);
  ojson damaged_names = ojson::array();
  ojson regions = ojson::array();
  for (std::size_t k = 0; k < ml.regions.size(); ++k) {
    const morpho::MeshRegion& r = ml.regions[k];
    metrics::IndexSelection selection;
    selection.restrict_to = r.faces;
    const std::vector<bool> mask = metrics::selection_mask(
        selection, mesh.n_faces(), m_.labels->path + ": region '" + r.name + "' on " + L.file);
    if (r.damaged) {
      damaged_names.push_back(r.name);
      for (std::size_t f = 0; f < n_f; ++f) damaged[f] = damaged[f] || mask[f];
    }
    ojson e;
    e["name"] = r.name;
    const morpho::Label* label = labels_->find(r.name);
    if (label && !label->parent.empty()) e["parent"] = label->parent;
    e["damaged"] = r.damaged;
    e["area_mm2"] = r.area_mm2;
    if (li > 0 && k < level_labels_[0].regions.size() && level_labels_[0].regions[k].area_mm2 > 0)
      e["area_change"] = r.area_mm2 / level_labels_[0].regions[k].area_mm2 - 1;
    else if (li == 0)
      e["area_change"] = 0.0;
    const ojson m = masked_metrics(mask, ps, sc, so, "region '" + r.name + "'");
    for (const auto& [key, value] : m.items()) e[key] = value;
    regions.push_back(e);
  }
  j["regions"] = regions;
  std::vector<bool> kept(n_f);
  for (std::size_t f = 0; f < n_f; ++f) kept[f] = !damaged[f];
  ojson x;
  x["damaged_regions"] = damaged_names;
  const ojson m = masked_metrics(kept, ps, sc, so, "surface without the damaged regions");
  for (const auto& [key, value] : m.items()) x[key] = value;
  j["excluding_damaged"] = x;
  level_labels_.push_back(std::move(ml));
}

// Landmarks (moved distance) and lines (length, connected) of the labels on every level.
ojson Runner::labels_morphometrics() const {
  ojson j;
  j["file"] = m_.labels->path;
  j["schema"] = morpho::kLabelsSchema;
  j["placement"] = m_.labels_placement;
  if (!level_labels_.empty()) {
    const Eigen::Matrix4d T = level_labels_[0].world_from_bone.matrix();
    ojson rows = ojson::array();
    for (int r = 0; r < 4; ++r) rows.push_back({T(r, 0), T(r, 1), T(r, 2), T(r, 3)});
    j["world_from_bone"] = rows;
  }
  ojson levels = ojson::array();
  for (std::size_t li = 0; li < level_labels_.size(); ++li) {
    const morpho::MeshLabels& ml = level_labels_[li];
    ojson marks = ojson::array(), lines = ojson::array();
    for (const morpho::MeshLandmark& l : ml.landmarks) {
      ojson e = {{"name", l.name}, {"position_mm", vec3(l.position_mm)}, {"face", l.face}};
      put(e, "moved_mm", l.moved_mm);
      marks.push_back(e);
    }
    for (const morpho::MeshLine& l : ml.lines) {
      ojson e = {{"name", l.name}, {"points", l.points_mm.rows()}, {"connected", l.connected}};
      put(e, "length_mm", l.length_mm);
      lines.push_back(e);
    }
    levels.push_back({{"level", levels_[li].name}, {"landmarks", marks}, {"lines", lines}});
  }
  j["levels"] = levels;
  return j;
}

void Runner::morphometrics() {
  stage_ = "morphometrics";
  progress("morphometrics", 0.95);
  const auto phase = Clock::now();
  ojson j;
  ojson marks = ojson::array();
  if (!landmark_lists_.empty()) {
    for (const morpho::Landmark& l : landmark_lists_[0].landmarks) {
      if (!l.position_mm) continue;
      marks.push_back(
          {{"name", l.name}, {"position_mm", vec3(*l.position_mm)}, {"source", m_.landmarks[0].path}});
    }
  }
  j["landmarks"] = marks;
  // The finest closed level (the Poisson mesh unless it is open).
  const Level* finest = nullptr;
  for (const Level& L : levels_) {
    if (L.closed) {
      finest = &L;
      break;
    }
  }
  if (!finest)
    throw StageFailure{"morphometrics", levels_[0].file, "no level is a closed surface: no volume pose"};
  stage_file_ = finest->file;
  morpho::LongBoneOptions lo;
  lo.pose.method = morpho::PoseOptions::Method::Volume;
  lo.pose.name = "'" + finest->file + "'";
  lo.section_level = m_.metrics.section_level;
  const morpho::LongBoneResult lb = morpho::measure_long_bone(*finest->mesh, lo);
  ojson axes = ojson::array();
  for (int r = 0; r < 3; ++r) axes.push_back(vec3(lb.pose.axes.row(r).transpose()));
  const metrics::MassProperties& mp = *finest->mass;
  j["pose"] = {{"method", "volume moments"},
               {"level", finest->name},
               {"origin_mm", vec3(lb.pose.centroid_mm)},
               {"axes", axes},
               {"variances_mm2", vec3(lb.pose.variances_mm2)}};
  if (mp.volume) j["pose"]["principal_moments"] = vec3(mp.volume->principal_moments_mm5);
  ojson ms = ojson::array();
  std::vector<std::pair<std::string, double>> digital;
  std::vector<std::pair<std::string, std::string>> digital_ids;  // catalog id -> name
  const auto add = [&](const std::string& name, double v, const std::string& method,
                       const std::string& id = "") {
    if (!std::isfinite(v)) return;
    ojson e = {{"name", name}, {"value", v}, {"unit", "mm"}, {"method", method}};
    if (!id.empty()) e["id"] = id;
    ms.push_back(e);
    digital.emplace_back(name, v);
  };
  // For the bones the catalog knows, its "Maximum length" and "Midshaft circumference" are the
  // ones reported (with their definitions and ids): each measurement is listed once.
  const std::optional<morpho::Bone> catalog_bone = morpho::parse_bone(m_.bone.name);
  if (!catalog_bone)
    add("maximum length", lb.length.maximum_length_mm,
        "osteometric board (max over a 10 degree tilt), " + finest->file);
  char level[32];
  std::snprintf(level, sizeof level, "%g%%", 100 * m_.metrics.section_level);
  if (lb.midshaft.outer >= 0) {
    const std::string at = "plane section at " + std::string(level) + " of the axial length, ";
    if (!catalog_bone)
      add("midshaft circumference", lb.midshaft.hull_perimeter_mm, at + "convex hull perimeter (a tape)");
    add("midshaft contour perimeter", lb.midshaft.perimeter_mm, at + "contour length");
    add("midshaft maximum diameter", lb.midshaft.max_diameter_mm, at + "largest caliper width");
    add("midshaft minimum diameter", lb.midshaft.min_diameter_mm, at + "smallest caliper width");
  } else {
    diagnostics_.push_back({{"code", "sample.no_midshaft_section"},
                            {"message", finest->file + ": the midshaft plane cuts no closed loop"}});
  }
  // The named catalog of long-bone measurements, for the bones it knows.
  if (const std::optional<morpho::Bone> bone = catalog_bone) {
    morpho::CatalogOptions co;
    co.bone = *bone;
    co.side = m_.bone.side == "L" ? morpho::Side::Left : morpho::Side::Right;
    if (!landmark_lists_.empty()) co.landmarks = landmark_lists_[0];
    co.name = "'" + finest->file + "'";
    // The reference population: the subject's sex (both sexes when not recorded), the bone's side.
    std::optional<morpho::ReferencePopulation> population;
    if (m_.reference_population) {
      stage_file_ = m_.reference_population->path;
      population = morpho::ReferencePopulation::read_csv(m_.reference_population->open);
      stage_file_.clear();
    }
    const morpho::Sex sex = m_.subject.sex == "F"   ? morpho::Sex::Female
                            : m_.subject.sex == "M" ? morpho::Sex::Male
                                                    : morpho::Sex::Unknown;
    for (const morpho::CatalogMeasurement& c : morpho::measure_catalog(*finest->mesh, co)) {
      if (c.value_mm) {
        ojson e = {
            {"name", c.name}, {"value", *c.value_mm}, {"unit", c.unit}, {"method", c.method}, {"id", c.id}};
        if (!c.goldman_column.empty()) e["goldman_column"] = c.goldman_column;
        e["definition"] = c.definition;
        // goldman_column is side-qualified ("LTML"); the population is asked for the base ("TML").
        const std::string base = c.goldman_column.size() > 1 ? c.goldman_column.substr(1) : "";
        if (population && !base.empty() && population->has_column(base)) {
          if (const auto cmp = population->compare(base, sex, co.side, *c.value_mm)) {
            e["reference"] = {{"population", fs::path(m_.reference_population->path).filename().string()},
                              {"column", c.goldman_column},
                              {"sex", sex == morpho::Sex::Unknown ? "both" : morpho::to_string(sex)},
                              {"n", cmp->stats.n},
                              {"mean_mm", cmp->stats.mean_mm},
                              {"sd_mm", cmp->stats.sd_mm},
                              {"z", cmp->z},
                              {"percentile", cmp->percentile},
                              {"implausible", cmp->implausible}};
            if (cmp->implausible) {
              char text[160];
              std::snprintf(text, sizeof text, ": %.2f mm is z = %+.2f against %lld %s values of ", *c.value_mm,
                            cmp->z, static_cast<long long>(cmp->stats.n), c.goldman_column.c_str());
              diagnostics_.push_back({{"code", "sample.measurement_implausible"},
                                      {"message", c.id + text + m_.reference_population->path +
                                                      " (|z| > 3: a wrong unit, a broken landmark, or a rare bone)"}});
            }
          }
        }
        ms.push_back(e);
        digital.emplace_back(c.name, *c.value_mm);
        digital_ids.emplace_back(c.id, c.name);
      } else {
        diagnostics_.push_back({{"code", "sample.catalog_undefined"}, {"message", c.id + ": " + c.reason}});
      }
    }
  }
  j["measurements"] = ms;
  if (labels_) j["labels"] = labels_morphometrics();

  if (m_.caliper) {
    stage_file_ = m_.caliper->path;
    // measurement,value (mm), or the long format of osteon morpho agree (rows of this sample by
    // a method other than "digital").
    const std::string text = read_file(m_.caliper->open);
    std::istringstream lines(text);
    std::string header;
    std::getline(lines, header);
    std::vector<std::string> cols;
    split_csv_line(trim_csv_blank(header), cols);
    for (std::string& c : cols) c = std::string(trim_csv_blank(c));
    std::vector<std::pair<std::string, double>> caliper;
    std::int64_t line_no = 1;
    if (cols.size() == 2 && cols[0] == "measurement" && cols[1] == "value") {
      for (std::string line; std::getline(lines, line);) {
        ++line_no;
        if (trim_csv_blank(line).empty()) continue;
        std::vector<std::string> f;
        if (!split_csv_line(line, f) || f.size() != 2)
          throw FileError::at_line(m_.caliper->path, line_no, "expected measurement,value");
        char* end = nullptr;
        const std::string v(trim_csv_blank(f[1]));
        const double x = std::strtod(v.c_str(), &end);
        if (v.empty() || *end != 0 || !std::isfinite(x))
          throw FileError::at_line(m_.caliper->path, line_no, "value '" + v + "' is not a number");
        caliper.emplace_back(std::string(trim_csv_blank(f[0])), x);
      }
    } else {
      const agreement::AgreementTable t = agreement::parse_agreement_csv(text, m_.caliper->path);
      for (const agreement::Observation& o : t.rows)
        if (o.method != "digital" && (o.sample == m_.id || o.sample.empty()))
          caliper.emplace_back(o.measurement, o.value);
    }
    ojson pairs = ojson::array();
    std::vector<double> a, b;
    for (const auto& [name, value] : caliper) {
      // A caliper name matches a digital one ignoring case ("maximum length" is the catalog's
      // "Maximum length"), or a catalog id ("tibia.maximum_length") or its last part
      // ("maximum_length", underscores for spaces).
      const auto lower = [](std::string t) {
        for (char& c : t) c = c == '_' ? ' ' : static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
        return t;
      };
      std::string wanted = lower(name);
      for (const auto& [id, catalog_name] : digital_ids) {
        const std::string tail = id.substr(id.find('.') + 1);
        if (name == id || lower(tail) == wanted) wanted = lower(catalog_name);
      }
      const auto it = std::find_if(digital.begin(), digital.end(),
                                   [&](const auto& d) { return lower(d.first) == wanted; });
      if (it == digital.end()) {
        diagnostics_.push_back({{"code", "sample.caliper_unmatched"},
                                {"message", m_.caliper->path + ": caliper measurement '" + name +
                                                "' has no digital counterpart"}});
        continue;
      }
      pairs.push_back({{"measurement", name}, {"digital", it->second}, {"caliper", value}});
      a.push_back(value);
      b.push_back(it->second);
    }
    ojson ag;
    ag["pairs"] = pairs;
    if (a.size() >= 2) {
      const Eigen::VectorXd ca =
          Eigen::Map<const Eigen::VectorXd>(a.data(), static_cast<Eigen::Index>(a.size()));
      const Eigen::VectorXd cb =
          Eigen::Map<const Eigen::VectorXd>(b.data(), static_cast<Eigen::Index>(b.size()));
      const agreement::PairResult pr = agreement::compare_pair(ca, cb);  // differences digital - caliper
      ojson ba;
      ba["n"] = pr.n;
      put(ba, "bias", pr.bias.value);
      put(ba, "sd", pr.sd_difference);
      put(ba, "loa_low", pr.loa_lower.value);
      put(ba, "loa_high", pr.loa_upper.value);
      ba["unit"] = "mm";
      ba["difference"] = "digital - caliper";
      ag["bland_altman"] = ba;
      put(ag, "ccc", pr.ccc.value);
      put(ag, "pearson_r", pr.pearson_r.value);
      put(ag, "tem", pr.tem);
      put(ag, "rtem_percent", pr.rtem_percent);
      for (const Diagnostic& d : pr.diagnostics)
        diagnostics_.push_back({{"code", d.code}, {"message", d.message}});
    }
    j["agreement"] = ag;
  }
  morpho_ = j;
  timings_["morphometrics"] = seconds_since(phase);
  stage_file_.clear();
}

void Runner::checks() {
  ojson list = ojson::array();
  const auto check = [&](const std::string& name, const ojson& value, double limit, const std::string& unit,
                         bool upper) {
    if (!value.is_number()) return;
    const double v = value.get<double>();
    list.push_back({{"name", name},
                    {"value", v},
                    {"limit", limit},
                    {"unit", unit},
                    {"pass", upper ? v <= limit : v >= limit}});
  };
  const Tolerances& t = m_.tolerances;
  const ojson& finest = levels_json_[0];
  if (t.mean_error_mm)
    check("mean scan-to-surface error, finest level", get_or_null(finest, {"scan_to_surface_mm", "mean"}),
          *t.mean_error_mm, "mm", true);
  if (t.p95_error_mm)
    check("P95 scan-to-surface error, finest level", get_or_null(finest, {"scan_to_surface_mm", "p95"}),
          *t.p95_error_mm, "mm", true);
  if (t.max_unsupported_share)
    check("unsupported surface share (Poisson)", result_.poisson->unsupported_area_share,
          *t.max_unsupported_share, "share", true);
  if (t.max_lod_deviation_p95_mm) {
    for (std::size_t i = 1; i < levels_json_.size(); ++i)
      check("P95 deviation from full resolution, " + levels_json_[i]["name"].get<std::string>(),
            get_or_null(levels_json_[i], {"deviation_from_full_mm", "p95"}), *t.max_lod_deviation_p95_mm,
            "mm", true);
  }
  if (t.min_coverage && !finest["coverage"].empty())
    check("coverage within " + g17(finest["coverage"][0]["radius_mm"].get<double>()) + " mm, finest level",
          finest["coverage"][0]["share"], *t.min_coverage, "share", false);
  checks_ = list;
}

void Runner::write_tables() {
  // Every row of every table belongs to this sample: the sample and its subject close each row,
  // so that the tables of many runs, concatenated, can be grouped by subject (empty = not recorded).
  const std::vector<ojson> who = {m_.id, m_.subject.id ? ojson(*m_.subject.id) : ojson(nullptr),
                                  m_.subject.age_at_death ? ojson(*m_.subject.age_at_death) : ojson(nullptr),
                                  m_.subject.sex ? ojson(*m_.subject.sex) : ojson(nullptr),
                                  m_.subject.origin ? ojson(*m_.subject.origin) : ojson(nullptr)};
  const auto header_row = [](std::vector<ojson> cells) {
    for (const char* c : {"sample_id", "subject_id", "age_at_death", "sex", "origin"}) cells.emplace_back(c);
    return csv_row(cells);
  };
  const auto sample_row = [&who](std::vector<ojson> cells) {
    cells.insert(cells.end(), who.begin(), who.end());
    return csv_row(cells);
  };
  // levels.csv
  std::string s = header_row({"name",
                              "file",
                              "file_bytes",
                              "target_edge_mm",
                              "distance_error_mm",
                              "vertices",
                              "triangles",
                              "closed",
                              "manifold",
                              "edge_mean_mm",
                              "edge_min_mm",
                              "edge_max_mm",
                              "min_angle_deg",
                              "slivers",
                              "area_mm2",
                              "volume_mm3",
                              "area_change",
                              "volume_change",
                              "deviation_mean_mm",
                              "deviation_p95_mm",
                              "deviation_max_mm",
                              "scan_to_surface_mean_mm",
                              "scan_to_surface_rms_mm",
                              "scan_to_surface_p95_mm",
                              "scan_to_surface_max_mm",
                              "scan_to_surface_mean_signed_mm",
                              "surface_to_scan_mean_mm",
                              "surface_to_scan_p95_mm",
                              "coverage_radius_mm",
                              "coverage_share"});
  for (const ojson& l : levels_json_) {
    const auto g = [&](std::vector<std::string> p) { return get_or_null(l, p); };
    s += sample_row({l["name"],
                     l["file"],
                     l["file_bytes"],
                     g({"target_edge_mm"}),
                     g({"distance_error_mm"}),
                     l["vertices"],
                     l["triangles"],
                     l["closed"],
                     l["manifold"],
                     g({"edge_length_mm", "mean"}),
                     g({"edge_length_mm", "min"}),
                     g({"edge_length_mm", "max"}),
                     g({"min_angle_deg"}),
                     l["slivers"],
                     g({"area_mm2"}),
                     g({"volume_mm3"}),
                     g({"area_change"}),
                     g({"volume_change"}),
                     g({"deviation_from_full_mm", "mean"}),
                     g({"deviation_from_full_mm", "p95"}),
                     g({"deviation_from_full_mm", "max"}),
                     g({"scan_to_surface_mm", "mean"}),
                     g({"scan_to_surface_mm", "rms"}),
                     g({"scan_to_surface_mm", "p95"}),
                     g({"scan_to_surface_mm", "max"}),
                     g({"scan_to_surface_mm", "mean_signed"}),
                     g({"surface_to_scan_mm", "mean"}),
                     g({"surface_to_scan_mm", "p95"}),
                     l["coverage"].empty() ? ojson(nullptr) : l["coverage"][0]["radius_mm"],
                     l["coverage"].empty() ? ojson(nullptr) : l["coverage"][0]["share"]});
  }
  write_text("levels_csv", "levels.csv", s);
  if (labels_) {
    // regions.csv: one row per level and region, then per level the surface without the damaged
    // regions (region "(excluding damaged)") and the whole surface ("(all)").
    s = header_row({"level", "region", "parent", "damaged", "area_mm2", "area_change", "faces",
                    "faces_area_mm2", "scan_points", "scan_to_surface_mean_mm", "scan_to_surface_rms_mm",
                    "scan_to_surface_p95_mm", "scan_to_surface_max_mm", "scan_to_surface_mean_signed_mm",
                    "surface_to_scan_mean_mm", "surface_to_scan_p95_mm", "surface_to_scan_max_mm",
                    "coverage_radius_mm", "coverage_share"});
    const auto row = [&](const ojson& level, const ojson& name, const ojson& r, const ojson& area, const ojson& faces,
                         const ojson& faces_area, const ojson& points, const ojson& s2s, const ojson& sts,
                         const ojson& cov) {
      const auto g = [&](const ojson& stats, const char* key) { return get_or_null(stats, {key}); };
      return sample_row({level["name"], name, get_or_null(r, {"parent"}), get_or_null(r, {"damaged"}), area,
                         get_or_null(r, {"area_change"}), faces, faces_area, points, g(s2s, "mean"),
                         g(s2s, "rms"), g(s2s, "p95"), g(s2s, "max"), g(s2s, "mean_signed"), g(sts, "mean"),
                         g(sts, "p95"), g(sts, "max"),
                         cov.is_array() && !cov.empty() ? cov[0]["radius_mm"] : ojson(nullptr),
                         cov.is_array() && !cov.empty() ? cov[0]["share"] : ojson(nullptr)});
    };
    for (const ojson& l : levels_json_) {
      if (!l.contains("regions")) continue;
      for (const ojson& r : l["regions"])
        s += row(l, r["name"], r, r["area_mm2"], r["faces"], r["faces_area_mm2"], r["scan_points"],
                 get_or_null(r, {"scan_to_surface_mm"}), get_or_null(r, {"surface_to_scan_mm"}),
                 get_or_null(r, {"coverage"}));
      const ojson& x = l["excluding_damaged"];
      s += row(l, "(excluding damaged)", ojson::object(), nullptr, x["faces"], x["faces_area_mm2"], x["scan_points"],
               get_or_null(x, {"scan_to_surface_mm"}), get_or_null(x, {"surface_to_scan_mm"}),
               get_or_null(x, {"coverage"}));
      // Every scan point: those kept by the cut-off and those beyond it.
      const ojson& all = l["scan_to_surface_mm"];
      const std::int64_t points = all["count"].get<std::int64_t>() + all.value("cut_off_count", std::int64_t{0});
      s += row(l, "(all)", ojson::object(), l["area_mm2"], l["triangles"], l["area_mm2"], points, all,
               l["surface_to_scan_mm"], l["coverage"]);
    }
    write_text("regions_csv", "regions.csv", s);
  }
  // cleaning.csv
  s = header_row({"pass", "file", "points_in", "points_kept", "crop", "slab", "plasticine", "other"});
  for (const ojson& c : report_["cleaning"])
    s += sample_row({c["pass"], c["file"], c["points_in"], c["points_kept"], c["removed"]["crop"],
                     c["removed"]["slab"], c["removed"]["plasticine"], c["removed"]["other"]});
  write_text("cleaning_csv", "cleaning.csv", s);
  // alignment.csv
  s = header_row({"pass", "file", "method", "rms_mm", "overlap", "landmark_rms_mm", "iterations", "converged",
                  "rotation_deg", "tx_mm", "ty_mm", "tz_mm"});
  for (const ojson& a : report_["alignment"]) {
    s += sample_row({a["pass"], a["file"], a["method"], get_or_null(a, {"rms_mm"}),
                     get_or_null(a, {"overlap"}), get_or_null(a, {"landmark_rms_mm"}),
                     get_or_null(a, {"iterations"}), a["converged"], a["rotation_deg"], a["transform"][0][3],
                     a["transform"][1][3], a["transform"][2][3]});
  }
  write_text("alignment_csv", "alignment.csv", s);
  // measurements.csv
  s = header_row({"name", "value", "unit", "method", "id"});
  for (const ojson& e : morpho_["measurements"])
    s += sample_row({e["name"], e["value"], e["unit"], e["method"], get_or_null(e, {"id"})});
  write_text("measurements_csv", "measurements.csv", s);
  if (morpho_.contains("agreement")) {
    s = header_row({"measurement", "digital", "caliper", "difference"});
    for (const ojson& p : morpho_["agreement"]["pairs"])
      s += sample_row({p["measurement"], p["digital"], p["caliper"],
                       p["digital"].get<double>() - p["caliper"].get<double>()});
    write_text("agreement_csv", "agreement.csv", s);
  }
}

void Runner::write_reports(bool ok) {
  (void)ok;
  std::error_code ec;
  ojson prov;
  prov["schema"] = "osteon.provenance/1";
  prov["osteon"] = {{"version", o_.osteon_version}};
  ojson libs = ojson::object();
  for (const auto& [k, v] : o_.library_versions) libs[k] = v;
  prov["libraries"] = libs;
  prov["command_line"] = o_.command_line;
  prov["command"] = o_.command;
  prov["working_directory"] = fs::current_path(ec).string();
  prov["inputs"] = inputs_;
  prov["parameters"] = ojson::parse(recon::parameters_json(m_.parameters));
  prov["seed"] = m_.parameters.pipeline.seed;
  prov["threads"] = m_.parameters.pipeline.threads;
  prov["status"] = report_["status"];
  prov["failed_stage"] = report_.contains("failed_stage") ? report_["failed_stage"] : ojson(nullptr);
  prov["failure"] = report_.contains("error") ? report_["error"] : ojson(nullptr);
  prov["stages"] = stages_;
  if (reuse_) prov["reused_reconstruction"] = true;
  prov["timings_s"] = timings_;
  // report.json is listed with the outputs of provenance.json, not the other way round.
  write_text("report", "report.json", report_.dump(2) + "\n");
  summary_.report_json_path = out("report.json");
  prov["outputs"] = outputs_;
  write_file_atomically(out("provenance.json"), prov.dump(2) + "\n");
  if (std::find(summary_.outputs.begin(), summary_.outputs.end(), "provenance.json") ==
      summary_.outputs.end())
    summary_.outputs.push_back("provenance.json");
}

RunSummary Runner::run() {
  if (o_.out_dir.empty()) throw InvalidInput("run_sample: out_dir is empty");
  build_options();
  std::error_code ec;
  fs::create_directories(dir_, ec);
  if (!fs::is_directory(dir_)) throw FileError(o_.out_dir, "", "cannot create the output folder");
  // Never into the folder of an input (the outputs' fixed names could replace it).
  std::vector<std::string> inputs = {m_.path};
  for (const ManifestFile& f : m_.scans) inputs.push_back(f.open);
  for (const ManifestFile& f : m_.landmarks) inputs.push_back(f.open);
  if (m_.caliper) inputs.push_back(m_.caliper->open);
  if (m_.reference_population) inputs.push_back(m_.reference_population->open);
  if (m_.labels) inputs.push_back(m_.labels->open);
  for (const std::string& in : inputs) {
    fs::path folder = fs::path(in).parent_path();
    if (folder.empty()) folder = ".";
    if (fs::equivalent(folder, dir_, ec)) {
      throw InvalidInput("--out '" + o_.out_dir + "' is the folder of the input '" + in +
                         "'; choose another folder");
    }
  }
  // The labels are read before anything runs: a broken file is an error of the input (FileError
  // naming it and the JSON pointer), not of a stage an hour later.
  if (m_.labels) labels_ = morpho::read_labels(m_.labels->open);
  reuse_ = find_reusable();
  // Stale outputs of an earlier run go first, so that none can pass for this run's (a reused
  // reconstruction stays).
  for (const fs::directory_entry& e : fs::directory_iterator(dir_, ec)) {
    const std::string name = e.path().filename().string();
    if (reuse_ && (name == "cloud.ply" || name == "poisson.ply" || name.rfind("lod_", 0) == 0)) continue;
    const bool lod = name.rfind("lod_", 0) == 0 && name.size() > 8 && name.substr(name.size() - 4) == ".ply";
    static const std::vector<std::string> ours = {
        "cloud.ply",  "poisson.ply",   "error_map.ply", "report.json",      "report.html",  "provenance.json",
        "levels.csv", "alignment.csv", "cleaning.csv",  "measurements.csv", "agreement.csv", "regions.csv"};
    if (lod || std::find(ours.begin(), ours.end(), name) != ours.end()) fs::remove(e.path(), ec);
  }

  report_["schema"] = kReportSchema;
  report_["osteon_version"] = o_.osteon_version;
  report_["status"] = "ok";
  ojson sample;
  sample["id"] = m_.id;
  sample["manifest"] = m_.path;
  sample["manifest_sha256"] = m_.sha256;
  ojson subject = ojson::object();
  if (m_.subject.id) subject["id"] = *m_.subject.id;
  if (m_.subject.age_at_death) subject["age_at_death"] = *m_.subject.age_at_death;
  if (m_.subject.sex) subject["sex"] = *m_.subject.sex;
  if (m_.subject.origin) subject["origin"] = *m_.subject.origin;
  sample["subject"] = subject;
  sample["bone"] = {{"name", m_.bone.name}, {"side", m_.bone.side}};
  report_["sample"] = sample;

  std::optional<StageFailure> failure;
  try {
    load_inputs();
    if (reuse_) load_reconstruction();
    else run_pipeline();
    level_metrics();
    morphometrics();
  } catch (const StageFailure& f) {
    failure = f;
  } catch (const Error& e) {
    failure = StageFailure{stage_, stage_file_, e.what()};
  }
  if (!levels_json_.empty()) {
    report_["finest_level"] = levels_json_[0]["name"];
    report_["levels"] = levels_json_;
  }
  if (!error_map_.is_null()) report_["error_map"] = error_map_;
  if (!morpho_.is_null()) report_["morphometrics"] = morpho_;
  if (!failure && !levels_json_.empty()) {
    checks();
    report_["checks"] = checks_;
  }
  timings_["total"] = seconds_since(start_);
  ojson inputs_list = ojson::array();
  for (const char* role : {"scans", "landmarks", "caliper", "reference_population", "labels"})
    if (inputs_.contains(role))
      for (const ojson& in : inputs_[role])
        inputs_list.push_back({{"path", in["path"]}, {"sha256", in["sha256"]}, {"bytes", in["bytes"]}});
  ojson versions;
  versions["osteon"] = o_.osteon_version;
  for (const auto& [k, v] : o_.library_versions) versions[k] = v;
  ojson timings;
  const auto sum_prefix = [&](const std::string& prefix) {
    double t = 0;
    for (const auto& [k, v] : timings_.items())
      if (k.rfind(prefix, 0) == 0) t += v.get<double>();
    return t;
  };
  timings["clean"] = sum_prefix("clean");
  timings["align"] = sum_prefix("align");
  timings["outliers"] = sum_prefix("merge") + sum_prefix("filter");
  timings["poisson"] = sum_prefix("poisson");
  timings["remesh"] = sum_prefix("remesh");
  timings["metrics"] = sum_prefix("metrics");
  timings["morphometrics"] = sum_prefix("morphometrics");
  timings["total"] = timings_["total"];
  report_["provenance"] = {
      {"file", "provenance.json"}, {"command", o_.command},
      {"inputs", inputs_list},     {"versions", versions},
      {"timings_s", timings},      {"parameters", ojson::parse(recon::parameters_json(m_.parameters))}};
  if (reuse_) report_["provenance"]["reused_reconstruction"] = true;
  ojson diag = diagnostics_;
  report_["diagnostics"] = diag;
  for (const ojson& d : diag) summary_.warnings.push_back(d["message"].get<std::string>());

  if (failure) {
    std::string where = failure->file.empty() ? "" : " on '" + failure->file + "'";
    summary_.status = "failed";
    summary_.failed_stage = failure->stage;
    summary_.error =
        "sample " + m_.id + ": stage " + failure->stage + " failed" + where + ": " + failure->message;
    for (char& c : summary_.error)
      if (c == '\n') c = ' ';
    // status first: rebuild with the failure keys after it.
    ojson r;
    for (const auto& [k, v] : report_.items()) {
      if (k == "status") {
        r["status"] = "failed";
        r["failed_stage"] = failure->stage;
        r["error"] = summary_.error;
      } else {
        r[k] = v;
      }
    }
    report_ = r;
  } else {
    summary_.status = "ok";
    write_tables();
  }
  write_reports(!failure);
  if (o_.write_html) write_sample_page_html();
  summary_.seconds = seconds_since(start_);
  if (o_.progress) o_.progress("done", 1.0);
  return summary_;
}

}  // namespace

RunSummary run_sample(const Manifest& manifest, const RunOptions& options) {
  Runner r(manifest, options);
  return r.run();
}

}  // namespace osteon::sample
