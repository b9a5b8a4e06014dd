#include "osteon/metrics/curvature.h"

#include "detail/neumaier_sum.h"

#include "osteon/core/validate.h"

#include <Eigen/Geometry>
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>
#include <string>

namespace osteon::metrics {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr double kPi = 3.14159265358979323846;

// Per-face quantities, computed once and read by the three vertices of the face.
struct FaceGeometry {
  double angle[3] = {0, 0, 0};  // interior angle at each corner [rad]
  double cot[3] = {0, 0, 0};    // its cotangent
  double area_mm2 = 0;
  Eigen::Vector3d unit_normal = Eigen::Vector3d::Zero();
  bool degenerate = false;      // zero area to rounding: no angles or cotangents to trust
};

// |cross| below this fraction of the longest edge squared is a collinear triple to rounding
// (an angle below ~1e-12 rad); cotangents there are meaningless.
constexpr double kDegenerateSine = 1e-12;

FaceGeometry face_geometry(const Eigen::Vector3d p[3]) {
  FaceGeometry g;
  const Eigen::Vector3d n = (p[1] - p[0]).cross(p[2] - p[0]);
  const double cross_norm = n.norm();
  double longest_sq = 0;
  for (int k = 0; k < 3; ++k) longest_sq = std::max(longest_sq, (p[(k + 1) % 3] - p[k]).squaredNorm());
  g.area_mm2 = 0.5 * cross_norm;
  if (!(cross_norm > kDegenerateSine * longest_sq)) {
    g.degenerate = true;
    return g;
  }
  g.unit_normal = n / cross_norm;
  for (int k = 0; k < 3; ++k) {
    const Eigen::Vector3d u = p[(k + 1) % 3] - p[k], v = p[(k + 2) % 3] - p[k];
    // atan2 of |u×v| and u·v is accurate for every angle, acos(u·v/|u||v|) is not near 0 and π.
    const double s = u.cross(v).norm(), c = u.dot(v);
    g.angle[k] = std::atan2(s, c);
    g.cot[k] = c / s;
  }
  return g;
}

struct HalfEdge {
  std::int32_t lo, hi;
  bool forward;  // walked lo -> hi by its face
};

// Deterministic tangent frame: the coordinate axis least aligned with n, projected.
void tangent_frame(const Eigen::Vector3d& n, Eigen::Vector3d& t1, Eigen::Vector3d& t2) {
  Eigen::Index axis = 0;
  for (Eigen::Index i = 1; i < 3; ++i) {
    if (std::abs(n[i]) < std::abs(n[axis])) axis = i;
  }
  const Eigen::Vector3d e = Eigen::Vector3d::Unit(axis);
  t1 = (e - e.dot(n) * n).normalized();
  t2 = n.cross(t1);
}

ValueSummary weighted_summary(const std::vector<double>& values, const Eigen::VectorXd& weights) {
  const Eigen::Map<const Eigen::VectorXd> x(values.data(), static_cast<Eigen::Index>(values.size()));
  return summarize(x, &weights);
}

}  // namespace

std::string_view to_string(CurvatureStatus status) {
  switch (status) {
    case CurvatureStatus::Interior: return "interior";
    case CurvatureStatus::Isolated: return "isolated";
    case CurvatureStatus::Boundary: return "boundary";
    case CurvatureStatus::NonManifold: return "non_manifold";
    case CurvatureStatus::InconsistentOrientation: return "inconsistent_orientation";
    case CurvatureStatus::Degenerate: return "degenerate";
  }
  return "unknown";
}

CurvatureResult vertex_curvature(const TriMesh& mesh, const CurvatureOptions& options) {
  const std::string name = options.name.empty() ? std::string("mesh") : "mesh '" + options.name + "'";
  validate(mesh, "metrics::vertex_curvature: " + name);
  const Points3& V = mesh.V;
  const Triangles& F = mesh.F;
  const Eigen::Index n_v = V.rows(), n_f = F.rows();
  const bool masked = !selects_everything(options.faces);
  const std::vector<bool> face_selected =
      selection_mask(options.faces, n_f, "metrics::vertex_curvature: CurvatureOptions::faces");

  // Faces with a repeated index carry no geometry and no edge (as in mesh_topology).
  std::vector<char> face_used(static_cast<std::size_t>(n_f), 0);
  for (Eigen::Index f = 0; f < n_f; ++f) {
    face_used[static_cast<std::size_t>(f)] = F(f, 0) != F(f, 1) && F(f, 1) != F(f, 2) && F(f, 0) != F(f, 2);
  }

  std::vector<FaceGeometry> faces(static_cast<std::size_t>(n_f));
  tbb::parallel_for(tbb::blocked_range<Eigen::Index>(0, n_f, 4096), [&](const tbb::blocked_range<Eigen::Index>& r) {
    for (Eigen::Index f = r.begin(); f < r.end(); ++f) {
      if (!face_used[static_cast<std::size_t>(f)]) continue;
      const Eigen::Vector3d p[3] = {V.row(F(f, 0)).transpose(), V.row(F(f, 1)).transpose(), V.row(F(f, 2)).transpose()};
      faces[static_cast<std::size_t>(f)] = face_geometry(p);
    }
  });

  // Vertex -> incident faces (CSR, faces in increasing index: the summation order).
  std::vector<std::int64_t> offset(static_cast<std::size_t>(n_v) + 1, 0);
  for (Eigen::Index f = 0; f < n_f; ++f) {
    if (!face_used[static_cast<std::size_t>(f)]) continue;
    for (int k = 0; k < 3; ++k) ++offset[static_cast<std::size_t>(F(f, k)) + 1];
  }
  std::partial_sum(offset.begin(), offset.end(), offset.begin());
  std::vector<std::int32_t> incident(static_cast<std::size_t>(offset.back()));
  {
    std::vector<std::int64_t> fill(offset.begin(), offset.end() - 1);
    for (Eigen::Index f = 0; f < n_f; ++f) {
      if (!face_used[static_cast<std::size_t>(f)]) continue;
      for (int k = 0; k < 3; ++k) {
        incident[static_cast<std::size_t>(fill[static_cast<std::size_t>(F(f, k))]++)] = static_cast<std::int32_t>(f);
      }
    }
  }

  CurvatureResult result;
  result.status.assign(static_cast<std::size_t>(n_v), CurvatureStatus::Interior);
  std::vector<CurvatureStatus>& status = result.status;
  auto mark = [&](std::int32_t v, CurvatureStatus s) {
    // Keep the first condition in the documented order (enum order after Interior).
    CurvatureStatus& current = status[static_cast<std::size_t>(v)];
    if (current == CurvatureStatus::Interior || s < current) current = s;
  };

  // Edge classification through sorted half-edges.
  std::vector<HalfEdge> half_edges;
  half_edges.reserve(static_cast<std::size_t>(3 * n_f));
  for (Eigen::Index f = 0; f < n_f; ++f) {
    if (!face_used[static_cast<std::size_t>(f)]) continue;
    for (int k = 0; k < 3; ++k) {
      const std::int32_t a = F(f, k), b = F(f, (k + 1) % 3);
      half_edges.push_back({std::min(a, b), std::max(a, b), a < b});
    }
  }
  std::sort(half_edges.begin(), half_edges.end(), [](const HalfEdge& x, const HalfEdge& y) {
    return x.lo != y.lo ? x.lo < y.lo : (x.hi != y.hi ? x.hi < y.hi : x.forward < y.forward);
  });
  for (std::size_t begin = 0; begin < half_edges.size();) {
    std::size_t end = begin + 1;
    while (end < half_edges.size() && half_edges[end].lo == half_edges[begin].lo &&
           half_edges[end].hi == half_edges[begin].hi) {
      ++end;
    }
    const HalfEdge& e = half_edges[begin];
    const std::size_t uses = end - begin;
    CurvatureStatus s = CurvatureStatus::Interior;
    if (uses == 1) {
      s = CurvatureStatus::Boundary;
    } else if (uses > 2) {
      s = CurvatureStatus::NonManifold;
    } else if (half_edges[begin].forward == half_edges[begin + 1].forward) {
      s = CurvatureStatus::InconsistentOrientation;
    }
    if (s != CurvatureStatus::Interior) {
      mark(e.lo, s);
      mark(e.hi, s);
    }
    begin = end;
  }
  for (Eigen::Index v = 0; v < n_v; ++v) {
    if (offset[static_cast<std::size_t>(v)] == offset[static_cast<std::size_t>(v) + 1]) {
      mark(static_cast<std::int32_t>(v), CurvatureStatus::Isolated);
    }
  }
  for (Eigen::Index f = 0; f < n_f; ++f) {
    if (!face_used[static_cast<std::size_t>(f)] || !faces[static_cast<std::size_t>(f)].degenerate) continue;
    for (int k = 0; k < 3; ++k) mark(F(f, k), CurvatureStatus::Degenerate);
  }

  result.mean_curvature_per_mm = Eigen::VectorXd::Constant(n_v, kNaN);
  result.gaussian_curvature_per_mm2 = Eigen::VectorXd::Constant(n_v, kNaN);
  result.k1_per_mm = Eigen::VectorXd::Constant(n_v, kNaN);
  result.k2_per_mm = Eigen::VectorXd::Constant(n_v, kNaN);
  result.direction1 = Points3::Constant(n_v, 3, kNaN);
  result.direction2 = Points3::Constant(n_v, 3, kNaN);
  result.normal = Points3::Constant(n_v, 3, kNaN);
  result.mixed_area_mm2 = Eigen::VectorXd::Zero(n_v);
  std::vector<double> angle_defect(static_cast<std::size_t>(n_v), 0.0);
  // The part of each mixed area inside the selected faces, and whether a selected face uses it.
  std::vector<double> selected_area(static_cast<std::size_t>(n_v), 0.0);
  std::vector<char> in_selection(static_cast<std::size_t>(n_v), 0);

  tbb::parallel_for(tbb::blocked_range<Eigen::Index>(0, n_v, 1024), [&](const tbb::blocked_range<Eigen::Index>& r) {
    std::vector<std::int32_t> fan_parent;
    for (Eigen::Index i = r.begin(); i < r.end(); ++i) {
      const auto first = static_cast<std::size_t>(offset[static_cast<std::size_t>(i)]);
      const auto last = static_cast<std::size_t>(offset[static_cast<std::size_t>(i) + 1]);
      if (first == last) continue;
      const Eigen::Vector3d xi = V.row(i).transpose();

      // Mixed area (also at vertices whose curvature is undefined: the areas partition the surface).
      detail::NeumaierSum mixed_area, region_area;
      Eigen::Vector3d normal_sum = Eigen::Vector3d::Zero();
      for (std::size_t n = first; n < last; ++n) {
        const std::int32_t f = incident[n];
        const FaceGeometry& g = faces[static_cast<std::size_t>(f)];
        const int ci = F(f, 0) == i ? 0 : (F(f, 1) == i ? 1 : 2);
        const int cj = (ci + 1) % 3, ck = (ci + 2) % 3;
        const bool selected = face_selected[static_cast<std::size_t>(f)];
        if (selected) in_selection[static_cast<std::size_t>(i)] = 1;
        double piece = 0;
        if (g.degenerate) {
          piece = g.area_mm2 / 3;  // zero to rounding; keeps Σ A_i = area exact in form
        } else {
          normal_sum += g.angle[ci] * g.unit_normal;
          const double half_pi = 0.5 * kPi;
          if (g.angle[ci] > half_pi) {
            piece = 0.5 * g.area_mm2;
          } else if (g.angle[cj] > half_pi || g.angle[ck] > half_pi) {
            piece = 0.25 * g.area_mm2;
          } else {
            const Eigen::Vector3d xj = V.row(F(f, cj)).transpose(), xk = V.row(F(f, ck)).transpose();
            // Voronoi part: edge ij is opposite corner k, edge ik opposite corner j.
            piece = 0.125 * ((xi - xj).squaredNorm() * g.cot[ck] + (xi - xk).squaredNorm() * g.cot[cj]);
          }
        }
        mixed_area.add(piece);
        if (selected) region_area.add(piece);
      }
      const double area_i = mixed_area.value();
      result.mixed_area_mm2[i] = area_i;
      selected_area[static_cast<std::size_t>(i)] = masked ? region_area.value() : area_i;
      if (normal_sum.norm() > 0) result.normal.row(i) = normal_sum.normalized().transpose();
      if (status[static_cast<std::size_t>(i)] != CurvatureStatus::Interior) continue;

      // A closed fan: every incident edge has two faces; check they form one cycle, not several
      // cycles pinched at i (two cones touching at their tips).
      const std::size_t m = last - first;
      fan_parent.resize(m);
      std::iota(fan_parent.begin(), fan_parent.end(), 0);
      auto root = [&](std::int32_t x) {
        while (fan_parent[static_cast<std::size_t>(x)] != x) x = fan_parent[static_cast<std::size_t>(x)];
        return x;
      };
      for (std::size_t a = 0; a < m; ++a) {
        for (std::size_t b = a + 1; b < m; ++b) {
          const std::int32_t fa = incident[first + a], fb = incident[first + b];
          int shared = 0;
          for (int ka = 0; ka < 3; ++ka) {
            for (int kb = 0; kb < 3; ++kb) shared += (F(fa, ka) == F(fb, kb)) ? 1 : 0;
          }
          if (shared >= 2) {
            const std::int32_t ra = root(static_cast<std::int32_t>(a)), rb = root(static_cast<std::int32_t>(b));
            fan_parent[static_cast<std::size_t>(std::max(ra, rb))] = std::min(ra, rb);
          }
        }
      }
      bool single_fan = true;
      for (std::size_t a = 1; a < m; ++a) single_fan = single_fan && root(static_cast<std::int32_t>(a)) == 0;
      // A closed fan of two faces is a fold (two copies of one triangle, back to back), not a disk.
      if (!single_fan || m < 3) {
        status[static_cast<std::size_t>(i)] = CurvatureStatus::NonManifold;
        continue;
      }

      if (!(normal_sum.norm() > 0)) {
        // Angle-weighted face normals that cancel: a star that folds back onto itself has no tangent plane.
        status[static_cast<std::size_t>(i)] = CurvatureStatus::Degenerate;
        continue;
      }
      const Eigen::Vector3d n = normal_sum.normalized();
      Eigen::Vector3d laplacian = Eigen::Vector3d::Zero();
      detail::NeumaierSum angle_sum;
      for (std::size_t q = first; q < last; ++q) {
        const std::int32_t f = incident[q];
        const FaceGeometry& g = faces[static_cast<std::size_t>(f)];
        const int ci = F(f, 0) == i ? 0 : (F(f, 1) == i ? 1 : 2);
        const int cj = (ci + 1) % 3, ck = (ci + 2) % 3;
        const Eigen::Vector3d xj = V.row(F(f, cj)).transpose(), xk = V.row(F(f, ck)).transpose();
        laplacian += g.cot[ck] * (xi - xj) + g.cot[cj] * (xi - xk);
        angle_sum.add(g.angle[ci]);
      }
      const Eigen::Vector3d mean_curvature_normal = laplacian / (2 * area_i);  // = 2 H n
      const double H = 0.5 * mean_curvature_normal.dot(n);
      const double defect = 2 * kPi - angle_sum.value();
      const double K = defect / area_i;
      const double delta = std::sqrt(std::max(H * H - K, 0.0));
      angle_defect[static_cast<std::size_t>(i)] = defect;
      result.mean_curvature_per_mm[i] = H;
      result.gaussian_curvature_per_mm2[i] = K;
      result.k1_per_mm[i] = H + delta;
      result.k2_per_mm[i] = H - delta;

      // Curvature tensor B = [[H + p, q], [q, H − p]] in the frame (t1, t2): the normal
      // curvature along unit tangent (cos t, sin t) is H + p cos 2t + q sin 2t.
      Eigen::Vector3d t1, t2;
      tangent_frame(n, t1, t2);
      double m11 = 0, m12 = 0, m22 = 0, b1 = 0, b2 = 0;
      for (std::size_t q = first; q < last; ++q) {
        const std::int32_t f = incident[q];
        const FaceGeometry& g = faces[static_cast<std::size_t>(f)];
        const int ci = F(f, 0) == i ? 0 : (F(f, 1) == i ? 1 : 2);
        for (const int cn : {(ci + 1) % 3, (ci + 2) % 3}) {
          // Each edge ij is met in both of its faces, each adding its own area: Taubin's weight.
          const Eigen::Vector3d e = V.row(F(f, cn)).transpose() - xi;
          const Eigen::Vector3d tangential = e - e.dot(n) * n;
          const double length = tangential.norm();
          if (!(length > 0)) continue;
          const double kappa = -2 * n.dot(e) / e.squaredNorm();
          const double c = tangential.dot(t1) / length, s = tangential.dot(t2) / length;
          const double c2 = c * c - s * s, s2 = 2 * c * s, w = g.area_mm2;
          m11 += w * c2 * c2;
          m12 += w * c2 * s2;
          m22 += w * s2 * s2;
          b1 += w * c2 * (kappa - H);
          b2 += w * s2 * (kappa - H);
        }
      }
      const double det = m11 * m22 - m12 * m12;
      double p = 0, qq = 0;
      if (det > 1e-12 * (m11 + m22) * (m11 + m22)) {
        p = (m22 * b1 - m12 * b2) / det;
        qq = (m11 * b2 - m12 * b1) / det;
      }
      const double phi = 0.5 * std::atan2(qq, p);  // 0 at an umbilic: t1, deterministic
      Eigen::Vector3d d1 = std::cos(phi) * t1 + std::sin(phi) * t2;
      Eigen::Index largest = 0;
      for (Eigen::Index c = 1; c < 3; ++c) {
        if (std::abs(d1[c]) > std::abs(d1[largest])) largest = c;
      }
      if (d1[largest] < 0) d1 = -d1;
      result.direction1.row(i) = d1.transpose();
      result.direction2.row(i) = n.cross(d1).transpose();
    }
  });

  // Counts, integrals and summaries, in vertex order.
  std::vector<double> H, K, k1, k2;
  std::vector<double> weights;
  detail::NeumaierSum total_k, total_h, defined_area;
  for (Eigen::Index i = 0; i < n_v; ++i) {
    switch (status[static_cast<std::size_t>(i)]) {
      case CurvatureStatus::Interior: ++result.n_defined; break;
      case CurvatureStatus::Isolated: ++result.n_isolated; continue;
      case CurvatureStatus::Boundary: ++result.n_boundary; continue;
      case CurvatureStatus::NonManifold: ++result.n_non_manifold; continue;
      case CurvatureStatus::InconsistentOrientation: ++result.n_inconsistent; continue;
      case CurvatureStatus::Degenerate: ++result.n_degenerate; continue;
    }
    if (!in_selection[static_cast<std::size_t>(i)]) continue;
    ++result.n_selected_defined;
    const double a = selected_area[static_cast<std::size_t>(i)];
    H.push_back(result.mean_curvature_per_mm[i]);
    K.push_back(result.gaussian_curvature_per_mm2[i]);
    k1.push_back(result.k1_per_mm[i]);
    k2.push_back(result.k2_per_mm[i]);
    weights.push_back(a);
    // Under a mask: K_i times the vertex's share of the region (its whole angle defect without).
    total_k.add(masked ? result.gaussian_curvature_per_mm2[i] * a : angle_defect[static_cast<std::size_t>(i)]);
    total_h.add(result.mean_curvature_per_mm[i] * a);
    defined_area.add(a);
  }
  for (const char v : in_selection) result.n_selected_vertices += v ? 1 : 0;
  result.total_gaussian_curvature = total_k.value();
  result.total_mean_curvature_mm = total_h.value();
  result.defined_area_mm2 = defined_area.value();
  const Eigen::Map<const Eigen::VectorXd> w(weights.data(), static_cast<Eigen::Index>(weights.size()));
  const Eigen::VectorXd weight_vector = w;
  result.mean_curvature_per_mm_summary = weighted_summary(H, weight_vector);
  result.gaussian_curvature_per_mm2_summary = weighted_summary(K, weight_vector);
  result.k1_per_mm_summary = weighted_summary(k1, weight_vector);
  result.k2_per_mm_summary = weighted_summary(k2, weight_vector);

  if (masked && result.n_selected_defined == 0) {
    result.diagnostics.push_back({"curvature.empty_selection",
                                  "CurvatureOptions::faces leaves no vertex with a defined curvature (" +
                                      std::to_string(result.n_selected_vertices) +
                                      " vertices selected): the summaries are empty (count 0)"});
  }
  const std::int64_t referenced = n_v - result.n_isolated;
  const std::int64_t undefined = referenced - result.n_defined;
  if (result.n_defined == 0 && referenced > 0) {
    result.diagnostics.push_back({"curvature.none_defined", "curvature undefined at every vertex"});
  }
  if (undefined > 0) {
    std::string text = "curvature undefined at " + std::to_string(undefined) + " of " + std::to_string(referenced) +
                       " vertices:";
    const std::pair<std::int64_t, const char*> parts[] = {
        {result.n_boundary, "on a boundary"},
        {result.n_non_manifold, "non-manifold"},
        {result.n_inconsistent, "next to an inconsistently oriented edge"},
        {result.n_degenerate, "on a zero-area face"}};
    bool first_part = true;
    for (const auto& [count, what] : parts) {
      if (count == 0) continue;
      text += std::string(first_part ? " " : ", ") + std::to_string(count) + " " + what;
      first_part = false;
    }
    result.diagnostics.push_back({"curvature.undefined_vertices", text});
  }
  return result;
}

}  // namespace osteon::metrics
