// osteon scan-sim MESH --out DIR: simulated multi-pass laser scans of a mesh, with their truth.
#include <CLI/CLI.hpp>
#include <chrono>
#include <cmath>
#include <iostream>
#include <memory>
#include <string>
#include <vector>

#include "build_info.h"
#include "cli.h"
#include "osteon/core/error.h"
#include "osteon/core/io.h"
#include "osteon/sim/scan_files.h"
#include "osteon/sim/virtual_scanner.h"

namespace osteon::cli {
namespace {

constexpr double kRadPerDeg = 3.14159265358979323846 / 180.0;

struct ScanSimCommand {
  std::string mesh_path;
  std::string out_dir;
  std::string landmarks_path;
  InputOptions input;
  sim::ScanSimOptions sim;
  // Angles in degrees on the command line, radians in the library.
  double max_incidence_deg = 80;
  std::vector<double> elevations_deg = {35, 65, 90};
  bool fixed_frames = false;
};

void run_scan_sim(ScanSimCommand& c) {
  const auto start = std::chrono::steady_clock::now();
  // Degree flags are checked here so that the message names the flag the user typed.
  if (!(c.max_incidence_deg > 0 && c.max_incidence_deg < 90)) {
    throw InvalidInput("--max-incidence-deg must be in (0, 90) degrees, got " +
                       std::to_string(c.max_incidence_deg));
  }
  for (double e : c.elevations_deg) {
    if (!(e > 0 && e <= 90)) {
      throw InvalidInput("--elevations-deg: every elevation must be in (0, 90] degrees, got " +
                         std::to_string(e));
    }
  }
  c.sim.max_incidence_rad = c.max_incidence_deg * kRadPerDeg;
  c.sim.view_elevations_rad.clear();
  for (double e : c.elevations_deg) c.sim.view_elevations_rad.push_back(e * kRadPerDeg);
  c.sim.randomize_pass_frames = !c.fixed_frames;
  sim::check_options(c.sim);

  sim::ScanFilesOptions files;
  files.input_mesh_path = c.mesh_path;
  files.landmarks_path = c.landmarks_path;
  files.input_unit = c.input.unit;
  files.generator = "osteon " OSTEON_VERSION_STRING " scan-sim";
  // Before any work: never let an output replace an input.
  sim::check_outputs_spare_inputs(c.out_dir, c.sim.n_passes, files);

  const ReadOptions read = to_read_options(c.input);
  GeometryData data = read_geometry(c.mesh_path, read);
  for (const Diagnostic& d : data.diagnostics) print_warning(d.message);
  if (data.mesh.n_faces() == 0) {
    throw FileError(c.mesh_path, "",
                    "holds points only (" + std::to_string(data.mesh.n_vertices()) +
                        " vertices, no faces); scan-sim needs a mesh");
  }
  const TriMesh& mesh = data.mesh;
  LandmarkSet landmarks;
  if (!c.landmarks_path.empty()) landmarks = read_landmarks_csv(c.landmarks_path, read.scale_to_mm);

  const sim::ScanSimResult result = sim::simulate_scan(mesh, c.sim, landmarks);
  for (const Diagnostic& d : result.diagnostics) print_warning(d.message);
  const sim::ScanFiles written = sim::write_scan_files(c.out_dir, result, c.sim, landmarks, files);
  const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();

  std::cout << "scan-sim " << c.mesh_path << ": " << mesh.n_vertices() << " vertices, " << mesh.n_faces()
            << " triangles; seed " << c.sim.seed << ", " << c.sim.n_passes << " passes, spacing "
            << c.sim.spacing_mm << " mm, noise sigma " << c.sim.noise_sigma_mm << " mm, outliers "
            << c.sim.outlier_fraction << "\n";
  for (std::size_t k = 0; k < result.passes.size(); ++k) {
    const sim::ScanPass& pass = result.passes[k];
    std::cout << "  pass " << pass.index + 1 << " (turned "
              << fixed(pass.rotation_about_long_axis_rad / kRadPerDeg, 0) << " deg, "
              << pass.viewpoints_pass_mm.rows() << " viewpoints, " << pass.n_rays
              << " rays): " << pass.cloud.n_points() << " points = ";
    for (int l = 0; l < sim::kScanLabelCount; ++l) {
      std::cout << (l ? ", " : "") << pass.n_points_by_label[static_cast<std::size_t>(l)] << ' '
                << sim::to_string(static_cast<sim::ScanLabel>(l));
    }
    std::cout << "\n    scan  " << written.scan_paths[k] << "\n    truth " << written.truth_paths[k] << '\n';
  }
  std::cout << "  truth.json " << written.truth_json_path
            << " (poses, slab planes, noise model, landmarks)\n";
  std::cout << "  done in " << fixed(seconds, 2) << " s\n";
}

}  // namespace

void add_scan_sim(CLI::App& app) {
  auto c = std::make_shared<ScanSimCommand>();
  CLI::App* command = app.add_subcommand(
      "scan-sim",
      "Simulate laser-scan passes of a closed mesh (bone on a slab held by plasticine, turned between "
      "passes; Embree line of sight, noise along the beam, outliers) with their truth; see docs/sim.md");
  command->add_option("mesh", c->mesh_path, "Mesh to scan (PLY, OBJ, STL, OFF), millimetres unless --unit")
      ->required()
      ->check(CLI::ExistingFile);
  command->add_option("--out", c->out_dir, "Output folder (created): passN.ply, passN_truth.ply, truth.json")
      ->required();
  add_input_options(*command, c->input);
  command
      ->add_option("--landmarks", c->landmarks_path,
                   "CSV of landmarks in the mesh frame (header line, then name,x,y,z), carried into "
                   "every pass frame in truth.json")
      ->check(CLI::ExistingFile);
  sim::ScanSimOptions& o = c->sim;
  command->add_option("--seed", o.seed, "Random seed: same seed, same files")->capture_default_str();
  command->add_option("--passes", o.n_passes, "Number of passes, turned by 360/N degrees about the long axis")
      ->capture_default_str();
  command->add_option("--noise-mm", o.noise_sigma_mm, "Noise standard deviation along the beam [mm]")
      ->capture_default_str();
  command
      ->add_option("--spacing-mm", o.spacing_mm,
                   "Ray spacing per viewpoint at the bone [mm] (lower for more points)")
      ->capture_default_str();
  command
      ->add_option("--outlier-fraction", o.outlier_fraction,
                   "Fraction of points pushed 1-10 mm along the beam")
      ->capture_default_str();
  command->add_option("--gap-mm", o.gap_mm, "Height of the bone's lowest point above the slab [mm]")
      ->capture_default_str();
  command->add_option("--blobs", o.n_blobs, "Number of plasticine blobs under the bone")
      ->capture_default_str();
  command->add_option("--blob-radius-mm", o.blob_radius_mm, "Horizontal radius of each blob [mm]")
      ->capture_default_str();
  command
      ->add_option("--slab-margin-mm", o.slab_margin_mm,
                   "Band of support scanned around the bone's outline in each view [mm]")
      ->capture_default_str();
  command
      ->add_option("--standoff-mm", o.standoff_mm,
                   "Distance of the viewpoints from the scene's bounding sphere [mm]")
      ->capture_default_str();
  command
      ->add_option("--elevations-deg", c->elevations_deg, "Elevations of the viewpoint rings [deg], (0, 90]")
      ->capture_default_str();
  command->add_option("--azimuths", o.azimuths_per_elevation, "Viewpoints per ring below 90 degrees")
      ->capture_default_str();
  command
      ->add_option("--max-incidence-deg", c->max_incidence_deg,
                   "Drop hits whose beam is farther than this from the surface normal [deg]")
      ->capture_default_str();
  command
      ->add_option("--max-translation-mm", o.max_pass_translation_mm,
                   "Largest translation of a pass frame from the table frame, per axis [mm]")
      ->capture_default_str();
  command->add_flag("--table-frame", c->fixed_frames,
                    "Write every pass in the table frame instead of a random rigid pose");
  command->add_option("--max-rays-per-pass", o.max_rays_per_pass, "Safety limit on the rays of one pass")
      ->capture_default_str();
  command->callback([c] { run_scan_sim(*c); });
}

}  // namespace osteon::cli
