#include "osteon/core/topology.h"

#include "osteon/core/error.h"

#include <Eigen/Geometry>

#include <algorithm>
#include <array>
#include <numeric>
#include <string>

namespace osteon {
namespace {

class UnionFind {
 public:
  explicit UnionFind(std::size_t n) : parent_(n) { std::iota(parent_.begin(), parent_.end(), 0); }
  std::size_t find(std::size_t x) {
    while (parent_[x] != x) {
      parent_[x] = parent_[parent_[x]];  // path halving
      x = parent_[x];
    }
    return x;
  }
  // The smaller root wins, so roots (and everything derived from them) are deterministic.
  void unite(std::size_t a, std::size_t b) {
    a = find(a);
    b = find(b);
    if (a == b) return;
    if (a < b) std::swap(a, b);
    parent_[a] = b;
  }

 private:
  std::vector<std::size_t> parent_;
};

// One corner-to-next-corner side of a face: the edge a->b as the face walks it.
struct HalfEdge {
  std::int32_t lo, hi;   // undirected key, lo < hi
  std::int32_t face;
  std::int8_t corner;    // k: the edge runs from corner k to corner k+1
  bool forward;          // walked lo -> hi
};

bool is_degenerate(const Triangles& F, Eigen::Index f) {
  return F(f, 0) == F(f, 1) || F(f, 1) == F(f, 2) || F(f, 0) == F(f, 2);
}

}  // namespace

MeshTopology mesh_topology(const TriMesh& mesh, const TopologyOptions& options) {
  const Points3& V = mesh.V;
  const Triangles& F = mesh.F;
  const auto n_v = static_cast<std::int64_t>(V.rows());
  const auto n_f = static_cast<std::int64_t>(F.rows());
  for (Eigen::Index f = 0; f < F.rows(); ++f) {
    for (int k = 0; k < 3; ++k) {
      if (F(f, k) < 0 || F(f, k) >= n_v) {
        throw InvalidInput("mesh_topology: face " + std::to_string(f) + " refers to vertex " +
                           std::to_string(F(f, k)) + ", outside [0, " + std::to_string(n_v) + ")");
      }
    }
  }

  MeshTopology t;
  t.n_vertices = n_v;
  t.n_faces = n_f;

  std::vector<bool> referenced(static_cast<std::size_t>(n_v), false);
  std::vector<HalfEdge> half_edges;
  half_edges.reserve(static_cast<std::size_t>(3 * n_f));
  std::vector<std::array<std::int32_t, 3>> sorted_faces;
  sorted_faces.reserve(static_cast<std::size_t>(n_f));
  for (Eigen::Index f = 0; f < F.rows(); ++f) {
    if (is_degenerate(F, f)) {
      ++t.n_degenerate_faces;
      continue;
    }
    const Eigen::Vector3d a = V.row(F(f, 0)), b = V.row(F(f, 1)), c = V.row(F(f, 2));
    if ((b - a).cross(c - a).norm() <= options.zero_area_tolerance_mm2) ++t.n_zero_area_faces;
    std::array<std::int32_t, 3> key{F(f, 0), F(f, 1), F(f, 2)};
    std::sort(key.begin(), key.end());
    sorted_faces.push_back(key);
    for (int k = 0; k < 3; ++k) {
      const std::int32_t from = F(f, k), to = F(f, (k + 1) % 3);
      referenced[static_cast<std::size_t>(from)] = true;
      half_edges.push_back({std::min(from, to), std::max(from, to), static_cast<std::int32_t>(f),
                            static_cast<std::int8_t>(k), from < to});
    }
  }
  t.n_referenced_vertices = std::count(referenced.begin(), referenced.end(), true);
  t.n_isolated_vertices = n_v - t.n_referenced_vertices;
  const std::int64_t n_valid_faces = n_f - t.n_degenerate_faces;

  std::sort(sorted_faces.begin(), sorted_faces.end());
  for (std::size_t i = 1; i < sorted_faces.size(); ++i) {
    if (sorted_faces[i] == sorted_faces[i - 1]) ++t.n_duplicate_faces;
  }

  std::sort(half_edges.begin(), half_edges.end(), [](const HalfEdge& x, const HalfEdge& y) {
    if (x.lo != y.lo) return x.lo < y.lo;
    if (x.hi != y.hi) return x.hi < y.hi;
    return x.face < y.face;
  });

  // Corners (3f + k) joined across shared edges: a vertex whose corners end up in more than one
  // group is a pinch point (its faces form several fans).
  UnionFind corners(static_cast<std::size_t>(3 * n_f));
  UnionFind vertex_components(static_cast<std::size_t>(n_v));
  std::vector<std::array<std::int32_t, 2>> boundary;  // directed as walked by their one face
  for (std::size_t begin = 0; begin < half_edges.size();) {
    std::size_t end = begin + 1;
    while (end < half_edges.size() && half_edges[end].lo == half_edges[begin].lo &&
           half_edges[end].hi == half_edges[begin].hi) {
      ++end;
    }
    const std::size_t uses = end - begin;
    ++t.n_edges;
    const HalfEdge& first = half_edges[begin];
    vertex_components.unite(static_cast<std::size_t>(first.lo), static_cast<std::size_t>(first.hi));
    if (uses == 1) {
      ++t.n_boundary_edges;
      boundary.push_back(first.forward ? std::array<std::int32_t, 2>{first.lo, first.hi}
                                       : std::array<std::int32_t, 2>{first.hi, first.lo});
    } else if (uses == 2) {
      if (half_edges[begin].forward == half_edges[begin + 1].forward) ++t.n_inconsistent_edges;
    } else {
      ++t.n_non_manifold_edges;
    }
    for (std::size_t i = begin + 1; i < end; ++i) {
      // The corner at vertex v of face f is the corner whose index in F(f,:) equals v.
      for (const std::int32_t v : {first.lo, first.hi}) {
        auto corner_of = [&](const HalfEdge& h) {
          const std::int64_t f = h.face;
          const int k = (F(f, 0) == v) ? 0 : (F(f, 1) == v ? 1 : 2);
          return static_cast<std::size_t>(3 * f + k);
        };
        corners.unite(corner_of(half_edges[begin]), corner_of(half_edges[i]));
      }
    }
    begin = end;
  }

  // Pinch vertices: count distinct corner groups per vertex.
  std::vector<std::size_t> first_group(static_cast<std::size_t>(n_v), SIZE_MAX);
  std::vector<bool> pinched(static_cast<std::size_t>(n_v), false);
  for (Eigen::Index f = 0; f < F.rows(); ++f) {
    if (is_degenerate(F, f)) continue;
    for (int k = 0; k < 3; ++k) {
      const auto v = static_cast<std::size_t>(F(f, k));
      const std::size_t group = corners.find(static_cast<std::size_t>(3 * f + k));
      if (first_group[v] == SIZE_MAX) {
        first_group[v] = group;
      } else if (first_group[v] != group) {
        pinched[v] = true;
      }
    }
  }
  t.n_non_manifold_vertices = std::count(pinched.begin(), pinched.end(), true);

  // Components over referenced vertices, with per-component V, E, F for the genus.
  std::vector<std::int64_t> component_of_root(static_cast<std::size_t>(n_v), -1);
  std::vector<std::array<std::int64_t, 3>> vef;  // per component: V, E, F
  for (std::int64_t v = 0; v < n_v; ++v) {
    if (!referenced[static_cast<std::size_t>(v)]) continue;
    const std::size_t root = vertex_components.find(static_cast<std::size_t>(v));
    if (component_of_root[root] < 0) {
      component_of_root[root] = static_cast<std::int64_t>(vef.size());
      vef.push_back({0, 0, 0});
    }
    ++vef[static_cast<std::size_t>(component_of_root[root])][0];
  }
  t.n_components = static_cast<std::int64_t>(vef.size());
  for (std::size_t begin = 0; begin < half_edges.size();) {
    std::size_t end = begin + 1;
    while (end < half_edges.size() && half_edges[end].lo == half_edges[begin].lo &&
           half_edges[end].hi == half_edges[begin].hi) {
      ++end;
    }
    const std::size_t root = vertex_components.find(static_cast<std::size_t>(half_edges[begin].lo));
    ++vef[static_cast<std::size_t>(component_of_root[root])][1];
    begin = end;
  }
  for (Eigen::Index f = 0; f < F.rows(); ++f) {
    if (is_degenerate(F, f)) continue;
    const std::size_t root = vertex_components.find(static_cast<std::size_t>(F(f, 0)));
    ++vef[static_cast<std::size_t>(component_of_root[root])][2];
  }

  // Boundary loops: follow each boundary edge's head to an unused boundary edge leaving it
  // (lowest index first, so the walk is deterministic) until the walk closes or gets stuck.
  std::sort(boundary.begin(), boundary.end());
  std::vector<bool> used(boundary.size(), false);
  auto unused_edge_from = [&](std::int32_t vertex) -> std::size_t {
    auto it = std::lower_bound(boundary.begin(), boundary.end(), std::array<std::int32_t, 2>{vertex, INT32_MIN});
    for (; it != boundary.end() && (*it)[0] == vertex; ++it) {
      const auto index = static_cast<std::size_t>(it - boundary.begin());
      if (!used[index]) return index;
    }
    return SIZE_MAX;
  };
  std::vector<std::vector<std::int32_t>> loops;
  for (std::size_t start = 0; start < boundary.size(); ++start) {
    if (used[start]) continue;
    std::vector<std::int32_t> chain;
    std::size_t current = start;
    while (current != SIZE_MAX) {
      used[current] = true;
      chain.push_back(boundary[current][0]);
      if (boundary[current][1] == boundary[start][0]) break;
      current = unused_edge_from(boundary[current][1]);
    }
    ++t.n_boundary_loops;
    loops.push_back(std::move(chain));
  }
  std::stable_sort(loops.begin(), loops.end(),
                   [](const auto& a, const auto& b) { return a.size() > b.size(); });
  if (loops.size() > options.max_reported_loops) loops.resize(options.max_reported_loops);
  t.boundary_loops = std::move(loops);

  t.euler_characteristic = t.n_referenced_vertices - t.n_edges + n_valid_faces;
  t.is_closed = n_valid_faces > 0 && t.n_boundary_edges == 0 && t.n_non_manifold_edges == 0;
  t.is_manifold = t.n_non_manifold_edges == 0 && t.n_non_manifold_vertices == 0;
  t.is_oriented = t.n_inconsistent_edges == 0;
  if (t.is_closed && t.is_manifold && t.is_oriented) {
    t.has_genus = true;
    for (const auto& c : vef) t.genus += (2 - (c[0] - c[1] + c[2])) / 2;
  }
  return t;
}

}  // namespace osteon
