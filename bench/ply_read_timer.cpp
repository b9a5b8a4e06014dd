// Command-line helper for bench/ply_vs_open3d.sh:
//   osteon_ply_read_timer generate FILE [N_POINTS]   writes the benchmark scan
//   osteon_ply_read_timer read FILE [REPEATS]        prints the best wall times, in seconds, of
//                                                    osteon::read_point_cloud(FILE),
//                                                    osteon::read_geometry(FILE) and of parsing
//                                                    the bytes already in memory, then the count
// A separate program (not the Google benchmark) so that the script times osteon and Open3D on
// one file it controls, with the same "best of N" rule for both.
#include "ply_bench_data.h"

#include "osteon/core/atomic_file.h"
#include "osteon/core/io.h"

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <exception>
#include <string>

int main(int argc, char** argv) {
  try {
    const std::string command = argc > 2 ? argv[1] : "";
    if (command == "generate") {
      const std::int64_t n = argc > 3 ? std::atoll(argv[3]) : osteon::bench::kScanPoints;
      osteon::bench::write_scan_ply(argv[2], n);
      return 0;
    }
    if (command == "read") {
      const std::string path = argv[2];
      const int repeats = argc > 3 ? std::max(1, std::atoi(argv[3])) : 5;
      // Best wall time of `read` over the repeats, in seconds.
      auto best_of = [&](auto&& read) {
        double best_s = 1e300;
        for (int r = 0; r < repeats; ++r) {
          const auto start = std::chrono::steady_clock::now();
          read();
          const std::chrono::duration<double> elapsed = std::chrono::steady_clock::now() - start;
          best_s = std::min(best_s, elapsed.count());
        }
        return best_s;
      };
      std::int64_t n_points = 0;
      const double cloud_s = best_of([&] {
        const osteon::PointCloud cloud = osteon::read_point_cloud(path);
        if (!cloud.has_normals()) throw std::runtime_error("normals missing");
        n_points = cloud.n_points();
      });
      const double geometry_s = best_of([&] {
        const osteon::GeometryData data = osteon::read_geometry(path);
        if (data.mesh.n_vertices() != n_points) throw std::runtime_error("point count differs");
      });
      const std::string bytes = osteon::read_file(path);
      const double parse_s = best_of([&] {
        const osteon::GeometryData data = osteon::read_geometry_from_memory(bytes, path);
        if (data.mesh.n_vertices() != n_points) throw std::runtime_error("point count differs");
      });
      // One line, for the script: read_point_cloud, read_geometry, parse from memory, points.
      std::printf("%.6f %.6f %.6f %lld\n", cloud_s, geometry_s, parse_s, static_cast<long long>(n_points));
      return 0;
    }
    std::fprintf(stderr, "usage: %s generate FILE [N_POINTS] | read FILE [REPEATS]\n", argv[0]);
    return 2;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "error: %s\n", e.what());
    return 1;
  }
}
