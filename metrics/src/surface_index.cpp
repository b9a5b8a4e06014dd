// The only file of osteon_metrics that includes Embree.
//
// Division of labour: a sparse grid of cubes with per-cube triangle lists (Grid), and Embree's
// float BVH over the occupied cubes for far queries, decide which triangles a query can
// possibly be closest to; for those, the exact closest point is computed in double from our
// own recentred double vertices. The answer for a query is the lexicographic minimum of
// (squared distance, face index) over all triangles, which makes it independent of traversal
// order, thread count and of the initial search radius, as long as culling is conservative
// (see culling_radius, Grid and far_callback below).
#include "osteon/metrics/surface_index.h"

#include "osteon/core/error.h"
#include "osteon/core/memory.h"
#include "osteon/core/validate.h"
#include "osteon/embree_device/device.h"
#include "radix_sort.h"

#include <embree3/rtcore.h>
#include <immintrin.h>
#include <tbb/blocked_range.h>
#include <tbb/enumerable_thread_specific.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_reduce.h>
#include <tbb/parallel_sort.h>
#include <tbb/task_arena.h>
#include <tbb/task_group.h>

#include <Eigen/Geometry>

#include <algorithm>
#include <array>
#include <atomic>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <functional>
#include <limits>
#include <mutex>
#include <numeric>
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
// A query the certificate leaves open whose candidate ball overlaps at most this many cubes is
// answered from their lists; one overlapping more searches Embree's BVH over the cubes.
constexpr std::int64_t kNearCubes = 64;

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
  bool is_closed = false;
  double signed_volume_mm3 = 0;             // Σ a·(b×c)/6 over the faces, recentred
};

// Float rounding toward -inf / +inf: Embree's boxes must contain the double ones.
inline float float_down(double x) {
  const auto f = static_cast<float>(x);
  return static_cast<double>(f) > x ? std::nextafter(f, -std::numeric_limits<float>::infinity()) : f;
}
inline float float_up(double x) {
  const auto f = static_cast<float>(x);
  return static_cast<double>(f) < x ? std::nextafter(f, std::numeric_limits<float>::infinity()) : f;
}

// Bits set in x (SWAR: the x86-64 baseline has no popcnt instruction, and the library call is slow).
inline std::int64_t popcount(std::uint64_t x) {
  x -= (x >> 1) & 0x5555555555555555ull;
  x = (x & 0x3333333333333333ull) + ((x >> 2) & 0x3333333333333333ull);
  x = (x + (x >> 4)) & 0x0F0F0F0F0F0F0F0Full;
  return static_cast<std::int64_t>((x * 0x0101010101010101ull) >> 56);
}

// The sparse grid of cubes (docs/metrics.md, "Certified cells"): cubes of side cell_mm from
// `origin`, and for each cube that any triangle comes near, the list of every triangle whose
// bounding box meets the cube grown by delta_mm on every side (in double, with a slack that
// only lengthens the lists, see bin_slack_mm). Three uses:
// - a query q in cube C whose best listed triangle lies at d <= delta + (distance from q to C's
//   boundary) is answered: B(q, d) lies inside C grown by delta, so every triangle at most d
//   from q meets that box and is listed (ties included);
// - any ball B(q, r) is covered by the lists of the cubes it overlaps: a point x of a triangle
//   lies in some cube, whose list holds that triangle (its box contains x);
// - Embree's BVH over the occupied cubes (user primitives) finds the cubes a far query's
//   shrinking ball overlaps.
// Storage: one occupancy bit per cube of the dense box of cubes (linear index x + nx (y + ny z))
// with a rank per 64-bit word, so a cube's slot is found in O(1); per slot the cube's linear
// index and its list, CSR, internal face ids ascending. Built in parallel, identical for any
// thread count.
// Cubes without core faces get an inverted (non-finite) box, which Embree's builder drops.
struct Grid {
  Vec3 origin = Vec3::Zero();  // corner of cube (0, 0, 0), recentred [mm]
  double cell_mm = 0, inv_cell = 0;
  double delta_mm = 0;     // the certificate's margin
  double bin_slack_mm = 0;  // added to delta when binning: covers the rounding of the cube bounds
  std::array<std::int64_t, 3> dims{0, 0, 0};
  std::vector<std::uint64_t> occupied;  // one bit per cube
  std::vector<std::uint32_t> rank;      // occupied cubes before word w
  // Slots follow the Morton order of the cubes (the order in which the Morton-ordered faces
  // fill them and the Morton-ordered queries read them), when the codes fit 64 bits with the
  // rank, else the linear order. The k-th occupied cube in linear order has slot slot_of_rank[k].
  std::vector<std::int32_t> slot_of_rank;
  std::vector<std::int64_t> cube;       // slot -> linear cube index
  // Slot s lists ref[offset[s] .. offset[s + 1]): first its core, ref[offset[s] .. core_end[s]),
  // the faces whose own box meets the cube, then those that only meet it grown by delta.
  std::vector<std::int64_t> offset, core_end;
  std::vector<std::int32_t> ref;        // internal face ids, ascending within each part
  std::vector<std::array<float, 6>> box;  // per slot: lower x, y, z, upper x, y, z (see build_grid)
  // Per slot: a point of the mesh near the cube (the nearer to its centre of the closest point
  // of its first core face and the core faces' vertices).
  std::vector<Vec3> near_vertex;
  // Per slot: a unit direction n and the range [lo, hi] of n·v over the core faces' vertices v:
  // a slab that holds the core faces (see far_callback).
  struct Slab {
    Vec3 n = Vec3::Zero();
    double lo = 0, hi = 0;
  };
  std::vector<Slab> slab;

  std::int64_t n_cubes() const { return static_cast<std::int64_t>(cube.size()); }
  std::int64_t linear(const std::array<std::int64_t, 3>& c) const { return c[0] + dims[0] * (c[1] + dims[1] * c[2]); }
  std::array<std::int64_t, 3> coords(std::int64_t i) const {
    return {i % dims[0], (i / dims[0]) % dims[1], i / (dims[0] * dims[1])};
  }
  // Cube c's lower bound along axis k and its centre, recentred [mm].
  double lower(const std::array<std::int64_t, 3>& c, std::size_t k) const {
    return origin[static_cast<Eigen::Index>(k)] + static_cast<double>(c[k]) * cell_mm;
  }
  Vec3 centre(const std::array<std::int64_t, 3>& c) const {
    return origin + cell_mm * Vec3(static_cast<double>(c[0]) + 0.5, static_cast<double>(c[1]) + 0.5,
                                   static_cast<double>(c[2]) + 0.5);
  }
  // The slot of an occupied cube, -1 for an empty one or one outside the grid.
  std::int64_t slot(const std::array<std::int64_t, 3>& c) const {
    for (std::size_t k = 0; k < 3; ++k) {
      if (c[k] < 0 || c[k] >= dims[k]) return -1;
    }
    return slot_of_linear(linear(c));
  }
  std::int64_t slot_of_linear(std::int64_t i) const {
    if (!(occupied[static_cast<std::size_t>(i >> 6)] & (std::uint64_t{1} << (i & 63)))) return -1;
    return slot_of_rank[rank_of_linear(i)];
  }
  // The place of occupied cube i among the occupied cubes in linear order.
  std::size_t rank_of_linear(std::int64_t i) const {
    const std::uint64_t word = occupied[static_cast<std::size_t>(i >> 6)];
    const std::uint64_t below = (std::uint64_t{1} << (i & 63)) - 1;
    return static_cast<std::size_t>(rank[static_cast<std::size_t>(i >> 6)] + popcount(word & below));
  }
  // Cube coordinates of x, clamped to [-1, dims] (so that huge or far coordinates stay integers).
  std::int64_t axis_cell(double x, std::size_t k) const {
    const double c = std::floor((x - origin[static_cast<Eigen::Index>(k)]) * inv_cell);
    return static_cast<std::int64_t>(std::clamp(c, -1.0, static_cast<double>(dims[k])));
  }
  // The cubes [a, b] (inclusive, clamped to the grid) that the box [lo - grow, hi + grow] can
  // overlap; false if none.
  bool range(const Vec3& lo, const Vec3& hi, double grow, std::array<std::int64_t, 3>& a,
             std::array<std::int64_t, 3>& b) const {
    for (std::size_t k = 0; k < 3; ++k) {
      a[k] = std::max<std::int64_t>(0, axis_cell(lo[static_cast<Eigen::Index>(k)] - grow, k));
      b[k] = std::min<std::int64_t>(dims[k] - 1, axis_cell(hi[static_cast<Eigen::Index>(k)] + grow, k));
      if (a[k] > b[k]) return false;
    }
    return true;
  }
};

// What the query callbacks read: the exact geometry and the grid.
struct Geometry {
  Points3 V;                       // recentred double vertices [mm]
  Triangles F;
  std::vector<std::uint8_t> kind;  // FaceKind per face
  std::vector<std::int32_t> original_face;  // internal face -> the input's face index
  Grid grid;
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

// Per instruction set: the first lane of the smallest of eight values (plane_bounds_body), and
// lane-wise square roots in place (GCC vectors have no operator for them); by reference, as a
// vector argument of 64 bytes would change the ABI of the baseline build.
// (Avx512::sqrt cannot be always_inline into the target-less template; it is inlined once the
// template is, into plane_setup_avx512.)
struct Avx512 {
  // The first lane holding the smallest value (the one the scalar loop of Baseline finds).
  __attribute__((target("avx512f"))) static std::size_t first_smallest(const Double8& x) {
    // The minimum in every lane: halves, quarters, then pairs swapped (x holds no NaN). (GCC's
    // vector operations: its unmasked AVX-512 intrinsics read an undefined vector and warn.)
    Double8 m = x;
    for (const Int8 swap : {Int8{4, 5, 6, 7, 0, 1, 2, 3}, Int8{2, 3, 0, 1, 6, 7, 4, 5}, Int8{1, 0, 3, 2, 5, 4, 7, 6}}) {
      const Double8 other = __builtin_shuffle(m, swap);
      m = other < m ? other : m;
    }
    const __mmask8 at = _mm512_cmp_pd_mask(reinterpret_cast<__m512d>(x), reinterpret_cast<__m512d>(m), _CMP_EQ_OQ);
    return at == 0 ? 0 : static_cast<std::size_t>(__builtin_ctz(at));
  }
  __attribute__((target("avx512f"))) static void sqrt(Double8& x) {
    // (The masked form: GCC's _mm512_sqrt_pd reads an undefined vector and warns about it.)
    const auto v = reinterpret_cast<__m512d>(x);
    x = reinterpret_cast<Double8>(_mm512_mask_sqrt_pd(v, static_cast<__mmask8>(0xFF), v));
  }
};
struct Baseline {
  __attribute__((always_inline)) static std::size_t first_smallest(const Double8& x) {
    std::size_t best = 0;
    for (int k = 1; k < 8; ++k) best = x[k] < x[best] ? static_cast<std::size_t>(k) : best;
    return best;
  }
  __attribute__((always_inline)) static void sqrt(Double8& x) {
    __m128d part[4];
    std::memcpy(part, &x, sizeof x);
    for (__m128d& v : part) v = _mm_sqrt_pd(v);
    std::memcpy(&x, part, sizeof x);
  }
};

// lb² of the triangles [0, n) (n a multiple of 8) into out, and the index of the smallest; plain
// GCC vectors, compiled once for AVX-512 (eight lanes) and once for the x86-64 baseline (SSE2,
// as pairs) and picked at run time. Any index of a smallest bound is fine (see nearest()).
template <class Isa>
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
  return static_cast<std::size_t>(smallest_at[Isa::first_smallest(smallest)]);
}

// The four bounding planes (see above) of the triangles [0, n) (n a multiple of 8), eight at a
// time, into kPlaneRows rows of `stride`. corner: nine rows of `stride`, the x, y, z of corners 0,
// 1, 2 in the face's own order; regular: −1 for a kRegular triangle, 0 otherwise (and for the
// padding). Triangles that are not regular, or not well shaped (kShapedSq), get zero planes.
// The AVX-512 build may contract a * b + c into one fused multiply-add, and computes 1/√‖n‖²
// and then products where the scalar code divided: both only remove or move single roundings,
// so every computed value keeps the error bound of the argument at kShapedSq (a few ε of its
// terms' magnitudes, ~1e-15 relative, against the 1e-12 granted there and kBoundRel = 1e-10):
// a fused a * b + c is within ε|a b + c| + 0 of the exact value where the unfused one is within
// ε(|a b| + |a b + c|), and x · (1/√s) within 2ε of x / √s. The bounds stay bounds, so the
// set of triangles offered may differ between builds in near-ties only, and the answer (the
// minimum over the offered ones, each tested exactly and identically) not at all.
template <class Isa>
__attribute__((always_inline)) inline void plane_setup_body(const double* corner, const std::int64_t* regular,
                                                            std::size_t stride, std::size_t n, double* plane) {
  const Double8 zero = {};
  const Double8 one = zero + 1.0;
  for (std::size_t t = 0; t < n; t += 8) {
    Double8 c[9];
    for (std::size_t k = 0; k < 9; ++k) std::memcpy(&c[k], corner + k * stride + t, sizeof c[k]);
    Int8 ok;
    std::memcpy(&ok, regular + t, sizeof ok);
    // Edge k runs p_k -> p_k+1.
    Double8 e[3][3];
    for (std::size_t k = 0; k < 3; ++k) {
      for (std::size_t i = 0; i < 3; ++i) e[k][i] = c[3 * ((k + 1) % 3) + i] - c[3 * k + i];
    }
    // n = (p1 - p0) × (p2 - p0), as in closest_on_triangle.
    const Double8 f[3] = {c[6] - c[0], c[7] - c[1], c[8] - c[2]};
    const Double8 nx = e[0][1] * f[2] - e[0][2] * f[1];
    const Double8 ny = e[0][2] * f[0] - e[0][0] * f[2];
    const Double8 nz = e[0][0] * f[1] - e[0][1] * f[0];
    const Double8 nn = nx * nx + ny * ny + nz * nz;
    Double8 l_sq = zero;
    for (std::size_t k = 0; k < 3; ++k) {
      const Double8 len_sq = e[k][0] * e[k][0] + e[k][1] * e[k][1] + e[k][2] * e[k][2];
      l_sq = len_sq > l_sq ? len_sq : l_sq;
    }
    // (nn > 0: a triangle whose l⁴ underflows would pass the shape test with nn = 0.)
    ok &= (nn >= kShapedSq * l_sq * l_sq) & (nn > zero);
    Double8 norm = ok ? nn : one, edge = ok ? l_sq : one;
    Isa::sqrt(norm);
    Isa::sqrt(edge);
    const Double8 inv_norm = one / norm, edge_scale = one / edge;
    const Double8 u[3] = {nx * inv_norm, ny * inv_norm, nz * inv_norm};
    auto put = [&](std::size_t k, const Double8 (&normal)[3], std::size_t through) {
      const Double8 offset =
          zero - (normal[0] * c[3 * through] + normal[1] * c[3 * through + 1] + normal[2] * c[3 * through + 2]);
      for (std::size_t i = 0; i < 3; ++i) {
        const Double8 v = ok ? normal[i] : zero;
        std::memcpy(plane + (4 * k + i) * stride + t, &v, sizeof v);
      }
      const Double8 v = ok ? offset : zero;
      std::memcpy(plane + (4 * k + 3) * stride + t, &v, sizeof v);
    };
    put(0, u, 0);
    for (std::size_t k = 0; k < 3; ++k) {
      // e × n points out of the triangle and has length |e| <= l: scaled by 1/l, not 1/|e| (one
      // square root instead of three), o_k only gets smaller.
      const Double8 m[3] = {edge_scale * (e[k][1] * u[2] - e[k][2] * u[1]),
                            edge_scale * (e[k][2] * u[0] - e[k][0] * u[2]),
                            edge_scale * (e[k][0] * u[1] - e[k][1] * u[0])};
      put(k + 1, m, k);
    }
  }
}

__attribute__((target("avx512f"))) std::size_t plane_bounds_avx512(const double* plane, std::size_t stride,
                                                                   std::size_t n, const Vec3& p, double* out) {
  return plane_bounds_body<Avx512>(plane, stride, n, p, out);
}
std::size_t plane_bounds_baseline(const double* plane, std::size_t stride, std::size_t n, const Vec3& p, double* out) {
  return plane_bounds_body<Baseline>(plane, stride, n, p, out);
}
__attribute__((target("avx512f"))) void plane_setup_avx512(const double* corner, const std::int64_t* regular,
                                                           std::size_t stride, std::size_t n, double* plane) {
  plane_setup_body<Avx512>(corner, regular, stride, n, plane);
}
void plane_setup_baseline(const double* corner, const std::int64_t* regular, std::size_t stride, std::size_t n,
                          double* plane) {
  plane_setup_body<Baseline>(corner, regular, stride, n, plane);
}

// The triangles [0, n) (n a multiple of 8) whose bound is not above `limit` (a NaN bound
// included, like the scalar test `bound > limit` it replaces), ascending, into out; returns
// how many. One compare per 8 (AVX-512) or 2 (SSE2) bounds and a walk over the set bits: the
// certified points keep 2-3 of ~61.
__attribute__((target("avx512f"))) std::size_t candidates_avx512(const double* bound, std::size_t n, double limit,
                                                                 std::uint32_t* out) {
  const __m512d top = _mm512_set1_pd(limit);
  std::size_t count = 0;
  for (std::size_t t = 0; t < n; t += 8) {
    for (unsigned mask = _mm512_cmp_pd_mask(_mm512_loadu_pd(bound + t), top, _CMP_NGT_UQ); mask != 0; mask &= mask - 1) {
      out[count++] = static_cast<std::uint32_t>(t) + static_cast<std::uint32_t>(__builtin_ctz(mask));
    }
  }
  return count;
}
std::size_t candidates_baseline(const double* bound, std::size_t n, double limit, std::uint32_t* out) {
  const __m128d top = _mm_set1_pd(limit);
  std::size_t count = 0;
  for (std::size_t t = 0; t < n; t += 2) {
    for (auto mask = static_cast<unsigned>(_mm_movemask_pd(_mm_cmpngt_pd(_mm_loadu_pd(bound + t), top))); mask != 0;
         mask &= mask - 1) {
      out[count++] = static_cast<std::uint32_t>(t) + static_cast<std::uint32_t>(__builtin_ctz(mask));
    }
  }
  return count;
}

// The kernels one closest() call uses: AVX-512 where the CPU has it, unless the environment
// variable OSTEON_SIMD=baseline asks for the x86-64 baseline (so that tests on an AVX-512
// machine cover the path a machine without it takes; docs/metrics.md). Read once per call.
struct PlaneKernels {
  std::size_t (*bounds)(const double*, std::size_t, std::size_t, const Vec3&, double*);
  void (*setup)(const double*, const std::int64_t*, std::size_t, std::size_t, double*);
  std::size_t (*candidates)(const double*, std::size_t, double, std::uint32_t*);
};
PlaneKernels plane_kernels() {
  static const bool has_avx512 = __builtin_cpu_supports("avx512f");
  const char* forced = std::getenv("OSTEON_SIMD");
  if (forced != nullptr && *forced != '\0') {
    if (std::strcmp(forced, "baseline") != 0) {
      throw InvalidInput(std::string("metrics::SurfaceIndex: OSTEON_SIMD is '") + forced +
                         "'; it must be 'baseline' or unset");
    }
    return {plane_bounds_baseline, plane_setup_baseline, candidates_baseline};
  }
  if (has_avx512) return {plane_bounds_avx512, plane_setup_avx512, candidates_avx512};
  return {plane_bounds_baseline, plane_setup_baseline, candidates_baseline};
}

// The grid's shape (docs/metrics.md, "Certified cells"): cubes kCellRel mean edges wide and the
// certificate margin delta a fraction kDeltaFrac of the cube (measured on the paper-scale case:
// against 3 and 0.25, a third fewer references to build and set up, for 0.8% instead of 0.5%
// of the points left to the fallback).
constexpr double kCellRel = 3.5;
constexpr double kDeltaFrac = 0.15;
// Budgets against degenerate lattices (a few huge triangles among many tiny ones, a long thin
// mesh): at most this many cubes in the dense box (one bit each) and references in the lists;
// the cube grows until both hold (with cubes as wide as the mesh both always hold).
constexpr double kMaxCubesPerFace = 64, kMaxRefsPerFace = 32;

// Builds g.grid over the recentred mesh box [lo, hi] (see Grid). Lists depend only on the
// geometry: every pass is a per-face loop whose result (bits, counts, sorted lists) does not
// depend on the order the faces are visited in.
void build_grid(Geometry& g, const Vec3& lo, const Vec3& hi, double mean_edge_mm, double radius_mm) {
  Grid& grid = g.grid;
  const Eigen::Index n_f = g.F.rows();
  const double extent_mm = (hi - lo).maxCoeff();
  double cell = kCellRel * mean_edge_mm;
  if (!(cell > 0)) cell = extent_mm > 0 ? extent_mm / 16 : 1.0;  // every face is a point
  const double max_cubes = std::max(kMaxCubesPerFace * static_cast<double>(n_f), 16777216.0);
  const double max_refs = kMaxRefsPerFace * static_cast<double>(n_f) + 1048576.0;
  auto face_box = [&](Eigen::Index f, Vec3& a, Vec3& b) {
    a = b = g.V.row(g.F(f, 0));
    for (int k = 1; k < 3; ++k) {
      a = a.cwiseMin(Vec3(g.V.row(g.F(f, k))));
      b = b.cwiseMax(Vec3(g.V.row(g.F(f, k))));
    }
  };
  double grow = 0;  // what each face box is grown by when binned: delta plus the slack
  // Calls visit(f, linear cube index, core) for every cube face f is binned in; core: the
  // face's own box (grown by the slack only) meets the cube. Faces in parallel, or in ascending
  // order on this thread.
  // With a budget, stops early once the faces' boxes (grown by delta) span more than max_refs
  // cubes between them (and says so in over_budget), so that the cube can grow first.
  std::atomic<std::int64_t> boxed_total{0};
  std::atomic<bool> over_budget{false};
  auto for_each_ref = [&](auto&& visit, Eigen::Index first = -1, Eigen::Index last = -1, bool budget = false) {
    auto body = [&](const tbb::blocked_range<Eigen::Index>& r) {
      std::array<std::int64_t, 3> a{}, b{}, ca{}, cb{};
      Vec3 flo, fhi;
      std::int64_t boxed_here = 0;
      if (budget && over_budget.load(std::memory_order_relaxed)) return;
      for (Eigen::Index f = r.begin(); f < r.end(); ++f) {
        face_box(f, flo, fhi);
        if (!grid.range(flo, fhi, grow, a, b)) continue;
        const std::int64_t boxed = (b[0] - a[0] + 1) * (b[1] - a[1] + 1) * (b[2] - a[2] + 1);
        if (budget) {
          // (A partial sum above the budget means the whole one is; the decision does not
          // depend on the order the faces are visited in.)
          boxed_here += boxed;
          if (static_cast<double>(boxed_here + boxed_total.load(std::memory_order_relaxed)) > max_refs) {
            over_budget.store(true, std::memory_order_relaxed);
            return;
          }
        }
        const bool any_core = grid.range(flo, fhi, grid.bin_slack_mm, ca, cb);
        // A large, well-shaped face (its box spans more than 8 cubes) is also tested against
        // each cube's plane distance: it can meet a box only if its plane does, i.e. if
        // |n·(c - p0)| <= Σ|n_k| (s/2 + grow) for the cube's centre c. Shape as for the lower
        // bounds (kShapedSq): the normal's direction is then good to ~1e-12 rad, so the
        // offsets of the face's own points are within ~1e-12 R |n| of zero, inside the slack.
        Vec3 n = Vec3::Zero(), p0 = g.V.row(g.F(f, 0));
        double reach_grow = 0, reach_core = 0, tol = 0;
        const bool large = boxed > 8;
        if (large && g.kind[static_cast<std::size_t>(f)] == kRegular) {
          const Vec3 p1 = g.V.row(g.F(f, 1)), p2 = g.V.row(g.F(f, 2));
          const double l_sq = std::max({(p1 - p0).squaredNorm(), (p2 - p1).squaredNorm(), (p2 - p0).squaredNorm()});
          const Vec3 cross = (p1 - p0).cross(p2 - p0);
          if (cross.squaredNorm() >= kShapedSq * l_sq * l_sq) {
            n = cross;
            const double n1 = n.cwiseAbs().sum();
            reach_grow = n1 * (0.5 * cell + grow);
            reach_core = n1 * (0.5 * cell + grid.bin_slack_mm);
            tol = n1 * grid.bin_slack_mm;
          }
        }
        const bool planar = tol > 0;
        for (std::int64_t z = a[2]; z <= b[2]; ++z) {
          const bool core_z = any_core && z >= ca[2] && z <= cb[2];
          for (std::int64_t y = a[1]; y <= b[1]; ++y) {
            const bool core_y = core_z && y >= ca[1] && y <= cb[1];
            const std::int64_t row = grid.dims[0] * (y + grid.dims[1] * z);
            for (std::int64_t x = a[0]; x <= b[0]; ++x) {
              bool core = core_y && x >= ca[0] && x <= cb[0];
              if (planar) {
                const Vec3 centre = grid.centre({x, y, z});
                const double offset = std::abs(n.dot(centre - p0));
                if (offset > reach_grow + tol) continue;
                core = core && offset <= reach_core + tol;
              }
              visit(static_cast<std::int32_t>(f), row + x, core);
            }
          }
        }
      }
      if (budget) boxed_total.fetch_add(boxed_here, std::memory_order_relaxed);
    };
    if (first >= 0) {  // faces [first, last) in ascending order, on this thread
      if (first < last) body(tbb::blocked_range<Eigen::Index>(first, last));
    } else {
      tbb::parallel_for(tbb::blocked_range<Eigen::Index>(0, n_f, 4096), body);
    }
  };
  for (int attempt = 0;; ++attempt) {
    grid.cell_mm = cell;
    grid.inv_cell = 1 / cell;
    grid.delta_mm = kDeltaFrac * cell;
    // The binning compares a face's box, grown by delta + slack, with cube bounds origin + c s;
    // the rounding of those few operations on numbers of magnitude <= R + 2 s is below 1e-15 of
    // that, far inside this slack. The certificate (closest()) uses delta alone.
    grid.bin_slack_mm = 1e-9 * (radius_mm + 2 * cell);
    grow = grid.delta_mm + grid.bin_slack_mm;
    grid.origin = lo.array() - 0.5 * cell;  // every grown face box starts in cube 0 or later
    double n_cubes = 1;
    for (std::size_t k = 0; k < 3; ++k) {
      const auto i = static_cast<Eigen::Index>(k);
      grid.dims[k] = static_cast<std::int64_t>(std::floor((hi[i] + grow - grid.origin[i]) * grid.inv_cell)) + 1;
      n_cubes *= static_cast<double>(grid.dims[k]);
    }
    if (n_cubes > max_cubes && attempt < 64) {
      cell *= 1.01 * std::cbrt(n_cubes / max_cubes);
      continue;
    }
    // The occupancy bits, in the same pass as the budget of references.
    const std::int64_t n_linear = grid.dims[0] * grid.dims[1] * grid.dims[2];
    grid.occupied.assign(static_cast<std::size_t>((n_linear + 63) / 64), 0);
    boxed_total = 0;
    over_budget = false;
    for_each_ref([&](std::int32_t, std::int64_t i, bool) {
      std::uint64_t* word = &grid.occupied[static_cast<std::size_t>(i >> 6)];
      const std::uint64_t bit = std::uint64_t{1} << (i & 63);
      if (!(__atomic_load_n(word, __ATOMIC_RELAXED) & bit)) __atomic_fetch_or(word, bit, __ATOMIC_RELAXED);
    }, -1, -1, attempt < 64);
    if (attempt < 64 && (over_budget.load() || static_cast<double>(boxed_total.load()) > max_refs)) {
      cell *= 1.5;
      continue;
    }
    break;
  }
  const std::size_t n_words = grid.occupied.size();
  grid.rank.resize(n_words + 1);
  std::uint32_t n_occupied = 0;
  for (std::size_t w = 0; w < n_words; ++w) {
    grid.rank[w] = n_occupied;
    n_occupied += static_cast<std::uint32_t>(popcount(grid.occupied[w]));
  }
  grid.rank[n_words] = n_occupied;
  grid.cube.resize(n_occupied);
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, n_words, 4096), [&](const tbb::blocked_range<std::size_t>& r) {
    for (std::size_t w = r.begin(); w < r.end(); ++w) {
      std::uint32_t s = grid.rank[w];
      for (std::uint64_t bits = grid.occupied[w]; bits != 0; bits &= bits - 1) {
        grid.cube[s++] = static_cast<std::int64_t>(64 * w) + __builtin_ctzll(bits);
      }
    }
  });
  {
    int rank_bits = 1, axis_bits = 1;
    while ((std::int64_t{1} << rank_bits) < static_cast<std::int64_t>(n_occupied)) ++rank_bits;
    while ((std::int64_t{1} << axis_bits) < std::max({grid.dims[0], grid.dims[1], grid.dims[2]})) ++axis_bits;
    resize_prepared(grid.slot_of_rank, n_occupied);
    if (3 * axis_bits + rank_bits <= 64 && axis_bits <= 21) {
      std::vector<std::uint64_t> keys(n_occupied);
      tbb::parallel_for(tbb::blocked_range<std::size_t>(0, n_occupied, 4096), [&](const tbb::blocked_range<std::size_t>& r) {
        for (std::size_t k = r.begin(); k < r.end(); ++k) {
          const std::array<std::int64_t, 3> c = grid.coords(grid.cube[k]);
          std::uint64_t code = 0;
          for (std::size_t a = 0; a < 3; ++a) code |= spread_bits(static_cast<std::uint64_t>(c[a])) << a;
          keys[k] = (code << rank_bits) | k;
        }
      });
      detail::radix_sort(keys, rank_bits);  // made in rank order
      const std::vector<std::int64_t> linear = grid.cube;
      const std::uint64_t mask = (std::uint64_t{1} << rank_bits) - 1;
      tbb::parallel_for(tbb::blocked_range<std::size_t>(0, n_occupied, 4096), [&](const tbb::blocked_range<std::size_t>& r) {
        for (std::size_t slot = r.begin(); slot < r.end(); ++slot) {
          const auto k = static_cast<std::size_t>(keys[slot] & mask);
          grid.slot_of_rank[k] = static_cast<std::int32_t>(slot);
          grid.cube[slot] = linear[k];
        }
      });
    } else {
      for (std::size_t k = 0; k < n_occupied; ++k) grid.slot_of_rank[k] = static_cast<std::int32_t>(k);
    }
  }
  // Counting sort of the references by cube, core ones first, in parallel over contiguous
  // ranges of faces (one per worker), each with its own counts: a cube's list is then range 0's
  // references, then range 1's, ..., each in ascending face order, so every part of every list
  // is sorted and the same for any number of ranges (no atomics, no order left to chance).
  const auto n_slots = static_cast<std::size_t>(n_occupied);
  const auto n_parts = static_cast<std::size_t>(
      std::clamp<Eigen::Index>(std::min<Eigen::Index>(tbb::this_task_arena::max_concurrency(), n_f / 4096), 1, 16));
  auto part_begin = [&](std::size_t k) { return static_cast<Eigen::Index>(static_cast<std::size_t>(n_f) * k / n_parts); };
  // Per range: its core count and its margin count per cube; then, in place, its cursors. Both
  // indexed by the cube's rank (its place among the occupied cubes in linear order), which the
  // occupancy bits give at once; the slots (Morton order) come in only once per cube.
  std::vector<std::vector<std::int64_t>> core_at(n_parts), margin_at(n_parts);
  tbb::parallel_for(std::size_t{0}, n_parts, [&](std::size_t k) {
    std::vector<std::int64_t>& core_count = core_at[k];
    std::vector<std::int64_t>& margin_count = margin_at[k];
    core_count.assign(n_slots, 0);
    margin_count.assign(n_slots, 0);
    for_each_ref(
        [&](std::int32_t, std::int64_t i, bool core) {
          const std::size_t r = grid.rank_of_linear(i);
          ++(core ? core_count[r] : margin_count[r]);
        },
        part_begin(k), part_begin(k + 1));
  });
  grid.offset.assign(n_slots + 1, 0);
  grid.core_end.assign(n_slots, 0);
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, n_slots, 4096), [&](const tbb::blocked_range<std::size_t>& r) {
    for (std::size_t rank = r.begin(); rank < r.end(); ++rank) {
      std::int64_t core = 0, margin = 0;
      for (std::size_t k = 0; k < n_parts; ++k) {
        core += core_at[k][rank];
        margin += margin_at[k][rank];
      }
      const auto s = static_cast<std::size_t>(grid.slot_of_rank[rank]);
      grid.core_end[s] = core;  // counts for now
      grid.offset[s + 1] = core + margin;
    }
  });
  for (std::size_t s = 0; s < n_slots; ++s) {
    grid.offset[s + 1] += grid.offset[s];
    grid.core_end[s] += grid.offset[s];
  }
  // Counts become each range's first position in the core and in the margin part.
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, n_slots, 4096), [&](const tbb::blocked_range<std::size_t>& r) {
    for (std::size_t rank = r.begin(); rank < r.end(); ++rank) {
      const auto s = static_cast<std::size_t>(grid.slot_of_rank[rank]);
      std::int64_t core = grid.offset[s], margin = grid.core_end[s];
      for (std::size_t k = 0; k < n_parts; ++k) {
        const std::int64_t n_core = core_at[k][rank], n_margin = margin_at[k][rank];
        core_at[k][rank] = core;
        margin_at[k][rank] = margin;
        core += n_core;
        margin += n_margin;
      }
    }
  });
  resize_prepared(grid.ref, static_cast<std::size_t>(grid.offset.back()));
  tbb::parallel_for(std::size_t{0}, n_parts, [&](std::size_t k) {
    std::vector<std::int64_t>& core_cursor = core_at[k];
    std::vector<std::int64_t>& margin_cursor = margin_at[k];
    for_each_ref(
        [&](std::int32_t f, std::int64_t i, bool core) {
          const std::size_t r = grid.rank_of_linear(i);
          grid.ref[static_cast<std::size_t>((core ? core_cursor[r] : margin_cursor[r])++)] = f;
        },
        part_begin(k), part_begin(k + 1));
  });
  // Per cube: its box for Embree and the far search: the union of its
  // core triangles' boxes cut to the cube (widened by the slack for the rounding of its
  // bounds), rounded outward to float. A triangle point x lies in some cube C, whose core list
  // holds the triangle; x is inside the triangle's box and C, so inside C's box.
  grid.box.resize(n_slots);
  grid.slab.resize(n_slots);
  grid.near_vertex.assign(n_slots, Vec3::Constant(std::numeric_limits<double>::infinity()));
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, n_slots, 1024), [&](const tbb::blocked_range<std::size_t>& r) {
    for (std::size_t s = r.begin(); s < r.end(); ++s) {
      const auto begin = grid.ref.begin() + grid.offset[s], mid = grid.ref.begin() + grid.core_end[s];
      Vec3 box_lo = Vec3::Constant(std::numeric_limits<double>::infinity()), box_hi = -box_lo;
      const std::array<std::int64_t, 3> c = grid.coords(grid.cube[s]);
      const Vec3 centre = grid.centre(c);
      double nearest_sq = std::numeric_limits<double>::infinity();
      Grid::Slab& slab = grid.slab[s];
      if (begin != mid) {  // a true mesh point near the cube (the far search's upper bound)
        const TriangleHit hit = closest_on_triangle(centre, load_triangle(g.V, g.F, g.kind, *begin));
        nearest_sq = hit.dist_sq;
        grid.near_vertex[s] = hit.point;
      }
      // One pass for the normal, the box and the nearest vertex, one more for the slab.
      Vec3 normal = Vec3::Zero();  // area-weighted, oriented by the first face
      for (auto it = begin; it != mid; ++it) {
        const std::array<Vec3, 3> v{Vec3(g.V.row(g.F(*it, 0))), Vec3(g.V.row(g.F(*it, 1))), Vec3(g.V.row(g.F(*it, 2)))};
        const Vec3 n = (v[1] - v[0]).cross(v[2] - v[0]);
        normal += normal.dot(n) < 0 ? -n : n;
        for (const Vec3& x : v) {
          box_lo = box_lo.cwiseMin(x);
          box_hi = box_hi.cwiseMax(x);
          if ((x - centre).squaredNorm() < nearest_sq) {
            nearest_sq = (x - centre).squaredNorm();
            grid.near_vertex[s] = x;
          }
        }
      }
      const double norm = normal.norm();
      slab.n = norm > 0 ? Vec3(normal / norm) : Vec3::Zero();
      slab.lo = std::numeric_limits<double>::infinity();
      slab.hi = -slab.lo;
      for (auto it = begin; it != mid; ++it) {
        for (int k = 0; k < 3; ++k) {
          const double h = slab.n.dot(Vec3(g.V.row(g.F(*it, k))));
          slab.lo = std::min(slab.lo, h);
          slab.hi = std::max(slab.hi, h);
        }
      }
      std::array<float, 6>& box = grid.box[s];
      for (std::size_t k = 0; k < 3; ++k) {
        const auto i = static_cast<Eigen::Index>(k);
        const double a = grid.lower(c, k);
        // (A cube with margin references only has no core: an empty box, never proposed.)
        box[k] = float_down(std::max(box_lo[i], a - grid.bin_slack_mm));
        box[k + 3] = float_up(std::min(box_hi[i], a + grid.cell_mm + grid.bin_slack_mm));
      }
    }
  });
}

}  // namespace

struct SurfaceIndex::Impl {
  // Declaration order matters: the scene's bounds callback reads geom, and the scene must be
  // released before its device, which is released before the error sink it points to.
  Geometry geom;
  Points3& V = geom.V;
  Triangles& F = geom.F;
  std::vector<std::uint8_t>& kind = geom.kind;
  Eigen::Vector3d centre_mm = Eigen::Vector3d::Zero();
  double mesh_radius_mm = 0;        // max |recentred vertex|
  std::int64_t n_degenerate = 0;
  std::int64_t n_input_vertices = 0;
  double jump_mm = 0;               // a seed farther than this looks for a face near the query's key
  // Morton keys of the internal faces' centroids (in input coordinates), ascending: a query's
  // own key finds faces near it in O(log F), a first candidate after a jump of the query curve.
  std::optional<MortonKeys> face_morton;
  std::vector<std::uint64_t> face_keys;
  BoundingBox bbox;
  // Declaration order matters: the scene must be released before its device.
  embree_device::Device device{"metrics::SurfaceIndex"};
  embree_device::Scene scene{device};

  std::once_flag sign_once;
  SignData sign;

  void throw_if_failed(const char* step) const { device.throw_if_failed(step); }

  void prepare_signs();
  SignStatus sign_normal(std::int32_t f, ClosestFeature feature, Vec3& normal) const;
  // A vertex's sign status: the worst of its edges' and faces', or NonManifold if its faces
  // form more than one fan. Computed when a query needs it, like vertex_normal: 77 of the
  // 6.7M closest points of the paper-scale case are vertices, and the pass over all 1.9M
  // vertices it replaces cost 0.1 s of the index build.
  SignStatus vertex_status(std::int32_t v) const;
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

// A far query, in two phases. Phase 1: Embree proposes the occupied cubes whose box meets the
// search sphere; each cube gives a lower bound L (the distance to its box) on the distance to
// the triangle points inside it, and an upper bound U on the distance to the mesh (the
// distance to a vertex of one of its core triangles). The sphere shrinks to the smallest upper bound so far, and every
// proposed cube with L <= that bound is kept. Phase 2 (far_search) visits the kept cubes in
// ascending L, offers each one's core triangles whose plane bound allows them to beat or tie the
// best (CellCandidates), and stops at the first L beyond the best distance. Exact: the closest
// triangle T has its closest point x in some cube C (core: T), with L(C) <= |q - x| <= every
// upper bound; C's box contains x, so Embree proposes C (the sphere is never smaller than an
// upper bound, widened by culling_radius), it is kept, and reached before the stop.
struct FarQuery {
  const Grid* grid = nullptr;
  Vec3 q = Vec3::Zero();  // recentred [mm]
  double margin_mm = 0;
  double upper_sq = 0;    // the smallest upper bound so far, squared
  double radius_mm = 0;   // the mesh's (R)
  std::vector<std::pair<double, std::int32_t>>* kept = nullptr;  // (L², slot)
};

bool far_callback(RTCPointQueryFunctionArguments* args) {
  auto* s = static_cast<FarQuery*>(args->userPtr);
  const auto slot = static_cast<std::int32_t>(args->primID);
  const std::array<float, 6>& box = s->grid->box[static_cast<std::size_t>(slot)];
  // The closest point x of a core face inside the cube lies in the box and in the slab. With q'
  // the projection of q on the slab's mid plane, h the distance from q to the slab and t its
  // thickness, |q - x|² = (n·(q - x))² + |P(q - x)|² >= h² + max(0, dist(q', box) - t/2)² (P the
  // projection along n: |P(q - x)| = |q' - P x| >= |q' - x| - t/2). A slab bound alone does not
  // separate the cubes of a flat region; with the lateral term it does.
  const Grid::Slab& slab = s->grid->slab[static_cast<std::size_t>(slot)];
  const double along = slab.n.dot(s->q);
  const double mid = 0.5 * (slab.lo + slab.hi), half = 0.5 * (slab.hi - slab.lo);
  const double h = std::max({slab.lo - along, along - slab.hi, 0.0});
  const Vec3 projected = s->q - (along - mid) * slab.n;
  double box_sq = 0;
  for (int k = 0; k < 3; ++k) {
    const double below = static_cast<double>(box[static_cast<std::size_t>(k)]) - projected[k];
    const double above = projected[k] - static_cast<double>(box[static_cast<std::size_t>(k) + 3]);
    const double gap = std::max({below, above, 0.0});
    box_sq += gap * gap;
  }
  const double lateral = std::max(0.0, std::sqrt(box_sq) - half);
  // Rounding of all the above (a few operations on numbers below |q| + R) is far inside the
  // relative slack: the bound is lowered by it, so it stays a lower bound.
  const double lower = std::max(0.0, std::sqrt(h * h + lateral * lateral) - 1e-9 * (s->q.norm() + s->radius_mm));
  const double lower_sq = lower * lower;
  // (1e-12: the bounds' own rounding, ~1e-16 relative, may not decide; kept means tested.)
  if (lower_sq > s->upper_sq * (1 + 1e-12)) return false;
  s->kept->push_back({lower_sq, slot});
  const double upper_sq = (s->grid->near_vertex[static_cast<std::size_t>(slot)] - s->q).squaredNorm();
  if (upper_sq >= s->upper_sq) return false;
  s->upper_sq = upper_sq;
  const float r = culling_radius(std::sqrt(upper_sq), s->margin_mm);
  if (r < args->query->radius) {
    args->query->radius = r;
    return true;
  }
  return false;
}

// Embree's box of an occupied cube (see build_grid).
void cube_bounds(const RTCBoundsFunctionArguments* args) {
  const Geometry& g = *static_cast<const Geometry*>(args->geometryUserPtr);
  const std::array<float, 6>& box = g.grid.box[static_cast<std::size_t>(args->primID)];
  RTCBounds* b = args->bounds_o;
  b->lower_x = box[0];
  b->lower_y = box[1];
  b->lower_z = box[2];
  b->upper_x = box[3];
  b->upper_y = box[4];
  b->upper_z = box[5];
}

// One certificate cube's candidates (see Grid): its listed faces, with their bounding planes for
// plane_bounds (padded to a multiple of 8 with infinite bounds). A listed triangle is loaded in
// full only when it is offered: a query offers one or two of the ~64.
struct CellCandidates {
  PlaneKernels kernels{};
  const std::int32_t* face = nullptr;  // the listed internal faces, in the grid's list
  std::size_t n_listed = 0;
  std::vector<double> corner;      // 9 rows of `stride` (plane_setup_body)
  std::vector<std::int64_t> regular;
  std::vector<double> plane, bound;  // kPlaneRows rows of `stride`; one lb² per triangle
  std::vector<std::uint32_t> candidate;  // nearest(): the triangles whose bound is within reach
  std::size_t stride = 0;

  // The cube's whole list, or with core_only its core (see Grid).
  void load(const Geometry& g, std::size_t slot, bool core_only = false) {
    const Grid& grid = g.grid;
    const auto begin = static_cast<std::size_t>(grid.offset[slot]);
    const auto end = static_cast<std::size_t>(core_only ? grid.core_end[slot] : grid.offset[slot + 1]);
    n_listed = end - begin;
    face = grid.ref.data() + begin;
    stride = (n_listed + 7) & ~std::size_t{7};
    corner.resize(9 * stride);
    regular.resize(stride);
    plane.resize(kPlaneRows * stride);
    bound.resize(stride);
    candidate.resize(stride);
    const double* V = g.V.data();  // row-major #V×3
    const std::int32_t* F = g.F.data();
    for (std::size_t t = 0; t < n_listed; ++t) {
      const auto f = static_cast<std::size_t>(face[t]);
      for (std::size_t k = 0; k < 3; ++k) {
        const double* v = V + 3 * static_cast<std::size_t>(F[3 * f + k]);
        for (std::size_t i = 0; i < 3; ++i) corner[(3 * k + i) * stride + t] = v[i];
      }
      regular[t] = g.kind[f] == kRegular ? -1 : 0;
    }
    // Padding: corners at the origin, not regular (zero planes); then an infinite bound, never
    // the smallest.
    for (std::size_t t = n_listed; t < stride; ++t) {
      for (std::size_t r = 0; r < 9; ++r) corner[r * stride + t] = 0;
      regular[t] = 0;
    }
    kernels.setup(corner.data(), regular.data(), stride, stride, plane.data());
    for (std::size_t t = n_listed; t < stride; ++t) plane[3 * stride + t] = std::numeric_limits<double>::infinity();
  }

  // The exact minimum over the listed triangles (at least one). The one with the smallest lower
  // bound is offered first: lb is its exact distance when the query projects inside it, so it is
  // nearly always the answer, and its distance then leaves only near-ties to test.
  Best nearest(const Geometry& g, const Vec3& p, double mesh_radius_mm) {
    Best b;
    // (The padding's bounds are infinite, so the smallest is a listed triangle; min() is a guard.)
    const std::size_t first = std::min(kernels.bounds(plane.data(), stride, stride, p, bound.data()), n_listed - 1);
    offer_listed(g, p, first, b);
    offer_candidates(g, p, mesh_radius_mm, b, first);
    return b;
  }

  // Offers to b every loaded triangle whose lower bound does not exclude it from beating or
  // tying b (the same test as in nearest(), against b's distance).
  void offer_within(const Geometry& g, const Vec3& p, double mesh_radius_mm, Best& b) {
    if (n_listed == 0) return;
    (void)kernels.bounds(plane.data(), stride, stride, p, bound.data());
    offer_candidates(g, p, mesh_radius_mm, b, stride);
  }

 private:
  void offer_listed(const Geometry& g, const Vec3& p, std::size_t t, Best& b) const {
    const std::int32_t f = face[t];
    offer(b, p, load_triangle(g.V, g.F, g.kind, f), f, g.original_face[static_cast<std::size_t>(f)]);
  }
  // Offers, after the bounds are computed, every triangle but `skip` whose bound is within b's
  // distance plus the slack (see kBoundRel).
  void offer_candidates(const Geometry& g, const Vec3& p, double mesh_radius_mm, Best& b, std::size_t skip) {
    const double d = std::sqrt(b.dist_sq) + kBoundRel * (p.norm() + mesh_radius_mm);
    const std::size_t n_candidates = kernels.candidates(bound.data(), stride, d * d, candidate.data());
    for (std::size_t k = 0; k < n_candidates; ++k) {
      if (candidate[k] != skip) offer_listed(g, p, candidate[k], b);
    }
  }
};

// The exact answer for q given a candidate b (its distance is the first upper bound).
void far_search(RTCScene scene, const Geometry& g, const Vec3& q, double mesh_radius_mm, Best& b,
                std::vector<std::pair<double, std::int32_t>>& kept, CellCandidates& cell) {
  const Grid& grid = g.grid;
  FarQuery fq;
  fq.grid = &grid;
  fq.q = q;
  fq.margin_mm = kMarginRel * (q.norm() + mesh_radius_mm);
  fq.upper_sq = b.dist_sq;
  fq.radius_mm = mesh_radius_mm;
  fq.kept = &kept;
  kept.clear();
  RTCPointQuery query;
  query.x = static_cast<float>(q.x());
  query.y = static_cast<float>(q.y());
  query.z = static_cast<float>(q.z());
  query.time = 0.0f;
  query.radius = culling_radius(std::sqrt(b.dist_sq), fq.margin_mm);
  RTCPointQueryContext context;
  rtcInitPointQueryContext(&context);
  rtcPointQuery(scene, &query, &context, far_callback, &fq);
  std::sort(kept.begin(), kept.end());
  const double slack = kBoundRel * (q.norm() + mesh_radius_mm);
  for (const auto& [lower_sq, slot] : kept) {
    const double reach = std::sqrt(b.dist_sq) + slack;
    if (lower_sq > reach * reach) break;
    // The cube's core triangles with their plane bounds, as the certificate does: a far query
    // sees a cube's ~40 core triangles at nearly the same distance, and the bounds leave ~12.
    cell.load(g, static_cast<std::size_t>(slot), true);
    cell.offer_within(g, q, mesh_radius_mm, b);
  }
}

}  // namespace

void SurfaceIndex::Impl::prepare_signs() {
  const Eigen::Index n_f = F.rows();
  const Eigen::Index n_v = V.rows();
  SignData& d = sign;
  // Every entry of these is written below; fresh pages are prepared first (osteon/core/memory.h).
  resize_prepared(d.neighbour, static_cast<std::size_t>(3 * n_f));
  resize_prepared(d.edge_status, static_cast<std::size_t>(3 * n_f));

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

SignStatus SurfaceIndex::Impl::vertex_status(std::int32_t v) const {
  const SignData& d = sign;
  const auto begin = d.offset[static_cast<std::size_t>(v)], end = d.offset[static_cast<std::size_t>(v) + 1];
  if (begin == end) return SignStatus::Degenerate;  // unreferenced, or only in repeated-index faces
  SignStatus status = SignStatus::Defined;
  for (auto i = begin; i < end; ++i) {
    const std::int32_t g = d.incident[static_cast<std::size_t>(i)];
    const int k = corner_of(g, v);
    status = worse(status, d.edge_status[static_cast<std::size_t>(3 * g + k)]);
    status = worse(status, d.edge_status[static_cast<std::size_t>(3 * g + (k + 2) % 3)]);
    if (kind[static_cast<std::size_t>(g)] == kFlat) status = worse(status, SignStatus::Degenerate);
  }
  if (status != SignStatus::Defined) return status;
  // Every edge here is manifold: walk the fan across edges at v; a pinched vertex (two fans
  // touching) returns to the start before visiting every incident face.
  const std::int32_t start = d.incident[static_cast<std::size_t>(begin)];
  std::int32_t g = start;
  int k = corner_of(g, v);
  std::int64_t steps = 0;
  std::int32_t came_from = -1;
  do {
    // The two edges of g at v are k (v -> next) and k+2 (prev -> v); leave by the one that does
    // not lead back to came_from.
    std::int32_t next = d.neighbour[static_cast<std::size_t>(3 * g + k)];
    if (next == came_from && steps > 0) next = d.neighbour[static_cast<std::size_t>(3 * g + (k + 2) % 3)];
    came_from = g;
    g = next;
    k = corner_of(g, v);
    ++steps;
  } while (g != start && steps <= end - begin);
  return steps == end - begin ? SignStatus::Defined : SignStatus::NonManifold;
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
  const SignStatus status = vertex_status(v);
  if (status != SignStatus::Defined) return status;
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
  // of a query) cache hits. Unreferenced vertices are left out. Corner order inside each face
  // is kept, so barycentric weights and features refer to the input's F(f, :); ties compare
  // input face indices.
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
    // m.F first holds the input's vertex indices, in internal face order.
    tbb::parallel_for(tbb::blocked_range<Eigen::Index>(0, n_f, 8192), [&](const tbb::blocked_range<Eigen::Index>& r) {
      for (Eigen::Index i = r.begin(); i < r.end(); ++i) {
        const auto f = static_cast<Eigen::Index>(morton.index(keys[static_cast<std::size_t>(i)]));
        m.geom.original_face[static_cast<std::size_t>(i)] = static_cast<std::int32_t>(f);
        for (int k = 0; k < 3; ++k) m.F(i, k) = mesh.F(f, k);
      }
    });
    // First use, in one serial pass over the corners: consecutive faces share most vertices,
    // so it touches a few cache lines at a time; it measured cheaper than the parallel scheme
    // it replaced (an atomic minimum per corner, then blocked prefix counts).
    const auto n_in = static_cast<std::size_t>(mesh.n_vertices());
    std::vector<std::int32_t> old_of_new, new_of_old(n_in, -1);
    old_of_new.reserve(n_in);
    std::int32_t* const corner = m.F.data();  // row-major: corner p = 3i + k
    const auto n_corners = static_cast<std::size_t>(3 * n_f);
    for (std::size_t p = 0; p < n_corners; ++p) {
      std::int32_t& id = new_of_old[static_cast<std::size_t>(corner[p])];
      if (id < 0) {
        id = static_cast<std::int32_t>(old_of_new.size());
        old_of_new.push_back(corner[p]);
      }
    }
    tbb::parallel_for(tbb::blocked_range<std::size_t>(0, n_corners, 65536), [&](const tbb::blocked_range<std::size_t>& r) {
      for (std::size_t p = r.begin(); p < r.end(); ++p) corner[p] = new_of_old[static_cast<std::size_t>(corner[p])];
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

  // Face kinds and the mean edge length in one pass, in fixed blocks summed in order, so that
  // the mean does not depend on the thread count (results never depend on it; timings would).
  m.kind.resize(static_cast<std::size_t>(n_f));
  double mean_edge_mm = 0;
  {
    constexpr Eigen::Index kBlock = 65536;
    const Eigen::Index n_blocks = (n_f + kBlock - 1) / kBlock;
    std::vector<double> partial(static_cast<std::size_t>(n_blocks), 0.0);
    std::vector<std::int64_t> degenerate(static_cast<std::size_t>(n_blocks), 0);
    tbb::parallel_for(Eigen::Index{0}, n_blocks, [&](Eigen::Index b) {
      double sum = 0;
      std::int64_t n_degenerate = 0;
      for (Eigen::Index f = b * kBlock; f < std::min(n_f, (b + 1) * kBlock); ++f) {
        const std::uint8_t kind = classify_face(m.V, m.F, f);
        m.kind[static_cast<std::size_t>(f)] = kind;
        n_degenerate += kind != kRegular;
        for (int k = 0; k < 3; ++k) sum += (m.V.row(m.F(f, k)) - m.V.row(m.F(f, (k + 1) % 3))).norm();
      }
      partial[static_cast<std::size_t>(b)] = sum;
      degenerate[static_cast<std::size_t>(b)] = n_degenerate;
    });
    double edge_sum_mm = 0;
    for (const double p : partial) edge_sum_mm += p;
    mean_edge_mm = edge_sum_mm / static_cast<double>(3 * n_f);
    m.n_degenerate = std::accumulate(degenerate.begin(), degenerate.end(), std::int64_t{0});
  }
  // A seed farther than 1.5 mean edges is probably a jump of the query curve (see closest()).
  m.jump_mm = 1.5 * mean_edge_mm;

  // The edge analysis (signs, closedness, the adjacency descend() walks) needs only F, V and
  // kind, which are final here: it runs beside the grid and the BVH, whose passes it fills the
  // gaps of (its vertex lists are built serially, see prepare_signs). Every query needs it.
  tbb::task_group edge_analysis;
  edge_analysis.run([&m] { std::call_once(m.sign_once, [&m] { m.prepare_signs(); }); });
  build_grid(m.geom, lo - m.centre_mm, hi - m.centre_mm, mean_edge_mm, m.mesh_radius_mm);

  // Embree's BVH over the occupied cubes, one user primitive each, boxed by cube_bounds: it
  // serves the far queries (closest()); the grid answers the others. LOW (Embree's Morton
  // builder): 0.05 s less than HIGH at 6.7M points, and the far queries are as fast.
  rtcSetSceneBuildQuality(m.scene.get(), RTC_BUILD_QUALITY_LOW);
  RTCGeometry geometry = rtcNewGeometry(m.device.get(), RTC_GEOMETRY_TYPE_USER);
  m.throw_if_failed("creating a user geometry");
  rtcSetGeometryUserPrimitiveCount(geometry, static_cast<unsigned int>(m.geom.grid.n_cubes()));
  // The bounds callback receives the geometry's user data as geometryUserPtr.
  rtcSetGeometryUserData(geometry, &m.geom);
  rtcSetGeometryBoundsFunction(geometry, cube_bounds, &m.geom);
  rtcCommitGeometry(geometry);
  rtcAttachGeometry(m.scene.get(), geometry);
  rtcReleaseGeometry(geometry);  // the scene keeps its own reference
  m.throw_if_failed("attaching the geometry");
  rtcCommitScene(m.scene.get());
  m.throw_if_failed("building the BVH");
  edge_analysis.wait();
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

namespace {

// Sizes the outputs of closest() for n queries. Every entry is written once, in scattered order:
// fresh pages are prepared first (osteon/core/memory.h).
void allocate_outputs(ClosestPoints& out, std::size_t n_rows, const ClosestQueryOptions& options) {
  const auto n_q = static_cast<Eigen::Index>(n_rows);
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
}

}  // namespace

ClosestPoints SurfaceIndex::closest(const Eigen::Ref<const Points3>& queries, const ClosestQueryOptions& options) const {
  const Impl& m = *impl_;
  const Eigen::Index n_q = queries.rows();
  // The edge analysis also gives the adjacency that descend() walks.
  std::call_once(impl_->sign_once, [this] { impl_->prepare_signs(); });

  ClosestPoints out;
  const auto n_rows = static_cast<std::size_t>(n_q);
  if (n_q == 0) {
    allocate_outputs(out, 0, options);
    return out;
  }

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
  // Along a curve that nests in the grid's cubes: each cube's queries come together and share
  // its candidate list.
  const Grid& grid = m.geom.grid;
  std::optional<MortonKeys> cell_morton;
  {
    // Cells over the queries' box (points beyond it share the border cells: still exact).
    const Eigen::Vector3d origin = grid.origin + m.centre_mm;
    const double cells = ((extent.hi - origin).cwiseMax(0.0) * grid.inv_cell).maxCoeff() + 1;
    if (extent.lo.minCoeff() > -1e15 && cells < 1e6) {
      cell_morton = MortonKeys::aligned(n_q, origin, grid.cell_mm, static_cast<std::int64_t>(cells));
    }
  }
  const MortonKeys morton = cell_morton ? *cell_morton : MortonKeys(n_q, extent.lo, extent.hi);
  tbb::parallel_for(tbb::blocked_range<Eigen::Index>(0, n_q, 16384), [&](const tbb::blocked_range<Eigen::Index>& r) {
    for (Eigen::Index i = r.begin(); i < r.end(); ++i) order[static_cast<std::size_t>(i)] = morton.key(queries.row(i), i);
  });
  detail::radix_sort(order, morton.index_bits());  // keys were made in query order
  // The outputs after the sort: they reuse its buffer's memory, already faulted in.
  allocate_outputs(out, n_rows, options);

  // Chunks of consecutive sorted queries, each gathered into a small buffer (independent random
  // reads, which the CPU overlaps) and answered in curve order, then scattered to the outputs.
  // Buffers are per thread and chunk-sized, not per query set: fresh memory is expensive to fault
  // in. The answer does not depend on the chunking (see the top of the file); a fixed grain keeps
  // the work per task predictable.
  constexpr std::size_t kChunk = 1024;
  const PlaneKernels kernels = plane_kernels();
  const std::size_t n_chunks = (order.size() + kChunk - 1) / kChunk;
  std::atomic<std::int64_t> n_undefined{0};
  // Each thread's buffers, reused by the chunks it runs instead of ~0.3 MB allocated and
  // initialised per chunk, and its current certificate cube, which stays loaded across the
  // chunks it runs: a cube's candidates depend only on the cube, not on the chunk.
  struct Scratch {
    // The whole chunk (q_all, row_all, best_all) and the queries the certificate leaves open
    // (q, row, answers; cell_best their best listed candidate, pending their place in the chunk).
    std::vector<Vec3> q_all, q;
    std::vector<Best> best_all, answers, cell_best;
    std::vector<Eigen::Index> row_all, row;
    std::vector<std::size_t> pending;
    Offered offered;
    std::vector<std::int32_t> gathered;  // the union of some cubes' lists (near fallback)
    std::vector<std::pair<double, std::int32_t>> kept;  // cubes of a far search
    CellCandidates cell;  // the current certificate cube's triangles
    std::int64_t cached = -1;  // its slot
    CellCandidates far_cell;  // a far search's cube (core triangles only)
  };
  tbb::enumerable_thread_specific<Scratch> scratch([&] {
    Scratch s;
    s.q_all.resize(kChunk);
    s.q.resize(kChunk);
    s.best_all.resize(kChunk);
    s.answers.resize(kChunk);
    s.cell_best.resize(kChunk);
    s.row_all.resize(kChunk);
    s.row.resize(kChunk);
    s.pending.resize(kChunk);
    s.gathered.reserve(1024);
    s.kept.reserve(1024);
    s.cell.kernels = kernels;
    s.far_cell.kernels = kernels;
    return s;
  });
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, n_chunks, 1), [&](const tbb::blocked_range<std::size_t>& r) {
    Scratch& local = scratch.local();
    std::vector<Vec3>& q_all = local.q_all;
    std::vector<Vec3>& q = local.q;
    std::vector<Best>& best_all = local.best_all;
    std::vector<Best>& answers = local.answers;
    std::vector<Best>& cell_best = local.cell_best;
    std::vector<Eigen::Index>& row_all = local.row_all;
    std::vector<Eigen::Index>& row = local.row;
    std::vector<std::size_t>& pending = local.pending;
    Offered& offered = local.offered;
    std::vector<std::int32_t>& gathered = local.gathered;
    std::vector<std::pair<double, std::int32_t>>& kept = local.kept;
    CellCandidates& cell = local.cell;
    std::int64_t& cached = local.cached;
    std::int64_t local_undefined = 0;
    for (std::size_t chunk = r.begin(); chunk < r.end(); ++chunk) {
      const std::size_t first = chunk * kChunk;
      const std::size_t n_all = std::min(order.size(), first + kChunk) - first;
      for (std::size_t j = 0; j < n_all; ++j) {
        row_all[j] = morton.index(order[first + j]);
        q_all[j] = Vec3(queries.row(row_all[j])) - m.centre_mm;
      }
      // Pass 1, the certificate (see Grid): each query in an occupied cube C is minimised
      // exactly over C's list; the answer is final when d <= delta + (distance to C's boundary).
      std::size_t n = 0;
      auto leave_open = [&](std::size_t j, const Best& b) {  // for pass 2, with b its best so far
        cell_best[n] = b;
        row[n] = row_all[j];
        q[n] = q_all[j];
        pending[n++] = j;
      };
      for (std::size_t j = 0; j < n_all; ++j) {
        const Vec3& p = q_all[j];
        std::array<std::int64_t, 3> c{};
        for (std::size_t k = 0; k < 3; ++k) c[k] = grid.axis_cell(p[static_cast<Eigen::Index>(k)], k);
        const std::int64_t slot = grid.slot(c);
        if (slot < 0) {  // outside the grid, or no triangle near this cube
          leave_open(j, Best{});
          continue;
        }
        if (slot != cached) {
          cached = slot;
          cell.load(m.geom, static_cast<std::size_t>(slot));
        }
        const Best b = cell.nearest(m.geom, p, m.mesh_radius_mm);
        // The room B(p, d) has inside C grown by delta. The cube's bounds and the differences
        // are rounded (below 1e-15 of |p| + R + s), d is computed in double like every rival's
        // distance (a triangle that ties or beats it in double is within d(1 + 1e-15) + 1e-15
        // (|p| + R)): the 1e-9 slack covers all of it, and the binning's own slack is extra.
        double room = std::numeric_limits<double>::infinity();
        for (std::size_t k = 0; k < 3; ++k) {
          const auto i = static_cast<Eigen::Index>(k);
          const double a = grid.lower(c, k);
          room = std::min({room, p[i] - a, a + grid.cell_mm - p[i]});
        }
        const double slack = 1e-9 * (p.norm() + m.mesh_radius_mm + grid.cell_mm);
        if (std::sqrt(b.dist_sq) + slack <= grid.delta_mm + room) {
          best_all[j] = b;
        } else {
          leave_open(j, b);
        }
      }
      // Pass 2, the rest. Every query first gets a real candidate: its best listed triangle, if
      // any, and the previous answer's face (after a jump of the query curve, the nearest of the
      // faces next to it on the face curve), improved by descend(). Its distance D is a tight
      // bound. If B(q, D) overlaps few cubes, the union of their lists holds every triangle
      // that can beat or tie D (see Grid), and the answer is the minimum over it; otherwise
      // Embree's BVH over the cubes runs a search whose radius shrinks from D.
      const double jump_sq = m.jump_mm * m.jump_mm;
      std::int32_t warm_face = -1;
      for (std::size_t s = 0; s < n; ++s) {
        Best& b = answers[s];
        b = cell_best[s];
        offered.n = 0;
        if (b.face >= 0) offered.add(b.face);
        if (warm_face >= 0 && warm_face != b.face) {
          offer(b, q[s], load_triangle(m.V, m.F, m.kind, warm_face), warm_face,
                m.geom.original_face[static_cast<std::size_t>(warm_face)]);
          offered.add(warm_face);
        }
        if (!(b.dist_sq <= jump_sq)) {
          const std::uint64_t key = m.face_morton->key(q[s] + m.centre_mm, 0);
          const auto at = static_cast<std::ptrdiff_t>(std::lower_bound(m.face_keys.begin(), m.face_keys.end(), key) -
                                                      m.face_keys.begin());
          const auto n_f = static_cast<std::ptrdiff_t>(m.face_keys.size());
          std::int32_t nearest = -1;
          double nearest_sq = b.dist_sq;
          for (std::ptrdiff_t f = std::max<std::ptrdiff_t>(0, at - 4); f < std::min(n_f, at + 4); ++f) {
            const double d_sq = (q[s] - Vec3(m.V.row(m.F(f, 0)))).squaredNorm();
            if (d_sq < nearest_sq) {
              nearest_sq = d_sq;
              nearest = static_cast<std::int32_t>(f);
            }
          }
          if (nearest >= 0) {
            offer(b, q[s], load_triangle(m.V, m.F, m.kind, nearest), nearest,
                  m.geom.original_face[static_cast<std::size_t>(nearest)]);
            offered.add(nearest);
          }
        }
        // The walk pays off near the surface only: a query still farther than a jump (an outlier)
        // goes to the searches below with the seed's distance, which they shrink themselves
        // (the 33k outliers of the paper-scale scan, 1-10 mm off: 0.32 s with the walk, 0.25 s
        // without).
        if (b.dist_sq <= jump_sq) descend(b, q[s], m.geom, m.sign, offered);
        if (b.face < 0) {
          // Cannot happen (the face curve always offers a face): fail loudly, not wrongly.
          throw DependencyError("metrics::SurfaceIndex::closest: no candidate face for query row " + std::to_string(row[s]));
        }
        // B(q, D), widened for rounding like the certificate's slack, in cubes.
        const double reach = std::sqrt(b.dist_sq) * (1 + 1e-9) + 1e-9 * (q[s].norm() + m.mesh_radius_mm + grid.cell_mm);
        std::array<std::int64_t, 3> lo{}, hi{};
        const bool inside = grid.range(q[s], q[s], reach, lo, hi);
        const std::int64_t n_cubes = inside ? (hi[0] - lo[0] + 1) * (hi[1] - lo[1] + 1) * (hi[2] - lo[2] + 1) : 0;
        if (inside && n_cubes <= kNearCubes) {
          gathered.clear();
          for (std::int64_t z = lo[2]; z <= hi[2]; ++z) {
            for (std::int64_t y = lo[1]; y <= hi[1]; ++y) {
              for (std::int64_t x = lo[0]; x <= hi[0]; ++x) {
                const std::int64_t slot = grid.slot({x, y, z});
                if (slot < 0) continue;
                gathered.insert(gathered.end(), grid.ref.begin() + grid.offset[static_cast<std::size_t>(slot)],
                                grid.ref.begin() + grid.core_end[static_cast<std::size_t>(slot)]);
              }
            }
          }
          std::sort(gathered.begin(), gathered.end());
          gathered.erase(std::unique(gathered.begin(), gathered.end()), gathered.end());
          for (const std::int32_t f : gathered) {
            if (!offered.has(f)) {
              offer(b, q[s], load_triangle(m.V, m.F, m.kind, f), f, m.geom.original_face[static_cast<std::size_t>(f)]);
            }
          }
        } else {
          far_search(m.scene.get(), m.geom, q[s], m.mesh_radius_mm, b, kept, local.far_cell);
        }
        warm_face = b.face;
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
