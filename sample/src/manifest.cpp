// The sample manifest reader (manifest.h; keys in docs/sample.md).
#include "osteon/sample/manifest.h"

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "osteon/core/atomic_file.h"
#include "osteon/core/error.h"
#include "osteon/core/hash.h"
#include "osteon/recon/remesh.h"

namespace osteon::sample {
namespace {

namespace fs = std::filesystem;
using json = nlohmann::json;

// Reads one manifest, every error naming the file and the JSON pointer.
class Reader {
 public:
  explicit Reader(std::string path) : path_(std::move(path)) {
    const fs::path folder = fs::path(path_).parent_path();
    folder_ = folder.empty() ? fs::path(".") : folder;
  }

  [[noreturn]] void fail(const std::string& pointer, const std::string& problem) const {
    throw FileError(path_, pointer, problem);
  }

  // Only `allowed` keys in the object at `pointer`.
  void keys(const json& object, const std::string& pointer, const std::vector<std::string>& allowed) const {
    if (!object.is_object()) fail(pointer.empty() ? "/" : pointer, "must be an object");
    for (const auto& [key, value] : object.items()) {
      bool known = false;
      for (const std::string& a : allowed) known = known || a == key;
      if (!known) {
        std::string list;
        for (const std::string& a : allowed) list += (list.empty() ? "" : ", ") + a;
        fail(pointer + "/" + key, "unknown key (allowed here: " + list + ")");
      }
    }
  }

  std::string text(const json& v, const std::string& pointer) const {
    if (!v.is_string()) fail(pointer, "must be a string, got " + v.dump());
    if (v.get<std::string>().empty()) fail(pointer, "must not be empty");
    return v.get<std::string>();
  }

  double number(const json& v, const std::string& pointer) const {
    if (!v.is_number() || !std::isfinite(v.get<double>()))
      fail(pointer, "must be a finite number, got " + v.dump());
    return v.get<double>();
  }

  double positive(const json& v, const std::string& pointer) const {
    const double x = number(v, pointer);
    if (!(x > 0)) fail(pointer, "must be > 0, got " + v.dump());
    return x;
  }

  double share(const json& v, const std::string& pointer) const {
    const double x = number(v, pointer);
    if (!(x >= 0 && x <= 1)) fail(pointer, "must be a share in [0, 1], got " + v.dump());
    return x;
  }

  // A file path relative to the manifest's folder; it must exist.
  ManifestFile file(const json& v, const std::string& pointer) const {
    ManifestFile f;
    f.path = text(v, pointer);
    const fs::path p(f.path);
    f.open = (p.is_absolute() ? p : folder_ / p).lexically_normal().string();
    std::error_code ec;
    if (!fs::is_regular_file(f.open, ec)) {
      throw FileError(f.open, "",
                      "does not exist or is not a file (listed at " + pointer + " of '" + path_ + "')");
    }
    return f;
  }

  std::vector<ManifestFile> files(const json& v, const std::string& pointer) const {
    if (!v.is_array()) fail(pointer, "must be an array of file paths");
    std::vector<ManifestFile> out;
    for (std::size_t i = 0; i < v.size(); ++i) out.push_back(file(v[i], pointer + "/" + std::to_string(i)));
    return out;
  }

  std::vector<double> positives(const json& v, const std::string& pointer) const {
    if (!v.is_array() || v.empty()) fail(pointer, "must be a non-empty array of numbers > 0");
    std::vector<double> out;
    for (std::size_t i = 0; i < v.size(); ++i)
      out.push_back(positive(v[i], pointer + "/" + std::to_string(i)));
    return out;
  }

  Eigen::Isometry3d pose(const json& v, const std::string& pointer) const {
    const std::string shape =
        "must be a 4x4 row-major rigid transform [[r00, r01, r02, t0], ..., [0, 0, 0, 1]] (mm)";
    if (!v.is_array() || v.size() != 4) fail(pointer, shape);
    Eigen::Matrix4d m;
    for (int r = 0; r < 4; ++r) {
      const json& row = v[static_cast<std::size_t>(r)];
      if (!row.is_array() || row.size() != 4) fail(pointer + "/" + std::to_string(r), shape);
      for (int c = 0; c < 4; ++c)
        m(r, c) = number(row[static_cast<std::size_t>(c)],
                         pointer + "/" + std::to_string(r) + "/" + std::to_string(c));
    }
    const Eigen::Matrix3d R = m.topLeftCorner<3, 3>();
    const double orth = (R.transpose() * R - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff();
    if (orth > 1e-6 || R.determinant() < 0 ||
        (m.row(3) - Eigen::RowVector4d(0, 0, 0, 1)).cwiseAbs().maxCoeff() > 1e-12) {
      fail(pointer,
           "is not a rigid motion (rotation part not orthonormal with det +1 to 1e-6, or last row not 0 0 0 "
           "1)");
    }
    Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
    T.linear() = R;
    T.translation() = m.topRightCorner<3, 1>();
    return T;
  }

  const std::string& path() const { return path_; }

 private:
  std::string path_;
  fs::path folder_;
};

}  // namespace

const std::vector<std::string>& manifest_keys() {
  static const std::vector<std::string> k = {
      "schema",        "comment", "id",         "subject",          "bone",       "scans",  "landmarks",
      "initial_poses", "caliper", "reference_population", "labels", "labels_placement", "parameters", "levels_of_detail",
      "tolerances", "metrics"};
  return k;
}

Manifest parse_manifest(std::string_view text, const std::string& path) {
  const Reader r(path);
  const json doc = json::parse(text, nullptr, false);
  if (doc.is_discarded()) r.fail("", "is not valid JSON");
  r.keys(doc, "", manifest_keys());
  Manifest m;
  m.path = path;
  m.sha256 = sha256_hex(text);
  if (!doc.contains("schema"))
    r.fail("/schema", "is missing (must be \"" + std::string(kManifestSchema) + "\")");
  if (doc["schema"] != std::string(kManifestSchema))
    r.fail("/schema", "must be \"" + std::string(kManifestSchema) + "\", got " + doc["schema"].dump());
  if (doc.contains("comment") && !doc["comment"].is_string()) r.fail("/comment", "must be a string");
  if (!doc.contains("id")) r.fail("/id", "is missing (the sample's identifier)");
  m.id = r.text(doc["id"], "/id");

  if (doc.contains("subject")) {
    const json& s = doc["subject"];
    r.keys(s, "/subject", {"id", "age_at_death", "sex", "origin"});
    if (s.contains("id")) m.subject.id = r.text(s["id"], "/subject/id");
    if (s.contains("age_at_death")) {
      const double age = r.number(s["age_at_death"], "/subject/age_at_death");
      if (!(age >= 0 && age <= 130))
        r.fail("/subject/age_at_death",
               "must be an age in years in [0, 130], got " + s["age_at_death"].dump());
      m.subject.age_at_death = age;
    }
    if (s.contains("sex")) {
      const std::string sex = r.text(s["sex"], "/subject/sex");
      if (sex != "F" && sex != "M" && sex != "U") r.fail("/subject/sex", "must be 'F', 'M' or 'U' (unknown)");
      m.subject.sex = sex;
    }
    if (s.contains("origin")) m.subject.origin = r.text(s["origin"], "/subject/origin");
  }

  if (!doc.contains("bone")) r.fail("/bone", "is missing ({\"name\": ..., \"side\": \"L\" or \"R\"})");
  r.keys(doc["bone"], "/bone", {"name", "side"});
  if (!doc["bone"].contains("name")) r.fail("/bone/name", "is missing");
  m.bone.name = r.text(doc["bone"]["name"], "/bone/name");
  if (!doc["bone"].contains("side")) r.fail("/bone/side", "is missing (must be 'L' or 'R')");
  if (!doc["bone"]["side"].is_string() || (doc["bone"]["side"] != "L" && doc["bone"]["side"] != "R"))
    r.fail("/bone/side", "must be 'L' or 'R'");
  m.bone.side = doc["bone"]["side"].get<std::string>();

  if (!doc.contains("scans")) r.fail("/scans", "is missing (the scan pass files)");
  m.scans = r.files(doc["scans"], "/scans");
  if (m.scans.empty()) r.fail("/scans", "must list at least one scan pass");
  if (doc.contains("landmarks")) {
    m.landmarks = r.files(doc["landmarks"], "/landmarks");
    if (m.landmarks.size() != m.scans.size()) {
      r.fail("/landmarks", "must list one file per scan pass (" + std::to_string(m.scans.size()) + "), got " +
                               std::to_string(m.landmarks.size()));
    }
  }
  if (doc.contains("initial_poses")) {
    const json& p = doc["initial_poses"];
    if (!p.is_array())
      r.fail("/initial_poses", "must be an array of 4x4 transforms, one per pass after the first");
    for (std::size_t i = 0; i < p.size(); ++i)
      m.initial_poses.push_back(r.pose(p[i], "/initial_poses/" + std::to_string(i)));
    if (m.initial_poses.size() + 1 != m.scans.size()) {
      r.fail("/initial_poses", "must hold one transform per pass after the first (" +
                                   std::to_string(m.scans.size() - 1) + "), got " +
                                   std::to_string(m.initial_poses.size()));
    }
    if (!m.landmarks.empty())
      r.fail("/initial_poses", "cannot be given with /landmarks (one source of initial poses)");
  }
  if (doc.contains("caliper")) m.caliper = r.file(doc["caliper"], "/caliper");
  if (doc.contains("reference_population"))
    m.reference_population = r.file(doc["reference_population"], "/reference_population");
  if (doc.contains("labels")) m.labels = r.file(doc["labels"], "/labels");
  if (doc.contains("labels_placement")) {
    const std::string placement = r.text(doc["labels_placement"], "/labels_placement");
    if (placement != "target_pose" && placement != "sample_frame")
      r.fail("/labels_placement", "must be \"target_pose\" or \"sample_frame\", got " + doc["labels_placement"].dump());
    if (!m.labels) r.fail("/labels_placement", "is given without /labels");
    m.labels_placement = placement;
  }

  m.parameters = recon::default_parameter_settings();
  if (doc.contains("parameters")) {
    const json& p = doc["parameters"];
    if (p.is_object() && p.contains("remesh") && p["remesh"].is_object() && p["remesh"].contains("levels") &&
        doc.contains("levels_of_detail")) {
      r.fail("/parameters/remesh/levels",
             "cannot be given with /levels_of_detail (give the levels in one place)");
    }
    recon::apply_parameters_json(m.parameters, p.dump(), path, "/parameters");
  }
  if (doc.contains("levels_of_detail")) {
    const json& l = doc["levels_of_detail"];
    if (!l.is_array())
      r.fail("/levels_of_detail", "must be an array of \"EDGE_MM:DISTANCE_MM\" strings, e.g. [\"1:0.1\"]");
    m.parameters.pipeline.levels_of_detail.clear();
    for (std::size_t i = 0; i < l.size(); ++i) {
      const std::string pointer = "/levels_of_detail/" + std::to_string(i);
      const std::string spec = r.text(l[i], pointer);
      try {
        m.parameters.pipeline.levels_of_detail.push_back(recon::parse_level_of_detail(spec));
      } catch (const Error& e) {
        r.fail(pointer, e.what());
      }
      m.levels_of_detail.push_back(spec);
    }
  } else {
    for (const recon::LevelOfDetail& lod : m.parameters.pipeline.levels_of_detail) {
      char spec[64];
      std::snprintf(spec, sizeof spec, "%g:%g", lod.edge_length_mm, lod.distance_mm);
      m.levels_of_detail.push_back(spec);
    }
  }
  if (!m.parameters.pipeline.reconstruct)
    r.fail("/parameters/poisson/enabled", "must be true: osteon run reports on the surfaces");

  if (doc.contains("tolerances")) {
    const json& t = doc["tolerances"];
    r.keys(t, "/tolerances",
           {"mean_error_mm", "p95_error_mm", "max_unsupported_share", "max_lod_deviation_p95_mm",
            "min_coverage"});
    if (t.contains("mean_error_mm"))
      m.tolerances.mean_error_mm = r.positive(t["mean_error_mm"], "/tolerances/mean_error_mm");
    if (t.contains("p95_error_mm"))
      m.tolerances.p95_error_mm = r.positive(t["p95_error_mm"], "/tolerances/p95_error_mm");
    if (t.contains("max_unsupported_share"))
      m.tolerances.max_unsupported_share =
          r.share(t["max_unsupported_share"], "/tolerances/max_unsupported_share");
    if (t.contains("max_lod_deviation_p95_mm"))
      m.tolerances.max_lod_deviation_p95_mm =
          r.positive(t["max_lod_deviation_p95_mm"], "/tolerances/max_lod_deviation_p95_mm");
    if (t.contains("min_coverage"))
      m.tolerances.min_coverage = r.share(t["min_coverage"], "/tolerances/min_coverage");
  }
  if (doc.contains("metrics")) {
    const json& t = doc["metrics"];
    r.keys(t, "/metrics",
           {"coverage_radii_mm", "within_mm", "sample_spacing_mm", "cut_off_mm", "histogram_bins",
            "section_level"});
    if (t.contains("coverage_radii_mm"))
      m.metrics.coverage_radii_mm = r.positives(t["coverage_radii_mm"], "/metrics/coverage_radii_mm");
    if (t.contains("within_mm")) m.metrics.within_mm = r.positives(t["within_mm"], "/metrics/within_mm");
    if (t.contains("sample_spacing_mm"))
      m.metrics.sample_spacing_mm = r.positive(t["sample_spacing_mm"], "/metrics/sample_spacing_mm");
    if (t.contains("cut_off_mm")) m.metrics.cut_off_mm = r.positive(t["cut_off_mm"], "/metrics/cut_off_mm");
    if (t.contains("histogram_bins")) {
      const json& b = t["histogram_bins"];
      if (!b.is_number_integer() || b.get<std::int64_t>() < 2 || b.get<std::int64_t>() > 1000)
        r.fail("/metrics/histogram_bins", "must be an integer in [2, 1000], got " + b.dump());
      m.metrics.histogram_bins = b.get<int>();
    }
    if (t.contains("section_level")) {
      const double x = r.number(t["section_level"], "/metrics/section_level");
      if (!(x > 0 && x < 1))
        r.fail("/metrics/section_level", "must be in (0, 1), got " + t["section_level"].dump());
      m.metrics.section_level = x;
    }
  }
  return m;
}

Manifest read_manifest(const std::string& path) {
  return parse_manifest(read_file(path), path);
}

}  // namespace osteon::sample
