// Osteometric measurements from a surface (docs/morpho.md, "Measurements"). The sphere fit is
// in sphere_fit.cpp (the Ceres bridge).
#include "osteon/morpho/measurements.h"

#include "osteon/core/error.h"
#include "osteon/core/validate.h"
#include "convex_hull_2d.h"

#include <Eigen/Geometry>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <numeric>
#include <string>
#include <unordered_map>
#include <utility>
#include <vector>

namespace osteon::morpho {
namespace {

constexpr double kPi = 3.14159265358979323846;

using detail::convex_hull;
using detail::cross2;
using detail::Vec2;

}  // namespace

// ---------------------------------------------------------------------------------------------

LandmarkDistance landmark_distance(const LandmarkList& list, const std::string& from, const std::string& to) {
  LandmarkDistance d;
  d.from = from;
  d.to = to;
  const auto i = list.find(from), j = list.find(to);
  for (const auto& [index, name] : {std::pair{i, from}, std::pair{j, to}}) {
    if (!index) throw InvalidInput("morpho::landmark_distance: no landmark named '" + name + "'");
  }
  const Landmark& a = list.landmarks[*i];
  const Landmark& b = list.landmarks[*j];
  if (a.is_missing() || b.is_missing()) {
    d.reason = "landmark '" + (a.is_missing() ? from : to) + "' is missing";
    return d;
  }
  d.distance_mm = (*a.position_mm - *b.position_mm).norm();
  return d;
}

std::vector<LandmarkDistance> all_landmark_distances(const LandmarkList& list) {
  std::vector<LandmarkDistance> out;
  for (std::size_t i = 0; i < list.landmarks.size(); ++i) {
    for (std::size_t j = i + 1; j < list.landmarks.size(); ++j) {
      out.push_back(landmark_distance(list, list.landmarks[i].name, list.landmarks[j].name));
    }
  }
  return out;
}

// ---------------------------------------------------------------------------------------------

BoardLengthResult board_length(const Points3& P, const Eigen::Vector3d& centroid_mm,
                               const BoardLengthOptions& options) {
  const std::string what = "morpho::board_length";
  if (P.rows() < 2) throw InvalidInput(what + ": needs at least 2 points, got " + std::to_string(P.rows()));
  if (!P.allFinite() || !centroid_mm.allFinite()) throw InvalidInput(what + ": non-finite coordinates");
  if (!(options.max_tilt_deg >= 0 && options.max_tilt_deg <= 45)) {
    throw InvalidInput(what + ": BoardLengthOptions::max_tilt_deg must be in [0, 45], got " +
                       std::to_string(options.max_tilt_deg));
  }
  if (!options.axis || !options.axis->allFinite() || !(options.axis->norm() > 0)) {
    throw InvalidInput(what + ": the board axis must be a finite non-zero vector");
  }
  BoardLengthResult r;
  const Eigen::Vector3d a = options.axis->normalized();
  r.axis = a;
  const Eigen::Index n = P.rows();
  Eigen::VectorXd s(n);
  double r_perp = 0;
  Eigen::Index imin = 0, imax = 0;
  for (Eigen::Index i = 0; i < n; ++i) {
    const Eigen::Vector3d x = P.row(i).transpose() - centroid_mm;
    s[i] = a.dot(x);
    r_perp = std::max(r_perp, (x - s[i] * a).norm());
    if (s[i] < s[imin]) imin = i;
    if (s[i] > s[imax]) imax = i;
  }
  r.axis_min_mm = s[imin] + a.dot(centroid_mm);
  r.axis_max_mm = s[imax] + a.dot(centroid_mm);
  r.axial_length_mm = s[imax] - s[imin];
  r.maximum_length_mm = r.axial_length_mm;
  r.direction = a;
  r.end_low_mm = P.row(imin).transpose();
  r.end_high_mm = P.row(imax).transpose();
  const double theta = options.max_tilt_deg * kPi / 180;
  if (theta == 0) return r;

  // Candidates: only points within 2 r tan(theta) of an end can touch a tilted plane.
  const double delta = 2 * r_perp * std::tan(theta);
  std::vector<Eigen::Index> top, bottom;
  for (Eigen::Index i = 0; i < n; ++i) {
    if (s[i] >= s[imax] - delta) top.push_back(i);
    if (s[i] <= s[imin] + delta) bottom.push_back(i);
  }
  const double cos_t = std::cos(theta);
  double best = r.axial_length_mm;
  Eigen::Index bp = imax, bq = imin;
  for (Eigen::Index p : top) {
    const Eigen::Vector3d vp = P.row(p).transpose();
    for (Eigen::Index q : bottom) {
      const Eigen::Vector3d w = vp - P.row(q).transpose();
      const double len = w.norm();
      if (!(len > best)) continue;  // the value never exceeds |w|
      const double c = a.dot(w) / len;
      double value;
      if (c >= cos_t) {
        value = len;  // w itself is inside the cone
      } else {
        // Best direction on the cone boundary: cos(angle(w, a) - theta).
        const double angle = std::acos(std::clamp(c, -1.0, 1.0));
        value = len * std::cos(std::min(angle - theta, kPi / 2));
      }
      if (value > best) {
        best = value;
        bp = p;
        bq = q;
      }
    }
  }
  r.n_candidate_pairs = static_cast<std::int64_t>(top.size()) * static_cast<std::int64_t>(bottom.size());
  r.maximum_length_mm = best;
  r.end_high_mm = P.row(bp).transpose();
  r.end_low_mm = P.row(bq).transpose();
  const Eigen::Vector3d w = r.end_high_mm - r.end_low_mm;
  if (bp == imax && bq == imin && best == r.axial_length_mm) {
    r.direction = a;
  } else if (a.dot(w) >= cos_t * w.norm()) {
    r.direction = w.normalized();
  } else {
    // The direction on the cone boundary in the plane of a and w.
    Eigen::Vector3d e = w - a.dot(w) * a;
    e = e.norm() > 0 ? e.normalized() : Eigen::Vector3d(a.unitOrthogonal());
    r.direction = (std::cos(theta) * a + std::sin(theta) * e).normalized();
    r.at_tilt_limit = true;
  }
  r.tilt_deg = std::acos(std::clamp(r.direction.dot(a), -1.0, 1.0)) * 180 / kPi;
  return r;
}

// ---------------------------------------------------------------------------------------------

SectionResult plane_section(const TriMesh& mesh, const Eigen::Vector3d& point_mm, const Eigen::Vector3d& e1,
                            const Eigen::Vector3d& e2) {
  const std::string what = "morpho::plane_section";
  validate(mesh, what + ": mesh");
  if (!point_mm.allFinite() || !e1.allFinite() || !e2.allFinite() || std::abs(e1.norm() - 1) > 1e-9 ||
      std::abs(e2.norm() - 1) > 1e-9 || std::abs(e1.dot(e2)) > 1e-9) {
    throw InvalidInput(what + ": e1 and e2 must be finite orthonormal vectors");
  }
  SectionResult r;
  r.point_mm = point_mm;
  r.e1 = e1;
  r.e2 = e2;
  r.normal = e1.cross(e2).normalized();
  const Eigen::Index nv = mesh.V.rows();
  Eigen::VectorXd sd(nv);
  for (Eigen::Index i = 0; i < nv; ++i) sd[i] = r.normal.dot(mesh.V.row(i).transpose() - point_mm);

  // Crossing points keyed by their edge (so neighbouring faces share them exactly).
  std::unordered_map<std::uint64_t, int> node_of_edge;
  std::vector<Eigen::Vector3d> node_point;
  std::vector<std::vector<int>> node_links;
  auto node = [&](std::int32_t i, std::int32_t j) {
    const std::uint64_t key = (static_cast<std::uint64_t>(std::min(i, j)) << 32) | static_cast<std::uint32_t>(std::max(i, j));
    auto [it, inserted] = node_of_edge.try_emplace(key, static_cast<int>(node_point.size()));
    if (inserted) {
      // i below (sd < 0), j above or on the plane.
      const std::int32_t lo = sd[i] < 0 ? i : j, hi = sd[i] < 0 ? j : i;
      const double t = sd[lo] / (sd[lo] - sd[hi]);
      const Eigen::Vector3d a = mesh.V.row(lo).transpose(), b = mesh.V.row(hi).transpose();
      node_point.push_back(sd[hi] == 0 ? b : Eigen::Vector3d(a + t * (b - a)));
      node_links.emplace_back();
    }
    return it->second;
  };
  for (Eigen::Index f = 0; f < mesh.F.rows(); ++f) {
    int ends[2], n_ends = 0;
    for (int k = 0; k < 3; ++k) {
      const std::int32_t i = mesh.F(f, k), j = mesh.F(f, (k + 1) % 3);
      if ((sd[i] < 0) != (sd[j] < 0)) ends[n_ends++] = node(i, j);
    }
    if (n_ends == 2 && ends[0] != ends[1]) {
      node_links[ends[0]].push_back(ends[1]);
      node_links[ends[1]].push_back(ends[0]);
    }
  }
  const int n_nodes = static_cast<int>(node_point.size());
  if (n_nodes == 0) {
    r.diagnostics.push_back({"section.empty", "the plane does not cut the mesh"});
    return r;
  }
  int n_non_manifold = 0;
  for (const auto& links : node_links) n_non_manifold += links.size() > 2;
  if (n_non_manifold > 0) {
    r.diagnostics.push_back({"section.non_manifold", std::to_string(n_non_manifold) +
                                                         " section points on edges shared by more than two faces: "
                                                         "the loops there are chained arbitrarily"});
  }

  // Walk chains (from dangling ends first), then cycles; node order = face order: deterministic.
  std::vector<std::vector<bool>> used(static_cast<std::size_t>(n_nodes));
  for (int i = 0; i < n_nodes; ++i) used[i].assign(node_links[i].size(), false);
  auto take_link = [&](int from, int to) {
    for (std::size_t k = 0; k < node_links[to].size(); ++k) {
      if (node_links[to][k] == from && !used[to][k]) {
        used[to][k] = true;
        return;
      }
    }
  };
  auto walk = [&](int start) {
    SectionLoop loop;
    int cur = start;
    loop.points_mm.push_back(node_point[cur]);
    while (true) {
      int next = -1;
      for (std::size_t k = 0; k < node_links[cur].size(); ++k) {
        if (!used[cur][k]) {
          used[cur][k] = true;
          next = node_links[cur][k];
          break;
        }
      }
      if (next < 0) break;
      take_link(cur, next);
      if (next == start) {
        loop.closed = true;
        break;
      }
      loop.points_mm.push_back(node_point[next]);
      cur = next;
    }
    return loop;
  };
  std::vector<SectionLoop> closed, open;
  for (int pass = 0; pass < 2; ++pass) {
    for (int i = 0; i < n_nodes; ++i) {
      const bool dangling = node_links[i].size() % 2 == 1;
      if (pass == 0 && !dangling) continue;
      while (std::find(used[i].begin(), used[i].end(), false) != used[i].end()) {
        SectionLoop loop = walk(i);
        if (loop.points_mm.size() >= 2 || loop.closed) (loop.closed ? closed : open).push_back(std::move(loop));
      }
    }
  }
  auto measure = [&](SectionLoop& loop) {
    const std::size_t m = loop.points_mm.size();
    double perimeter = 0, area2 = 0;
    for (std::size_t k = 0; k + 1 < m + (loop.closed ? 1 : 0); ++k) {
      const Eigen::Vector3d& a = loop.points_mm[k];
      const Eigen::Vector3d& b = loop.points_mm[(k + 1) % m];
      perimeter += (b - a).norm();
      if (loop.closed) {
        const Vec2 pa(e1.dot(a - point_mm), e2.dot(a - point_mm)), pb(e1.dot(b - point_mm), e2.dot(b - point_mm));
        area2 += pa.x() * pb.y() - pa.y() * pb.x();
      }
    }
    loop.perimeter_mm = perimeter;
    loop.area_mm2 = std::abs(area2) / 2;
  };
  for (SectionLoop& l : closed) measure(l);
  for (SectionLoop& l : open) measure(l);
  std::stable_sort(closed.begin(), closed.end(),
                   [](const SectionLoop& a, const SectionLoop& b) { return a.area_mm2 > b.area_mm2; });
  std::stable_sort(open.begin(), open.end(),
                   [](const SectionLoop& a, const SectionLoop& b) { return a.perimeter_mm > b.perimeter_mm; });
  if (!open.empty()) {
    r.diagnostics.push_back({"section.open_chain", std::to_string(open.size()) +
                                                       " section chains end at a boundary (the mesh has holes at "
                                                       "this level): they are not part of the circumference"});
  }
  r.loops = std::move(closed);
  const bool any_closed = !r.loops.empty();
  r.loops.insert(r.loops.end(), open.begin(), open.end());
  if (!any_closed) return r;
  r.outer = 0;
  const SectionLoop& outer = r.loops[0];
  r.perimeter_mm = outer.perimeter_mm;
  r.area_mm2 = outer.area_mm2;
  std::vector<Vec2> q;
  q.reserve(outer.points_mm.size());
  for (const Eigen::Vector3d& p : outer.points_mm) q.emplace_back(e1.dot(p - point_mm), e2.dot(p - point_mm));
  double min1 = INFINITY, max1 = -INFINITY, min2 = INFINITY, max2 = -INFINITY;
  for (const Vec2& p : q) {
    min1 = std::min(min1, p.x());
    max1 = std::max(max1, p.x());
    min2 = std::min(min2, p.y());
    max2 = std::max(max2, p.y());
  }
  r.diameter_e1_mm = max1 - min1;
  r.diameter_e2_mm = max2 - min2;
  const std::vector<Vec2> hull = convex_hull(q);
  const std::size_t h = hull.size();
  for (std::size_t k = 0; k < h; ++k) r.hull_perimeter_mm += (hull[(k + 1) % h] - hull[k]).norm();
  // Widths: the max over hull vertex pairs; the min over hull edges of the farthest vertex
  // (the minimum width of a convex polygon is attained with one jaw on an edge).
  for (std::size_t i = 0; i < h; ++i)
    for (std::size_t j = i + 1; j < h; ++j) r.max_diameter_mm = std::max(r.max_diameter_mm, (hull[i] - hull[j]).norm());
  r.min_diameter_mm = h >= 3 ? INFINITY : r.max_diameter_mm;
  for (std::size_t i = 0; i < h && h >= 3; ++i) {
    const Vec2 a = hull[i], b = hull[(i + 1) % h];
    const double len = (b - a).norm();
    if (!(len > 0)) continue;
    double far = 0;
    for (const Vec2& p : hull) far = std::max(far, std::abs(cross2(a, b, p)) / len);
    r.min_diameter_mm = std::min(r.min_diameter_mm, far);
  }
  return r;
}

// ---------------------------------------------------------------------------------------------

std::vector<std::int64_t> points_within(const Points3& P, const Eigen::Vector3d& center_mm, double radius_mm) {
  if (!center_mm.allFinite() || !(radius_mm > 0) || !std::isfinite(radius_mm)) {
    throw InvalidInput("morpho::points_within: the centre must be finite and the radius finite and > 0");
  }
  std::vector<std::int64_t> rows;
  const double r2 = radius_mm * radius_mm;
  for (Eigen::Index i = 0; i < P.rows(); ++i) {
    if ((P.row(i).transpose() - center_mm).squaredNorm() <= r2) rows.push_back(i);
  }
  return rows;
}

// ---------------------------------------------------------------------------------------------

LongBoneResult measure_long_bone(const TriMesh& mesh, const LongBoneOptions& options) {
  if (!(options.section_level > 0 && options.section_level < 1)) {
    throw InvalidInput("morpho::measure_long_bone: LongBoneOptions::section_level must be in (0, 1), got " +
                       std::to_string(options.section_level));
  }
  LongBoneResult r;
  r.pose = mesh_pose(mesh, options.pose);
  BoardLengthOptions length = options.length;
  if (!length.axis) length.axis = r.pose.axes.row(0).transpose();
  // Only vertices used by faces belong to the surface.
  std::vector<bool> used(static_cast<std::size_t>(mesh.n_vertices()), false);
  for (Eigen::Index f = 0; f < mesh.F.rows(); ++f)
    for (int k = 0; k < 3; ++k) used[static_cast<std::size_t>(mesh.F(f, k))] = true;
  Points3 P(std::count(used.begin(), used.end(), true), 3);
  for (Eigen::Index i = 0, row = 0; i < mesh.n_vertices(); ++i)
    if (used[static_cast<std::size_t>(i)]) P.row(row++) = mesh.V.row(i);
  r.length = board_length(P, r.pose.centroid_mm, length);
  r.section_level = options.section_level;
  const Eigen::Vector3d a = r.length.axis;
  const double level = r.length.axis_min_mm + options.section_level * r.length.axial_length_mm;
  // The plane point: the centroid moved along the axis to the level.
  const Eigen::Vector3d point = r.pose.centroid_mm + (level - a.dot(r.pose.centroid_mm)) * a;
  Eigen::Vector3d e1 = r.pose.axes.row(1).transpose();
  e1 -= a.dot(e1) * a;
  if (e1.norm() < 1e-6) {
    e1 = r.pose.axes.row(2).transpose();
    e1 -= a.dot(e1) * a;
  }
  e1.normalize();
  const Eigen::Vector3d e2 = a.cross(e1).normalized();
  r.midshaft = plane_section(mesh, point, e1, e2);
  r.diagnostics = r.pose.diagnostics;
  if (r.length.at_tilt_limit) {
    r.diagnostics.push_back({"length.at_tilt_limit",
                             "the maximum length lies at the tilt limit of the board axis: the axis may not be the "
                             "bone's long axis"});
  }
  r.diagnostics.insert(r.diagnostics.end(), r.midshaft.diagnostics.begin(), r.midshaft.diagnostics.end());
  return r;
}

}  // namespace osteon::morpho
