// Point-to-surface distance: index build and query throughput over icosphere levels and query
// counts (STYLE.md B10). The paper-scale comparison with Open3D is distance_vs_open3d.sh.
#include "osteon/core/rng.h"
#include "osteon/metrics/distance.h"
#include "osteon/metrics/surface_index.h"
#include "osteon/sim/analytic_shapes.h"

#include <benchmark/benchmark.h>

namespace {

// Scan-like queries: on the sphere of radius 10 mm plus 35 micron radial noise.
osteon::Points3 scan_like(std::int64_t n) {
  osteon::Points3 P(n, 3);
  for (std::int64_t i = 0; i < n; ++i) {
    osteon::Rng rng = osteon::rng_for(42, static_cast<std::uint64_t>(i));
    const Eigen::Vector3d dir = Eigen::Vector3d(rng.normal(), rng.normal(), rng.normal()).normalized();
    P.row(i) = (10.0 + 0.035 * rng.normal()) * dir;
  }
  return P;
}

void BM_SurfaceIndex_Build(benchmark::State& state) {
  const osteon::TriMesh mesh = osteon::sim::make_icosphere(10, static_cast<int>(state.range(0)));
  for (auto _ : state) {
    osteon::metrics::SurfaceIndex index(mesh);
    benchmark::DoNotOptimize(index.n_faces());
  }
  state.SetItemsProcessed(state.iterations() * mesh.n_faces());
  state.counters["faces"] = static_cast<double>(mesh.n_faces());
}
BENCHMARK(BM_SurfaceIndex_Build)->DenseRange(4, 8, 2)->Unit(benchmark::kMillisecond);

// Query throughput against a fixed level-7 icosphere (328k triangles), by query count.
void BM_SurfaceIndex_Closest(benchmark::State& state) {
  static const osteon::metrics::SurfaceIndex index(osteon::sim::make_icosphere(10, 7));
  const osteon::Points3 P = scan_like(state.range(0));
  osteon::metrics::ClosestQueryOptions options;
  options.signed_distance = true;
  for (auto _ : state) {
    const osteon::metrics::ClosestPoints r = index.closest(P, options);
    benchmark::DoNotOptimize(r.distance_mm.data());
  }
  state.SetItemsProcessed(state.iterations() * state.range(0));
}
BENCHMARK(BM_SurfaceIndex_Closest)->RangeMultiplier(10)->Range(10000, 1000000)->Unit(benchmark::kMillisecond);

// The same queries against finer and finer meshes (BVH depth and cache pressure).
void BM_SurfaceIndex_ClosestByLevel(benchmark::State& state) {
  const osteon::metrics::SurfaceIndex index(osteon::sim::make_icosphere(10, static_cast<int>(state.range(0))));
  const osteon::Points3 P = scan_like(200000);
  for (auto _ : state) {
    const osteon::metrics::ClosestPoints r = index.closest(P);
    benchmark::DoNotOptimize(r.distance_mm.data());
  }
  state.SetItemsProcessed(state.iterations() * P.rows());
  state.counters["faces"] = static_cast<double>(index.n_faces());
}
BENCHMARK(BM_SurfaceIndex_ClosestByLevel)->DenseRange(4, 8, 2)->Unit(benchmark::kMillisecond);

// Everything point_to_surface does after loading: index, signs, queries, statistics.
void BM_PointToSurface_EndToEnd(benchmark::State& state) {
  const osteon::TriMesh mesh = osteon::sim::make_icosphere(10, 7);
  const osteon::Points3 P = scan_like(state.range(0));
  for (auto _ : state) {
    const osteon::metrics::PointToSurfaceResult r = osteon::metrics::point_to_surface(P, mesh);
    benchmark::DoNotOptimize(r.statistics.summary.mean);
  }
  state.SetItemsProcessed(state.iterations() * state.range(0));
}
BENCHMARK(BM_PointToSurface_EndToEnd)->Arg(1000000)->Unit(benchmark::kMillisecond);

}  // namespace

BENCHMARK_MAIN();
