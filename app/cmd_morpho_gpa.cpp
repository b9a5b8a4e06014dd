// osteon morpho gpa FILE... [--json] [--out scores.csv]: generalized Procrustes analysis of the
// landmark configurations in FILEs (.mrk.json, .fcsv, .tps with any number of specimens, .csv)
// and the shape PCA of the aligned coordinates (docs/morpho.md, "Procrustes and shape PCA").
#include "cli.h"

#include "osteon/core/atomic_file.h"
#include "osteon/core/error.h"
#include "osteon/morpho/landmark_files.h"
#include "osteon/morpho/procrustes.h"

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include <algorithm>
#include <charconv>
#include <filesystem>
#include <iostream>
#include <map>
#include <memory>
#include <string>
#include <vector>

namespace osteon::cli {
namespace {

struct GpaCliOptions {
  std::vector<std::string> files;
  std::string out;
  bool json = false;
  bool tps_read_negative = false;
};

std::string shortest(double x) {
  char buffer[64];
  const auto r = std::to_chars(buffer, buffer + sizeof buffer, x);
  return std::string(buffer, r.ptr);
}

// A file's name without folder and landmark extension ("a/b/skull.mrk.json" -> "skull").
std::string stem(const std::string& path) {
  std::string name = std::filesystem::path(path).filename().string();
  for (const char* ext : {".mrk.json", ".fcsv", ".tps", ".csv"}) {
    const std::string e = ext;
    if (name.size() > e.size()) {
      std::string tail = name.substr(name.size() - e.size());
      std::transform(tail.begin(), tail.end(), tail.begin(), [](unsigned char c) { return std::tolower(c); });
      if (tail == e) return name.substr(0, name.size() - e.size());
    }
  }
  return name;
}

nlohmann::ordered_json rows_json(const Eigen::MatrixXd& X) {
  nlohmann::ordered_json rows = nlohmann::ordered_json::array();
  for (Eigen::Index r = 0; r < X.rows(); ++r) {
    nlohmann::ordered_json row = nlohmann::ordered_json::array();
    for (Eigen::Index c = 0; c < X.cols(); ++c) row.push_back(X(r, c));
    rows.push_back(std::move(row));
  }
  return rows;
}

nlohmann::ordered_json vector_values(const Eigen::VectorXd& v) {
  nlohmann::ordered_json a = nlohmann::ordered_json::array();
  for (Eigen::Index i = 0; i < v.size(); ++i) a.push_back(v[i]);
  return a;
}

void run_gpa(const GpaCliOptions& options) {
  if (!options.out.empty()) {
    for (const std::string& f : options.files) {
      if (same_file(f, options.out)) throw InvalidInput("--out '" + options.out + "' is one of the input files");
    }
  }
  struct Source {
    std::string file;
    std::string label;
    morpho::LandmarkList list;
  };
  std::vector<Source> sources;
  morpho::LandmarkReadOptions read;
  read.tps_negative_is_missing = !options.tps_read_negative;
  for (const std::string& path : options.files) {
    if (!morpho::landmark_format_from_path(path)) {
      throw InvalidInput("'" + path + "' has no landmark file extension (.mrk.json, .fcsv, .tps or .csv)");
    }
    morpho::LandmarkFile file = morpho::read_landmark_file(path, read);
    for (const Diagnostic& d : file.diagnostics) print_warning(path + ": " + d.message);
    for (std::size_t s = 0; s < file.specimens.size(); ++s) {
      std::string label = file.specimens[s].specimen_id;
      if (label.empty()) label = stem(path) + (file.specimens.size() > 1 ? "#" + std::to_string(s + 1) : "");
      sources.push_back({path, label, std::move(file.specimens[s])});
    }
  }
  // Labels name rows of the outputs: a label two files share gets its file in front.
  std::map<std::string, int> count;
  for (const Source& s : sources) ++count[s.label];
  for (Source& s : sources) {
    if (count[s.label] > 1) s.label = s.file + ":" + s.label;
  }
  if (sources.size() < 2) {
    throw InvalidInput("Procrustes analysis needs at least 2 specimens; the input holds " + std::to_string(sources.size()) +
                       " (give more files, or a TPS file with several specimens)");
  }
  std::vector<std::string> names;
  for (const morpho::Landmark& l : sources.front().list.landmarks) names.push_back(l.name);
  std::vector<morpho::Configuration> configurations;
  for (const Source& s : sources) {
    morpho::Configuration c;
    try {
      c = morpho::configuration_from(s.list, names, s.file + ": specimen '" + s.label + "'");
    } catch (const InvalidInput& e) {
      const std::string message = e.what();
      const bool tps = morpho::landmark_format_from_path(s.file) == morpho::LandmarkFormat::Tps;
      if (tps && !options.tps_read_negative && message.find("is missing") != std::string::npos) {
        throw InvalidInput(message + " (in a TPS file a negative coordinate marks a missing landmark; "
                                     "--tps-read-negative reads negative numbers as coordinates)");
      }
      throw;
    }
    c.name = s.label;
    configurations.push_back(std::move(c));
  }
  const morpho::ProcrustesResult r = morpho::generalized_procrustes(configurations, names);
  for (const Diagnostic& d : r.diagnostics) print_warning(d.message);
  const Eigen::Index n = static_cast<Eigen::Index>(sources.size());
  const Eigen::Index m = r.eigenvalues.size();

  if (!options.out.empty()) {
    std::string csv = "specimen,file,centroid_size_mm,procrustes_distance_full,procrustes_distance_partial";
    for (Eigen::Index c = 0; c < m; ++c) csv += ",PC" + std::to_string(c + 1);
    csv += "\n";
    auto quoted = [](const std::string& x) {
      if (x.find_first_of(",\"\n") == std::string::npos) return x;
      std::string q = "\"";
      for (char ch : x) q += ch == '"' ? std::string("\"\"") : std::string(1, ch);
      return q + "\"";
    };
    for (Eigen::Index i = 0; i < n; ++i) {
      const Source& s = sources[static_cast<std::size_t>(i)];
      csv += quoted(s.label) + "," + quoted(s.file) + "," + shortest(r.centroid_size_mm[i]) + "," +
             shortest(r.full_procrustes_distance[i]) + "," + shortest(r.partial_procrustes_distance[i]);
      for (Eigen::Index c = 0; c < m; ++c) csv += "," + shortest(r.scores(i, c));
      csv += "\n";
    }
    write_file_atomically(options.out, csv);
  }

  if (options.json) {
    nlohmann::ordered_json j;
    j["schema"] = "osteon.morpho.gpa/1";
    j["inputs"] = options.files;
    j["dimension"] = r.dimension;
    j["n_specimens"] = n;
    j["n_landmarks"] = names.size();
    j["landmark_names"] = names;
    j["iterations"] = r.iterations;
    j["converged"] = r.converged;
    j["final_mean_change"] = r.final_mean_change;
    j["sum_squared_distances"] = r.sum_squared_distances;
    j["mean_shape"] = rows_json(r.mean);
    nlohmann::ordered_json specimens = nlohmann::ordered_json::array();
    for (Eigen::Index i = 0; i < n; ++i) {
      const Source& s = sources[static_cast<std::size_t>(i)];
      nlohmann::ordered_json sj;
      sj["name"] = s.label;
      sj["file"] = s.file;
      sj["centroid_size_mm"] = r.centroid_size_mm[i];
      sj["procrustes_distance_full"] = r.full_procrustes_distance[i];
      sj["procrustes_distance_partial"] = r.partial_procrustes_distance[i];
      sj["procrustes_rho_rad"] = r.procrustes_rho[i];
      sj["scores"] = vector_values(r.scores.row(i).transpose());
      sj["aligned"] = rows_json(r.aligned[static_cast<std::size_t>(i)]);
      specimens.push_back(std::move(sj));
    }
    j["specimens"] = std::move(specimens);
    nlohmann::ordered_json pca;
    pca["space"] = "tangent (orthogonal projection at the mean)";
    pca["total_variance"] = r.total_variance;
    pca["eigenvalues"] = vector_values(r.eigenvalues);
    pca["variance_share"] = vector_values(r.variance_share);
    Eigen::VectorXd cumulative = r.variance_share;
    for (Eigen::Index c = 1; c < m; ++c) cumulative[c] += cumulative[c - 1];
    pca["cumulative_share"] = vector_values(cumulative);
    nlohmann::ordered_json directions = nlohmann::ordered_json::array();
    for (Eigen::Index c = 0; c < m; ++c) {
      // One PC as k rows of d: the displacement of each landmark per unit score.
      const Eigen::VectorXd v = r.pc_directions.col(c);
      directions.push_back(rows_json(Eigen::Map<const Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>>(
          v.data(), static_cast<Eigen::Index>(names.size()), r.dimension)));
    }
    pca["directions"] = std::move(directions);
    j["pca"] = std::move(pca);
    if (!options.out.empty()) j["scores_csv"] = options.out;
    nlohmann::ordered_json diagnostics = nlohmann::ordered_json::array();
    for (const Diagnostic& d : r.diagnostics) diagnostics.push_back({{"code", d.code}, {"message", d.message}});
    j["diagnostics"] = std::move(diagnostics);
    std::cout << j.dump(2) << "\n";
    return;
  }
  std::cout << "GPA: " << n << " specimens, " << names.size() << " landmarks, " << r.dimension << "D; "
            << (r.converged ? "converged" : "NOT converged") << " after " << r.iterations
            << " iterations (sum of squared Procrustes distances " << fixed(r.sum_squared_distances, 6) << ")\n";
  std::cout << "  specimen: centroid size [mm], full Procrustes distance to the mean";
  for (Eigen::Index c = 0; c < std::min<Eigen::Index>(m, 3); ++c) std::cout << ", PC" << c + 1;
  std::cout << "\n";
  for (Eigen::Index i = 0; i < n; ++i) {
    std::cout << "  " << sources[static_cast<std::size_t>(i)].label << ": " << fixed(r.centroid_size_mm[i], 3) << "  "
              << fixed(r.full_procrustes_distance[i], 5);
    for (Eigen::Index c = 0; c < std::min<Eigen::Index>(m, 3); ++c) std::cout << "  " << fixed(r.scores(i, c), 5);
    std::cout << "\n";
  }
  std::cout << "  shape PCA (tangent space), total variance " << shortest(r.total_variance) << ":\n";
  double cumulative = 0;
  for (Eigen::Index c = 0; c < m; ++c) {
    cumulative += r.variance_share[c];
    std::cout << "    PC" << c + 1 << ": eigenvalue " << shortest(r.eigenvalues[c]) << ", " << fixed(100 * r.variance_share[c], 2)
              << "% (cumulative " << fixed(100 * cumulative, 2) << "%)\n";
  }
  if (!options.out.empty()) std::cout << "wrote " << options.out << "\n";
}

}  // namespace

void add_morpho_gpa(CLI::App& app) {
  auto options = std::make_shared<GpaCliOptions>();
  CLI::App* command = morpho_group(app).add_subcommand(
      "gpa", "Generalized Procrustes analysis of landmark configurations (centre, unit centroid size, rotate to the "
             "mean) and shape PCA in the tangent space; same landmark names in every specimen");
  command->add_option("files", options->files, "Landmark files (.mrk.json, .fcsv, .tps with one or more specimens, .csv)")
      ->required()
      ->check(CLI::ExistingFile);
  command->add_flag("--json", options->json, "Print one JSON object (schema osteon.morpho.gpa/1) on stdout");
  command->add_option("--out", options->out,
                      "Write a CSV of specimens: centroid size, Procrustes distances, PC scores (atomically)");
  command->add_flag("--tps-read-negative", options->tps_read_negative,
                    "TPS input: read negative numbers as coordinates (default: a negative coordinate marks a missing "
                    "landmark, as in tpsDig and geomorph)");
  command->callback([options] { run_gpa(*options); });
}

}  // namespace osteon::cli
