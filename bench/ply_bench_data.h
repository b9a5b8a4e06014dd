// The benchmark's scan: a deterministic 6.7M-point cloud with normals, written as the layout
// scanners export (binary little-endian, float x y z nx ny nz: 24 bytes a point, 160 MB).
//
// It is written here by hand, not with osteon's writer, because osteon writes doubles (see
// core/src/ply_writer.cpp) and the benchmark must measure the float files users bring.
#pragma once

#include "osteon/core/rng.h"

#include <cmath>
#include <cstdint>
#include <cstring>
#include <fstream>
#include <stdexcept>
#include <string>
#include <vector>

namespace osteon::bench {

/// Points in a tibia scan (issue 2: "a tibia scan is about 6.7 million points").
constexpr std::int64_t kScanPoints = 6'700'000;

/// Writes `n_points` points of a noisy ellipsoid (semi-axes 22 x 28 x 180 mm, about a tibia's
/// size) with unit outward normals; point i depends only on (seed, i).
inline void write_scan_ply(const std::string& path, std::int64_t n_points, std::uint64_t seed = 2024) {
  const std::string header = "ply\nformat binary_little_endian 1.0\ncomment osteon benchmark scan, unit mm\n"
                             "element vertex " + std::to_string(n_points) +
                             "\nproperty float x\nproperty float y\nproperty float z\n"
                             "property float nx\nproperty float ny\nproperty float nz\nend_header\n";
  std::vector<char> body(static_cast<std::size_t>(n_points) * 24);
  const double a = 22.0, b = 28.0, c = 180.0;
  for (std::int64_t i = 0; i < n_points; ++i) {
    Rng rng = rng_for(seed, static_cast<std::uint64_t>(i));
    double u[3] = {rng.normal(), rng.normal(), rng.normal()};
    const double len = std::sqrt(u[0] * u[0] + u[1] * u[1] + u[2] * u[2]) + 1e-300;
    const double p[3] = {a * u[0] / len, b * u[1] / len, c * u[2] / len};
    double n[3] = {p[0] / (a * a), p[1] / (b * b), p[2] / (c * c)};  // gradient of the implicit form
    const double nlen = std::sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2]);
    const double noise_mm = 0.035 * rng.normal();  // FARO ScanArm precision, along the beam
    float record[6];
    for (int k = 0; k < 3; ++k) {
      n[k] /= nlen;
      record[k] = static_cast<float>(p[k] + noise_mm * n[k]);
      record[3 + k] = static_cast<float>(n[k]);
    }
    std::memcpy(body.data() + static_cast<std::size_t>(i) * 24, record, 24);  // host is little endian
  }
  std::ofstream out(path, std::ios::binary);
  out.write(header.data(), static_cast<std::streamsize>(header.size()));
  out.write(body.data(), static_cast<std::streamsize>(body.size()));
  if (!out) throw std::runtime_error("cannot write benchmark file " + path);
}

}  // namespace osteon::bench
