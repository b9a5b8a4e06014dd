#include "osteon/metrics/surface_sampling.h"

#include <Eigen/Geometry>
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_sort.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>
#include <string>

#include "osteon/core/error.h"
#include "osteon/core/validate.h"
#include "detail/neumaier_sum.h"

namespace osteon::metrics {
namespace {

Eigen::Vector3d corner(const TriMesh& mesh, Eigen::Index f, int c) { return mesh.V.row(mesh.F(f, c)).transpose(); }

// Lattice nodes of one face with n divisions: (n + 1)(n + 2) / 2.
std::int64_t nodes_per_face(std::int64_t n) { return (n + 1) * (n + 2) / 2; }

// One face's node lying inside one of its edges, before nodes of the same place are merged.
// t = p / q (reduced) is measured from the edge's lower-index vertex; equal rationals are the
// same point, so faces with different divisions share the nodes they have in common (1/2 = 2/4).
struct EdgeNode {
  std::int64_t p, q;
  std::int64_t slot;  // entry in the face-node arrays
  double weight_mm2;
};

// A face's edge e (corner e -> corner e+1) keyed by its undirected vertex pair; the face and the
// local edge make keys unique, so any sort gives the same order.
struct HalfEdge {
  std::int32_t lo, hi, face;
  std::int8_t e;
  bool operator<(const HalfEdge& o) const {
    if (lo != o.lo) return lo < o.lo;
    if (hi != o.hi) return hi < o.hi;
    if (face != o.face) return face < o.face;
    return e < o.e;
  }
};

}  // namespace

SurfaceSamples sample_surface(const TriMesh& mesh, const SurfaceSamplingOptions& options) {
  validate(mesh, "metrics::sample_surface: mesh");
  const double spacing = options.sample_spacing_mm;
  if (!(spacing > 0) || !std::isfinite(spacing)) {
    throw InvalidInput("SurfaceSamplingOptions::sample_spacing_mm must be finite and > 0, got " +
                       std::to_string(spacing));
  }
  if (options.max_samples <= 0 || options.max_samples > std::numeric_limits<std::int32_t>::max()) {
    throw InvalidInput("SurfaceSamplingOptions::max_samples must be in [1, 2^31 - 1], got " +
                       std::to_string(options.max_samples));
  }
  const TriMesh& M = mesh;
  const Eigen::Index n_f = M.F.rows();
  const Eigen::Index n_v = M.V.rows();
  SurfaceSamples out;

  // Face areas and lattice divisions.
  std::vector<double> area(static_cast<std::size_t>(n_f)), longest(static_cast<std::size_t>(n_f));
  tbb::parallel_for(tbb::blocked_range<Eigen::Index>(0, n_f), [&](const tbb::blocked_range<Eigen::Index>& r) {
    for (Eigen::Index f = r.begin(); f < r.end(); ++f) {
      const Eigen::Vector3d a = corner(M, f, 0), b = corner(M, f, 1), c = corner(M, f, 2);
      area[static_cast<std::size_t>(f)] = 0.5 * (b - a).cross(c - a).norm();
      longest[static_cast<std::size_t>(f)] = std::max({(b - a).norm(), (c - b).norm(), (a - c).norm()});
    }
  });
  // Count in double first: a huge L/spacing would overflow the integer count.
  double node_estimate = 0;
  for (Eigen::Index f = 0; f < n_f; ++f) {
    const double n = std::max(1.0, std::ceil(longest[static_cast<std::size_t>(f)] / spacing));
    node_estimate += (n + 1) * (n + 2) / 2;
  }
  if (node_estimate > static_cast<double>(options.max_samples)) {
    throw InvalidInput("metrics::sample_surface: sample_spacing_mm = " + std::to_string(spacing) + " would make " +
                       std::to_string(node_estimate) + " lattice nodes, more than SurfaceSamplingOptions::max_samples = " +
                       std::to_string(options.max_samples) + " (is the mesh in millimetres?)");
  }
  out.face_divisions.resize(n_f);
  out.face_node_offset.assign(static_cast<std::size_t>(n_f) + 1, 0);
  detail::NeumaierSum total_area;
  for (Eigen::Index f = 0; f < n_f; ++f) {
    const auto fs = static_cast<std::size_t>(f);
    const int n = static_cast<int>(std::max(1.0, std::ceil(longest[fs] / spacing)));
    out.face_divisions[f] = n;
    out.face_node_offset[fs + 1] = out.face_node_offset[fs] + nodes_per_face(n);
    total_area.add(area[fs]);
    out.max_subedge_mm = std::max(out.max_subedge_mm, longest[fs] / n);
  }
  out.area_mm2 = total_area.value();
  out.covering_radius_mm = out.max_subedge_mm / std::sqrt(3.0);
  const std::int64_t n_entries = out.face_node_offset.back();
  out.face_node_sample.assign(static_cast<std::size_t>(n_entries), -1);
  out.face_node_weight_mm2.assign(static_cast<std::size_t>(n_entries), 0.0);

  // Vertex samples: every referenced vertex, on the lowest face that uses it.
  out.vertex_sample = Eigen::VectorXi::Constant(n_v, -1);
  std::vector<std::int32_t> vertex_face(static_cast<std::size_t>(n_v), -1);
  std::vector<std::int8_t> vertex_corner(static_cast<std::size_t>(n_v), 0);
  for (Eigen::Index f = 0; f < n_f; ++f) {
    for (int c = 0; c < 3; ++c) {
      const auto v = static_cast<std::size_t>(M.F(f, c));
      if (vertex_face[v] < 0) {
        vertex_face[v] = static_cast<std::int32_t>(f);
        vertex_corner[v] = static_cast<std::int8_t>(c);
      }
    }
  }
  std::int64_t n_vertex_samples = 0;
  for (Eigen::Index v = 0; v < n_v; ++v) {
    if (vertex_face[static_cast<std::size_t>(v)] >= 0) out.vertex_sample[v] = static_cast<int>(n_vertex_samples++);
  }

  // Edges: group the faces' edges by undirected vertex pair; merge the nodes of one place.
  std::vector<HalfEdge> half_edges;
  half_edges.reserve(static_cast<std::size_t>(3 * n_f));
  for (Eigen::Index f = 0; f < n_f; ++f) {
    for (int e = 0; e < 3; ++e) {
      const std::int32_t a = M.F(f, e), b = M.F(f, (e + 1) % 3);
      if (a != b) {
        half_edges.push_back({std::min(a, b), std::max(a, b), static_cast<std::int32_t>(f), static_cast<std::int8_t>(e)});
      }
    }
  }
  tbb::parallel_sort(half_edges.begin(), half_edges.end());

  struct EdgeSample {
    std::int32_t lo, hi, face;
    std::int8_t corner_lo, corner_hi;
    double t, weight_mm2;
  };
  std::vector<EdgeSample> edge_samples;
  std::vector<EdgeNode> nodes;
  for (std::size_t g = 0; g < half_edges.size();) {
    std::size_t end = g;
    while (end < half_edges.size() && half_edges[end].lo == half_edges[g].lo && half_edges[end].hi == half_edges[g].hi) {
      ++end;
    }
    nodes.clear();
    for (std::size_t h = g; h < end; ++h) {
      const HalfEdge& he = half_edges[h];
      const std::int64_t n = out.face_divisions[he.face];
      const bool from_lo = M.F(he.face, he.e) == he.lo;
      const double w = area[static_cast<std::size_t>(he.face)] / static_cast<double>(n * n);
      for (std::int64_t k = 1; k < n; ++k) {
        std::int64_t p = from_lo ? k : n - k, q = n;
        const std::int64_t d = std::gcd(p, q);
        p /= d;
        q /= d;
        nodes.push_back({p, q, out.face_node_offset[static_cast<std::size_t>(he.face)] + 3 + he.e * (n - 1) + (k - 1), w});
      }
    }
    std::sort(nodes.begin(), nodes.end(), [](const EdgeNode& x, const EdgeNode& y) {
      const std::int64_t lhs = x.p * y.q, rhs = y.p * x.q;
      return lhs != rhs ? lhs < rhs : x.slot < y.slot;
    });
    // The lowest face on this edge carries the barycentrics (half_edges are sorted by face).
    const HalfEdge& first = half_edges[g];
    const int c0 = first.e, c1 = (first.e + 1) % 3;
    const bool c0_is_lo = M.F(first.face, c0) == first.lo;
    for (std::size_t i = 0; i < nodes.size();) {
      std::size_t j = i;
      const auto row = static_cast<std::int32_t>(n_vertex_samples + static_cast<std::int64_t>(edge_samples.size()));
      while (j < nodes.size() && nodes[j].p == nodes[i].p && nodes[j].q == nodes[i].q) {
        out.face_node_sample[static_cast<std::size_t>(nodes[j].slot)] = row;
        out.face_node_weight_mm2[static_cast<std::size_t>(nodes[j].slot)] = nodes[j].weight_mm2;
        ++j;
      }
      edge_samples.push_back({first.lo, first.hi, first.face, static_cast<std::int8_t>(c0_is_lo ? c0 : c1),
                              static_cast<std::int8_t>(c0_is_lo ? c1 : c0),
                              static_cast<double>(nodes[i].p) / static_cast<double>(nodes[i].q), 0.0});
      i = j;
    }
    g = end;
  }

  // Interior nodes: a prefix sum over faces fixes every row before the parallel fill.
  std::vector<std::int64_t> interior_offset(static_cast<std::size_t>(n_f) + 1, 0);
  for (Eigen::Index f = 0; f < n_f; ++f) {
    const std::int64_t n = out.face_divisions[f];
    interior_offset[static_cast<std::size_t>(f) + 1] = interior_offset[static_cast<std::size_t>(f)] + (n - 1) * (n - 2) / 2;
  }
  const auto n_edge_samples = static_cast<std::int64_t>(edge_samples.size());
  const std::int64_t n_face_samples = interior_offset.back();
  const std::int64_t n_samples = n_vertex_samples + n_edge_samples + n_face_samples;
  out.n_vertex_samples = n_vertex_samples;
  out.n_edge_samples = n_edge_samples;
  out.n_face_samples = n_face_samples;
  out.P.resize(n_samples, 3);
  out.barycentric = Points3::Zero(n_samples, 3);
  out.weight_mm2 = Eigen::VectorXd::Zero(n_samples);
  out.face.resize(n_samples);
  out.kind.resize(static_cast<std::size_t>(n_samples));

  for (Eigen::Index v = 0; v < n_v; ++v) {
    const int s = out.vertex_sample[v];
    if (s < 0) continue;
    out.P.row(s) = M.V.row(v);
    out.face[s] = vertex_face[static_cast<std::size_t>(v)];
    out.barycentric(s, vertex_corner[static_cast<std::size_t>(v)]) = 1.0;
    out.kind[static_cast<std::size_t>(s)] = SampleKind::Vertex;
  }
  for (std::int64_t i = 0; i < n_edge_samples; ++i) {
    const EdgeSample& es = edge_samples[static_cast<std::size_t>(i)];
    const Eigen::Index s = n_vertex_samples + i;
    const Eigen::Vector3d a = M.V.row(es.lo).transpose(), b = M.V.row(es.hi).transpose();
    out.P.row(s) = (a + es.t * (b - a)).transpose();
    out.face[s] = es.face;
    out.barycentric(s, es.corner_lo) = 1.0 - es.t;
    out.barycentric(s, es.corner_hi) = es.t;
    out.kind[static_cast<std::size_t>(s)] = SampleKind::Edge;
  }

  const std::int64_t interior_base = n_vertex_samples + n_edge_samples;
  tbb::parallel_for(tbb::blocked_range<Eigen::Index>(0, n_f), [&](const tbb::blocked_range<Eigen::Index>& r) {
    for (Eigen::Index f = r.begin(); f < r.end(); ++f) {
      const auto fs = static_cast<std::size_t>(f);
      const std::int64_t n = out.face_divisions[f];
      const double nn = static_cast<double>(n * n);
      const std::int64_t base = out.face_node_offset[fs];
      for (int c = 0; c < 3; ++c) {
        out.face_node_sample[static_cast<std::size_t>(base + c)] = out.vertex_sample[M.F(f, c)];
        out.face_node_weight_mm2[static_cast<std::size_t>(base + c)] = area[fs] / (3 * nn);
      }
      // A collapsed edge (repeated vertex index) has all its nodes at that vertex.
      for (int e = 0; e < 3; ++e) {
        const std::int32_t a = M.F(f, e);
        if (a != M.F(f, (e + 1) % 3)) continue;
        for (std::int64_t k = 1; k < n; ++k) {
          const auto slot = static_cast<std::size_t>(base + 3 + e * (n - 1) + (k - 1));
          out.face_node_sample[slot] = out.vertex_sample[a];
          out.face_node_weight_mm2[slot] = area[fs] / nn;
        }
      }
      const Eigen::Vector3d v0 = corner(M, f, 0), e1 = corner(M, f, 1) - v0, e2 = corner(M, f, 2) - v0;
      std::int64_t row = interior_base + interior_offset[fs];
      std::int64_t slot = base + 3 + 3 * (n - 1);
      const double inv_n = 1.0 / static_cast<double>(n);
      for (std::int64_t i = 1; i < n; ++i) {
        for (std::int64_t j = 1; i + j < n; ++j, ++row, ++slot) {
          const double bi = static_cast<double>(i) * inv_n, bj = static_cast<double>(j) * inv_n;
          out.P.row(row) = (v0 + bi * e1 + bj * e2).transpose();
          out.barycentric(row, 0) = static_cast<double>(n - i - j) * inv_n;
          out.barycentric(row, 1) = bi;
          out.barycentric(row, 2) = bj;
          out.face[row] = static_cast<int>(f);
          out.kind[static_cast<std::size_t>(row)] = SampleKind::Face;
          out.face_node_sample[static_cast<std::size_t>(slot)] = static_cast<std::int32_t>(row);
          out.face_node_weight_mm2[static_cast<std::size_t>(slot)] = 2 * area[fs] / nn;
        }
      }
    }
  });

  // Sample weights gathered in face order: the same sums for any thread count.
  for (std::size_t e = 0; e < out.face_node_sample.size(); ++e) {
    out.weight_mm2[out.face_node_sample[e]] += out.face_node_weight_mm2[e];
  }
  return out;
}

namespace {
void check_values(const SurfaceSamples& samples, const Eigen::Ref<const Eigen::VectorXd>& values, const char* what) {
  if (values.size() != samples.size()) {
    throw InvalidInput(std::string(what) + ": " + std::to_string(values.size()) + " values for " +
                       std::to_string(samples.size()) + " samples");
  }
}
}  // namespace

Eigen::VectorXd vertex_values(const SurfaceSamples& samples, const Eigen::Ref<const Eigen::VectorXd>& values) {
  check_values(samples, values, "metrics::vertex_values");
  Eigen::VectorXd out(samples.vertex_sample.size());
  for (Eigen::Index v = 0; v < out.size(); ++v) {
    const int s = samples.vertex_sample[v];
    out[v] = s >= 0 ? values[s] : std::numeric_limits<double>::quiet_NaN();
  }
  return out;
}

Eigen::VectorXd face_max(const SurfaceSamples& samples, const Eigen::Ref<const Eigen::VectorXd>& values) {
  check_values(samples, values, "metrics::face_max");
  const auto n_f = static_cast<Eigen::Index>(samples.face_node_offset.empty() ? 0 : samples.face_node_offset.size() - 1);
  Eigen::VectorXd out = Eigen::VectorXd::Constant(n_f, -std::numeric_limits<double>::infinity());
  for (Eigen::Index f = 0; f < n_f; ++f) {
    const auto fs = static_cast<std::size_t>(f);
    for (std::int64_t e = samples.face_node_offset[fs]; e < samples.face_node_offset[fs + 1]; ++e) {
      out[f] = std::max(out[f], values[samples.face_node_sample[static_cast<std::size_t>(e)]]);
    }
  }
  return out;
}

Eigen::VectorXd face_mean(const SurfaceSamples& samples, const Eigen::Ref<const Eigen::VectorXd>& values) {
  check_values(samples, values, "metrics::face_mean");
  const auto n_f = static_cast<Eigen::Index>(samples.face_node_offset.empty() ? 0 : samples.face_node_offset.size() - 1);
  Eigen::VectorXd out(n_f);
  for (Eigen::Index f = 0; f < n_f; ++f) {
    const auto fs = static_cast<std::size_t>(f);
    double weighted = 0, weight = 0, plain = 0;
    const std::int64_t begin = samples.face_node_offset[fs], end = samples.face_node_offset[fs + 1];
    for (std::int64_t e = begin; e < end; ++e) {
      const double x = values[samples.face_node_sample[static_cast<std::size_t>(e)]];
      weighted += samples.face_node_weight_mm2[static_cast<std::size_t>(e)] * x;
      weight += samples.face_node_weight_mm2[static_cast<std::size_t>(e)];
      plain += x;
    }
    out[f] = weight > 0 ? weighted / weight : plain / static_cast<double>(end - begin);
  }
  return out;
}

SampleSubset sample_subset(const SurfaceSamples& samples, const IndexSelection& faces, std::string_view option) {
  const auto n_f = static_cast<std::int64_t>(samples.face_node_offset.empty() ? 0 : samples.face_node_offset.size() - 1);
  const std::vector<bool> mask = selection_mask(faces, n_f, option);
  SampleSubset out;
  out.selected.assign(static_cast<std::size_t>(samples.size()), false);
  out.weight_mm2 = Eigen::VectorXd::Zero(samples.size());
  detail::NeumaierSum area;
  // Face order, as sample_surface sums the full weights: the same sums for any caller.
  for (std::int64_t f = 0; f < n_f; ++f) {
    if (!mask[static_cast<std::size_t>(f)]) continue;
    ++out.n_faces;
    for (std::int64_t e = samples.face_node_offset[static_cast<std::size_t>(f)];
         e < samples.face_node_offset[static_cast<std::size_t>(f) + 1]; ++e) {
      const std::int32_t s = samples.face_node_sample[static_cast<std::size_t>(e)];
      if (s < 0) continue;
      const double w = samples.face_node_weight_mm2[static_cast<std::size_t>(e)];
      out.selected[static_cast<std::size_t>(s)] = true;
      out.weight_mm2[s] += w;
      area.add(w);
    }
  }
  for (const bool b : out.selected) out.n_selected += b ? 1 : 0;
  out.area_mm2 = area.value();
  return out;
}

Eigen::VectorXd selected_values(const SampleSubset& subset, const Eigen::Ref<const Eigen::VectorXd>& values) {
  if (static_cast<std::size_t>(values.size()) != subset.selected.size()) {
    throw InvalidInput("metrics::selected_values: " + std::to_string(values.size()) + " values for " +
                       std::to_string(subset.selected.size()) + " samples");
  }
  Eigen::VectorXd out(subset.n_selected);
  Eigen::Index j = 0;
  for (Eigen::Index s = 0; s < values.size(); ++s) {
    if (subset.selected[static_cast<std::size_t>(s)]) out[j++] = values[s];
  }
  return out;
}

}  // namespace osteon::metrics
