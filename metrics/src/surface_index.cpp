// The only file of osteon_metrics that includes Embree.
//
// Division of labour: Embree's float BVH over a recentred copy of the mesh decides which
// triangles a query can possibly be closest to; for those, the callback computes the exact
// closest point in double from our own recentred double vertices. The answer for a query is
// the lexicographic minimum of (squared distance, face index) over all triangles, which makes
// it independent of traversal order, thread count and of the initial search radius, as long
// as culling is conservative (see query_radius below).
#include "osteon/metrics/surface_index.h"

#include "osteon/core/error.h"
#include "osteon/core/memory.h"
#include "osteon/core/validate.h"
#include "osteon/embree_device/device.h"
#include "radix_sort.h"

#include <embree3/rtcore.h>
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_reduce.h>
#include <tbb/parallel_sort.h>

#include <Eigen/Geometry>

#include <algorithm>
#include <array>
#include <atomic>
#include <cmath>
#include <cstring>
#include <limits>
#include <mutex>
#include <optional>
#include <string>
#include <utility>

namespace osteon::metrics {
namespace {

using Vec3 = Eigen::Vector3d;

// A triangle is "flat" (treated as its three segments, and without a usable normal) when
// |n|^2 <= kFlatSq * l^4, n = (b-a)x(c-a), l the longest edge: |n|/l^2 <= 3.2e-8, about the
// ratio of its height to its length. Below this the computed normal has a relative error of
// roughly 4 eps l^2/|n| > 1e-8, so projecting on the plane would no longer beat the boundary
// segments, whose distance differs from the true one by at most the triangle's inradius
// (|n| / perimeter <= 1.6e-8 l): the threshold balances the two errors.
constexpr double kFlatSq = 1e-15;

// Culling margin, relative to |q| + (radius of the recentred mesh), added to the best distance
// before it becomes Embree's float query radius. Sources of float error between our double
// geometry and Embree's culling test: vertices and query rounded to float (each coordinate by
// at most 2^-24 of its magnitude, so <= sqrt(3) 2^-24 (|q| + R) in position), and Embree's float
// arithmetic in the sphere/box test (a handful of roundings of magnitude <= |q| + R, each
// 2^-24 relative). Together fewer than 16 * 2^-24 ~ 1e-6 of |q| + R; quantised (compact) nodes
// round their boxes outward, which only adds conservatism. A larger margin costs nothing
// measurable (scan points are 1e-2 mm from a surface whose triangles are 1e-1 mm wide).
constexpr double kMarginRel = 4e-6;
// Relative slack on the distance itself, for the float radius conversion and squaring.
constexpr double kRadiusRel = 1e-6;
// Most queries answered together by one BVH traversal (see Patch).
constexpr std::size_t kMaxBlock = 64;

enum FaceKind : std::uint8_t { kRegular = 0, kFlat = 1, kRepeated = 2 };

// The closest point of one triangle, in the triangle's own corner order.
struct TriangleHit {
  double dist_sq = std::numeric_limits<double>::infinity();
  Vec3 point = Vec3::Zero();            // recentred [mm]
  std::array<double, 3> weight{};       // barycentric, per corner of F(f, :)
  ClosestFeature feature = ClosestFeature::Face;
};

// Edge k of a face runs from corner k to corner k+1; given two distinct corners, which edge.
inline ClosestFeature edge_between(int ka, int kb) {
  const int k = (kb == (ka + 1) % 3) ? ka : kb;
  return static_cast<ClosestFeature>(static_cast<int>(ClosestFeature::Edge0) + k);
}
inline ClosestFeature vertex_feature(int k) {
  return static_cast<ClosestFeature>(static_cast<int>(ClosestFeature::Vertex0) + k);
}

// Exact closest point of triangle f to q, in double.
//
// Everything is computed in a canonical vertex order (ascending vertex index) and every edge
// as the segment from its lower to its higher vertex index: two faces that share an edge or a
// vertex, or duplicate faces, then give bitwise-identical distances for points closest to the
// shared part, so that ties are exact and go to the lowest face index as documented.
// Interior: projection on the plane when the projection lies strictly inside (signs of the
// three sub-triangle areas against n); otherwise the closest point is on the boundary (the triangle is
// convex), found as the nearest of the three segments. Flat triangles skip the plane.
// Equivalent to Ericson, Real-Time Collision Detection (2005) 5.1.5, but order-independent.
// One triangle as a query reads it: corner vertex indices and positions (recentred, in the
// face's own corner order), its kind and its bounding box.
struct Triangle {
  std::array<std::int32_t, 3> vi;
  std::array<Vec3, 3> p;
  Vec3 lo, hi;
  std::uint8_t kind;
};

inline Triangle load_triangle(const Points3& V, const Triangles& F, const std::vector<std::uint8_t>& kind,
                              std::int32_t f) {
  Triangle t;
  for (int k = 0; k < 3; ++k) {
    t.vi[static_cast<std::size_t>(k)] = F(f, k);
    t.p[static_cast<std::size_t>(k)] = V.row(F(f, k));
  }
  t.lo = t.p[0].cwiseMin(t.p[1]).cwiseMin(t.p[2]);
  t.hi = t.p[0].cwiseMax(t.p[1]).cwiseMax(t.p[2]);
  t.kind = kind[static_cast<std::size_t>(f)];
  return t;
}

// bound_sq: the caller's best squared distance; a triangle whose plane is already farther is
// reported as infinitely far without finishing the computation (a lower bound, so never
// wrongly: the distance to a triangle is at least the distance to its plane).
inline TriangleHit closest_on_triangle(const Vec3& q, const Triangle& t,
                                       double bound_sq = std::numeric_limits<double>::infinity()) {
  const std::uint8_t kind = t.kind;
  const std::array<std::int32_t, 3>& vi = t.vi;
  std::array<int, 3> corner{0, 1, 2};  // corners sorted by vertex index
  if (vi[static_cast<std::size_t>(corner[0])] > vi[static_cast<std::size_t>(corner[1])]) std::swap(corner[0], corner[1]);
  if (vi[static_cast<std::size_t>(corner[1])] > vi[static_cast<std::size_t>(corner[2])]) std::swap(corner[1], corner[2]);
  if (vi[static_cast<std::size_t>(corner[0])] > vi[static_cast<std::size_t>(corner[1])]) std::swap(corner[0], corner[1]);
  const Vec3& p0 = t.p[static_cast<std::size_t>(corner[0])];
  const Vec3& p1 = t.p[static_cast<std::size_t>(corner[1])];
  const Vec3& p2 = t.p[static_cast<std::size_t>(corner[2])];

  TriangleHit hit;
  // Which segments can hold the closest point: with the projection outside, only edges whose
  // outer side contains it (s <= 0; a vertex closest point lies on such an edge too).
  std::array<bool, 3> visible{true, true, true};
  if (kind == kRegular) {
    const Vec3 n = (p1 - p0).cross(p2 - p0);
    const double nn = n.squaredNorm();
    const double h = (q - p0).dot(n);
    if (h * h > bound_sq * nn * (1 + 1e-12)) return hit;  // dist_sq stays infinite
    const double s0 = n.dot((p2 - p1).cross(q - p1));
    const double s1 = n.dot((p0 - p2).cross(q - p2));
    const double s2 = n.dot((p1 - p0).cross(q - p0));
    // Strictly inside only: a projection on an edge goes through the canonical segment below,
    // so that it ties exactly with the neighbour sharing that edge.
    if (s0 > 0 && s1 > 0 && s2 > 0) {
      hit.dist_sq = h * h / nn;
      hit.point = q - (h / nn) * n;
      const double total = s0 + s1 + s2;
      hit.weight[static_cast<std::size_t>(corner[0])] = s0 / total;
      hit.weight[static_cast<std::size_t>(corner[1])] = s1 / total;
      hit.weight[static_cast<std::size_t>(corner[2])] = s2 / total;
      hit.feature = ClosestFeature::Face;
      return hit;
    }
    visible = {s2 <= 0, s0 <= 0, s1 <= 0};  // segments (0,1), (1,2), (0,2) below
  }
  // Segments (lower, higher canonical corner): (0,1), (1,2), (0,2).
  const Vec3* ends[3][2] = {{&p0, &p1}, {&p1, &p2}, {&p0, &p2}};
  const int ends_corner[3][2] = {{corner[0], corner[1]}, {corner[1], corner[2]}, {corner[0], corner[2]}};
  for (int s = 0; s < 3; ++s) {
    if (!visible[static_cast<std::size_t>(s)]) continue;
    const Vec3& a = *ends[s][0];
    const Vec3& b = *ends[s][1];
    const Vec3 d = b - a;
    const double dd = d.squaredNorm();
    double u = dd > 0 ? (q - a).dot(d) / dd : 0.0;
    Vec3 c;
    if (u <= 0) {
      u = 0;
      c = a;  // exactly the vertex, so every face using it gives the same distance
    } else if (u >= 1) {
      u = 1;
      c = b;
    } else {
      c = a + u * d;
    }
    const double dist_sq = (q - c).squaredNorm();
    if (dist_sq < hit.dist_sq) {
      hit.dist_sq = dist_sq;
      hit.point = c;
      hit.weight = {0, 0, 0};
      const int ka = ends_corner[s][0], kb = ends_corner[s][1];
      if (u == 0) {
        hit.weight[static_cast<std::size_t>(ka)] = 1;
        hit.feature = vertex_feature(ka);
      } else if (u == 1) {
        hit.weight[static_cast<std::size_t>(kb)] = 1;
        hit.feature = vertex_feature(kb);
      } else {
        hit.weight[static_cast<std::size_t>(ka)] = 1 - u;
        hit.weight[static_cast<std::size_t>(kb)] = u;
        hit.feature = (vi[static_cast<std::size_t>(ka)] == vi[static_cast<std::size_t>(kb)])
                          ? vertex_feature(ka)
                          : edge_between(ka, kb);
      }
    }
  }
  return hit;
}

std::uint8_t classify_face(const Points3& V, const Triangles& F, Eigen::Index f) {
  const std::int32_t a = F(f, 0), b = F(f, 1), c = F(f, 2);
  if (a == b || b == c || a == c) return kRepeated;
  // Canonical order, so that the test agrees for every rotation of the same triangle.
  std::array<std::int32_t, 3> s{a, b, c};
  std::sort(s.begin(), s.end());
  const Vec3 p0 = V.row(s[0]), p1 = V.row(s[1]), p2 = V.row(s[2]);
  const double l_sq = std::max({(p1 - p0).squaredNorm(), (p2 - p1).squaredNorm(), (p2 - p0).squaredNorm()});
  const double n_sq = (p1 - p0).cross(p2 - p0).squaredNorm();
  return (n_sq <= kFlatSq * l_sq * l_sq) ? kFlat : kRegular;
}

// Morton code of 21-bit cell coordinates: interleave x, y, z bits.
inline std::uint64_t spread_bits(std::uint64_t x) {
  x &= 0x1FFFFF;
  x = (x | x << 32) & 0x1F00000000FFFFull;
  x = (x | x << 16) & 0x1F0000FF0000FFull;
  x = (x | x << 8) & 0x100F00F00F00F00Full;
  x = (x | x << 4) & 0x10C30C30C30C30C3ull;
  x = (x | x << 2) & 0x1249249249249249ull;
  return x;
}

// Morton order packed with the element index in one 64-bit key: the index takes the low
// bits (enough for n elements), the interleaved cell coordinates the rest (at most 21 bits per
// axis). Keys are unique, so the order is total and independent of the sort algorithm; sorting
// 8-byte keys moves half the memory of (code, index) pairs, which matters here: fresh memory
// costs about 3 s per GiB to fault in on these machines.
class MortonKeys {
 public:
  MortonKeys(std::int64_t n, const Eigen::Vector3d& lo, const Eigen::Vector3d& hi) {
    while ((std::int64_t{1} << index_bits_) < n) ++index_bits_;
    axis_bits_ = std::min(21, (64 - index_bits_) / 3);
    const double cells = static_cast<double>((std::uint64_t{1} << axis_bits_) - 1);
    lo_ = lo;
    cells_ = cells;
    scale_ = Eigen::Vector3d::Constant(cells).cwiseQuotient((hi - lo).cwiseMax(1e-300));
  }
  // Keys whose cells nest in a lattice of cubes of side `cell` from `origin` (cube (i, j, l)
  // holds the fine cells (i 2^k + a, ...)): sorted keys list every cube's points together.
  // Empty when `max_cells` cubes per axis do not fit the key.
  static std::optional<MortonKeys> aligned(std::int64_t n, const Eigen::Vector3d& origin, double cell,
                                           std::int64_t max_cells) {
    MortonKeys m(n, origin, origin + Eigen::Vector3d::Ones());
    int grid_bits = 0;
    while ((std::int64_t{1} << grid_bits) < max_cells) ++grid_bits;
    if (grid_bits > m.axis_bits_) return std::nullopt;
    m.scale_ = Eigen::Vector3d::Constant(std::ldexp(1.0, m.axis_bits_ - grid_bits) / cell);
    return m;
  }
  std::uint64_t key(const Eigen::Vector3d& p, std::int64_t index) const {
    std::uint64_t code = 0;
    for (int k = 0; k < 3; ++k) {
      const double cell = std::clamp((p[k] - lo_[k]) * scale_[k], 0.0, cells_);
      code |= spread_bits(static_cast<std::uint64_t>(cell)) << k;
    }
    return (code << index_bits_) | static_cast<std::uint64_t>(index);
  }
  std::int64_t index(std::uint64_t key) const {
    return static_cast<std::int64_t>(key & ((std::uint64_t{1} << index_bits_) - 1));
  }
  int index_bits() const { return index_bits_; }

 private:
  int index_bits_ = 1;
  int axis_bits_ = 21;
  double cells_ = 0;
  Eigen::Vector3d lo_, scale_;
};

inline SignStatus worse(SignStatus a, SignStatus b) {
  if (a == SignStatus::Defined) return b;
  if (b == SignStatus::Defined) return a;
  return std::min(a, b);  // Boundary < NonManifold < Inconsistent < Degenerate: the first cause wins
}

// What the pseudo-normal signs need (Bærentzen & Aanæs 2005), built once on demand.
struct SignData {
  std::vector<std::int32_t> neighbour;      // 3F: the face across edge k of f, or -1
  std::vector<SignStatus> edge_status;      // 3F
  // Faces around each vertex (repeated-index faces left out, as in mesh_topology), ascending,
  // as CSR: incident[offset[v] .. offset[v + 1]).
  std::vector<std::int64_t> offset;         // #V + 1
  std::vector<std::int32_t> incident;
  std::vector<SignStatus> vertex_status;    // #V
  bool is_closed = false;
  double signed_volume_mm3 = 0;             // Σ a·(b×c)/6 over the faces, recentred
};

// What the query callback reads: the exact geometry.
struct Geometry {
  Points3 V;                       // recentred double vertices [mm]
  Triangles F;                     // shared with Embree as its index buffer
  std::vector<std::uint8_t> kind;  // FaceKind per face
  std::vector<std::int32_t> original_face;  // internal face -> the input's face index
};

// Lower bounds on the distance from a query to the triangles of a certificate cube: a triangle
// lies in its plane and, inside that plane, behind each of its three edges, so its distance from
// p is at least that to the half-plane behind any one edge. With unit normal n and an outward
// in-plane normal m_k of edge k (m_k ⊥ n, |m_k| <= 1), that distance is at least
// sqrt(h² + max(0, o_k)²), h = n·p − n·p0 and o_k = m_k·p − m_k·p_k (exactly it for |m_k| = 1;
// here m_k = (e_k × n)/l, l the longest edge, which saves two square roots); so
//   lb² = h² + max(0, o_0, o_1, o_2)² ≤ d².
// Unlike the distance to the bounding box, this separates a face from its neighbours just past
// the shared edge (on a smooth surface their boxes all hold the query's height), and it is the
// exact distance when p projects inside the triangle. Stored per triangle as four planes
// (a, b, c, −offset), structure of arrays, `stride` (a multiple of 8) apart. Zero-area and badly
// shaped triangles get zero planes (lb = 0: always tested), see kShapedSq and kBoundRel.
constexpr std::size_t kPlanes = 4;
constexpr std::size_t kPlaneRows = 4 * kPlanes;
// A triangle gets planes only if |n|² >= kShapedSq · l⁴ (l its longest edge, so |n|/l² >= 1e-3:
// height at least ~1e-3 of the length). Then the unit normal's direction error is below
// 4 eps l²/|n| ≈ 1e-12 rad, and every term of lb is computed within ~1e-12 (|p| + R) of its
// exact value (R the largest recentred vertex norm).
constexpr double kShapedSq = 1e-6;
// A triangle is skipped only if lb > best distance + kBoundRel (|p| + R): 100 times the error
// above, and the best distance itself is exact to ~1e-15 of the same scale, so a triangle that
// could beat or tie the best in double is never skipped.
constexpr double kBoundRel = 1e-10;

typedef double Double8 __attribute__((vector_size(64)));
typedef std::int64_t Int8 __attribute__((vector_size(64)));

// lb² of the triangles [0, n) (n a multiple of 8) into out, and the index of the smallest; plain
// GCC vectors, compiled once for AVX-512 (eight lanes) and once for the x86-64 baseline (SSE2,
// as pairs) and picked at run time. Any index of a smallest bound is fine (see nearest()).
__attribute__((always_inline)) inline std::size_t plane_bounds_body(const double* plane, std::size_t stride,
                                                                    std::size_t n, const Vec3& p, double* out) {
  const Double8 zero = {};
  const Double8 x = zero + p.x(), y = zero + p.y(), z = zero + p.z();
  Double8 smallest = zero + std::numeric_limits<double>::infinity();
  Int8 smallest_at = {}, at = {0, 1, 2, 3, 4, 5, 6, 7};
  for (std::size_t t = 0; t < n; t += 8, at += 8) {
    Double8 h = zero, o = zero;
    for (std::size_t k = 0; k < kPlanes; ++k) {
      Double8 a, b, c, d;
      std::memcpy(&a, plane + (4 * k) * stride + t, sizeof a);
      std::memcpy(&b, plane + (4 * k + 1) * stride + t, sizeof b);
      std::memcpy(&c, plane + (4 * k + 2) * stride + t, sizeof c);
      std::memcpy(&d, plane + (4 * k + 3) * stride + t, sizeof d);
      const Double8 side = a * x + b * y + c * z + d;
      if (k == 0) {
        h = side;
      } else {
        o = side > o ? side : o;
      }
    }
    const Double8 lb_sq = h * h + o * o;
    std::memcpy(out + t, &lb_sq, sizeof lb_sq);
    const Int8 less = lb_sq < smallest;
    smallest = less ? lb_sq : smallest;
    smallest_at = less ? at : smallest_at;
  }
  std::size_t best = 0;
  for (int k = 1; k < 8; ++k) best = smallest[k] < smallest[best] ? static_cast<std::size_t>(k) : best;
  return static_cast<std::size_t>(smallest_at[best]);
}
__attribute__((target("avx512f"))) std::size_t plane_bounds_avx512(const double* plane, std::size_t stride,
                                                                   std::size_t n, const Vec3& p, double* out) {
  return plane_bounds_body(plane, stride, n, p, out);
}
std::size_t plane_bounds_baseline(const double* plane, std::size_t stride, std::size_t n, const Vec3& p, double* out) {
  return plane_bounds_body(plane, stride, n, p, out);
}
using PlaneBounds = std::size_t (*)(const double*, std::size_t, std::size_t, const Vec3&, double*);
const PlaneBounds plane_bounds = __builtin_cpu_supports("avx512f") ? plane_bounds_avx512 : plane_bounds_baseline;

// The certificate cells (docs/metrics.md, "Certified cells"): queries are grouped by the cube
// of side cell_mm (a lattice from `origin`) that holds them; one Embree query collects every
// triangle whose box meets the ball B(c, ball_mm) around the cube's centre c, ball_mm = half
// the cube's diagonal plus delta. For a member q whose best collected triangle lies at d with
// d + |q - c| <= ball_mm, every triangle at most d from q meets B(q, d) ⊂ B(c, ball_mm), so it
// was collected: d is the global minimum, ties included. Others take the path below.
struct Lattice {
  bool usable = false;
  Vec3 origin = Vec3::Zero();  // a lattice corner, recentred [mm]
  double cell_mm = 0, inv_cell = 0;
  double ball_mm = 0;
};

}  // namespace

struct SurfaceIndex::Impl {
  // Declaration order matters: the scene uses F's memory as a shared buffer, and must be
  // released before its device, which is released before the error sink it points to.
  Geometry geom;
  Points3& V = geom.V;
  Triangles& F = geom.F;
  std::vector<std::uint8_t>& kind = geom.kind;
  Eigen::Vector3d centre_mm = Eigen::Vector3d::Zero();
  double mesh_radius_mm = 0;        // max |recentred vertex|
  std::int64_t n_degenerate = 0;
  std::int64_t n_input_vertices = 0;
  double block_extent_mm = 0;       // largest diagonal of a block of queries (see Patch)
  // Morton keys of the internal faces' centroids (in input coordinates), ascending: a query's
  // own key finds faces near it in O(log F), a first candidate after a jump of the query curve.
  std::optional<MortonKeys> face_morton;
  std::vector<std::uint64_t> face_keys;
  BoundingBox bbox;
  Lattice lattice;  // groups queries near the surface for a certified answer
  // Declaration order matters: the scene must be released before its device.
  embree_device::Device device{"metrics::SurfaceIndex"};
  embree_device::Scene scene{device};

  std::once_flag sign_once;
  SignData sign;

  void throw_if_failed(const char* step) const { device.throw_if_failed(step); }

  void prepare_signs();
  SignStatus sign_normal(std::int32_t f, ClosestFeature feature, Vec3& normal) const;
  int corner_of(std::int32_t g, std::int32_t v) const { return F(g, 0) == v ? 0 : (F(g, 1) == v ? 1 : 2); }
  // Angle-weighted pseudo-normal of a vertex, not normalised (only signs matter). Computed
  // when a query needs it: few closest points are vertices, and an atan2 per corner of the
  // whole mesh up front costs more than all of those together.
  Vec3 vertex_normal(std::int32_t v) const {
    Vec3 normal = Vec3::Zero();
    for (auto i = sign.offset[static_cast<std::size_t>(v)]; i < sign.offset[static_cast<std::size_t>(v) + 1]; ++i) {
      const std::int32_t g = sign.incident[static_cast<std::size_t>(i)];
      const int k = corner_of(g, v);
      const Vec3 p = V.row(v);
      const Vec3 u = Vec3(V.row(F(g, (k + 1) % 3))) - p;
      const Vec3 w = Vec3(V.row(F(g, (k + 2) % 3))) - p;
      const double angle_rad = std::atan2(u.cross(w).norm(), u.dot(w));
      normal += angle_rad * face_normal(g);
    }
    return normal;
  }
  // Unit outward normal of a face, zero for flat and repeated-index faces. Recomputed where
  // needed rather than stored: #F×3 doubles of fresh memory cost more than the cross products.
  Vec3 face_normal(std::int32_t f) const {
    if (kind[static_cast<std::size_t>(f)] != kRegular) return Vec3::Zero();
    const Vec3 a = V.row(F(f, 0)), b = V.row(F(f, 1)), c = V.row(F(f, 2));
    return (b - a).cross(c - a).normalized();
  }
};

namespace {

// The best candidate of one query so far.
struct Best {
  double dist_sq = std::numeric_limits<double>::infinity();
  std::int32_t face = -1;                                      // internal index
  std::int32_t original = std::numeric_limits<std::int32_t>::max();  // the input's index, for ties
  TriangleHit hit;
};

// Offers a triangle to a query; true if it became the best. Ordering is lexicographic in
// (squared distance, input face index), so the result does not depend on the order of offers.
inline bool offer(Best& b, const Vec3& q, const Triangle& t, std::int32_t face, std::int32_t original) {
  // Cheap lower bound first: the distance to the triangle's bounding box; most candidates fail
  // it. The slack keeps a rounding difference from skipping a triangle that ties exactly (ties
  // go to the lowest index, so every tying triangle must be examined).
  const Vec3 gap = (t.lo - q).cwiseMax(q - t.hi).cwiseMax(0.0);
  if (gap.squaredNorm() > b.dist_sq * (1 + 1e-12)) return false;
  const TriangleHit hit = closest_on_triangle(q, t, b.dist_sq);
  if (hit.dist_sq < b.dist_sq || (hit.dist_sq == b.dist_sq && original < b.original)) {
    b.dist_sq = hit.dist_sq;
    b.face = face;
    b.original = original;
    b.hit = hit;
    return true;
  }
  return false;
}

// A greedy walk over the mesh from b's face: offers the faces next to the feature holding b's
// closest point (the face across an edge, the faces around a vertex) while that improves b.
// Gives a bound that is usually the answer, after a few triangle tests; only a bound, since a
// local minimum need not be the global one.
// Faces already offered to one query, so that a later pass can skip them (an offer of the same
// face again cannot change the answer). Holds the first kMax; later ones are simply re-offered.
struct Offered {
  static constexpr int kMax = 16;
  std::array<std::int32_t, kMax> face;
  int n = 0;
  void add(std::int32_t f) {
    if (n < kMax) face[static_cast<std::size_t>(n++)] = f;
  }
  bool has(std::int32_t f) const {
    for (int i = 0; i < n; ++i) {
      if (face[static_cast<std::size_t>(i)] == f) return true;
    }
    return false;
  }
};

void descend(Best& b, const Vec3& q, const Geometry& g, const SignData& sign, Offered& offered) {
  for (int step = 0; step < 64 && b.face >= 0; ++step) {
    const std::int32_t f = b.face;
    const int code = static_cast<int>(b.hit.feature);
    if (b.hit.feature == ClosestFeature::Face) return;
    bool improved = false;
    if (code <= static_cast<int>(ClosestFeature::Edge2)) {
      const int k = code - static_cast<int>(ClosestFeature::Edge0);
      const std::int32_t h = sign.neighbour[static_cast<std::size_t>(3 * f + k)];
      if (h >= 0) {
        improved = offer(b, q, load_triangle(g.V, g.F, g.kind, h), h, g.original_face[static_cast<std::size_t>(h)]);
        offered.add(h);
      }
    } else {
      const std::int32_t v = g.F(f, code - static_cast<int>(ClosestFeature::Vertex0));
      for (auto i = sign.offset[static_cast<std::size_t>(v)]; i < sign.offset[static_cast<std::size_t>(v) + 1]; ++i) {
        const std::int32_t h = sign.incident[static_cast<std::size_t>(i)];
        if (h == f) continue;
        improved |= offer(b, q, load_triangle(g.V, g.F, g.kind, h), h, g.original_face[static_cast<std::size_t>(h)]);
        offered.add(h);
      }
    }
    if (!improved) return;
  }
}

// The float radius Embree may cull with so that every triangle within `distance_mm` of the
// query is still offered (see kMarginRel, kRadiusRel).
inline float culling_radius(double distance_mm, double margin_mm) {
  const double r = distance_mm * (1 + kRadiusRel) + margin_mm;
  return std::nextafter(static_cast<float>(r), std::numeric_limits<float>::infinity());
}

// A single query whose search sphere shrinks as candidates improve (far points, and points
// whose neighbourhood is not cached in a Patch).
struct ShrinkingQuery {
  const Geometry* geometry = nullptr;
  Vec3 q = Vec3::Zero();  // recentred [mm]
  double margin_mm = 0;
  Best best;
};

bool shrinking_callback(RTCPointQueryFunctionArguments* args) {
  auto* s = static_cast<ShrinkingQuery*>(args->userPtr);
  const auto f = static_cast<std::int32_t>(args->primID);
  const Geometry& g = *s->geometry;
  if (!offer(s->best, s->q, load_triangle(g.V, g.F, g.kind, f), f, g.original_face[static_cast<std::size_t>(f)])) {
    return false;
  }
  const float r = culling_radius(std::sqrt(s->best.dist_sq), s->margin_mm);
  if (r < args->query->radius) {
    args->query->radius = r;
    return true;
  }
  return false;
}

// Scan points come in dense runs along the Morton curve. A block of consecutive queries that
// fits in a small box (about two triangles wide) is answered together: one Embree point query
// of fixed radius R around the block's centre collects every triangle that meets the ball
// B(centre, R), with R chosen so that each member's own search ball B(q, d_q) (d_q an upper
// bound on its distance: the exact distance to a nearby face) lies inside it. Every triangle
// that could be closest to a member is then in the block's list, and the exact answer is the
// minimum over that list: one BVH traversal for the whole block instead of one per point. Each
// answer is still the exact global minimum, so blocks change the speed, never the result.
struct PatchTriangle {
  Triangle t;
  std::int32_t face, original;
};
struct Patch {
  const Geometry* geometry = nullptr;
  Vec3 centre = Vec3::Zero();
  double radius_sq_mm2 = 0;  // keep triangles whose bounding box meets B(centre, radius)
  std::vector<PatchTriangle> triangles;
};

bool collect_callback(RTCPointQueryFunctionArguments* args) {
  auto* patch = static_cast<Patch*>(args->userPtr);
  const auto f = static_cast<std::int32_t>(args->primID);
  const Geometry& g = *patch->geometry;
  const Triangle t = load_triangle(g.V, g.F, g.kind, f);
  // Embree offers whole leaves; a triangle whose box misses the ball cannot meet it.
  const Vec3 gap = (t.lo - patch->centre).cwiseMax(patch->centre - t.hi).cwiseMax(0.0);
  if (gap.squaredNorm() <= patch->radius_sq_mm2) {
    patch->triangles.push_back({t, f, g.original_face[static_cast<std::size_t>(f)]});
  }
  return false;  // the radius stays: the patch is the whole ball
}

// One certificate cube's candidates (see Lattice): the triangles whose box meets the cube's
// ball, with their bounding planes for plane_bounds (padded to a multiple of 8 with infinite bounds).
struct CellCandidates {
  Vec3 centre = Vec3::Zero();
  Patch patch;
  std::vector<double> plane, bound;  // kPlaneRows rows of `stride`; one lb² per triangle
  std::size_t stride = 0;

  // Collects the ball of the cube with lattice coordinates c.
  void collect(RTCScene scene, const Lattice& lattice, const std::array<std::int64_t, 3>& c, double mesh_radius_mm) {
    for (int k = 0; k < 3; ++k) {
      centre[k] = lattice.origin[k] + (static_cast<double>(c[static_cast<std::size_t>(k)]) + 0.5) * lattice.cell_mm;
    }
    patch.triangles.clear();
    patch.centre = centre;
    patch.radius_sq_mm2 = lattice.ball_mm * lattice.ball_mm * (1 + 1e-9);
    RTCPointQuery query;
    query.x = static_cast<float>(centre.x());
    query.y = static_cast<float>(centre.y());
    query.z = static_cast<float>(centre.z());
    query.time = 0.0f;
    query.radius = culling_radius(lattice.ball_mm, kMarginRel * (centre.norm() + lattice.ball_mm + mesh_radius_mm));
    RTCPointQueryContext context;
    rtcInitPointQueryContext(&context);
    rtcPointQuery(scene, &query, &context, collect_callback, &patch);
    const std::size_t n_listed = patch.triangles.size();
    stride = (n_listed + 7) & ~std::size_t{7};
    plane.assign(kPlaneRows * stride, 0.0);
    bound.resize(stride);
    // Padding: an infinite bound, never the smallest.
    for (std::size_t t = n_listed; t < stride; ++t) plane[3 * stride + t] = std::numeric_limits<double>::infinity();
    for (std::size_t t = 0; t < n_listed; ++t) {
      const Triangle& tri = patch.triangles[t].t;
      if (tri.kind != kRegular) continue;
      const Vec3 n = (tri.p[1] - tri.p[0]).cross(tri.p[2] - tri.p[0]);
      double l_sq = 0;
      for (std::size_t k = 0; k < 3; ++k) l_sq = std::max(l_sq, (tri.p[(k + 1) % 3] - tri.p[k]).squaredNorm());
      if (!(n.squaredNorm() >= kShapedSq * l_sq * l_sq)) continue;
      const Vec3 unit = n / std::sqrt(n.squaredNorm());
      const double edge_scale = 1 / std::sqrt(l_sq);
      auto put = [&](std::size_t k, const Vec3& normal, const Vec3& through) {
        for (int i = 0; i < 3; ++i) plane[(4 * k + static_cast<std::size_t>(i)) * stride + t] = normal[i];
        plane[(4 * k + 3) * stride + t] = -normal.dot(through);
      };
      put(0, unit, tri.p[0]);
      for (std::size_t k = 0; k < 3; ++k) {
        // Edge k runs p_k -> p_k+1; e x n points out of the triangle and has length |e| <= l:
        // scaled by 1/l, not 1/|e| (one square root instead of three), o_k only gets smaller.
        put(k + 1, edge_scale * (tri.p[(k + 1) % 3] - tri.p[k]).cross(unit), tri.p[k]);
      }
    }
  }

  // The exact minimum over the collected triangles. The one with the smallest lower bound is
  // offered first: lb is its exact distance when the query projects inside it, so it is nearly
  // always the answer, and its distance then leaves only near-ties to test.
  Best nearest(const Vec3& p, double mesh_radius_mm) {
    Best b;
    const std::size_t n_listed = patch.triangles.size();
    // (The padding's bounds are infinite, so the smallest is a listed triangle; min() is a guard.)
    const std::size_t first = std::min(plane_bounds(plane.data(), stride, stride, p, bound.data()), n_listed - 1);
    const PatchTriangle& likely = patch.triangles[first];
    offer(b, p, likely.t, likely.face, likely.original);
    const double d = std::sqrt(b.dist_sq) + kBoundRel * (p.norm() + mesh_radius_mm);
    const double limit = d * d;
    for (std::size_t t = 0; t < n_listed; ++t) {
      if (bound[t] > limit || t == first) continue;
      const PatchTriangle& pt = patch.triangles[t];
      offer(b, p, pt.t, pt.face, pt.original);
    }
    return b;
  }
};

}  // namespace

void SurfaceIndex::Impl::prepare_signs() {
  const Eigen::Index n_f = F.rows();
  const Eigen::Index n_v = V.rows();
  SignData& d = sign;
  // Every entry of these is written below; fresh pages are prepared first (osteon/core/memory.h).
  resize_prepared(d.neighbour, static_cast<std::size_t>(3 * n_f));
  resize_prepared(d.edge_status, static_cast<std::size_t>(3 * n_f));
  resize_prepared(d.vertex_status, static_cast<std::size_t>(n_v));

  // CSR of the faces around each vertex. Serial, so that each list is in ascending face order
  // (which fixes the order of the pseudo-normal sums): counts, inclusive prefix sums, then a
  // fill from the last face down that leaves offset[v] at the start of v's list.
  std::vector<std::int64_t>& offset = d.offset;
  resize_prepared(offset, static_cast<std::size_t>(n_v + 1));
  for (Eigen::Index f = 0; f < n_f; ++f) {
    if (kind[static_cast<std::size_t>(f)] == kRepeated) continue;
    for (int k = 0; k < 3; ++k) ++offset[static_cast<std::size_t>(F(f, k))];
  }
  for (std::size_t v = 1; v < static_cast<std::size_t>(n_v); ++v) offset[v] += offset[v - 1];
  offset[static_cast<std::size_t>(n_v)] = n_v > 0 ? offset[static_cast<std::size_t>(n_v) - 1] : 0;
  std::vector<std::int32_t>& incident = d.incident;
  resize_prepared(incident, static_cast<std::size_t>(offset.back()));
  for (Eigen::Index f = n_f - 1; f >= 0; --f) {
    if (kind[static_cast<std::size_t>(f)] == kRepeated) continue;
    for (int k = 2; k >= 0; --k) {
      incident[static_cast<std::size_t>(--offset[static_cast<std::size_t>(F(f, k))])] = static_cast<std::int32_t>(f);
    }
  }

  tbb::parallel_for(tbb::blocked_range<Eigen::Index>(0, n_f, 8192), [&](const tbb::blocked_range<Eigen::Index>& r) {
    for (Eigen::Index f = r.begin(); f < r.end(); ++f) {
      if (kind[static_cast<std::size_t>(f)] != kRepeated) continue;
      for (int k = 0; k < 3; ++k) {
        d.edge_status[static_cast<std::size_t>(3 * f + k)] = SignStatus::Degenerate;
        d.neighbour[static_cast<std::size_t>(3 * f + k)] = -1;
      }
    }
  });

  // Edges, from the vertex they leave: edge k of g runs v -> next; every face holding both v
  // and next is in v's list, with next either after v (same direction as g) or before it. Each
  // edge of a face is written by exactly one vertex.
  std::atomic<bool> open_or_non_manifold{false};
  tbb::parallel_for(tbb::blocked_range<Eigen::Index>(0, n_v, 4096), [&](const tbb::blocked_range<Eigen::Index>& r) {
    bool local_open = false;
    std::vector<std::int32_t> next, prev;
    std::vector<int> corner;
    for (Eigen::Index v = r.begin(); v < r.end(); ++v) {
      const auto begin = offset[static_cast<std::size_t>(v)], end = offset[static_cast<std::size_t>(v) + 1];
      const auto n = static_cast<std::size_t>(end - begin);
      next.resize(n);
      prev.resize(n);
      corner.resize(n);
      for (std::size_t i = 0; i < n; ++i) {
        const std::int32_t g = incident[static_cast<std::size_t>(begin) + i];
        const int k = corner_of(g, static_cast<std::int32_t>(v));
        corner[i] = k;
        next[i] = F(g, (k + 1) % 3);
        prev[i] = F(g, (k + 2) % 3);
      }
      for (std::size_t i = 0; i < n; ++i) {
        const std::int32_t f = incident[static_cast<std::size_t>(begin) + i];
        int uses = 1;
        std::int32_t other = -1;
        bool same_direction = false;
        for (std::size_t j = 0; j < n; ++j) {
          if (j == i) continue;
          const bool forward = next[j] == next[i];
          if (!forward && prev[j] != next[i]) continue;
          ++uses;
          other = incident[static_cast<std::size_t>(begin) + j];  // read only when it is the one other face
          same_direction = forward;
        }
        SignStatus status = SignStatus::Defined;
        if (uses == 1) {
          status = SignStatus::Boundary;
          local_open = true;
        } else if (uses >= 3) {
          status = SignStatus::NonManifold;
          local_open = true;
        } else if (same_direction) {
          status = SignStatus::Inconsistent;
        } else if (kind[static_cast<std::size_t>(f)] == kFlat || kind[static_cast<std::size_t>(other)] == kFlat) {
          status = SignStatus::Degenerate;
        }
        const auto e = static_cast<std::size_t>(3 * f + corner[i]);
        d.edge_status[e] = status;
        d.neighbour[e] = uses == 2 ? other : -1;
      }
    }
    if (local_open) open_or_non_manifold.store(true, std::memory_order_relaxed);
  });
  const bool any_face = std::any_of(kind.begin(), kind.end(), [](std::uint8_t k) { return k != kRepeated; });
  d.is_closed = any_face && !open_or_non_manifold.load();

  tbb::parallel_for(tbb::blocked_range<Eigen::Index>(0, n_v, 4096), [&](const tbb::blocked_range<Eigen::Index>& r) {
    for (Eigen::Index v = r.begin(); v < r.end(); ++v) {
      const auto begin = offset[static_cast<std::size_t>(v)], end = offset[static_cast<std::size_t>(v) + 1];
      if (begin == end) {  // unreferenced, or only in repeated-index faces: never a signed feature
        d.vertex_status[static_cast<std::size_t>(v)] = SignStatus::Degenerate;
        continue;
      }
      SignStatus status = SignStatus::Defined;
      for (auto i = begin; i < end; ++i) {
        const std::int32_t g = incident[static_cast<std::size_t>(i)];
        const int k = corner_of(g, static_cast<std::int32_t>(v));
        status = worse(status, d.edge_status[static_cast<std::size_t>(3 * g + k)]);
        status = worse(status, d.edge_status[static_cast<std::size_t>(3 * g + (k + 2) % 3)]);
        if (kind[static_cast<std::size_t>(g)] == kFlat) status = worse(status, SignStatus::Degenerate);
      }
      if (status == SignStatus::Defined) {
        // Every edge here is manifold: walk the fan across edges at v; a pinched vertex (two
        // fans touching) returns to the start before visiting every incident face.
        const std::int32_t start = incident[static_cast<std::size_t>(begin)];
        std::int32_t g = start;
        int k = corner_of(g, static_cast<std::int32_t>(v));
        std::int64_t steps = 0;
        std::int32_t came_from = -1;
        do {
          // The two edges of g at v are k (v -> next) and k+2 (prev -> v); leave by the one that
          // does not lead back to came_from.
          std::int32_t next = d.neighbour[static_cast<std::size_t>(3 * g + k)];
          if (next == came_from && steps > 0) next = d.neighbour[static_cast<std::size_t>(3 * g + (k + 2) % 3)];
          came_from = g;
          g = next;
          k = corner_of(g, static_cast<std::int32_t>(v));
          ++steps;
        } while (g != start && steps <= end - begin);
        if (steps != end - begin) status = SignStatus::NonManifold;
      }
      d.vertex_status[static_cast<std::size_t>(v)] = status;
    }
  });

  // Orientation: the signed volume, in fixed blocks summed in order (the same bits for any
  // thread count). Positive when the faces point out of the volume they enclose.
  {
    constexpr Eigen::Index kBlock = 65536;
    const Eigen::Index n_blocks = (n_f + kBlock - 1) / kBlock;
    std::vector<double> partial(static_cast<std::size_t>(n_blocks), 0.0);
    tbb::parallel_for(Eigen::Index{0}, n_blocks, [&](Eigen::Index b) {
      double sum = 0;
      for (Eigen::Index f = b * kBlock; f < std::min(n_f, (b + 1) * kBlock); ++f) {
        sum += Vec3(V.row(F(f, 0))).dot(Vec3(V.row(F(f, 1))).cross(Vec3(V.row(F(f, 2)))));
      }
      partial[static_cast<std::size_t>(b)] = sum;
    });
    double volume = 0;
    for (const double p : partial) volume += p;
    d.signed_volume_mm3 = volume / 6;
  }
}

SignStatus SurfaceIndex::Impl::sign_normal(std::int32_t f, ClosestFeature feature, Vec3& normal) const {
  // Flat and repeated-index faces never report Face; their edges and vertices carry Degenerate.
  if (kind[static_cast<std::size_t>(f)] == kRepeated) return SignStatus::Degenerate;
  const int code = static_cast<int>(feature);
  if (feature == ClosestFeature::Face) {
    // A face whose orientation disagrees with a neighbour's: one of them is flipped and nothing
    // local says which, so its side is not trusted either. Boundary edges do not matter here:
    // the interior of a face of an open mesh still has a well-defined side.
    for (int k = 0; k < 3; ++k) {
      if (sign.edge_status[static_cast<std::size_t>(3 * f + k)] == SignStatus::Inconsistent) return SignStatus::Inconsistent;
    }
    normal = face_normal(f);
    return SignStatus::Defined;
  }
  if (code <= static_cast<int>(ClosestFeature::Edge2)) {
    const int k = code - static_cast<int>(ClosestFeature::Edge0);
    const auto e = static_cast<std::size_t>(3 * f + k);
    if (sign.edge_status[e] != SignStatus::Defined) return sign.edge_status[e];
    normal = face_normal(f) + face_normal(sign.neighbour[e]);
    return SignStatus::Defined;
  }
  const std::int32_t v = F(f, code - static_cast<int>(ClosestFeature::Vertex0));
  if (sign.vertex_status[static_cast<std::size_t>(v)] != SignStatus::Defined) {
    return sign.vertex_status[static_cast<std::size_t>(v)];
  }
  normal = vertex_normal(v);
  return SignStatus::Defined;
}

SurfaceIndex::SurfaceIndex(const TriMesh& mesh) : impl_(std::make_unique<Impl>()) {
  const char* what = "metrics::SurfaceIndex: mesh";
  validate(mesh, what);
  if (mesh.n_faces() == 0) throw InvalidInput(std::string(what) + " has no faces");
  Impl& m = *impl_;

  // Recentre on the bounding box of the referenced vertices: float keeps 24 bits relative to
  // the coordinate's magnitude, so a bone 1000 mm from the origin would otherwise lose 3 orders
  // of magnitude of culling precision.
  const Eigen::Index n_f = mesh.n_faces();
  std::vector<bool> used(static_cast<std::size_t>(mesh.n_vertices()), false);
  for (Eigen::Index f = 0; f < n_f; ++f) {
    for (int k = 0; k < 3; ++k) used[static_cast<std::size_t>(mesh.F(f, k))] = true;
  }
  Eigen::Vector3d lo = Eigen::Vector3d::Constant(std::numeric_limits<double>::infinity());
  Eigen::Vector3d hi = -lo;
  for (Eigen::Index v = 0; v < mesh.n_vertices(); ++v) {
    if (!used[static_cast<std::size_t>(v)]) continue;
    const Eigen::Vector3d p = mesh.V.row(v);
    if (p.cwiseAbs().maxCoeff() > 1e15) {
      throw InvalidInput(std::string(what) + ": vertex " + std::to_string(v) +
                         " has a coordinate beyond 1e15 mm (outside what the float BVH can cull)");
    }
    lo = lo.cwiseMin(p);
    hi = hi.cwiseMax(p);
  }
  m.bbox.min_mm = lo;
  m.bbox.max_mm = hi;
  m.centre_mm = 0.5 * (lo + hi);
  m.n_input_vertices = mesh.n_vertices();

  // Internal order: faces sorted along a Morton curve of their centroids, vertices numbered by
  // first use in that order. Meshes come in any order (Loop subdivision scatters the children
  // of a face over the whole array); in spatial order the triangles a query looks at, and
  // their vertices, sit together in memory, which makes the exact double tests (the main cost
  // of a query) cache hits. Corner order inside each face is kept, so barycentric weights and
  // features refer to the input's F(f, :); ties compare input face indices.
  // All in parallel: the first-use numbering is the rank of each vertex's first position
  // 3i + k in the sorted faces (an atomic minimum), counted by a blocked prefix sum.
  {
    const MortonKeys morton(n_f, lo, hi);
    std::vector<std::uint64_t> keys;
    resize_prepared(keys, static_cast<std::size_t>(n_f));
    tbb::parallel_for(tbb::blocked_range<Eigen::Index>(0, n_f, 8192), [&](const tbb::blocked_range<Eigen::Index>& r) {
      for (Eigen::Index f = r.begin(); f < r.end(); ++f) {
        const Eigen::Vector3d c = (Eigen::Vector3d(mesh.V.row(mesh.F(f, 0))) + Eigen::Vector3d(mesh.V.row(mesh.F(f, 1))) +
                                   Eigen::Vector3d(mesh.V.row(mesh.F(f, 2)))) / 3;
        keys[static_cast<std::size_t>(f)] = morton.key(c, f);
      }
    });
    detail::radix_sort(keys, morton.index_bits());  // keys were made in face order
    m.face_morton = morton;
    resize_prepared(m.geom.original_face, static_cast<std::size_t>(n_f));
    m.F.resize(n_f, 3);
    prepare_for_writing(m.F.data(), static_cast<std::size_t>(3 * n_f) * sizeof(std::int32_t));
    const auto n_in = static_cast<std::size_t>(mesh.n_vertices());
    constexpr std::uint64_t kNever = std::numeric_limits<std::uint64_t>::max();
    std::vector<std::uint64_t> first;
    first.reserve(n_in);
    prepare_for_writing(first.data(), n_in * sizeof(std::uint64_t));
    first.assign(n_in, kNever);
    // m.F first holds the input's vertex indices, in internal face order.
    tbb::parallel_for(tbb::blocked_range<Eigen::Index>(0, n_f, 8192), [&](const tbb::blocked_range<Eigen::Index>& r) {
      for (Eigen::Index i = r.begin(); i < r.end(); ++i) {
        const auto f = static_cast<Eigen::Index>(morton.index(keys[static_cast<std::size_t>(i)]));
        m.geom.original_face[static_cast<std::size_t>(i)] = static_cast<std::int32_t>(f);
        for (int k = 0; k < 3; ++k) {
          const std::int32_t v = mesh.F(f, k);
          m.F(i, k) = v;
          const auto position = static_cast<std::uint64_t>(3 * i + k);
          std::uint64_t seen = __atomic_load_n(&first[static_cast<std::size_t>(v)], __ATOMIC_RELAXED);
          while (position < seen && !__atomic_compare_exchange_n(&first[static_cast<std::size_t>(v)], &seen, position,
                                                                  true, __ATOMIC_RELAXED, __ATOMIC_RELAXED)) {
          }
        }
      }
    });
    // New vertex id = number of first positions before this one, per block of positions.
    const std::int32_t* const corner = m.F.data();  // row-major: corner p = 3i + k
    const auto n_corners = static_cast<std::size_t>(3 * n_f);
    constexpr std::size_t kBlock = std::size_t{1} << 16;
    const std::size_t n_blocks = (n_corners + kBlock - 1) / kBlock;
    std::vector<std::int32_t> block_start(n_blocks + 1, 0);
    tbb::parallel_for(std::size_t{0}, n_blocks, [&](std::size_t b) {
      std::int32_t count = 0;
      for (std::size_t p = b * kBlock; p < std::min(n_corners, (b + 1) * kBlock); ++p) {
        count += first[static_cast<std::size_t>(corner[p])] == p;
      }
      block_start[b + 1] = count;
    });
    for (std::size_t b = 0; b < n_blocks; ++b) block_start[b + 1] += block_start[b];
    std::vector<std::int32_t> old_of_new, new_of_old;
    resize_prepared(old_of_new, static_cast<std::size_t>(block_start[n_blocks]));
    resize_prepared(new_of_old, n_in);
    tbb::parallel_for(std::size_t{0}, n_blocks, [&](std::size_t b) {
      std::int32_t id = block_start[b];
      for (std::size_t p = b * kBlock; p < std::min(n_corners, (b + 1) * kBlock); ++p) {
        const std::int32_t v = corner[p];
        if (first[static_cast<std::size_t>(v)] != p) continue;
        old_of_new[static_cast<std::size_t>(id)] = v;
        new_of_old[static_cast<std::size_t>(v)] = id++;
      }
    });
    std::int32_t* const renumbered = m.F.data();
    tbb::parallel_for(tbb::blocked_range<std::size_t>(0, n_corners, 65536), [&](const tbb::blocked_range<std::size_t>& r) {
      for (std::size_t p = r.begin(); p < r.end(); ++p) {
        renumbered[p] = new_of_old[static_cast<std::size_t>(renumbered[p])];
      }
    });
    m.face_keys = std::move(keys);  // internal face i has key face_keys[i]
    m.V.resize(static_cast<Eigen::Index>(old_of_new.size()), 3);
    prepare_for_writing(m.V.data(), old_of_new.size() * 3 * sizeof(double));
    tbb::parallel_for(tbb::blocked_range<Eigen::Index>(0, m.V.rows(), 8192), [&](const tbb::blocked_range<Eigen::Index>& r) {
      for (Eigen::Index v = r.begin(); v < r.end(); ++v) {
        m.V.row(v) = mesh.V.row(old_of_new[static_cast<std::size_t>(v)]) - m.centre_mm.transpose();
      }
    });
  }
  m.mesh_radius_mm = tbb::parallel_reduce(
      tbb::blocked_range<Eigen::Index>(0, m.V.rows(), 8192), 0.0,
      [&](const tbb::blocked_range<Eigen::Index>& r, double radius) {
        for (Eigen::Index v = r.begin(); v < r.end(); ++v) radius = std::max(radius, m.V.row(v).norm());
        return radius;
      },
      [](double a, double b) { return std::max(a, b); });

  m.kind.resize(static_cast<std::size_t>(m.F.rows()));
  tbb::parallel_for(tbb::blocked_range<Eigen::Index>(0, m.F.rows(), 8192), [&](const tbb::blocked_range<Eigen::Index>& r) {
    for (Eigen::Index f = r.begin(); f < r.end(); ++f) m.kind[static_cast<std::size_t>(f)] = classify_face(m.V, m.F, f);
  });
  m.n_degenerate = std::count_if(m.kind.begin(), m.kind.end(), [](std::uint8_t k) { return k != kRegular; });
  // Blocks about 1.5 triangles wide (measured best between 1 and 3): wide enough for a run of scan points, small enough that
  // testing every collected triangle stays cheap. Fixed blocks summed in order, so that the
  // value does not depend on the thread count (results never depend on it; timings would).
  {
    constexpr Eigen::Index kBlock = 65536;
    const Eigen::Index n_blocks = (n_f + kBlock - 1) / kBlock;
    std::vector<double> partial(static_cast<std::size_t>(n_blocks), 0.0);
    tbb::parallel_for(Eigen::Index{0}, n_blocks, [&](Eigen::Index b) {
      double sum = 0;
      for (Eigen::Index f = b * kBlock; f < std::min(n_f, (b + 1) * kBlock); ++f) {
        for (int k = 0; k < 3; ++k) sum += (m.V.row(m.F(f, k)) - m.V.row(m.F(f, (k + 1) % 3))).norm();
      }
      partial[static_cast<std::size_t>(b)] = sum;
    });
    double edge_sum_mm = 0;
    for (const double p : partial) edge_sum_mm += p;
    m.block_extent_mm = 1.5 * edge_sum_mm / static_cast<double>(3 * n_f);
  }

  {
    // Cubes three mean edges wide, delta a fifth of one (measured best among 1-5 edges and
    // 0.2-0.5, docs/metrics.md): a ball holds ~80 triangles, the cube ~20 scan points, and all
    // scan points but the outliers are certified.
    const double mean_edge_mm = m.block_extent_mm / 1.5;
    constexpr double cell_rel = 3.0, delta_rel = 0.2;
    if (mean_edge_mm > 0) {
      m.lattice.usable = true;
      m.lattice.cell_mm = cell_rel * mean_edge_mm;
      m.lattice.inv_cell = 1 / m.lattice.cell_mm;
      m.lattice.origin = (lo - m.centre_mm).array() - 0.5 * m.lattice.cell_mm;
      m.lattice.ball_mm = 0.5 * std::sqrt(3.0) * m.lattice.cell_mm + delta_rel * mean_edge_mm;
    }
  }

  // Compact: triangles stored by index (Triangle4i), not by copied vertices: less memory and
  // cache traffic; the callback reads our double vertices anyway. High quality: a better SAH
  // tree visits fewer nodes per query (see docs/metrics.md for the measured build/query trade).
  rtcSetSceneFlags(m.scene.get(), RTC_SCENE_FLAG_COMPACT);
  rtcSetSceneBuildQuality(m.scene.get(), RTC_BUILD_QUALITY_HIGH);

  RTCGeometry geometry = rtcNewGeometry(m.device.get(), RTC_GEOMETRY_TYPE_TRIANGLE);
  m.throw_if_failed("creating a triangle geometry");
  // rtcSetNewGeometryBuffer pads the vertex buffer for Embree's 16-byte SIMD loads.
  auto* vertices = static_cast<float*>(rtcSetNewGeometryBuffer(geometry, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT3,
                                                               3 * sizeof(float), static_cast<std::size_t>(m.V.rows())));
  if (!vertices) {
    rtcReleaseGeometry(geometry);
    m.throw_if_failed("allocating the vertex buffer");
    throw DependencyError("metrics::SurfaceIndex: Embree returned no vertex buffer");
  }
  tbb::parallel_for(tbb::blocked_range<Eigen::Index>(0, m.V.rows(), 8192), [&](const tbb::blocked_range<Eigen::Index>& r) {
    for (Eigen::Index v = r.begin(); v < r.end(); ++v) {
      for (int k = 0; k < 3; ++k) vertices[3 * v + k] = static_cast<float>(m.V(v, k));
    }
  });
  // The int32 row-major #F×3 index matrix has exactly Embree's UINT3 layout (indices validated >= 0).
  rtcSetSharedGeometryBuffer(geometry, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT3, m.F.data(), 0,
                             3 * sizeof(std::int32_t), static_cast<std::size_t>(m.F.rows()));
  rtcCommitGeometry(geometry);
  rtcAttachGeometry(m.scene.get(), geometry);
  rtcReleaseGeometry(geometry);  // the scene keeps its own reference
  m.throw_if_failed("attaching the geometry");
  rtcCommitScene(m.scene.get());
  m.throw_if_failed("building the BVH");
}

SurfaceIndex::~SurfaceIndex() = default;
SurfaceIndex::SurfaceIndex(SurfaceIndex&&) noexcept = default;
SurfaceIndex& SurfaceIndex::operator=(SurfaceIndex&&) noexcept = default;

std::int64_t SurfaceIndex::n_vertices() const { return impl_->n_input_vertices; }
std::int64_t SurfaceIndex::n_faces() const { return impl_->F.rows(); }
std::int64_t SurfaceIndex::n_degenerate_faces() const { return impl_->n_degenerate; }
BoundingBox SurfaceIndex::bounding_box() const { return impl_->bbox; }

bool SurfaceIndex::is_closed() const {
  std::call_once(impl_->sign_once, [this] { impl_->prepare_signs(); });
  return impl_->sign.is_closed;
}

bool SurfaceIndex::is_inward() const {
  std::call_once(impl_->sign_once, [this] { impl_->prepare_signs(); });
  return impl_->sign.is_closed && impl_->sign.signed_volume_mm3 < 0;
}

ClosestPoints SurfaceIndex::closest(const Eigen::Ref<const Points3>& queries, const ClosestQueryOptions& options) const {
  const Impl& m = *impl_;
  const Eigen::Index n_q = queries.rows();
  // The edge analysis also gives the adjacency that descend() walks.
  std::call_once(impl_->sign_once, [this] { impl_->prepare_signs(); });

  ClosestPoints out;
  // Every output entry is written once, in scattered order: fresh pages are prepared first
  // (osteon/core/memory.h).
  const auto n_rows = static_cast<std::size_t>(n_q);
  out.distance_mm.resize(n_q);
  prepare_for_writing(out.distance_mm.data(), n_rows * sizeof(double));
  out.face.resize(n_q);
  prepare_for_writing(out.face.data(), n_rows * sizeof(std::int32_t));
  resize_prepared(out.feature, n_rows);
  if (options.barycentrics) {
    out.barycentric.resize(n_q, 3);
    prepare_for_writing(out.barycentric.data(), 3 * n_rows * sizeof(double));
  }
  if (options.closest_points) {
    out.closest_mm.resize(n_q, 3);
    prepare_for_writing(out.closest_mm.data(), 3 * n_rows * sizeof(double));
  }
  if (options.signed_distance) {
    out.signed_distance_mm.resize(n_q);
    prepare_for_writing(out.signed_distance_mm.data(), n_rows * sizeof(double));
    resize_prepared(out.sign_status, n_rows);
  }
  if (n_q == 0) return out;

  // Query bounding box (and the first non-finite row, reported deterministically).
  struct Extent {
    Eigen::Vector3d lo = Eigen::Vector3d::Constant(std::numeric_limits<double>::infinity());
    Eigen::Vector3d hi = Eigen::Vector3d::Constant(-std::numeric_limits<double>::infinity());
    Eigen::Index first_bad = std::numeric_limits<Eigen::Index>::max();
  };
  const Extent extent = tbb::parallel_reduce(
      tbb::blocked_range<Eigen::Index>(0, n_q, 16384), Extent{},
      [&](const tbb::blocked_range<Eigen::Index>& r, Extent e) {
        for (Eigen::Index i = r.begin(); i < r.end(); ++i) {
          const Eigen::Vector3d p = queries.row(i);
          if (!p.allFinite()) {
            e.first_bad = std::min(e.first_bad, i);
            continue;
          }
          e.lo = e.lo.cwiseMin(p);
          e.hi = e.hi.cwiseMax(p);
        }
        return e;
      },
      [](Extent a, const Extent& b) {
        a.lo = a.lo.cwiseMin(b.lo);
        a.hi = a.hi.cwiseMax(b.hi);
        a.first_bad = std::min(a.first_bad, b.first_bad);
        return a;
      });
  if (extent.first_bad != std::numeric_limits<Eigen::Index>::max()) {
    throw InvalidInput("metrics::SurfaceIndex::closest: query row " + std::to_string(extent.first_bad) +
                       " is not finite (NaN or Inf)");
  }

  // Morton (Z-order) sort: consecutive queries are neighbours in space, so the BVH path and the
  // triangles stay in cache, and the previous query's closest face is an excellent first guess.
  std::vector<std::uint64_t> order;
  resize_prepared(order, n_rows);
  // With the certified cells, along a curve that nests in the cubes: each cube's queries come
  // together and share one point query.
  std::optional<MortonKeys> cell_morton;
  if (m.lattice.usable) {
    // Cells over the queries' box (points beyond it share the border cells: still exact).
    const Eigen::Vector3d origin = m.lattice.origin + m.centre_mm;
    const double cells = ((extent.hi - origin).cwiseMax(0.0) * m.lattice.inv_cell).maxCoeff() + 1;
    if (extent.lo.minCoeff() > -1e15 && cells < 1e6) {
      cell_morton = MortonKeys::aligned(n_q, origin, m.lattice.cell_mm, static_cast<std::int64_t>(cells));
    }
  }
  const MortonKeys morton = cell_morton ? *cell_morton : MortonKeys(n_q, extent.lo, extent.hi);
  tbb::parallel_for(tbb::blocked_range<Eigen::Index>(0, n_q, 16384), [&](const tbb::blocked_range<Eigen::Index>& r) {
    for (Eigen::Index i = r.begin(); i < r.end(); ++i) order[static_cast<std::size_t>(i)] = morton.key(queries.row(i), i);
  });
  detail::radix_sort(order, morton.index_bits());  // keys were made in query order

  // Chunks of consecutive sorted queries, each gathered into a small buffer (independent random
  // reads, which the CPU overlaps) and answered in curve order, then scattered to the outputs.
  // Buffers are per chunk, not per query set: fresh memory is expensive to fault in. The answer
  // does not depend on the chunking (see the top of the file); a fixed grain keeps the work per
  // task predictable.
  constexpr std::size_t kChunk = 1024;
  const std::size_t n_chunks = (order.size() + kChunk - 1) / kChunk;
  std::atomic<std::int64_t> n_undefined{0};
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, n_chunks, 1), [&](const tbb::blocked_range<std::size_t>& r) {
    // The whole chunk (q_all, row_all, best_all) and the queries the certificate leaves open
    // (q, row, answers; cell_best their best collected candidate, pending their place in the chunk).
    std::vector<Vec3> q_all(kChunk), q(kChunk);
    std::vector<Best> best_all(kChunk), answers(kChunk), cell_best(kChunk);
    std::vector<Eigen::Index> row_all(kChunk), row(kChunk);
    std::vector<std::size_t> pending(kChunk);
    std::vector<Offered> offered(kChunk);
    Patch patch;
    patch.geometry = &m.geom;
    patch.triangles.reserve(256);
    CellCandidates cell;  // the current certificate cube's triangles
    cell.patch.geometry = &m.geom;
    cell.patch.triangles.reserve(256);
    std::int64_t local_undefined = 0;
    for (std::size_t chunk = r.begin(); chunk < r.end(); ++chunk) {
      const std::size_t first = chunk * kChunk;
      const std::size_t n_all = std::min(order.size(), first + kChunk) - first;
      for (std::size_t j = 0; j < n_all; ++j) {
        row_all[j] = morton.index(order[first + j]);
        q_all[j] = Vec3(queries.row(row_all[j])) - m.centre_mm;
      }
      // Pass 1, the certificate cells (see Lattice): per cell one Embree query collects the
      // triangles that meet its ball; each member's exact minimum over them is final when it
      // lies inside the ball.
      std::size_t n = 0;
      {
        const Lattice& lattice = m.lattice;
        std::array<std::int64_t, 3> cached{0, 0, 0};
        bool have_cell = false;
        for (std::size_t j = 0; j < n_all; ++j) {
          const Vec3& p = q_all[j];
          std::array<std::int64_t, 3> c{};
          bool usable = lattice.usable;
          for (int k = 0; k < 3 && usable; ++k) {
            const double x = std::floor((p[k] - lattice.origin[k]) * lattice.inv_cell);
            usable = std::abs(x) < 0x1p52;  // a far point: the fallback below
            c[static_cast<std::size_t>(k)] = usable ? static_cast<std::int64_t>(x) : 0;
          }
          if (usable && (!have_cell || c != cached)) {
            have_cell = true;
            cached = c;
            cell.collect(m.scene.get(), lattice, c, m.mesh_radius_mm);
          }
          if (!usable || cell.patch.triangles.empty()) {  // no triangle within the ball
            cell_best[n] = Best{};
            row[n] = row_all[j];
            q[n] = p;
            pending[n++] = j;
            continue;
          }
          const Best b = cell.nearest(p, m.mesh_radius_mm);
          // Every triangle at most as far as the best lies in B(p, best) ⊂ B(centre, ball):
          // collected (the collection's slack, 1e-9 relative, dwarfs the rounding here).
          if (std::sqrt(b.dist_sq) + (p - cell.centre).norm() <= lattice.ball_mm) {
            best_all[j] = b;
          } else {
            cell_best[n] = b;
            row[n] = row_all[j];
            q[n] = p;
            pending[n++] = j;
          }
        }
      }
      // Every query first gets a real candidate: the previous answer's face (after a jump of
      // the query curve, the nearest of the faces next to it on the face curve), improved by
      // descend(). Its distance is a tight bound, which keeps the BVH searches below small.
      const double block_extent_sq = m.block_extent_mm * m.block_extent_mm;
      std::int32_t warm_face = -1;
      auto seed = [&](std::size_t j) {
        Best& b = answers[j];
        b = cell_best[j];
        Offered& o = offered[j];
        o.n = 0;
        if (b.face >= 0) o.add(b.face);
        if (warm_face >= 0 && warm_face != b.face) {
          offer(b, q[j], load_triangle(m.V, m.F, m.kind, warm_face), warm_face,
                m.geom.original_face[static_cast<std::size_t>(warm_face)]);
          o.add(warm_face);
        }
        if (!(b.dist_sq <= block_extent_sq)) {
          const std::uint64_t key = m.face_morton->key(q[j] + m.centre_mm, 0);
          const auto at = static_cast<std::ptrdiff_t>(std::lower_bound(m.face_keys.begin(), m.face_keys.end(), key) -
                                                      m.face_keys.begin());
          const auto n_f = static_cast<std::ptrdiff_t>(m.face_keys.size());
          std::int32_t nearest = -1;
          double nearest_sq = b.dist_sq;
          for (std::ptrdiff_t f = std::max<std::ptrdiff_t>(0, at - 4); f < std::min(n_f, at + 4); ++f) {
            const double d_sq = (q[j] - Vec3(m.V.row(m.F(f, 0)))).squaredNorm();
            if (d_sq < nearest_sq) {
              nearest_sq = d_sq;
              nearest = static_cast<std::int32_t>(f);
            }
          }
          if (nearest >= 0) {
            offer(b, q[j], load_triangle(m.V, m.F, m.kind, nearest), nearest,
                  m.geom.original_face[static_cast<std::size_t>(nearest)]);
            o.add(nearest);
          }
        }
        descend(b, q[j], m.geom, m.sign, o);
        warm_face = b.face;
      };
      std::size_t s = 0;
      bool seeded = false;  // answers[s] already seeded (it ended the previous block)
      while (s < n) {
        if (!seeded) seed(s);
        seeded = false;
        // Grow a block while its members stay close together and close to the surface.
        Vec3 lo = q[s], hi = q[s];
        std::size_t e = s;
        if (answers[s].dist_sq <= block_extent_sq) {
          ++e;
          while (e < n && e - s < kMaxBlock) {
            const Vec3 new_lo = lo.cwiseMin(q[e]), new_hi = hi.cwiseMax(q[e]);
            if ((new_hi - new_lo).squaredNorm() > block_extent_sq) break;
            seed(e);
            if (!(answers[e].dist_sq <= block_extent_sq)) {
              seeded = true;
              break;
            }
            lo = new_lo;
            hi = new_hi;
            ++e;
          }
        }
        if (e == s) {
          // A lone point (far from the surface): a single query whose radius shrinks as
          // candidates improve.
          ShrinkingQuery single;
          single.geometry = &m.geom;
          single.q = q[s];
          single.margin_mm = kMarginRel * (q[s].norm() + m.mesh_radius_mm);
          single.best = answers[s];
          RTCPointQuery query;
          query.x = static_cast<float>(q[s].x());
          query.y = static_cast<float>(q[s].y());
          query.z = static_cast<float>(q[s].z());
          query.time = 0.0f;
          query.radius = std::isfinite(single.best.dist_sq) ? culling_radius(std::sqrt(single.best.dist_sq), single.margin_mm)
                                                            : std::numeric_limits<float>::infinity();
          RTCPointQueryContext context;
          rtcInitPointQueryContext(&context);
          rtcPointQuery(m.scene.get(), &query, &context, shrinking_callback, &single);
          answers[s] = single.best;
          e = s + 1;
        } else {
          // Every triangle that can beat or tie member j's candidate meets B(q_j, D_j), D_j its
          // distance (computed in double like every other, see kRadiusRel); the block's ball
          // holds all of these balls.
          const Vec3 centre = 0.5 * (lo + hi);
          double radius_mm = 0;
          for (std::size_t j = s; j < e; ++j) {
            radius_mm = std::max(radius_mm, (q[j] - centre).norm() + std::sqrt(answers[j].dist_sq));
          }
          // The factor covers the rounding of the line above: every member's ball is inside.
          radius_mm *= 1 + 1e-9;
          patch.triangles.clear();
          patch.centre = centre;
          patch.radius_sq_mm2 = radius_mm * radius_mm * (1 + 1e-9);
          RTCPointQuery query;
          query.x = static_cast<float>(centre.x());
          query.y = static_cast<float>(centre.y());
          query.z = static_cast<float>(centre.z());
          query.time = 0.0f;
          query.radius = culling_radius(radius_mm, kMarginRel * (centre.norm() + radius_mm + m.mesh_radius_mm));
          RTCPointQueryContext context;
          rtcInitPointQueryContext(&context);
          rtcPointQuery(m.scene.get(), &query, &context, collect_callback, &patch);
          for (std::size_t j = s; j < e; ++j) {
            for (const PatchTriangle& pt : patch.triangles) {
              if (!offered[j].has(pt.face)) offer(answers[j], q[j], pt.t, pt.face, pt.original);
            }
          }
        }
        for (std::size_t j = s; j < e; ++j) {
          if (answers[j].face < 0) {
            // Cannot happen with a valid scene (every face is a primitive): fail loudly, not wrongly.
            throw DependencyError("metrics::SurfaceIndex::closest: Embree returned no triangle for query row " +
                                  std::to_string(row[j]));
          }
        }
        if (!seeded) warm_face = answers[e - 1].face;
        s = e;
      }
      for (std::size_t k = 0; k < n; ++k) best_all[pending[k]] = answers[k];

      for (std::size_t j = 0; j < n_all; ++j) {
        const Eigen::Index i = row_all[j];
        const Best& best = best_all[j];
        const TriangleHit& hit = best.hit;
        const double distance_mm = std::sqrt(hit.dist_sq);
        out.distance_mm[i] = distance_mm;
        out.face[i] = best.original;
        out.feature[static_cast<std::size_t>(i)] = hit.feature;
        if (options.barycentrics) out.barycentric.row(i) << hit.weight[0], hit.weight[1], hit.weight[2];
        if (options.closest_points) out.closest_mm.row(i) = (hit.point + m.centre_mm).transpose();
        if (options.signed_distance) {
          Vec3 normal;
          const SignStatus status = m.sign_normal(best.face, hit.feature, normal);
          out.sign_status[static_cast<std::size_t>(i)] = status;
          if (status != SignStatus::Defined) {
            out.signed_distance_mm[i] = std::numeric_limits<double>::quiet_NaN();
            ++local_undefined;
          } else if (distance_mm == 0) {
            out.signed_distance_mm[i] = 0;
          } else {
            // Bærentzen & Aanæs (2005): on a closed manifold, (q - c)·n has the sign of the side
            // of q, with n the angle-weighted pseudo-normal of the feature holding c.
            out.signed_distance_mm[i] = (q_all[j] - hit.point).dot(normal) >= 0 ? distance_mm : -distance_mm;
          }
        }
      }
    }
    n_undefined.fetch_add(local_undefined, std::memory_order_relaxed);
  }, tbb::simple_partitioner());
  // Embree reports errors through the callback, possibly from worker threads.
  impl_->device.throw_if_failed("answering closest-point queries");
  out.n_sign_undefined = n_undefined.load();
  return out;
}

}  // namespace osteon::metrics
