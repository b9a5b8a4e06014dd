// Generates the paper-scale point-to-surface case for distance_vs_open3d.sh (not a Google
// benchmark, not a test):
//
//   osteon_distance_bench_data mesh BONE.ply LEVELS OUT_MESH.ply
//       Loop-subdivides a real bone LEVELS times (OpenMesh's LoopT, a smooth limit surface with
//       4^LEVELS times the triangles: tibia_L_VHF.ply, 59456 triangles, level 3 -> 3.8M) and
//       writes it as binary PLY (double coordinates).
//   osteon_distance_bench_data scan MESH.ply N_POINTS SEED OUT_SCAN.ply
//       A synthetic scan of MESH: N points area-uniform on the triangles (rng_for(seed, i), so
//       the same seed gives the same file for any N prefix and thread count), each moved along
//       its face normal by Gaussian noise of sigma 0.035 mm (the paper's scanner precision);
//       0.5% of them (every point whose own stream says so) are outliers pushed a further
//       1-10 mm out or in. Written as a scanner writes it: binary little-endian PLY, float32
//       x, y, z, nx, ny, nz, in stripe order (see make_scan); with OSTEON_SCAN_SHUFFLED set in
//       the environment, in generation (random) order instead.
//
// Deterministic: same arguments, same bytes.
#include "osteon/core/error.h"
#include "osteon/core/io.h"
#include "osteon/core/rng.h"

#include <OpenMesh/Core/Mesh/TriMesh_ArrayKernelT.hh>
#include <OpenMesh/Tools/Subdivider/Uniform/LoopT.hh>

#include <Eigen/Geometry>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <numeric>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <iostream>
#include <string>
#include <vector>

namespace {

using OmMesh = OpenMesh::TriMesh_ArrayKernelT<OpenMesh::DefaultTraitsDouble>;

// The scan file is written as raw little-endian float32, the layout its header declares.
static_assert(__BYTE_ORDER__ == __ORDER_LITTLE_ENDIAN__, "the scan writer assumes a little-endian host");

constexpr double kNoiseSigmaMm = 0.035;
constexpr double kOutlierFraction = 0.005;

int make_mesh(const std::string& in, int levels, const std::string& out) {
  const osteon::TriMesh bone = osteon::read_mesh(in);
  OmMesh om;
  std::vector<OmMesh::VertexHandle> handles;
  handles.reserve(static_cast<std::size_t>(bone.n_vertices()));
  for (Eigen::Index v = 0; v < bone.n_vertices(); ++v) {
    handles.push_back(om.add_vertex(OmMesh::Point(bone.V(v, 0), bone.V(v, 1), bone.V(v, 2))));
  }
  for (Eigen::Index f = 0; f < bone.n_faces(); ++f) {
    om.add_face(handles[static_cast<std::size_t>(bone.F(f, 0))], handles[static_cast<std::size_t>(bone.F(f, 1))],
                handles[static_cast<std::size_t>(bone.F(f, 2))]);
  }
  OpenMesh::Subdivider::Uniform::LoopT<OmMesh, double> loop;
  loop.attach(om);
  loop(static_cast<std::size_t>(levels));
  loop.detach();
  osteon::TriMesh mesh;
  mesh.V.resize(static_cast<Eigen::Index>(om.n_vertices()), 3);
  for (const auto v : om.vertices()) {
    const auto p = om.point(v);
    mesh.V.row(v.idx()) << p[0], p[1], p[2];
  }
  mesh.F.resize(static_cast<Eigen::Index>(om.n_faces()), 3);
  for (const auto f : om.faces()) {
    int k = 0;
    for (const auto v : om.fv_range(f)) mesh.F(f.idx(), k++) = v.idx();
  }
  osteon::WriteOptions write;
  write.comments = {"Loop subdivision (OpenMesh LoopT), " + std::to_string(levels) + " levels, of " + in};
  osteon::write_mesh(out, mesh, write);
  std::cout << mesh.n_vertices() << " vertices, " << mesh.n_faces() << " triangles\n";
  return 0;
}

int make_scan(const std::string& mesh_path, std::int64_t n, std::uint64_t seed, const std::string& out) {
  const osteon::TriMesh mesh = osteon::read_mesh(mesh_path);
  const Eigen::Index n_f = mesh.n_faces();
  std::vector<double> cumulative(static_cast<std::size_t>(n_f));
  double total = 0;
  for (Eigen::Index f = 0; f < n_f; ++f) {
    const Eigen::Vector3d a = mesh.V.row(mesh.F(f, 0)), b = mesh.V.row(mesh.F(f, 1)), c = mesh.V.row(mesh.F(f, 2));
    total += 0.5 * (b - a).cross(c - a).norm();
    cumulative[static_cast<std::size_t>(f)] = total;
  }
  const std::string header = "ply\nformat binary_little_endian 1.0\ncomment synthetic scan of " + mesh_path +
                             ": area-uniform, noise sigma 0.035 mm along the normal, 0.5% outliers 1-10 mm, seed " +
                             std::to_string(seed) + "\nelement vertex " + std::to_string(n) +
                             "\nproperty float x\nproperty float y\nproperty float z\nproperty float nx\n"
                             "property float ny\nproperty float nz\nend_header\n";
  // Points are generated independently (stream i for point i), then written in the order a
  // laser line scanner produces: stripe by stripe (0.1 mm apart along the bone's long axis, z
  // here), and along each stripe by angle around the axis. Readers and the distance query see
  // the spatial coherence of a real scan file, not a shuffled one (SHUFFLE=1 in
  // distance_vs_open3d.sh measures that worst case too).
  const bool shuffled = std::getenv("OSTEON_SCAN_SHUFFLED") != nullptr;
  std::vector<float> xyzn(static_cast<std::size_t>(6 * n));
  std::int64_t n_outliers = 0;
  for (std::int64_t i = 0; i < n; ++i) {
    osteon::Rng rng = osteon::rng_for(seed, static_cast<std::uint64_t>(i));
    const double pick = rng.uniform01() * total;
    const auto f = static_cast<Eigen::Index>(std::min<std::ptrdiff_t>(
        std::upper_bound(cumulative.begin(), cumulative.end(), pick) - cumulative.begin(), n_f - 1));
    const Eigen::Vector3d a = mesh.V.row(mesh.F(f, 0)), b = mesh.V.row(mesh.F(f, 1)), c = mesh.V.row(mesh.F(f, 2));
    double u = rng.uniform01(), v = rng.uniform01();
    if (u + v > 1) {
      u = 1 - u;
      v = 1 - v;
    }
    const Eigen::Vector3d normal = (b - a).cross(c - a).normalized();
    double offset_mm = kNoiseSigmaMm * rng.normal();
    if (rng.uniform01() < kOutlierFraction) {
      offset_mm += (rng.uniform01() < 0.5 ? -1 : 1) * rng.uniform(1.0, 10.0);
      ++n_outliers;
    }
    const Eigen::Vector3d p = a + u * (b - a) + v * (c - a) + offset_mm * normal;
    for (int k = 0; k < 3; ++k) {
      xyzn[static_cast<std::size_t>(6 * i + k)] = static_cast<float>(p[k]);
      xyzn[static_cast<std::size_t>(6 * i + 3 + k)] = static_cast<float>(normal[k]);
    }
  }
  std::vector<std::int64_t> order(static_cast<std::size_t>(n));
  std::iota(order.begin(), order.end(), 0);
  if (!shuffled) {
    const Eigen::RowVector3d centre = mesh.V.colwise().mean();
    std::vector<std::pair<std::int64_t, double>> key(static_cast<std::size_t>(n));
    for (std::int64_t i = 0; i < n; ++i) {
      const float* q = &xyzn[static_cast<std::size_t>(6 * i)];
      key[static_cast<std::size_t>(i)] = {static_cast<std::int64_t>(std::floor(q[2] / 0.1)),
                                          std::atan2(q[1] - centre[1], q[0] - centre[0])};
    }
    std::sort(order.begin(), order.end(), [&](std::int64_t x, std::int64_t y) {
      const auto& kx = key[static_cast<std::size_t>(x)];
      const auto& ky = key[static_cast<std::size_t>(y)];
      return kx != ky ? kx < ky : x < y;
    });
  }
  std::ofstream file(out, std::ios::binary);
  if (!file) throw osteon::FileError(out, "", "cannot open for writing");
  file.write(header.data(), static_cast<std::streamsize>(header.size()));
  std::vector<float> buffer;
  constexpr std::int64_t kBlock = 1 << 16;
  for (std::int64_t start = 0; start < n; start += kBlock) {
    const std::int64_t end = std::min(n, start + kBlock);
    buffer.clear();
    for (std::int64_t i = start; i < end; ++i) {
      const float* q = &xyzn[static_cast<std::size_t>(6 * order[static_cast<std::size_t>(i)])];
      buffer.insert(buffer.end(), q, q + 6);
    }
    file.write(reinterpret_cast<const char*>(buffer.data()), static_cast<std::streamsize>(buffer.size() * sizeof(float)));
  }
  if (!file.flush()) throw osteon::FileError(out, "", "write failed");
  std::cout << n << " points, " << n_outliers << " outliers, surface area " << total << " mm^2\n";
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  try {
    const std::vector<std::string> args(argv + 1, argv + argc);
    if (args.size() == 4 && args[0] == "mesh") return make_mesh(args[1], std::stoi(args[2]), args[3]);
    if (args.size() == 5 && args[0] == "scan") {
      return make_scan(args[1], std::stoll(args[2]), std::stoull(args[3]), args[4]);
    }
    std::cerr << "usage: osteon_distance_bench_data mesh BONE.ply LEVELS OUT.ply\n"
                 "       osteon_distance_bench_data scan MESH.ply N_POINTS SEED OUT.ply\n";
    return 1;
  } catch (const std::exception& e) {
    std::cerr << "osteon_distance_bench_data: " << e.what() << '\n';
    return 1;
  }
}
