// Writes a sample report page from the building blocks of osteon_report, for the headless
// browser check (scripts/check-report-page) and for looking at by eye. The bone is a bundled
// fixture; every number on the page is synthetic and the page says so.
//
// Usage: osteon_report_sample OUT.html [MESH]
//        osteon_report_sample --fixture OUT_DIR
//   The second form writes the sample page and the collection page of the hand-built report.json
//   fixtures (fixtures/report/) with an error map made from the bundled tibia and a synthetic
//   signed_error_mm field: OUT_DIR/report.json, error_map.ply, report.html, failed/report.html,
//   collection.html and collection.csv.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <exception>
#include <filesystem>
#include <stdexcept>
#include <string>
#include <vector>

#include "osteon/core/atomic_file.h"
#include "osteon/core/io.h"
#include "osteon/report/html.h"
#include "osteon/report/sample_page.h"
#include "osteon/report/render.h"
#include "osteon/report/svg_plot.h"

using namespace osteon;
using namespace osteon::report;

namespace {

Axis axis(const std::string& label, const std::string& unit) {
  Axis a;
  a.label = label;
  a.unit = unit;
  return a;
}

int run(const std::string& out_path, const std::string& mesh_path) {
  const TriMesh mesh = read_mesh(mesh_path);
  // A smooth synthetic "signed error" [mm]: bands along the bone plus a small ripple.
  constexpr double kPi = 3.14159265358979323846;
  Eigen::VectorXd error(mesh.n_vertices());
  for (Eigen::Index v = 0; v < mesh.n_vertices(); ++v) {
    error[v] = 0.2 * std::sin(2 * kPi * mesh.V(v, 2) / 90.0) + 0.05 * std::cos(mesh.V(v, 0) / 4.0);
  }
  error[0] = std::nan("");  // one vertex without data, as a real map may have

  HtmlPage page("osteon report: building-block sample", "Bone: " + mesh_path + " · all numbers are synthetic");
  page.section("About this page")
      .status(Status::Info, "A sample of the report building blocks (charts, renderer, tables). The error field is "
                            "synthetic: it is not a measurement.")
      .status(Status::Pass, "Example of a passed check: RMS error below the 0.25 mm tolerance.")
      .status(Status::Warn, "Example of a warning: 1 vertex has no error value.");

  page.section("Reconstruction quality");
  std::vector<double> values, magnitudes;
  for (Eigen::Index v = 0; v < error.size(); ++v) {
    values.push_back(error[v]);
    magnitudes.push_back(std::abs(error[v]));
  }
  HistogramData h;
  const int bins = 30;
  const double lo = -0.3, hi = 0.3;
  for (int i = 0; i <= bins; ++i) h.edges.push_back(lo + (hi - lo) * i / bins);
  h.counts.assign(bins, 0);
  for (double e : values) {
    if (!std::isfinite(e)) continue;
    const int b = std::min(bins - 1, std::max(0, static_cast<int>((e - lo) / (hi - lo) * bins)));
    h.counts[b] += 1;
  }
  PlotOptions ho;
  ho.title = "Signed error per vertex";
  ho.x = axis("signed distance", "mm");
  ho.y = axis("vertices", "");
  ho.x_markers = {{-0.25, "−0.25 mm"}, {0.25, "+0.25 mm"}};
  page.svg(histogram_svg(h, ho).svg, "Histogram of the signed error (synthetic), 30 bins of 0.02 mm.");
  PlotOptions co;
  co.title = "Cumulative distribution of the unsigned error";
  co.x = axis("unsigned distance", "mm");
  co.x_markers = {{0.1, "0.1 mm"}, {0.25, "0.25 mm"}};
  page.svg(cumulative_svg(magnitudes, {}, co).svg, "Share of vertices within each distance (synthetic).");
  page.table({"Error statistics (synthetic)",
              {"direction", "mean [mm]", "RMS [mm]", "P95 [mm]", "max [mm]", "within 0.25 mm [%]"},
              {{"scan → surface", "0.118", "0.142", "0.251", "0.298", "94.7"},
               {"surface → scan", "0.121", "0.147", "0.262", "0.301", "93.9"}},
              {false, true, true, true, true, true}});

  page.section("Levels of detail");
  const std::vector<double> tris = {3716, 7432, 14864, 29728, 59456};
  PlotOptions lo_opts;
  lo_opts.title = "Deviation from full resolution";
  lo_opts.x = axis("triangles", "");
  lo_opts.x.log_scale = true;
  lo_opts.y = axis("deviation", "mm");
  page.svg(line_plot_svg({{"RMS", tris, {0.21, 0.11, 0.055, 0.026, 0}},
                          {"P95", tris, {0.42, 0.22, 0.11, 0.05, 0}},
                          {"max", tris, {0.95, 0.51, 0.27, 0.12, 0}}},
                         lo_opts)
               .svg,
           "Error vs level of detail (synthetic).");
  page.table({"Levels of detail (synthetic)",
              {"level", "triangles", "mean edge [mm]", "RMS deviation [mm]", "volume change [%]"},
              {{"LOD0", "59456", "1.21", "0", "0"},
               {"LOD1", "29728", "1.71", "0.026", "-0.01"},
               {"LOD2", "14864", "2.42", "0.055", "-0.04"},
               {"LOD3", "7432", "3.42", "0.11", "-0.15"},
               {"LOD4", "3716", "4.84", "0.21", "-0.58"}},
              {false, true, true, true, true}});

  page.section("Images of the bone");
  MeshRenderer renderer(mesh);
  RenderOptions ro;
  ro.width_px = ro.height_px = 300;
  std::vector<GalleryImage> grey, heat;
  ColorScale scale;
  scale.kind = ColorMapKind::Diverging;
  scale.min = -0.25;
  scale.max = 0.25;
  scale.label = "signed distance (synthetic)";
  scale.unit = "mm";
  ColorRange range;
  for (const View& v : axis_views()) {
    grey.push_back({renderer.render(v, ro).image, "view from " + v.name});
    RenderResult r = renderer.render_scalar(v, error, scale, ro);
    range = r.range;
    heat.push_back({std::move(r.image), "signed error, view from " + v.name});
  }
  page.subheading("Lambertian grey");
  page.gallery(grey);
  page.subheading("Signed error (synthetic)");
  page.gallery(heat, color_bar_svg(scale, range, true));

  page.section("Morphometrics");
  const std::vector<std::string> names = {"max length", "condylar width", "plateau depth", "shaft AP",
                                          "shaft ML",   "malleolus width", "torsion arm", "tuberosity"};
  const std::vector<double> caliper = {362.1, 74.3, 48.9, 26.2, 21.7, 42.5, 58.0, 33.4};
  const std::vector<double> digital = {362.6, 74.0, 49.4, 26.5, 21.5, 42.9, 58.6, 33.3};
  PlotOptions so;
  so.title = "Digital vs caliper";
  so.x = axis("caliper", "mm");
  so.y = axis("digital", "mm");
  page.svg(scatter_identity_svg(caliper, digital, names, so).svg, "Each point is one measurement (synthetic).");
  PlotOptions bo;
  bo.title = "Bland–Altman: digital − caliper";
  bo.x = axis("mean of caliper and digital", "mm");
  bo.y = axis("digital − caliper", "mm");
  BlandAltmanStats stats;
  page.svg(bland_altman_svg(caliper, digital, names, bo, &stats).svg,
           "Bias and 95 % limits of agreement (Bland & Altman 1986), synthetic data.");

  page.section("Provenance");
  page.key_values({{"mesh", mesh_path},
                   {"vertices", std::to_string(mesh.n_vertices())},
                   {"triangles", std::to_string(mesh.n_faces())},
                   {"command", "osteon_report_sample " + out_path + " " + mesh_path}});
  page.write(out_path);
  std::printf("%s\n", out_path.c_str());
  return 0;
}

// The fixture report with the tibia as its error map: a smooth synthetic field of about
// ±0.1 mm, and no data on the distal 15 mm (as if the bone stood on plasticine there).
int run_fixture(const std::string& out_dir, const std::string& mesh_path) {
  namespace fs = std::filesystem;
  fs::create_directories(fs::path(out_dir) / "failed");
  TriMesh mesh = read_mesh(mesh_path);
  const double z_min = mesh.V.col(2).minCoeff();
  constexpr double kPi = 3.14159265358979323846;
  Eigen::VectorXd error(mesh.n_vertices());
  for (Eigen::Index v = 0; v < mesh.n_vertices(); ++v) {
    const double z = mesh.V(v, 2);
    error[v] = z < z_min + 15 ? std::nan("")
                              : 0.02 + 0.06 * std::sin(2 * kPi * (z - z_min) / 120.0) + 0.03 * std::cos(mesh.V(v, 0) / 6.0);
  }
  mesh.scalars.push_back({"signed_error_mm", error});
  const std::string fixtures = OSTEON_FIXTURES_DIR;
  const fs::path out(out_dir);
  write_file_atomically((out / "report.json").string(), read_file(fixtures + "/report/report_ok.json"));
  write_file_atomically((out / "failed" / "report.json").string(), read_file(fixtures + "/report/report_failed.json"));
  write_mesh((out / "error_map.ply").string(), mesh);
  write_sample_page((out / "report.json").string(), (out / "error_map.ply").string(), (out / "report.html").string());
  write_sample_page((out / "failed" / "report.json").string(), "", (out / "failed" / "report.html").string());
  write_collection({(out / "report.json").string(), (out / "failed" / "report.json").string()}, out_dir);
  std::printf("%s\n%s\n%s\n", (out / "report.html").string().c_str(), (out / "failed" / "report.html").string().c_str(),
              (out / "collection.html").string().c_str());
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc < 2 || argc > 3) {
    std::fprintf(stderr, "usage: osteon_report_sample OUT.html [MESH]\n       osteon_report_sample --fixture OUT_DIR\n");
    return 2;
  }
  try {
    if (std::string(argv[1]) == "--fixture") {
      if (argc != 3) throw std::runtime_error("--fixture needs OUT_DIR");
      return run_fixture(argv[2], std::string(OSTEON_FIXTURES_DIR) + "/bones/tibia_L_VHF.ply");
    }
    return run(argv[1], argc == 3 ? argv[2] : std::string(OSTEON_FIXTURES_DIR) + "/bones/tibia_L_VHF.ply");
  } catch (const std::exception& e) {
    std::fprintf(stderr, "osteon_report_sample: %s\n", e.what());
    return 1;
  }
}
