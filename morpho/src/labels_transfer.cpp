// Labels onto meshes: transfer, point sets, anchoring, authoring (docs/morpho.md, "Labels").
//
// A region is re-cut on every target: its boundary loops are resampled far below the target's
// edge length, projected onto it (metrics::SurfaceIndex, exact closest points) and traced as a
// connected curve whose every segment lies inside one face (consecutive samples in different
// faces are joined through the faces between them, crossing each shared edge once). The pieces
// of the curve inside a face ("chords", from edge to edge) split it exactly; the area on the
// curve's left is the sum of the polygons formed by the chords and the face's boundary walked
// counter-clockwise. Faces the curve does not cross take the side of the face-connected piece
// of the surface they belong to. So the region's area is the exact area of the target surface
// inside the traced curve, whatever the triangulation.
#include "osteon/morpho/labels.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <functional>
#include <map>
#include <numeric>
#include <queue>
#include <unordered_map>

#include "osteon/core/error.h"
#include "osteon/metrics/surface_index.h"
#include "osteon/morpho/pose.h"

namespace osteon::morpho {
namespace {

using Vec = Eigen::Vector3d;

Vec row(const Points3& P, Eigen::Index i) { return P.row(i).transpose(); }

// The target mesh with what tracing needs: exact closest points, face normals and areas, and
// the neighbour across each edge (-1 at a boundary or non-manifold edge).
struct Surface {
  const TriMesh& mesh;
  metrics::SurfaceIndex index;
  std::vector<Vec> normal, centroid;
  std::vector<double> area;
  std::vector<std::array<std::int64_t, 3>> nbr;
  double median_edge = 0, total_area = 0, scale = 1;

  explicit Surface(const TriMesh& m) : mesh(m), index(m) {
    const Eigen::Index nf = m.n_faces();
    normal.resize(static_cast<std::size_t>(nf));
    centroid.resize(static_cast<std::size_t>(nf));
    area.resize(static_cast<std::size_t>(nf));
    nbr.assign(static_cast<std::size_t>(nf), {-1, -1, -1});
    std::vector<double> edges;
    edges.reserve(static_cast<std::size_t>(3 * nf));
    std::vector<std::array<std::int64_t, 4>> keys;  // (min, max, face, k)
    keys.reserve(static_cast<std::size_t>(3 * nf));
    for (Eigen::Index f = 0; f < nf; ++f) {
      const Vec a = corner(f, 0), b = corner(f, 1), c = corner(f, 2);
      const Vec cr = (b - a).cross(c - a);
      const double len = cr.norm();
      area[static_cast<std::size_t>(f)] = 0.5 * len;
      normal[static_cast<std::size_t>(f)] = len > 0 ? Vec(cr / len) : Vec::Zero();
      centroid[static_cast<std::size_t>(f)] = (a + b + c) / 3;
      total_area += 0.5 * len;
      for (int k = 0; k < 3; ++k) {
        const std::int64_t u = m.F(f, k), v = m.F(f, (k + 1) % 3);
        edges.push_back((corner(f, k) - corner(f, (k + 1) % 3)).norm());
        if (u != v) keys.push_back({std::min(u, v), std::max(u, v), f, k});
      }
    }
    std::sort(keys.begin(), keys.end());
    for (std::size_t i = 0; i < keys.size();) {
      std::size_t j = i;
      while (j < keys.size() && keys[j][0] == keys[i][0] && keys[j][1] == keys[i][1]) ++j;
      if (j - i == 2) {
        nbr[static_cast<std::size_t>(keys[i][2])][static_cast<std::size_t>(keys[i][3])] = keys[i + 1][2];
        nbr[static_cast<std::size_t>(keys[i + 1][2])][static_cast<std::size_t>(keys[i + 1][3])] = keys[i][2];
      }
      i = j;
    }
    if (!edges.empty()) {
      std::nth_element(edges.begin(), edges.begin() + static_cast<std::ptrdiff_t>(edges.size() / 2), edges.end());
      median_edge = edges[edges.size() / 2];
    }
    scale = std::max(1.0, index.bounding_box().diagonal_mm());
  }

  Vec corner(Eigen::Index f, int k) const { return mesh.V.row(mesh.F(f, k)).transpose(); }

  // Closest points and faces of the rows of Q.
  void project(const Points3& Q, Points3& P, std::vector<std::int64_t>& faces) const {
    metrics::ClosestQueryOptions o;
    o.barycentrics = false;
    const metrics::ClosestPoints c = index.closest(Q, o);
    P = c.closest_mm;
    faces.resize(static_cast<std::size_t>(Q.rows()));
    for (Eigen::Index i = 0; i < Q.rows(); ++i) faces[static_cast<std::size_t>(i)] = c.face(i);
  }

  // Perimeter parameter of a point on face f's boundary: k + u on edge k (corner k to k+1), in
  // [0, 3); `off` gets its distance from the boundary.
  double param(std::int64_t f, const Vec& p, double* off = nullptr) const {
    double best = std::numeric_limits<double>::infinity(), t = 0;
    for (int k = 0; k < 3; ++k) {
      const Vec a = corner(f, k), b = corner(f, (k + 1) % 3);
      const double l2 = (b - a).squaredNorm();
      const double u = l2 > 0 ? std::clamp((p - a).dot(b - a) / l2, 0.0, 1.0) : 0.0;
      const double d = (a + u * (b - a) - p).norm();
      if (d < best) {
        best = d;
        t = k + u;
      }
    }
    if (off) *off = best;
    return t >= 3 ? t - 3 : t;
  }
};

double point_segment_distance(const Vec& p, const Vec& a, const Vec& b) {
  const Vec d = b - a;
  const double l2 = d.squaredNorm();
  const double u = l2 > 0 ? std::clamp((p - a).dot(d) / l2, 0.0, 1.0) : 0.0;
  return (a + u * d - p).norm();
}

// The point of segment [a, b] closest to segment [p, q] (Ericson, Real-Time Collision Detection 5.1.9).
Vec closest_on_edge(const Vec& a, const Vec& b, const Vec& p, const Vec& q) {
  const Vec d1 = b - a, d2 = q - p, r = a - p;
  const double A = d1.squaredNorm(), E = d2.squaredNorm(), F = d2.dot(r);
  if (A <= 0) return a;
  double s = 0, t = 0;
  if (E <= 0) {
    s = std::clamp(-d1.dot(r) / A, 0.0, 1.0);
  } else {
    const double C = d1.dot(r), B = d1.dot(d2), den = A * E - B * B;
    s = den > 0 ? std::clamp((B * F - C * E) / den, 0.0, 1.0) : 0.0;
    t = (B * s + F) / E;
    if (t < 0) s = std::clamp(-C / A, 0.0, 1.0);
    else if (t > 1) s = std::clamp((B - C) / A, 0.0, 1.0);
  }
  return a + s * d1;
}

// A curve on the surface: segment i runs from point i to point i + 1 (cyclic for loops) inside
// face seg_face[i].
struct Curve {
  std::vector<Vec> p;
  std::vector<std::int64_t> seg_face;
  bool broken = false;
};

// The faces from f to g, consecutive ones sharing an edge, preferring faces near segment [q, t].
bool face_path(const Surface& s, std::int64_t f, std::int64_t g, const Vec& q, const Vec& t,
               std::vector<std::int64_t>& path) {
  path.clear();
  if (f == g) {
    path = {f};
    return true;
  }
  for (int k = 0; k < 3; ++k) {
    if (s.nbr[static_cast<std::size_t>(f)][static_cast<std::size_t>(k)] == g) {
      path = {f, g};
      return true;
    }
  }
  // Dijkstra on the dual graph, bounded: consecutive samples are close, so the path is short.
  using Item = std::pair<double, std::int64_t>;
  std::priority_queue<Item, std::vector<Item>, std::greater<Item>> open;
  std::unordered_map<std::int64_t, std::pair<double, std::int64_t>> best;  // face -> (cost, previous)
  best[f] = {0.0, -1};
  open.push({0.0, f});
  int expanded = 0;
  while (!open.empty() && expanded < 4000) {
    const auto [cost, u] = open.top();
    open.pop();
    if (cost > best[u].first) continue;
    if (u == g) break;
    ++expanded;
    for (int k = 0; k < 3; ++k) {
      const std::int64_t v = s.nbr[static_cast<std::size_t>(u)][static_cast<std::size_t>(k)];
      if (v < 0) continue;
      const Vec& cv = s.centroid[static_cast<std::size_t>(v)];
      const double c = cost + (cv - s.centroid[static_cast<std::size_t>(u)]).norm() +
                       2 * point_segment_distance(cv, q, t);
      auto it = best.find(v);
      if (it == best.end() || c < it->second.first) {
        best[v] = {c, u};
        open.push({c, v});
      }
    }
  }
  if (!best.count(g)) return false;
  for (std::int64_t u = g; u >= 0; u = best[u].second) path.push_back(u);
  std::reverse(path.begin(), path.end());
  return true;
}

// Appends to `curve` the point q (in face f) and the crossings towards t (in face g).
void trace(const Surface& s, const Vec& q, std::int64_t f, const Vec& t, std::int64_t g, Curve& curve) {
  std::vector<std::int64_t> path;
  if (!face_path(s, f, g, q, t, path)) {
    curve.broken = true;
    curve.p.push_back(q);
    curve.seg_face.push_back(f);
    return;
  }
  curve.p.push_back(q);
  curve.seg_face.push_back(path.front());
  for (std::size_t j = 0; j + 1 < path.size(); ++j) {
    const std::int64_t a_face = path[j], b_face = path[j + 1];
    int k = 0;
    while (k < 3 && s.nbr[static_cast<std::size_t>(a_face)][static_cast<std::size_t>(k)] != b_face) ++k;
    const Vec a = s.corner(a_face, k), b = s.corner(a_face, (k + 1) % 3);
    Vec x;
    if (path.size() == 2) {
      // One shared edge: unfold t into f's plane about the edge; cross where the straight line does.
      const double len = (b - a).norm();
      const Vec e = (b - a) / len;
      const Vec n = s.normal[static_cast<std::size_t>(a_face)];
      const Vec out = e.cross(n);  // away from f's interior (f is counter-clockwise about n)
      const double te = (t - a).dot(e);
      const double w = ((t - a) - te * e).norm();
      const Vec tu = a + te * e + w * out;
      const double dq = (q - a).dot(out), dt = (tu - a).dot(out);
      Vec hit = 0.5 * (q + t);
      if (dt - dq > 0) hit = q + (-dq / (dt - dq)) * (tu - q);
      const double u = std::clamp((hit - a).dot(e) / len, 0.0, 1.0);
      x = a + u * (b - a);
    } else {
      x = closest_on_edge(a, b, q, t);
    }
    curve.p.push_back(x);
    curve.seg_face.push_back(b_face);
  }
}

// Points of P in order with extra points so that no segment exceeds h (closing segment too for loops).
Points3 densify(const Points3& P, bool closed, double h) {
  std::vector<Vec> out;
  const Eigen::Index n = P.rows();
  const Eigen::Index segments = closed ? n : n - 1;
  for (Eigen::Index i = 0; i < n; ++i) {
    const Vec a = row(P, i);
    out.push_back(a);
    if (i >= segments) continue;
    const Vec b = row(P, (i + 1) % n);
    const int k = static_cast<int>(std::ceil((b - a).norm() / h));
    for (int j = 1; j < k; ++j) out.push_back(a + (b - a) * (static_cast<double>(j) / k));
  }
  Points3 Q(static_cast<Eigen::Index>(out.size()), 3);
  for (std::size_t i = 0; i < out.size(); ++i) Q.row(static_cast<Eigen::Index>(i)) = out[i].transpose();
  return Q;
}

Points3 transform(const Eigen::Isometry3d& T, const Points3& P) {
  Points3 Q(P.rows(), 3);
  for (Eigen::Index i = 0; i < P.rows(); ++i) Q.row(i) = (T * row(P, i)).transpose();
  return Q;
}

Points3 to_points(const std::vector<Vec>& v) {
  Points3 P(static_cast<Eigen::Index>(v.size()), 3);
  for (std::size_t i = 0; i < v.size(); ++i) P.row(static_cast<Eigen::Index>(i)) = v[i].transpose();
  return P;
}

// A curve through the projections of P (placed in the mesh frame already), densified to h.
Curve trace_curve(const Surface& s, const Points3& P, bool closed, double h) {
  const Points3 Q = densify(P, closed, h);
  Points3 X;
  std::vector<std::int64_t> faces;
  s.project(Q, X, faces);
  Curve c;
  const Eigen::Index n = X.rows();
  for (Eigen::Index i = 0; i < n; ++i) {
    if (i + 1 < n) trace(s, row(X, i), faces[static_cast<std::size_t>(i)], row(X, i + 1), faces[static_cast<std::size_t>(i + 1)], c);
    else if (closed) trace(s, row(X, i), faces[static_cast<std::size_t>(i)], row(X, 0), faces[0], c);
    else {
      c.p.push_back(row(X, i));
      c.seg_face.push_back(faces[static_cast<std::size_t>(i)]);
    }
  }
  return c;
}

double polygon_area(const std::vector<Vec>& poly, const Vec& n, const Vec& o) {
  double a = 0;
  for (std::size_t i = 0; i < poly.size(); ++i) a += n.dot((poly[i] - o).cross(poly[(i + 1) % poly.size()] - o));
  return 0.5 * a;
}

// One loop cut into the mesh: per face, the fraction of its area on the curve's left (-1: on
// a piece of the surface the loop does not touch).
struct LoopCut {
  std::vector<double> left;
  std::map<std::int64_t, std::vector<std::vector<Vec>>> left_polygons;  // band faces
  double left_area = 0, right_area = 0;
  bool inconsistent = false;
};

struct Chord {
  std::vector<Vec> pts;
  double ta = 0, tb = 0;
};

LoopCut cut_loop(const Surface& s, const Curve& c) {
  const std::size_t nf = s.area.size();
  LoopCut cut;
  cut.left.assign(nf, -1.0);
  std::map<std::int64_t, std::vector<Chord>> chords;
  const std::size_t n = c.p.size();
  std::size_t start = n;
  for (std::size_t i = 0; i < n; ++i) {
    if (c.seg_face[(i + n - 1) % n] != c.seg_face[i]) {
      start = i;
      break;
    }
  }
  // Per band face: whether each edge is on the left (1), right (0) or touched by the curve (-1).
  std::map<std::int64_t, std::array<int, 3>> edge_side;
  if (start == n) {
    // The whole loop inside one face.
    const std::int64_t f = c.seg_face[0];
    const double sa = polygon_area(c.p, s.normal[static_cast<std::size_t>(f)], s.corner(f, 0));
    const double af = s.area[static_cast<std::size_t>(f)];
    cut.left[static_cast<std::size_t>(f)] = af > 0 ? std::clamp((sa > 0 ? sa : af + sa) / af, 0.0, 1.0) : 0.0;
    if (sa > 0) cut.left_polygons[f] = {c.p};
    edge_side[f] = {sa < 0 ? 1 : 0, sa < 0 ? 1 : 0, sa < 0 ? 1 : 0};
  } else {
    for (std::size_t m = 0; m < n;) {
      const std::size_t i = (start + m) % n;
      const std::int64_t f = c.seg_face[i];
      Chord ch;
      std::size_t j = m;
      double length = 0;
      while (j < n && c.seg_face[(start + j) % n] == f) {
        ch.pts.push_back(c.p[(start + j) % n]);
        length += (c.p[(start + j + 1) % n] - c.p[(start + j) % n]).norm();
        ++j;
      }
      ch.pts.push_back(c.p[(start + j) % n]);
      m = j;
      if (length <= 1e-12 * s.scale) continue;  // touches a vertex or an edge only: no cut
      ch.ta = s.param(f, ch.pts.front());
      ch.tb = s.param(f, ch.pts.back());
      chords[f].push_back(std::move(ch));
    }
    for (auto& [f, list] : chords) {
      const Vec n_f = s.normal[static_cast<std::size_t>(f)];
      const Vec o = s.corner(f, 0);
      std::vector<bool> used(list.size(), false);
      std::array<int, 3> side{0, 0, 0};
      std::vector<std::pair<double, double>> walked;  // (from, length) along the perimeter
      double area = 0;
      for (std::size_t c0 = 0; c0 < list.size(); ++c0) {
        if (used[c0]) continue;
        std::vector<Vec> poly;
        std::size_t cur = c0;
        for (std::size_t guard = 0; guard <= list.size(); ++guard) {
          used[cur] = true;
          poly.insert(poly.end(), list[cur].pts.begin(), list[cur].pts.end());
          const double tb = list[cur].tb;
          std::size_t next = cur;
          double delta = 4;
          for (std::size_t k = 0; k < list.size(); ++k) {
            double d = std::fmod(list[k].ta - tb + 3.0, 3.0);
            if (d > 3.0 - 1e-12) d = 0;
            if (d < delta) {
              delta = d;
              next = k;
            }
          }
          std::vector<std::pair<double, int>> corners;
          for (int k = 0; k < 3; ++k) {
            const double off = std::fmod(k - tb + 3.0, 3.0);
            if (off > 1e-12 && off < delta - 1e-12) corners.push_back({off, k});
          }
          std::sort(corners.begin(), corners.end());
          for (const auto& [off, k] : corners) poly.push_back(s.corner(f, k));
          walked.push_back({tb, delta});
          if (next == c0) break;
          if (used[next]) {
            cut.inconsistent = true;
            break;
          }
          cur = next;
        }
        area += polygon_area(poly, n_f, o);
        cut.left_polygons[f].push_back(std::move(poly));
      }
      for (int k = 0; k < 3; ++k) {
        bool touched = false;
        for (const Chord& ch : list) {
          for (double t : {ch.ta, ch.tb}) touched = touched || (t > k + 1e-9 && t < k + 1 - 1e-9);
        }
        bool left = false;
        for (const auto& [from, len] : walked) left = left || std::fmod(k + 0.5 - from + 3.0, 3.0) < len;
        side[static_cast<std::size_t>(k)] = touched ? -1 : (left ? 1 : 0);
      }
      edge_side[f] = side;
      const double af = s.area[static_cast<std::size_t>(f)];
      if (area < -1e-9 * af || area > af * (1 + 1e-9)) cut.inconsistent = true;
      cut.left[static_cast<std::size_t>(f)] = af > 0 ? std::clamp(area / af, 0.0, 1.0) : 0.0;
    }
  }
  // The faces the curve does not cross, in edge-connected pieces; each takes the side its
  // band neighbours give it (majority).
  std::vector<std::int64_t> comp(nf, -1);
  std::int64_t n_comp = 0;
  std::vector<std::int64_t> stack;
  for (std::size_t f = 0; f < nf; ++f) {
    if (comp[f] >= 0 || edge_side.count(static_cast<std::int64_t>(f))) continue;
    comp[f] = n_comp;
    stack.assign(1, static_cast<std::int64_t>(f));
    while (!stack.empty()) {
      const std::int64_t u = stack.back();
      stack.pop_back();
      for (std::int64_t v : s.nbr[static_cast<std::size_t>(u)]) {
        if (v < 0 || comp[static_cast<std::size_t>(v)] >= 0 || edge_side.count(v)) continue;
        comp[static_cast<std::size_t>(v)] = n_comp;
        stack.push_back(v);
      }
    }
    ++n_comp;
  }
  std::vector<std::int64_t> votes(static_cast<std::size_t>(n_comp), 0);
  for (const auto& [f, side] : edge_side) {
    for (int k = 0; k < 3; ++k) {
      const std::int64_t g = s.nbr[static_cast<std::size_t>(f)][static_cast<std::size_t>(k)];
      if (g < 0 || side[static_cast<std::size_t>(k)] < 0 || comp[static_cast<std::size_t>(g)] < 0) continue;
      votes[static_cast<std::size_t>(comp[static_cast<std::size_t>(g)])] += side[static_cast<std::size_t>(k)] ? 1 : -1;
    }
  }
  for (std::size_t f = 0; f < nf; ++f) {
    if (comp[f] < 0) continue;
    const std::int64_t v = votes[static_cast<std::size_t>(comp[f])];
    cut.left[f] = v > 0 ? 1.0 : (v < 0 ? 0.0 : -1.0);
  }
  for (std::size_t f = 0; f < nf; ++f) {
    if (cut.left[f] < 0) continue;
    cut.left_area += cut.left[f] * s.area[f];
    cut.right_area += (1 - cut.left[f]) * s.area[f];
  }
  return cut;
}

// Whether p (in band face f) is on the loop's left: inside one of the face's left polygons.
bool on_left(const Surface& s, const LoopCut& cut, std::int64_t f, const Vec& p) {
  const auto it = cut.left_polygons.find(f);
  if (it == cut.left_polygons.end()) return false;
  const Vec n = s.normal[static_cast<std::size_t>(f)];
  const Vec o = s.corner(f, 0);
  const Vec e1 = (s.corner(f, 1) - o).normalized(), e2 = n.cross(e1);
  const auto flat = [&](const Vec& x) { return Eigen::Vector2d((x - o).dot(e1), (x - o).dot(e2)); };
  const Eigen::Vector2d q = flat(p);
  for (const auto& poly : it->second) {
    bool inside = false;
    for (std::size_t i = 0, j = poly.size() - 1; i < poly.size(); j = i++) {
      const Eigen::Vector2d a = flat(poly[i]), b = flat(poly[j]);
      if ((a.y() > q.y()) != (b.y() > q.y()) && q.x() < (b.x() - a.x()) * (q.y() - a.y()) / (b.y() - a.y()) + a.x()) {
        inside = !inside;
      }
    }
    if (inside) return true;
  }
  return false;
}

double curve_length(const std::vector<Vec>& p, bool closed) {
  double l = 0;
  for (std::size_t i = 0; i + 1 < p.size(); ++i) l += (p[i + 1] - p[i]).norm();
  if (closed && p.size() > 1) l += (p.front() - p.back()).norm();
  return l;
}

}  // namespace

MeshLabels transfer_labels(const SampleLabels& labels, const TriMesh& mesh, const LabelTransferOptions& options) {
  validate(labels, "labels");
  const std::string what = options.name.empty() ? std::string("mesh") : options.name;
  if (!(options.resample_fraction > 0 && options.resample_fraction <= 1)) {
    throw InvalidInput("transfer_labels: resample_fraction must be in (0, 1], got " +
                       std::to_string(options.resample_fraction));
  }
  if (mesh.n_faces() == 0) throw InvalidInput(what + ": has no faces, labels cannot be transferred onto it");
  MeshLabels out;
  if (options.world_from_bone) {
    out.world_from_bone = *options.world_from_bone;
  } else if (options.placement == Placement::TargetPose) {
    PoseOptions po;
    po.name = what;
    const PoseResult pose = mesh_pose(mesh, po);
    out.world_from_bone.matrix() = pose.world_from_bone;
    for (const Diagnostic& d : pose.diagnostics) out.diagnostics.push_back(d);
  } else {
    out.world_from_bone = labels.world_from_bone;
  }
  const Surface s(mesh);
  out.surface_area_mm2 = s.total_area;
  const double h = std::max(options.resample_fraction * s.median_edge, 1e-9 * s.scale);
  const Eigen::Isometry3d& T = out.world_from_bone;
  const std::size_t nf = s.area.size();

  for (const Label& l : labels.labels) {
    switch (l.kind) {
      case LabelKind::Landmark: {
        Points3 Q(1, 3), X;
        Q.row(0) = (T * l.point_bone_mm).transpose();
        std::vector<std::int64_t> faces;
        s.project(Q, X, faces);
        MeshLandmark m;
        m.name = l.name;
        m.position_mm = row(X, 0);
        m.face = faces[0];
        m.moved_mm = (row(X, 0) - row(Q, 0)).norm();
        out.landmarks.push_back(m);
        break;
      }
      case LabelKind::Line: {
        const Curve c = trace_curve(s, transform(T, l.polyline_bone_mm), false, h);
        MeshLine m;
        m.name = l.name;
        m.points_mm = to_points(c.p);
        m.faces = c.seg_face;
        m.length_mm = curve_length(c.p, false);
        m.connected = !c.broken;
        if (c.broken) {
          out.diagnostics.push_back({"labels.line_disconnected", "line '" + l.name + "' could not be traced as one "
                                                                  "connected curve on " + what});
        }
        out.lines.push_back(std::move(m));
        break;
      }
      case LabelKind::Region: {
        MeshRegion m;
        m.name = l.name;
        m.damaged = l.damaged;
        std::optional<std::pair<Vec, std::int64_t>> seed;
        if (l.seed_bone_mm) {
          Points3 Q(1, 3), X;
          Q.row(0) = (T * *l.seed_bone_mm).transpose();
          std::vector<std::int64_t> faces;
          s.project(Q, X, faces);
          seed = std::make_pair(row(X, 0), faces[0]);
        }
        m.seeded = seed.has_value();
        std::vector<double> inside(nf, m.seeded ? 1.0 : 0.0);
        for (const Points3& loop : l.loops_bone_mm) {
          const Curve c = trace_curve(s, transform(T, loop), true, h);
          m.loops_mm.push_back(to_points(c.p));
          if (c.broken) {
            out.diagnostics.push_back({"labels.region_boundary_broken",
                                       "region '" + l.name + "': a boundary loop could not be traced as one connected "
                                       "curve on " + what + "; its area is approximate"});
          }
          const LoopCut cut = cut_loop(s, c);
          if (cut.inconsistent) {
            out.diagnostics.push_back({"labels.region_boundary_crossing",
                                       "region '" + l.name + "': a boundary loop crosses itself or another pass on " +
                                       what + "; the area of the faces involved is approximate"});
          }
          bool left = cut.left_area <= cut.right_area;  // the smaller side
          if (seed) {
            const std::int64_t fs = seed->second;
            const double v = cut.left[static_cast<std::size_t>(fs)];
            if (v < 0) {
              out.diagnostics.push_back({"labels.seed_off_loop", "region '" + l.name + "': the seed is on a part of " +
                                         what + " the boundary loop does not touch; using the smaller side"});
            } else if (cut.left_polygons.count(fs)) {
              left = on_left(s, cut, fs, seed->first);
            } else {
              left = v > 0.5;
            }
          }
          for (std::size_t f = 0; f < nf; ++f) {
            const double v = cut.left[f] < 0 ? 0.0 : (left ? cut.left[f] : 1 - cut.left[f]);
            // Seeded: the region is inside every loop's seed side (holes need a seed); without a
            // seed, the union of every loop's smaller side (separate patches).
            inside[f] = m.seeded ? std::max(0.0, inside[f] + v - 1) : std::min(1.0, inside[f] + v);
          }
        }
        for (std::size_t f = 0; f < nf; ++f) {
          m.area_mm2 += inside[f] * s.area[f];
          if (inside[f] >= 0.5 && s.area[f] > 0) m.faces.push_back(static_cast<std::int64_t>(f));
        }
        m.face_fraction = std::move(inside);
        if (m.faces.empty()) {
          out.diagnostics.push_back({"labels.region_empty", "region '" + l.name + "' holds no whole face of " + what +
                                     " (area " + std::to_string(m.area_mm2) + " mm^2)"});
        }
        out.regions.push_back(std::move(m));
        break;
      }
    }
  }
  return out;
}

std::vector<std::vector<std::int64_t>> region_points(const MeshLabels& on_surface, const TriMesh& surface,
                                                     const Points3& points) {
  std::vector<std::vector<std::int64_t>> out(on_surface.regions.size());
  if (points.rows() == 0) return out;
  const metrics::SurfaceIndex index(surface);
  metrics::ClosestQueryOptions o;
  o.barycentrics = false;
  o.closest_points = false;
  const metrics::ClosestPoints c = index.closest(points, o);
  for (std::size_t r = 0; r < on_surface.regions.size(); ++r) {
    const std::vector<std::int64_t>& faces = on_surface.regions[r].faces;
    for (Eigen::Index i = 0; i < points.rows(); ++i) {
      if (std::binary_search(faces.begin(), faces.end(), static_cast<std::int64_t>(c.face(i)))) out[r].push_back(i);
    }
  }
  return out;
}

SampleLabels anchor_labels(const MeshLabels& on_mesh, const TriMesh& mesh, const SampleLabels& like) {
  SampleLabels out;
  out.sample_id = like.sample_id;
  out.world_from_bone = on_mesh.world_from_bone;
  out.reference_triangles = mesh.n_faces();
  out.reference_surface = "anchored on a mesh of " + std::to_string(mesh.n_faces()) + " triangles (anchor_labels)";
  const Eigen::Isometry3d B = on_mesh.world_from_bone.inverse();
  const auto base = [&](const std::string& name, LabelKind kind) {
    Label l;
    l.name = name;
    l.kind = kind;
    if (const Label* c = like.find(name)) {
      l.parent = c->parent;
      l.notes = c->notes;
      l.damaged = c->damaged;
      l.seed_bone_mm = c->seed_bone_mm;
    }
    if (kind != LabelKind::Region) {
      l.damaged = false;
      l.seed_bone_mm.reset();
    } else if (name == kDamagedRegion) {
      l.damaged = true;
    }
    return l;
  };
  // Keep `like`'s order, then anything new.
  std::vector<std::string> order;
  for (const Label& l : like.labels) order.push_back(l.name);
  for (const auto& m : on_mesh.landmarks) if (!like.find(m.name)) order.push_back(m.name);
  for (const auto& m : on_mesh.regions) if (!like.find(m.name)) order.push_back(m.name);
  for (const auto& m : on_mesh.lines) if (!like.find(m.name)) order.push_back(m.name);
  for (const std::string& name : order) {
    if (const MeshLandmark* m = on_mesh.find_landmark(name)) {
      Label l = base(name, LabelKind::Landmark);
      l.point_bone_mm = B * m->position_mm;
      out.labels.push_back(std::move(l));
    } else if (const MeshRegion* r = on_mesh.find_region(name)) {
      Label l = base(name, LabelKind::Region);
      l.damaged = l.damaged || r->damaged;
      for (const Points3& loop : r->loops_mm) {
        // Drop repeated points (a curve through a vertex) and a closing repeat.
        std::vector<Vec> kept;
        for (Eigen::Index i = 0; i < loop.rows(); ++i) {
          const Vec p = B * row(loop, i);
          if (kept.empty() || (p - kept.back()).norm() > 1e-9) kept.push_back(p);
        }
        while (kept.size() > 1 && (kept.front() - kept.back()).norm() <= 1e-9) kept.pop_back();
        if (kept.size() >= 3) l.loops_bone_mm.push_back(to_points(kept));
      }
      if (l.loops_bone_mm.empty()) throw InvalidInput("anchor_labels: region '" + name + "' has no boundary loop on the mesh");
      out.labels.push_back(std::move(l));
    } else if (const MeshLine* ln = on_mesh.find_line(name)) {
      Label l = base(name, LabelKind::Line);
      std::vector<Vec> kept;
      for (Eigen::Index i = 0; i < ln->points_mm.rows(); ++i) {
        const Vec p = B * row(ln->points_mm, i);
        if (kept.empty() || (p - kept.back()).norm() > 1e-9) kept.push_back(p);
      }
      if (kept.size() < 2) throw InvalidInput("anchor_labels: line '" + name + "' has fewer than 2 points on the mesh");
      l.polyline_bone_mm = to_points(kept);
      out.labels.push_back(std::move(l));
    }
  }
  // Parents that did not survive (a label missing from on_mesh) are dropped rather than dangling.
  for (Label& l : out.labels) if (!l.parent.empty() && !out.find(l.parent)) l.parent.clear();
  validate(out, "anchor_labels");
  return out;
}

SampleLabels make_labels(const std::vector<LabelSource>& sources, const TriMesh& surface,
                         const MakeLabelsOptions& options) {
  if (surface.n_faces() == 0) throw InvalidInput("make_labels: the reference surface has no faces");
  const Surface s(surface);
  PoseOptions po;
  po.name = options.reference_file.empty() ? "reference surface" : "'" + options.reference_file + "'";
  const PoseResult pose = mesh_pose(surface, po);
  SampleLabels out;
  out.sample_id = options.sample_id;
  out.world_from_bone.matrix() = pose.world_from_bone;
  out.reference_file = options.reference_file;
  out.reference_sha256 = options.reference_sha256;
  out.reference_triangles = surface.n_faces();
  out.reference_surface = (options.reference_file.empty() ? std::string("surface") : options.reference_file) + ", " +
                          std::to_string(surface.n_faces()) + " triangles" +
                          (options.reference_sha256.empty() ? std::string() : ", sha256 " + options.reference_sha256);
  const double h = options.max_spacing_mm > 0 ? options.max_spacing_mm : 0.25 * s.median_edge;
  const Eigen::Isometry3d B = out.world_from_bone.inverse();
  const auto project_one = [&](const Vec& x) {
    Points3 Q(1, 3), X;
    Q.row(0) = x.transpose();
    std::vector<std::int64_t> faces;
    s.project(Q, X, faces);
    return Vec(B * row(X, 0));
  };
  const auto project_curve = [&](const Points3& P, bool closed) {
    if (!P.allFinite()) throw InvalidInput("make_labels: a curve has a non-finite point");
    Points3 X;
    std::vector<std::int64_t> faces;
    s.project(densify(P, closed, h), X, faces);
    std::vector<Vec> kept;
    for (Eigen::Index i = 0; i < X.rows(); ++i) {
      const Vec p = B * row(X, i);
      if (kept.empty() || (p - kept.back()).norm() > 1e-9) kept.push_back(p);
    }
    if (closed) while (kept.size() > 1 && (kept.front() - kept.back()).norm() <= 1e-9) kept.pop_back();
    return to_points(kept);
  };
  for (const LabelSource& src : sources) {
    Label l;
    l.name = src.name;
    l.kind = src.kind;
    l.parent = src.parent;
    l.notes = src.notes;
    l.damaged = src.kind == LabelKind::Region && (src.damaged || src.name == kDamagedRegion);
    switch (src.kind) {
      case LabelKind::Landmark:
        if (!src.point_mm.allFinite()) throw InvalidInput("make_labels: landmark '" + src.name + "' is not finite");
        l.point_bone_mm = project_one(src.point_mm);
        break;
      case LabelKind::Region:
        for (const Points3& loop : src.loops_mm) {
          if (loop.rows() < 3) {
            throw InvalidInput("make_labels: region '" + src.name + "': a boundary loop needs at least 3 points, has " +
                               std::to_string(loop.rows()));
          }
          l.loops_bone_mm.push_back(project_curve(loop, true));
        }
        if (src.seed_mm) {
          if (!src.seed_mm->allFinite()) throw InvalidInput("make_labels: region '" + src.name + "': seed is not finite");
          l.seed_bone_mm = project_one(*src.seed_mm);
        }
        break;
      case LabelKind::Line:
        if (src.polyline_mm.rows() < 2) {
          throw InvalidInput("make_labels: line '" + src.name + "' needs at least 2 points, has " +
                             std::to_string(src.polyline_mm.rows()));
        }
        l.polyline_bone_mm = project_curve(src.polyline_mm, false);
        break;
    }
    out.labels.push_back(std::move(l));
  }
  validate(out, "make_labels");
  return out;
}

}  // namespace osteon::morpho
