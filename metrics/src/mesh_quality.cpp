#include "osteon/metrics/mesh_quality.h"

#include "detail/format.h"

#include "osteon/core/error.h"
#include "osteon/core/validate.h"

#include <Eigen/Geometry>

#include <algorithm>
#include <cmath>
#include <limits>
#include <utility>

namespace osteon::metrics {
namespace {

constexpr double kRadToDeg = 57.29577951308232087680;  // 180 / pi

// |cross| at most this fraction of the longest edge squared: collinear corners to rounding (the
// same tolerance as the curvature code), so the radius ratio would be a quotient of rounding errors.
constexpr double kZeroAreaSine = 1e-12;

ValueSummary summary_of(const std::vector<double>& values) {
  return summarize(Eigen::Map<const Eigen::VectorXd>(values.data(), static_cast<Eigen::Index>(values.size())));
}

void check_options(const MeshQualityOptions& o) {
  if (!(o.sliver_min_angle_deg > 0 && o.sliver_min_angle_deg < 60)) {
    throw InvalidInput("MeshQualityOptions::sliver_min_angle_deg must be in (0, 60), got " +
                       detail::format_number(o.sliver_min_angle_deg));
  }
  if (!(o.sliver_max_angle_deg > 60 && o.sliver_max_angle_deg < 180)) {
    throw InvalidInput("MeshQualityOptions::sliver_max_angle_deg must be in (60, 180), got " +
                       detail::format_number(o.sliver_max_angle_deg));
  }
  if (o.angle_histogram_bins < 1) {
    throw InvalidInput("MeshQualityOptions::angle_histogram_bins must be >= 1, got " +
                       std::to_string(o.angle_histogram_bins));
  }
}

}  // namespace

MeshQuality mesh_quality(const TriMesh& mesh, const MeshQualityOptions& options) {
  const std::string name = options.name.empty() ? std::string("mesh") : "mesh '" + options.name + "'";
  validate(mesh, "metrics::mesh_quality: " + name);
  check_options(options);
  const Points3& V = mesh.V;
  const Triangles& F = mesh.F;
  const bool masked = !selects_everything(options.faces);
  const std::vector<bool> selected = selection_mask(options.faces, F.rows(), "metrics::mesh_quality: MeshQualityOptions::faces");

  MeshQuality q;
  q.sliver_min_angle_deg = options.sliver_min_angle_deg;
  q.sliver_max_angle_deg = options.sliver_max_angle_deg;
  q.topology = mesh_topology(mesh);

  const int bins = options.angle_histogram_bins;
  q.angle_histogram.edges_deg.resize(static_cast<std::size_t>(bins) + 1);
  for (int b = 0; b <= bins; ++b) q.angle_histogram.edges_deg[static_cast<std::size_t>(b)] = 180.0 * b / bins;
  q.angle_histogram.counts.assign(static_cast<std::size_t>(bins), 0);

  std::vector<double> angles, min_angles, max_angles, radius_ratios, edge_altitude_ratios;
  angles.reserve(static_cast<std::size_t>(3 * F.rows()));
  for (Eigen::Index f = 0; f < F.rows(); ++f) {
    if (!selected[static_cast<std::size_t>(f)]) continue;
    ++q.n_faces_selected;
    if (F(f, 0) == F(f, 1) || F(f, 1) == F(f, 2) || F(f, 0) == F(f, 2)) continue;
    const Eigen::Vector3d p[3] = {V.row(F(f, 0)).transpose(), V.row(F(f, 1)).transpose(), V.row(F(f, 2)).transpose()};
    double length[3];  // length[k]: the edge opposite corner k
    for (int k = 0; k < 3; ++k) length[k] = (p[(k + 2) % 3] - p[(k + 1) % 3]).norm();
    if (!(length[0] > 0 && length[1] > 0 && length[2] > 0)) continue;  // coincident corners: no angles
    ++q.n_faces_measured;
    double face_angles[3];
    for (int k = 0; k < 3; ++k) {
      const Eigen::Vector3d u = p[(k + 1) % 3] - p[k], v = p[(k + 2) % 3] - p[k];
      face_angles[k] = std::atan2(u.cross(v).norm(), u.dot(v)) * kRadToDeg;
      angles.push_back(face_angles[k]);
      const auto bin = std::min(static_cast<std::size_t>(face_angles[k] / 180.0 * bins), static_cast<std::size_t>(bins - 1));
      ++q.angle_histogram.counts[bin];
    }
    const double smallest = std::min({face_angles[0], face_angles[1], face_angles[2]});
    const double largest = std::max({face_angles[0], face_angles[1], face_angles[2]});
    min_angles.push_back(smallest);
    max_angles.push_back(largest);

    const double longest = std::max({length[0], length[1], length[2]});
    const double twice_area = (p[1] - p[0]).cross(p[2] - p[0]).norm();
    const bool zero_area = !(twice_area > kZeroAreaSine * longest * longest);
    const bool needle = smallest < options.sliver_min_angle_deg;
    const bool cap = largest > options.sliver_max_angle_deg;
    q.n_needles += needle ? 1 : 0;
    q.n_caps += cap ? 1 : 0;
    q.n_slivers += (needle || cap || zero_area) ? 1 : 0;
    if (zero_area) {
      ++q.n_zero_area_faces;
      continue;
    }
    const double area = 0.5 * twice_area;
    // R/(2r) = abc s / (8 A²) with the area from the cross product: the Heron form
    // (s−a)(s−b)(s−c) cancels catastrophically for needles.
    radius_ratios.push_back(length[0] * length[1] * length[2] * (length[0] + length[1] + length[2]) /
                            (16 * area * area));
    edge_altitude_ratios.push_back(longest * longest / twice_area);
  }
  q.angles_deg = summary_of(angles);
  q.min_angle_deg = summary_of(min_angles);
  q.max_angle_deg = summary_of(max_angles);
  q.radius_ratio = summary_of(radius_ratios);
  q.edge_altitude_ratio = summary_of(edge_altitude_ratios);

  // Distinct undirected edges, each measured once.
  std::vector<std::pair<std::int32_t, std::int32_t>> edges;
  edges.reserve(static_cast<std::size_t>(3 * F.rows()));
  for (Eigen::Index f = 0; f < F.rows(); ++f) {
    if (!selected[static_cast<std::size_t>(f)]) continue;
    if (F(f, 0) == F(f, 1) || F(f, 1) == F(f, 2) || F(f, 0) == F(f, 2)) continue;  // as mesh_topology
    for (int k = 0; k < 3; ++k) {
      const std::int32_t a = F(f, k), b = F(f, (k + 1) % 3);
      edges.emplace_back(std::min(a, b), std::max(a, b));
    }
  }
  std::sort(edges.begin(), edges.end());
  edges.erase(std::unique(edges.begin(), edges.end()), edges.end());
  std::vector<double> lengths;
  lengths.reserve(edges.size());
  for (const auto& [a, b] : edges) lengths.push_back((V.row(a) - V.row(b)).norm());
  q.edge_length_mm = summary_of(lengths);

  if (options.check_self_intersections) {
    SelfIntersectionOptions si = options.self_intersection;
    if (si.name.empty()) si.name = options.name;
    if (masked) {
      // List every pair, keep those touching the region, then cut the list as asked.
      const std::int64_t listed = si.max_listed_pairs;
      si.max_listed_pairs = std::numeric_limits<std::int64_t>::max();
      SelfIntersections all = self_intersections(mesh, si);
      SelfIntersections& kept = q.self_intersections;
      kept.n_degenerate_faces_skipped = all.n_degenerate_faces_skipped;
      std::vector<std::int32_t> involved;
      for (const auto& pair : all.pairs) {
        if (!selected[static_cast<std::size_t>(pair[0])] && !selected[static_cast<std::size_t>(pair[1])]) continue;
        ++kept.n_intersecting_pairs;
        involved.push_back(pair[0]);
        involved.push_back(pair[1]);
        if (static_cast<std::int64_t>(kept.pairs.size()) < listed) kept.pairs.push_back(pair);
      }
      std::sort(involved.begin(), involved.end());
      kept.n_faces_involved = std::unique(involved.begin(), involved.end()) - involved.begin();
    } else {
      q.self_intersections = self_intersections(mesh, si);
    }
    q.self_intersections_checked = true;
    if (q.self_intersections.n_intersecting_pairs > 0) {
      q.diagnostics.push_back({"quality.self_intersections",
                               std::to_string(q.self_intersections.n_intersecting_pairs) +
                                   " pairs of faces intersect (" + std::to_string(q.self_intersections.n_faces_involved) +
                                   " faces involved)"});
    }
  }
  if (masked && q.n_faces_selected == 0) {
    q.diagnostics.push_back({"quality.empty_selection",
                             "MeshQualityOptions::faces selects no face: no quality statistics (count 0)"});
  }
  if (q.n_slivers > 0) {
    q.diagnostics.push_back({"quality.slivers", std::to_string(q.n_slivers) + " of " + std::to_string(q.n_faces_measured) +
                                                    " faces are slivers (" + std::to_string(q.n_needles) +
                                                    " with an angle below " + detail::format_number(q.sliver_min_angle_deg) +
                                                    " deg, " + std::to_string(q.n_caps) + " above " +
                                                    detail::format_number(q.sliver_max_angle_deg) + " deg, " +
                                                    std::to_string(q.n_zero_area_faces) + " of zero area)"});
  }
  if (q.n_zero_area_faces > 0) {
    q.diagnostics.push_back({"quality.zero_area_faces",
                             std::to_string(q.n_zero_area_faces) + " faces have collinear corners (zero area)"});
  }
  return q;
}

}  // namespace osteon::metrics
