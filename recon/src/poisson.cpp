// Screened Poisson (Kazhdan's code, shipped in Open3D). Open3D itself is only in the module
// osteon_recon_open3d (detail/open3d_poisson.cpp), loaded on the first call through
// osteon/core/lazy_module.h: its 105 shared libraries cost every other process 0.1 s at start-up.
#include "osteon/recon/poisson.h"

#include <Eigen/Geometry>
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <exception>
#include <future>
#include <memory>
#include <mutex>
#include <numeric>
#include <string>
#include <thread>
#include <vector>

#include <malloc.h>
#include <pthread.h>
#include <sys/mman.h>
#include <unistd.h>

#include "detail/kd_tree.h"
#include "detail/open3d_module.h"
#include "osteon/core/error.h"
#include "osteon/core/lazy_module.h"
#include "osteon/core/memory.h"
#include "osteon/core/topology.h"
#include "osteon/core/validate.h"

namespace osteon::recon {
namespace {

using Clock = std::chrono::steady_clock;
constexpr const char* kWhere = "recon::reconstruct_poisson: ";
constexpr std::int64_t kMinPoints = 10;
// The median spacing is taken over every k-th point, at most this many (deterministic).
constexpr std::int64_t kSpacingSample = 200000;
// Retries with a doubled cube when the surface leaves it.
constexpr int kMaxEnlargements = 2;
// The engine's peak memory per input point at depth 10 on bone scans, with margin (measured 340
// bytes: 390 MB for 1.15M points); only sizes the heap's growth ahead (address space).
constexpr std::size_t kEngineBytesPerPoint = 512;

std::string number(double value) {
  char text[32];
  std::snprintf(text, sizeof text, "%g", value);
  return text;
}

// Kazhdan's code keeps its thread pool and Open3D its log level in globals: one engine call at
// a time, with the log level restored (libraries never print; Open3D warns on stdout: the
// module sets and restores the level).
std::mutex& engine_mutex() {
  static std::mutex m;
  return m;
}

#ifndef OSTEON_RECON_OPEN3D_MODULE
#define OSTEON_RECON_OPEN3D_MODULE ""
#endif

// The Open3D module, loaded on the first reconstruction (DependencyError when it cannot be).
const detail::Open3dModuleApi& open3d_module() {
  static const LazyModule module("osteon_recon_open3d.so", OSTEON_RECON_OPEN3D_MODULE, "osteon_recon_open3d_api",
                                 "Poisson reconstruction (Open3D)");
  return module.table<detail::Open3dModuleApi>(detail::kOpen3dModuleAbi);
}

// glibc's malloc maps every block above its mmap threshold (128 KiB at first) afresh, unmaps it
// when freed and trims the heap top, and Kazhdan's code allocates and frees hundreds of MB of
// octree arrays: 145k page faults in a 1.15M-point solve. During the call the main heap serves
// blocks up to glibc's 32 MiB ceiling, keeps what is freed, is grown ahead by the engine's
// expected peak and advised for transparent huge pages (THP "madvise" mode, Debian's default):
// 47k faults and about 9% less CPU time (docs/recon.md "Where the engine's time went").
// Addresses do not change the engine's output: ASLR moves them every run, and the single-threaded
// output is bit-identical from run to run. Afterwards M_TOP_PAD and M_TRIM_THRESHOLD are glibc's
// defaults again and the heap is trimmed; the mmap threshold stays at 32 MiB, where glibc's own
// dynamic threshold ends up after the first large free anyway.
class EngineHeap {
 public:
  explicit EngineHeap(std::size_t expected_bytes) {
    // mallopt takes an int: the pad is at most 1 GiB (the heap grows again, unadvised, beyond).
    const int pad = static_cast<int>(std::clamp<std::size_t>(expected_bytes, std::size_t{256} << 20, std::size_t{1} << 30));
    mallopt(M_MMAP_THRESHOLD, kMaxMmapThreshold);
    mallopt(M_TRIM_THRESHOLD, pad);
    mallopt(M_TOP_PAD, pad);
    // Blocks just below the threshold until the heap grows (by the pad); untouched, they cost
    // no memory. A call from a thread with its own arena (not the brk heap) only gets the
    // thresholds.
    char* const brk_before = static_cast<char*>(sbrk(0));
    std::vector<char*> probes;
    for (int i = 0; i < 64; ++i) {
      char* const p = static_cast<char*>(std::malloc(kMaxMmapThreshold - (1 << 20)));
      if (!p) break;
      probes.push_back(p);
      if (p >= static_cast<char*>(sbrk(0)) || static_cast<char*>(sbrk(0)) != brk_before) break;
    }
    char* const brk_after = static_cast<char*>(sbrk(0));
    char* low = brk_after;
    for (char* p : probes) {
      if (p < brk_after) low = std::min(low, p);
      std::free(p);
    }
    constexpr std::uintptr_t kHuge = std::uintptr_t{2} << 20;
    char* const start = reinterpret_cast<char*>((reinterpret_cast<std::uintptr_t>(low) + kHuge - 1) & ~(kHuge - 1));
    if (brk_after != brk_before && start < brk_after)
      madvise(start, static_cast<std::size_t>(brk_after - start), MADV_HUGEPAGE);
  }
  ~EngineHeap() {
    constexpr int kDefault = 128 * 1024;  // mallopt(3): the defaults of M_TOP_PAD, M_TRIM_THRESHOLD
    mallopt(M_TOP_PAD, kDefault);
    mallopt(M_TRIM_THRESHOLD, kDefault);
    malloc_trim(0);
  }
  EngineHeap(const EngineHeap&) = delete;
  EngineHeap& operator=(const EngineHeap&) = delete;

 private:
  static constexpr int kMaxMmapThreshold = 32 << 20;  // glibc's ceiling on 64-bit
};

// Kazhdan's iso-surface extractor starts std::async threads as it sweeps the slices: 18 423
// threads for the tibia's 1.15M points at depth 10, even with n_threads = 1. glibc caches the
// stacks of exited threads up to 40 MiB in all, four of the default 8 MiB, so most of them got a
// fresh stack (mmap, munmap, page faults) and its static TLS block initialised anew: 95 KB in
// osteon (CGAL's Mesh_3, glog and metis), 1.6 KB in Open3D's Python process. This, not the call,
// made the engine slower in osteon than in Python: 388k page faults against 160k, 6.5 s of sys
// time against 3. With 1 MiB stacks the cache keeps them: 145k faults, 2.3 s sys, the solve a
// third faster. The threads do slice bookkeeping (and OpenMP's workers, created under this
// default in the non-deterministic mode, loop over nodes), far from 1 MiB of stack. The process
// default is restored afterwards; threads created elsewhere meanwhile get 1 MiB too (TBB's
// workers set their own size).
class EngineThreadStacks {
 public:
  EngineThreadStacks() {
    pthread_attr_t attr;
    if (pthread_getattr_default_np(&attr) != 0) return;
    std::size_t size = 0;
    if (pthread_attr_getstacksize(&attr, &size) == 0) {
      saved_ = size;
      if (size > kStackBytes && pthread_attr_setstacksize(&attr, kStackBytes) == 0)
        changed_ = pthread_setattr_default_np(&attr) == 0;
    }
    pthread_attr_destroy(&attr);
  }
  ~EngineThreadStacks() {
    if (!changed_) return;
    pthread_attr_t attr;
    if (pthread_getattr_default_np(&attr) != 0) return;
    if (pthread_attr_setstacksize(&attr, saved_) == 0) pthread_setattr_default_np(&attr);
    pthread_attr_destroy(&attr);
  }
  EngineThreadStacks(const EngineThreadStacks&) = delete;
  EngineThreadStacks& operator=(const EngineThreadStacks&) = delete;

 private:
  static constexpr std::size_t kStackBytes = std::size_t{1} << 20;
  std::size_t saved_ = 0;
  bool changed_ = false;
};

// Reserves room for n elements and prepares its pages (huge, pre-faulted: osteon/core/memory.h)
// before it is written: the engine's copy of a 3.95M-point cloud (190 MB) took 0.65 s to fill on
// 4 KiB pages, nearly all of it in page faults.
template <class T, class Allocator>
void reserve_prepared(std::vector<T, Allocator>& v, std::size_t n) {
  v.reserve(n);
  prepare_for_writing(v.data(), n * sizeof(T));
}

int resolve_threads(int threads) {
  if (threads > 0) return threads;
  return std::max(1, static_cast<int>(std::thread::hardware_concurrency()));
}

// Twice the signed volume contribution summed over faces, about `origin` (cancellation-safe
// for a bone far from the coordinate origin): > 0 for outward-facing faces.
double signed_volume_mm3(const TriMesh& m, const Eigen::Vector3d& origin) {
  double v = 0;
  for (Eigen::Index f = 0; f < m.F.rows(); ++f) {
    const Eigen::Vector3d a = m.V.row(m.F(f, 0)).transpose() - origin;
    const Eigen::Vector3d b = m.V.row(m.F(f, 1)).transpose() - origin;
    const Eigen::Vector3d c = m.V.row(m.F(f, 2)).transpose() - origin;
    v += a.dot(b.cross(c));
  }
  return v / 6.0;
}

double face_area_mm2(const TriMesh& m, Eigen::Index f) {
  const Eigen::Vector3d a = m.V.row(m.F(f, 0)).transpose();
  const Eigen::Vector3d b = m.V.row(m.F(f, 1)).transpose();
  const Eigen::Vector3d c = m.V.row(m.F(f, 2)).transpose();
  return 0.5 * (b - a).cross(c - a).norm();
}

// Drops faces with a repeated vertex index and vertices no face uses (order kept otherwise).
std::size_t drop_degenerate(TriMesh& m) {
  std::vector<Eigen::Index> keep;
  keep.reserve(static_cast<std::size_t>(m.F.rows()));
  for (Eigen::Index f = 0; f < m.F.rows(); ++f) {
    const auto& t = m.F.row(f);
    if (t(0) != t(1) && t(1) != t(2) && t(0) != t(2)) keep.push_back(f);
  }
  const std::size_t removed = static_cast<std::size_t>(m.F.rows()) - keep.size();
  std::vector<std::int32_t> new_index(static_cast<std::size_t>(m.V.rows()), -1);
  for (Eigen::Index f : keep)
    for (int k = 0; k < 3; ++k) new_index[static_cast<std::size_t>(m.F(f, k))] = 0;
  std::int32_t next = 0;
  for (auto& i : new_index)
    if (i == 0) i = next++;
  if (removed == 0 && next == m.V.rows()) return 0;
  Points3 V(next, 3);
  for (std::size_t v = 0; v < new_index.size(); ++v)
    if (new_index[v] >= 0) V.row(new_index[v]) = m.V.row(static_cast<Eigen::Index>(v));
  Triangles F(static_cast<Eigen::Index>(keep.size()), 3);
  for (std::size_t k = 0; k < keep.size(); ++k)
    for (int c = 0; c < 3; ++c) F(static_cast<Eigen::Index>(k), c) = new_index[static_cast<std::size_t>(m.F(keep[k], c))];
  m.V = std::move(V);
  m.F = std::move(F);
  return removed;
}

// What the support labelling needs from the cloud alone: its k-d tree and median spacing.
struct CloudSupport {
  std::unique_ptr<detail::RadiusIndex> index;
  double median_spacing_mm = 0;
};

// threads == 1: serial, no TBB (it then runs beside the engine's single thread). The result is
// the same for any count: every spacing is computed on its own, the median by nth_element.
CloudSupport cloud_support(const Points3& P, int threads) {
  const std::int64_t n = P.rows();
  std::vector<std::int64_t> rows(static_cast<std::size_t>(n));
  std::iota(rows.begin(), rows.end(), std::int64_t{0});
  CloudSupport s;
  s.index = std::make_unique<detail::RadiusIndex>(P, std::move(rows));
  // Median spacing: distance of every stride-th point to its nearest other point (k = 2: the
  // point itself comes first at distance 0; only distances are used, ties cannot change it).
  const std::int64_t stride = std::max<std::int64_t>(1, (n + kSpacingSample - 1) / kSpacingSample);
  const std::int64_t n_spacing = (n + stride - 1) / stride;
  std::vector<double> spacing(static_cast<std::size_t>(n_spacing));
  const auto spacing_of = [&](std::int64_t begin, std::int64_t end) {
    std::vector<std::uint32_t> positions;
    std::vector<double> distances_sq;
    for (std::int64_t k = begin; k != end; ++k) {
      s.index->nearest_k(P.row(k * stride).transpose(), 2, positions, distances_sq);
      spacing[static_cast<std::size_t>(k)] = distances_sq.size() == 2 ? std::sqrt(distances_sq[1]) : 0.0;
    }
  };
  if (threads <= 1) {
    spacing_of(0, n_spacing);
  } else {
    tbb::task_arena arena(threads);
    arena.execute([&] {
      tbb::parallel_for(tbb::blocked_range<std::int64_t>(0, n_spacing, 1024),
                        [&](const tbb::blocked_range<std::int64_t>& range) { spacing_of(range.begin(), range.end()); });
    });
  }
  const auto mid = spacing.begin() + static_cast<std::ptrdiff_t>(spacing.size() / 2);
  std::nth_element(spacing.begin(), mid, spacing.end());
  s.median_spacing_mm = *mid;
  return s;
}

}  // namespace

void check_options(const PoissonOptions& o) {
  if (o.depth < 2 || o.depth > 16)
    throw InvalidInput("PoissonOptions::depth must be an integer in [2, 16], got " + std::to_string(o.depth));
  if (!(std::isfinite(o.scale) && o.scale >= 1.0))
    throw InvalidInput("PoissonOptions::scale must be a finite number >= 1, got " + number(o.scale));
  if (o.threads < 0)
    throw InvalidInput("PoissonOptions::threads must be an integer >= 0 (0 = all cores), got " +
                       std::to_string(o.threads));
  if (!(std::isfinite(o.unsupported_distance_mm) && o.unsupported_distance_mm >= 0))
    throw InvalidInput("PoissonOptions::unsupported_distance_mm must be a finite number >= 0 (0 = automatic), got " +
                       number(o.unsupported_distance_mm));
}

PoissonResult reconstruct_poisson(const PointCloud& cloud, const PoissonOptions& o) {
  const Clock::time_point start = Clock::now();
  check_options(o);
  validate(cloud, std::string(kWhere) + "cloud");
  const std::int64_t n = cloud.n_points();
  if (n == 0) throw InvalidInput(std::string(kWhere) + "the cloud is empty (0 points)");
  if (!cloud.has_normals()) {
    throw InvalidInput(std::string(kWhere) + "the cloud has no normals (" + std::to_string(n) +
                       " points); Poisson reconstruction needs outward normals (estimate and orient them first)");
  }
  if (!cloud.N.allFinite()) throw InvalidInput(std::string(kWhere) + "the cloud has non-finite normals");
  if (n < kMinPoints) {
    throw InvalidInput(std::string(kWhere) + "the cloud has " + std::to_string(n) + " points; at least " +
                       std::to_string(kMinPoints) + " are needed for a surface");
  }
  if (n > static_cast<std::int64_t>(INT32_MAX))
    throw InvalidInput(std::string(kWhere) + "more than 2^31 - 1 points");
  std::int64_t n_oriented = 0;
  for (std::int64_t i = 0; i < n; ++i) n_oriented += cloud.N.row(i).squaredNorm() > 0;
  if (n_oriented < kMinPoints) {
    throw InvalidInput(std::string(kWhere) + "only " + std::to_string(n_oriented) +
                       " points have a non-zero normal; at least " + std::to_string(kMinPoints) + " are needed");
  }
  const BoundingBox box = bounding_box(cloud.P);
  const double extent_mm = box.extent_mm().maxCoeff();
  if (!(extent_mm > 0)) throw InvalidInput(std::string(kWhere) + "every point of the cloud is at one position");

  PoissonResult r;
  r.n_input_points = static_cast<std::size_t>(n);
  r.cell_width_mm = o.scale * extent_mm / std::ldexp(1.0, o.depth);
  const int threads = resolve_threads(o.threads);
  r.engine_threads = o.deterministic ? 1 : threads;

  // Kazhdan's code reads the points in float before mapping them to the unit cube: recentring on
  // the box centre first keeps float's 24 bits for the shape, not for the offset from the origin.
  const Eigen::Vector3d centre = 0.5 * (box.min_mm + box.max_mm);
  // Loaded before the cloud is copied: a missing module fails at once.
  const detail::Open3dModuleApi& engine = open3d_module();
  std::vector<Eigen::Vector3d> engine_points, engine_normals;  // Open3D's PointCloud members
  reserve_prepared(engine_points, static_cast<std::size_t>(n));
  reserve_prepared(engine_normals, static_cast<std::size_t>(n));
  for (std::int64_t i = 0; i < n; ++i) {
    engine_points.emplace_back(cloud.P.row(i).transpose() - centre);
    engine_normals.emplace_back(cloud.N.row(i).transpose());
  }

  // In the deterministic mode the engine runs on one thread, so the cloud's half of the support
  // labelling (k-d tree, median spacing) is built meanwhile on a second one when `threads` allows.
  std::future<CloudSupport> support_ahead;
  if (r.engine_threads == 1 && threads > 1)
    support_ahead = std::async(std::launch::async, [&cloud] { return cloud_support(cloud.P, 1); });

  // Kazhdan's cube spans scale * the samples' bounding box: where the surface must close over an
  // unsampled region reaching beyond the box (a missing cap), the cube cuts it open. Then the
  // cube is doubled and the depth raised by one, which keeps the finest cell width (the octree
  // adapts to the samples, so the cost hardly grows), at most kMaxEnlargements times.
  TriMesh& mesh = r.mesh;
  int depth = o.depth;
  double scale = o.scale;
  MeshTopology topology;
  for (int attempt = 0;; ++attempt) {
    mesh = TriMesh();
    const Clock::time_point solve_start = Clock::now();
    detail::PoissonEngineCall call;
    call.points = &engine_points;
    call.normals = &engine_normals;
    call.depth = static_cast<std::size_t>(depth);
    call.scale = static_cast<float>(scale);
    call.linear_fit = o.linear_fit;
    call.threads = r.engine_threads;
    std::string engine_error;
    detail::PoissonEngineStatus status = detail::PoissonEngineStatus::Ok;
    {
      const std::lock_guard<std::mutex> lock(engine_mutex());
      const EngineThreadStacks stacks;
      const EngineHeap heap(kEngineBytesPerPoint * static_cast<std::size_t>(n));
      status = engine.poisson(&call, &engine_error);
    }
    if (status == detail::PoissonEngineStatus::OutOfMemory) throw std::bad_alloc();
    if (status != detail::PoissonEngineStatus::Ok) {
      throw DependencyError(std::string(kWhere) + "Open3D's Poisson reconstruction failed: " + engine_error);
    }
    r.solve_seconds += std::chrono::duration<double>(Clock::now() - solve_start).count();
    if (call.triangles.empty()) {
      throw DependencyError(std::string(kWhere) + "Open3D's Poisson reconstruction returned no surface (" +
                            std::to_string(n) + " points, depth " + std::to_string(depth) + ")");
    }
    mesh.V.resize(static_cast<Eigen::Index>(call.vertices.size()), 3);
    for (std::size_t v = 0; v < call.vertices.size(); ++v)
      mesh.V.row(static_cast<Eigen::Index>(v)) = (call.vertices[v] + centre).transpose();
    mesh.F.resize(static_cast<Eigen::Index>(call.triangles.size()), 3);
    for (std::size_t f = 0; f < call.triangles.size(); ++f)
      mesh.F.row(static_cast<Eigen::Index>(f)) = call.triangles[f].cast<std::int32_t>().transpose();
    std::vector<Eigen::Vector3d>().swap(call.vertices);
    std::vector<Eigen::Vector3i>().swap(call.triangles);
    r.n_removed_faces = drop_degenerate(mesh);
    if (mesh.F.rows() == 0) {
      throw DependencyError(std::string(kWhere) + "Open3D's Poisson reconstruction returned only degenerate faces");
    }
    topology = mesh_topology(mesh);
    const bool cut_by_cube = topology.n_boundary_edges > 0 && topology.n_non_manifold_edges == 0;
    if (!cut_by_cube || attempt == kMaxEnlargements || depth == 16) break;
    r.diagnostics.push_back({"recon.poisson.cube_enlarged",
                             "the surface left the reconstruction cube at scale " + number(scale) + ", depth " +
                                 std::to_string(depth) + " (" + std::to_string(topology.n_boundary_edges) +
                                 " boundary edges): redone at scale " + number(2 * scale) + ", depth " +
                                 std::to_string(depth + 1) + ", same finest cell"});
    scale *= 2;
    depth += 1;
  }
  std::vector<Eigen::Vector3d>().swap(engine_points);
  std::vector<Eigen::Vector3d>().swap(engine_normals);
  r.depth_used = depth;
  r.scale_used = scale;

  // The contract: closed, manifold, oriented, outward (Kazhdan's extractor gives the first three
  // inside the cube). Anything else is refused, never returned as an open surface.
  r.n_components = static_cast<std::size_t>(topology.n_components);
  if (!topology.is_closed || !topology.is_manifold || !topology.is_oriented) {
    std::string what;
    if (topology.n_boundary_edges > 0)
      what += std::to_string(topology.n_boundary_edges) + " boundary edges in " +
              std::to_string(topology.n_boundary_loops) + " loops";
    if (topology.n_non_manifold_edges > 0)
      what += (what.empty() ? "" : ", ") + std::to_string(topology.n_non_manifold_edges) + " non-manifold edges";
    if (topology.n_non_manifold_vertices > 0)
      what += (what.empty() ? "" : ", ") + std::to_string(topology.n_non_manifold_vertices) + " non-manifold vertices";
    if (topology.n_inconsistent_edges > 0)
      what += (what.empty() ? "" : ", ") + std::to_string(topology.n_inconsistent_edges) + " inconsistently oriented edges";
    throw DependencyError(std::string(kWhere) + "the Poisson surface is not closed and manifold (" + what +
                          ") at scale " + number(scale) + ", depth " + std::to_string(depth) +
                          "; boundary edges mean it leaves the reconstruction cube: give a cloud that covers more "
                          "of the bone, or a larger scale");
  }
  // Orientation: every component outward. Kazhdan's indicator is 1 inside; a whole surface
  // facing inward would have negative volume (one component per sign check is enough for a
  // single bone; several components are reported as a diagnostic).
  if (signed_volume_mm3(mesh, centre) < 0) {
    mesh.F.col(1).swap(mesh.F.col(2));
    r.diagnostics.push_back({"recon.poisson.flipped", "the engine's faces faced inward and were flipped"});
  }
  if (topology.n_components > 1) {
    r.diagnostics.push_back({"recon.poisson.components",
                             "the surface has " + std::to_string(topology.n_components) +
                                 " connected components (outliers or separate pieces grow their own surfaces)"});
  }

  // Support labelling: distance from each vertex to its nearest input point.
  const Clock::time_point label_start = Clock::now();
  const CloudSupport cs = support_ahead.valid() ? support_ahead.get() : cloud_support(cloud.P, threads);
  const detail::RadiusIndex& index = *cs.index;
  const Eigen::Index nv = mesh.V.rows();
  Eigen::VectorXd support(nv);
  tbb::task_arena arena(threads);
  arena.execute([&] {
    tbb::parallel_for(tbb::blocked_range<Eigen::Index>(0, nv, 1024), [&](const tbb::blocked_range<Eigen::Index>& range) {
      for (Eigen::Index v = range.begin(); v != range.end(); ++v) {
        std::uint32_t position = 0;
        double distance_sq = 0;
        index.nearest(mesh.V.row(v).transpose(), position, distance_sq);
        support[v] = std::sqrt(distance_sq);
      }
    });
  });
  r.median_spacing_mm = cs.median_spacing_mm;
  r.unsupported_distance_mm = o.unsupported_distance_mm > 0
                                  ? o.unsupported_distance_mm
                                  : std::max(4.0 * r.median_spacing_mm, 1.5 * r.cell_width_mm);

  Eigen::VectorXd unsupported(nv);
  for (Eigen::Index v = 0; v < nv; ++v) {
    unsupported[v] = support[v] > r.unsupported_distance_mm ? 1.0 : 0.0;
    r.unsupported_vertices += support[v] > r.unsupported_distance_mm;
  }
  double unsupported_area = 0;
  for (Eigen::Index f = 0; f < mesh.F.rows(); ++f) {
    const double a = face_area_mm2(mesh, f);
    r.area_mm2 += a;
    if (unsupported[mesh.F(f, 0)] > 0 && unsupported[mesh.F(f, 1)] > 0 && unsupported[mesh.F(f, 2)] > 0)
      unsupported_area += a;
  }
  r.unsupported_area_share = r.area_mm2 > 0 ? unsupported_area / r.area_mm2 : 0.0;
  mesh.scalars.push_back({"support_distance_mm", std::move(support)});
  mesh.scalars.push_back({"unsupported", std::move(unsupported)});
  r.label_seconds = std::chrono::duration<double>(Clock::now() - label_start).count();
  if (!o.deterministic && threads > 1) {
    r.diagnostics.push_back({"recon.poisson.nondeterministic",
                             "the Poisson solver ran on " + std::to_string(threads) +
                                 " threads: vertex positions can differ by float rounding, and the vertex and "
                                 "face order, from run to run"});
  }
  r.seconds = std::chrono::duration<double>(Clock::now() - start).count();
  return r;
}

}  // namespace osteon::recon
