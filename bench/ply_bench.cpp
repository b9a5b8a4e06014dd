// PLY read and write throughput on a tibia-sized scan (6.7M points with normals).
//
//   BM_Ply_ReadBinary          osteon::read_point_cloud on the 160 MB float file scanners write
//   BM_Ply_ReadBinaryGeometry  osteon::read_geometry on the same file (no conversion to PointCloud)
//   BM_Ply_WriteBinary         osteon::write_point_cloud of the same cloud (doubles: 321 MB)
//   BM_Ply_WriteBinaryMesh     osteon::write_mesh of the same points as a TriMesh without faces
// The *Geometry / *Mesh variants isolate the PLY code from the PointCloud <-> TriMesh copies
// that read_point_cloud and write_point_cloud make (io.cpp, mesh.cpp).
// The input is generated once per process into a temporary folder (bench/ply_bench_data.h)
// and removed at exit. Compare with Open3D through bench/ply_vs_open3d.sh.
#include "ply_bench_data.h"

#include "osteon/core/io.h"

#include <benchmark/benchmark.h>

#include <algorithm>
#include <filesystem>
#include <string>
#include <unistd.h>
#include <vector>

namespace osteon::bench {
namespace {

// One temporary folder holding the generated scan for the whole run.
class ScanFile {
 public:
  static const ScanFile& get() {
    static const ScanFile instance;
    return instance;
  }
  const std::string& path() const { return path_; }
  std::filesystem::path folder() const { return folder_; }
  ~ScanFile() {
    std::error_code ec;
    std::filesystem::remove_all(folder_, ec);
  }

 private:
  ScanFile()
      : folder_(std::filesystem::temp_directory_path() / ("osteon_ply_bench_" + std::to_string(::getpid()))) {
    std::filesystem::create_directories(folder_);
    path_ = (folder_ / "scan_6.7M.ply").string();
    write_scan_ply(path_, kScanPoints);
  }
  std::filesystem::path folder_;
  std::string path_;
};

double min_of(const std::vector<double>& v) { return *std::min_element(v.begin(), v.end()); }

void BM_Ply_ReadBinary(benchmark::State& state) {
  const std::string& path = ScanFile::get().path();
  const auto bytes = static_cast<std::int64_t>(std::filesystem::file_size(path));
  for (auto _ : state) {
    PointCloud cloud = read_point_cloud(path);
    benchmark::DoNotOptimize(cloud.P.data());
  }
  state.SetItemsProcessed(state.iterations() * kScanPoints);
  state.SetBytesProcessed(state.iterations() * bytes);
}
BENCHMARK(BM_Ply_ReadBinary)->Unit(benchmark::kMillisecond)->ComputeStatistics("min", min_of);

void BM_Ply_ReadBinaryGeometry(benchmark::State& state) {
  const std::string& path = ScanFile::get().path();
  for (auto _ : state) {
    GeometryData data = read_geometry(path);
    benchmark::DoNotOptimize(data.mesh.V.data());
  }
  state.SetItemsProcessed(state.iterations() * kScanPoints);
  state.SetBytesProcessed(state.iterations() * static_cast<std::int64_t>(std::filesystem::file_size(path)));
}
BENCHMARK(BM_Ply_ReadBinaryGeometry)->Unit(benchmark::kMillisecond)->ComputeStatistics("min", min_of);

void BM_Ply_WriteBinary(benchmark::State& state) {
  const PointCloud cloud = read_point_cloud(ScanFile::get().path());
  const std::string out = (ScanFile::get().folder() / "written.ply").string();
  for (auto _ : state) {
    write_point_cloud(out, cloud);
  }
  state.SetItemsProcessed(state.iterations() * kScanPoints);
  state.SetBytesProcessed(state.iterations() * static_cast<std::int64_t>(std::filesystem::file_size(out)));
}
BENCHMARK(BM_Ply_WriteBinary)->Unit(benchmark::kMillisecond)->ComputeStatistics("min", min_of);

void BM_Ply_WriteBinaryMesh(benchmark::State& state) {
  const TriMesh mesh = read_geometry(ScanFile::get().path()).mesh;
  const std::string out = (ScanFile::get().folder() / "written_mesh.ply").string();
  for (auto _ : state) {
    write_mesh(out, mesh);
  }
  state.SetItemsProcessed(state.iterations() * kScanPoints);
  state.SetBytesProcessed(state.iterations() * static_cast<std::int64_t>(std::filesystem::file_size(out)));
}
BENCHMARK(BM_Ply_WriteBinaryMesh)->Unit(benchmark::kMillisecond)->ComputeStatistics("min", min_of);

}  // namespace
}  // namespace osteon::bench

BENCHMARK_MAIN();
