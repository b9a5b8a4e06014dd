#include "osteon/metrics/coverage.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <string>

#include "detail/format.h"
#include "detail/neumaier_sum.h"
#include "osteon/core/error.h"
#include "osteon/metrics/surface_index.h"

namespace osteon::metrics {
namespace {

void check_options(const SurfaceToScanOptions& options) {
  if (options.coverage_radii_mm.empty()) {
    throw InvalidInput("SurfaceToScanOptions::coverage_radii_mm must hold at least one radius, got none");
  }
  for (double r : options.coverage_radii_mm) {
    if (!(r > 0) || !std::isfinite(r)) {
      throw InvalidInput("SurfaceToScanOptions::coverage_radii_mm must all be finite and > 0, got " +
                         std::to_string(r));
    }
  }
}

// The largest value and its lowest row; -1 for an empty vector.
std::pair<double, Eigen::Index> max_with_row(const Eigen::Ref<const Eigen::VectorXd>& x) {
  double best = 0;
  Eigen::Index row = -1;
  for (Eigen::Index i = 0; i < x.size(); ++i) {
    if (row < 0 || x[i] > best) {
      best = x[i];
      row = i;
    }
  }
  return {best, row};
}

}  // namespace

SurfaceToScanResult surface_to_scan(const TriMesh& surface, const PointIndex& scan, const SurfaceToScanOptions& options) {
  check_options(options);
  if (surface.n_faces() == 0) throw InvalidInput("metrics::surface_to_scan: the surface has no faces");
  if (scan.size() == 0) throw InvalidInput("metrics::surface_to_scan: the scan has no points");
  SurfaceToScanResult out;
  out.samples = sample_surface(surface, options.sampling);
  const SurfaceSamples& S = out.samples;
  out.area_mm2 = S.area_mm2;

  const NearestPoints nearest = scan.nearest(S.P);
  out.sample_distance_mm = nearest.distance_mm;
  out.sample_nearest_point = nearest.index;
  const Eigen::VectorXd& d = out.sample_distance_mm;

  const bool masked = !selects_everything(options.faces);
  SampleSubset subset;
  if (masked) {
    subset = sample_subset(S, options.faces, "metrics::surface_to_scan: SurfaceToScanOptions::faces");
    out.included = subset.selected;
    out.n_included = subset.n_selected;
    out.area_mm2 = subset.area_mm2;
  } else {
    out.included.assign(static_cast<std::size_t>(S.size()), true);
    out.n_included = S.size();
  }
  const Eigen::VectorXd counted_d = masked ? selected_values(subset, d) : d;
  const Eigen::VectorXd counted_w = masked ? selected_values(subset, subset.weight_mm2) : S.weight_mm2;
  const auto [max_d, max_row] = max_with_row(counted_d);
  out.max_mm = max_d;
  out.farthest_sample = static_cast<std::int32_t>(max_row);
  if (masked && max_row >= 0) {
    // Back from the subset's row to the sample's row.
    Eigen::Index k = -1;
    for (Eigen::Index s = 0; s < S.size(); ++s) {
      if (out.included[static_cast<std::size_t>(s)] && ++k == max_row) {
        out.farthest_sample = static_cast<std::int32_t>(s);
        break;
      }
    }
  }
  out.max_upper_bound_mm = out.max_mm + S.covering_radius_mm;
  out.statistics = distance_statistics(counted_d, nullptr, &counted_w, options.statistics);

  const auto n_radii = static_cast<Eigen::Index>(options.coverage_radii_mm.size());
  out.face_unsupported_fraction.resize(surface.n_faces(), n_radii);
  Eigen::VectorXd beyond(S.size());
  for (Eigen::Index k = 0; k < n_radii; ++k) {
    const double r = options.coverage_radii_mm[static_cast<std::size_t>(k)];
    detail::NeumaierSum covered, unsupported;
    for (Eigen::Index s = 0; s < S.size(); ++s) {
      const bool far = d[s] > r;
      beyond[s] = far ? 1.0 : 0.0;
    }
    for (Eigen::Index s = 0; s < counted_d.size(); ++s) (counted_d[s] > r ? unsupported : covered).add(counted_w[s]);
    Coverage c;
    c.radius_mm = r;
    c.covered_area_mm2 = covered.value();
    c.unsupported_area_mm2 = unsupported.value();
    // Divide by the weights' own total, not by area_mm2: then a fully covered surface gives
    // exactly 1, whatever rounding the two sums had.
    const double total = c.covered_area_mm2 + c.unsupported_area_mm2;
    c.covered_fraction = total > 0 ? c.covered_area_mm2 / total : std::numeric_limits<double>::quiet_NaN();
    out.coverage.push_back(c);
    out.face_unsupported_fraction.col(k) = face_mean(S, beyond);
  }
  if (masked && out.n_included == 0) {
    out.max_mm = out.max_upper_bound_mm = std::numeric_limits<double>::quiet_NaN();
    out.diagnostics.push_back({"coverage.empty_selection",
                               "SurfaceToScanOptions::faces selects no face: no coverage or distance statistics"});
  }
  if (!(S.area_mm2 > 0) && !(masked && out.n_included == 0)) {
    out.diagnostics.push_back({"coverage.zero_area", "the surface has zero area (" + std::to_string(surface.n_faces()) +
                                                         " degenerate faces): coverage is undefined"});
  }
  out.vertex_distance_mm = vertex_values(S, d);
  out.face_max_distance_mm = face_max(S, d);
  return out;
}

SurfaceToScanResult surface_to_scan(const TriMesh& surface, const Eigen::Ref<const Points3>& scan_points,
                                    const SurfaceToScanOptions& options) {
  check_options(options);  // before the (possibly long) index build
  if (scan_points.rows() == 0) throw InvalidInput("metrics::surface_to_scan: the scan has no points");
  const PointIndex index(scan_points);
  return surface_to_scan(surface, index, options);
}

ScanSurfaceHausdorff scan_surface_hausdorff(const Eigen::Ref<const Points3>& scan_points, const TriMesh& surface,
                                            const SurfaceSamplingOptions& sampling) {
  if (scan_points.rows() == 0) throw InvalidInput("metrics::scan_surface_hausdorff: the scan has no points");
  const SurfaceIndex surface_index(surface);
  ClosestQueryOptions query;
  query.barycentrics = false;
  query.closest_points = false;
  const ClosestPoints closest = surface_index.closest(scan_points, query);
  SurfaceToScanOptions options;
  options.sampling = sampling;
  options.statistics.histogram_bins = 1;  // only the maximum is wanted here
  const SurfaceToScanResult reverse = surface_to_scan(surface, scan_points, options);
  return scan_surface_hausdorff(closest.distance_mm, reverse);
}

ScanSurfaceHausdorff scan_surface_hausdorff(const Eigen::Ref<const Eigen::VectorXd>& scan_to_surface_distance_mm,
                                            const SurfaceToScanResult& surface_to_scan) {
  if (scan_to_surface_distance_mm.size() == 0) {
    throw InvalidInput("metrics::scan_surface_hausdorff: no scan-to-surface distances (empty scan)");
  }
  if (static_cast<Eigen::Index>(surface_to_scan.sample_nearest_point.size()) > 0 &&
      surface_to_scan.sample_nearest_point.maxCoeff() >= scan_to_surface_distance_mm.size()) {
    throw InvalidInput("metrics::scan_surface_hausdorff: the surface-to-scan result refers to scan point " +
                       std::to_string(surface_to_scan.sample_nearest_point.maxCoeff()) + ", but only " +
                       std::to_string(scan_to_surface_distance_mm.size()) +
                       " scan-to-surface distances were given (not the same scan?)");
  }
  for (Eigen::Index i = 0; i < scan_to_surface_distance_mm.size(); ++i) {
    if (!(scan_to_surface_distance_mm[i] >= 0) || !std::isfinite(scan_to_surface_distance_mm[i])) {
      throw InvalidInput("metrics::scan_surface_hausdorff: scan-to-surface distance " + std::to_string(i) +
                         " must be finite and >= 0, got " + detail::format_number(scan_to_surface_distance_mm[i]));
    }
  }
  ScanSurfaceHausdorff h;
  const auto [max_d, max_row] = max_with_row(scan_to_surface_distance_mm);
  h.scan_to_surface_mm = max_d;
  h.farthest_scan_point = static_cast<std::int32_t>(max_row);
  h.surface_to_scan_mm = surface_to_scan.max_mm;
  h.surface_to_scan_upper_bound_mm = surface_to_scan.max_upper_bound_mm;
  h.covering_radius_mm = surface_to_scan.samples.covering_radius_mm;
  h.hausdorff_mm = std::max(h.scan_to_surface_mm, h.surface_to_scan_mm);
  h.hausdorff_upper_bound_mm = std::max(h.scan_to_surface_mm, h.surface_to_scan_upper_bound_mm);
  return h;
}

}  // namespace osteon::metrics
