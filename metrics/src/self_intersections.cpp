// Bridge to CGAL Polygon_mesh_processing for self-intersection tests. The only metrics TU that
// includes CGAL's Surface_mesh and PMP headers (compile time, STYLE.md B3/B12).
#include "osteon/metrics/mesh_quality.h"

#include "osteon/core/error.h"
#include "osteon/core/validate.h"

#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>
#include <CGAL/Polygon_mesh_processing/self_intersections.h>
#include <CGAL/Surface_mesh.h>

#include <algorithm>
#include <iterator>
#include <map>
#include <utility>

namespace osteon::metrics {
namespace {

using Kernel = CGAL::Exact_predicates_inexact_constructions_kernel;
using Point = Kernel::Point_3;
using SurfaceMesh = CGAL::Surface_mesh<Point>;
using VertexIndex = SurfaceMesh::Vertex_index;
using FaceIndex = SurfaceMesh::Face_index;
namespace PMP = CGAL::Polygon_mesh_processing;

bool has_repeated_index(const Triangles& F, Eigen::Index f) {
  return F(f, 0) == F(f, 1) || F(f, 1) == F(f, 2) || F(f, 0) == F(f, 2);
}

// Adds triangle (a, b, c), or its reverse when the winding conflicts with faces already there:
// orientation does not change whether triangles intersect, and a halfedge structure can only
// hold consistently oriented neighbours. Returns null_face() when neither fits.
FaceIndex add_either_winding(SurfaceMesh& sm, VertexIndex a, VertexIndex b, VertexIndex c) {
  FaceIndex f = sm.add_face(a, b, c);
  if (f == SurfaceMesh::null_face()) f = sm.add_face(a, c, b);
  return f;
}

// The mesh as a Surface_mesh. Surface_mesh::add_face refuses a face that would make an edge
// non-manifold (or a vertex carry two fans it cannot link); such a face goes to the next
// "layer", a fresh set of vertex copies; a face that fits in neither shared layer gets three
// vertices of its own (a private layer), so that pathological stacks of faces on one edge cost
// O(F), not O(F V). Faces of one layer share vertices exactly as in the input; faces of
// different layers share none.
constexpr std::int32_t kSharedLayers = 2;

struct LayeredMesh {
  SurfaceMesh sm;
  std::vector<std::int32_t> original_face;  // by Face_index::idx()
  std::vector<std::int32_t> layer_of_face;  // by original face, -1 when not inserted
};

LayeredMesh build_layered(const TriMesh& mesh, std::int64_t& n_repeated_index) {
  LayeredMesh out;
  const Eigen::Index n_v = mesh.V.rows();
  std::vector<std::vector<VertexIndex>> layers;
  auto vertex_in = [&](std::size_t layer, std::int32_t v) {
    while (layers.size() <= layer) layers.emplace_back(static_cast<std::size_t>(n_v), SurfaceMesh::null_vertex());
    VertexIndex& slot = layers[layer][static_cast<std::size_t>(v)];
    if (slot == SurfaceMesh::null_vertex()) slot = out.sm.add_vertex(Point(mesh.V(v, 0), mesh.V(v, 1), mesh.V(v, 2)));
    return slot;
  };
  out.layer_of_face.assign(static_cast<std::size_t>(mesh.F.rows()), -1);
  std::int32_t next_private_layer = kSharedLayers;
  for (Eigen::Index f = 0; f < mesh.F.rows(); ++f) {
    if (has_repeated_index(mesh.F, f)) {
      ++n_repeated_index;
      continue;
    }
    FaceIndex fi = SurfaceMesh::null_face();
    std::int32_t layer = 0;
    for (; layer < kSharedLayers && fi == SurfaceMesh::null_face(); ++layer) {
      const auto l = static_cast<std::size_t>(layer);
      fi = add_either_winding(out.sm, vertex_in(l, mesh.F(f, 0)), vertex_in(l, mesh.F(f, 1)), vertex_in(l, mesh.F(f, 2)));
    }
    --layer;
    if (fi == SurfaceMesh::null_face()) {
      // A face of its own: three private vertex copies always make a valid triangle.
      auto copy = [&](std::int32_t v) { return out.sm.add_vertex(Point(mesh.V(v, 0), mesh.V(v, 1), mesh.V(v, 2))); };
      fi = out.sm.add_face(copy(mesh.F(f, 0)), copy(mesh.F(f, 1)), copy(mesh.F(f, 2)));
      layer = next_private_layer++;
    }
    if (out.original_face.size() <= fi.idx()) out.original_face.resize(fi.idx() + 1, -1);
    out.original_face[fi.idx()] = static_cast<std::int32_t>(f);
    out.layer_of_face[static_cast<std::size_t>(f)] = layer;
  }
  return out;
}

bool share_a_vertex(const Triangles& F, std::int32_t f, std::int32_t g) {
  for (int a = 0; a < 3; ++a) {
    for (int b = 0; b < 3; ++b) {
      if (F(f, a) == F(g, b)) return true;
    }
  }
  return false;
}

// CGAL's verdict for faces f and g with the vertices they share in the input shared in the
// Surface_mesh too (so that touching in a shared edge or vertex is not an intersection).
bool intersect_with_sharing(const TriMesh& mesh, std::int32_t f, std::int32_t g) {
  SurfaceMesh sm;
  std::map<std::int32_t, VertexIndex> vertex;
  auto v = [&](std::int32_t i) {
    auto it = vertex.find(i);
    if (it != vertex.end()) return it->second;
    const VertexIndex created = sm.add_vertex(Point(mesh.V(i, 0), mesh.V(i, 1), mesh.V(i, 2)));
    vertex.emplace(i, created);
    return created;
  };
  add_either_winding(sm, v(mesh.F(f, 0)), v(mesh.F(f, 1)), v(mesh.F(f, 2)));
  if (add_either_winding(sm, v(mesh.F(g, 0)), v(mesh.F(g, 1)), v(mesh.F(g, 2))) == SurfaceMesh::null_face()) {
    // Not representable with sharing (not met in practice: two triangles always fit with one
    // of g's windings); keep the verdict without sharing, which CGAL already gave.
    return true;
  }
  std::vector<std::pair<FaceIndex, FaceIndex>> pairs;
  PMP::self_intersections<CGAL::Sequential_tag>(sm, std::back_inserter(pairs));
  for (const auto& [a, b] : pairs) {
    if (a != b) return true;
  }
  return false;
}

}  // namespace

SelfIntersections self_intersections(const TriMesh& mesh, const SelfIntersectionOptions& options) {
  const std::string name = options.name.empty() ? std::string("mesh") : "mesh '" + options.name + "'";
  validate(mesh, "metrics::self_intersections: " + name);
  if (options.max_listed_pairs < 0) {
    throw InvalidInput("SelfIntersectionOptions::max_listed_pairs must be >= 0, got " +
                       std::to_string(options.max_listed_pairs));
  }
  SelfIntersections result;
  try {
    std::int64_t n_repeated = 0;
    const LayeredMesh layered = build_layered(mesh, n_repeated);
    // Every face has three distinct vertices, so the precondition is_triangle_mesh holds; it is
    // an assertion that release builds drop (STYLE.md A2), hence checked here, always.
    if (!CGAL::is_triangle_mesh(layered.sm)) {
      throw DependencyError("metrics::self_intersections: " + name + ": Surface_mesh is not a triangle mesh");
    }
    std::vector<std::pair<FaceIndex, FaceIndex>> found;
    PMP::self_intersections<CGAL::Sequential_tag>(layered.sm, std::back_inserter(found));

    std::vector<std::array<std::int32_t, 2>> pairs;
    pairs.reserve(found.size());
    std::int64_t n_collinear = 0;
    for (const auto& [a, b] : found) {
      if (a == b) {
        ++n_collinear;  // CGAL's report of a degenerate face: not tested against others
        continue;
      }
      std::int32_t f = layered.original_face[a.idx()], g = layered.original_face[b.idx()];
      if (f > g) std::swap(f, g);
      const bool same_layer =
          layered.layer_of_face[static_cast<std::size_t>(f)] == layered.layer_of_face[static_cast<std::size_t>(g)];
      if (!same_layer && share_a_vertex(mesh.F, f, g) && !intersect_with_sharing(mesh, f, g)) continue;
      pairs.push_back({f, g});
    }
    // CGAL's box traversal order is an implementation detail: sort for a stable listing.
    std::sort(pairs.begin(), pairs.end());
    pairs.erase(std::unique(pairs.begin(), pairs.end()), pairs.end());
    result.n_intersecting_pairs = static_cast<std::int64_t>(pairs.size());
    std::vector<std::int32_t> involved;
    involved.reserve(2 * pairs.size());
    for (const auto& p : pairs) {
      involved.push_back(p[0]);
      involved.push_back(p[1]);
    }
    std::sort(involved.begin(), involved.end());
    result.n_faces_involved =
        static_cast<std::int64_t>(std::unique(involved.begin(), involved.end()) - involved.begin());
    if (static_cast<std::int64_t>(pairs.size()) > options.max_listed_pairs) {
      pairs.resize(static_cast<std::size_t>(options.max_listed_pairs));
    }
    result.pairs = std::move(pairs);
    result.n_degenerate_faces_skipped = n_repeated + n_collinear;
  } catch (const osteon::Error&) {
    throw;
  } catch (const std::exception& e) {
    throw DependencyError("metrics::self_intersections: " + name + ": CGAL failed: " + e.what());
  }
  return result;
}

}  // namespace osteon::metrics
