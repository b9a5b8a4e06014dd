// `osteon poisson` as a user runs it, on spiral samples of a sphere with exact normals.
#include <gtest/gtest.h>

#include <cmath>
#include <nlohmann/json.hpp>
#include <string>

#include "osteon/core/io.h"
#include "osteon/core/topology.h"
#include "run_command.h"
#include "test_paths.h"

namespace osteon {
namespace {

using test::run_osteon;
using test::shell_quote;

constexpr double kPi = 3.14159265358979323846;

// n spiral points of the sphere of radius 10 mm centred at (50, 0, 0), outward normals; only
// those with z in [z_min, z_max].
PointCloud sphere(int n, double z_min = -11, double z_max = 11) {
  const double golden = kPi * (3.0 - std::sqrt(5.0));
  PointCloud c;
  c.P.resize(n, 3);
  c.N.resize(n, 3);
  Eigen::Index k = 0;
  for (int i = 0; i < n; ++i) {
    const double z = 1.0 - 2.0 * (i + 0.5) / n, rho = std::sqrt(1.0 - z * z), t = golden * i;
    const Eigen::Vector3d u(rho * std::cos(t), rho * std::sin(t), z);
    if (10 * z < z_min || 10 * z > z_max) continue;
    c.P.row(k) = (10.0 * u + Eigen::Vector3d(50, 0, 0)).transpose();
    c.N.row(k) = u.transpose();
    ++k;
  }
  c.P.conservativeResize(k, 3);
  c.N.conservativeResize(k, 3);
  return c;
}

class CliPoisson : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new test::TempDir();
    write_point_cloud(dir_->file("sphere.ply"), sphere(6000));
    // The same sphere in two files: the lower and the upper half (overlapping at the equator).
    write_point_cloud(dir_->file("lower.ply"), sphere(6000, -11, 0.5));
    write_point_cloud(dir_->file("upper.ply"), sphere(6000, -0.5, 11));
    PointCloud bare = sphere(6000);
    bare.N.resize(0, 3);
    write_point_cloud(dir_->file("bare.ply"), bare);
  }
  static void TearDownTestSuite() { delete dir_; }
  static test::TempDir* dir_;
};
test::TempDir* CliPoisson::dir_ = nullptr;

TEST_F(CliPoisson, JsonAndMesh) {
  const auto r = run_osteon("poisson " + shell_quote(dir_->file("sphere.ply")) + " --out " +
                            shell_quote(dir_->file("sphere_mesh.ply")) + " --depth 5 --json");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_EQ(r.err, "");
  const nlohmann::json j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j["schema"], "osteon.poisson/1");
  EXPECT_EQ(j["points"], 6000);
  EXPECT_EQ(j["options"]["depth"], 5);
  EXPECT_EQ(j["engine"]["threads"], 1);
  EXPECT_EQ(j["mesh"]["topology"]["closed"], true);
  EXPECT_EQ(j["support"]["unsupported_vertices"], 0);
  EXPECT_EQ(j["support"]["automatic"], true);
  const TriMesh mesh = read_mesh(dir_->file("sphere_mesh.ply"));
  EXPECT_EQ(mesh.n_vertices(), j["mesh"]["vertices"].get<Eigen::Index>());
  EXPECT_TRUE(mesh_topology(mesh).is_closed);
  ASSERT_NE(find_scalar(mesh.scalars, "support_distance_mm"), nullptr);
  ASSERT_NE(find_scalar(mesh.scalars, "unsupported"), nullptr);
  // Area of the sphere, 4 pi 10^2, within 2% at depth 5 (cells of 0.69 mm).
  EXPECT_NEAR(j["mesh"]["area_mm2"].get<double>(), 400 * kPi, 0.02 * 400 * kPi);
}

// --nondeterministic and --threads reach PoissonOptions: the engine runs on the threads asked for
// (deterministic mode pins it to one whatever --threads says), with the diagnostic.
TEST_F(CliPoisson, ThreadFlagsReachTheEngine) {
  const std::string base = "poisson " + shell_quote(dir_->file("sphere.ply")) + " --depth 4 --json --threads 2";
  auto r = run_osteon(base + " --out " + shell_quote(dir_->file("det_mesh.ply")));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  nlohmann::json j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j["options"]["threads"], 2);
  EXPECT_EQ(j["options"]["deterministic"], true);
  EXPECT_EQ(j["engine"]["threads"], 1);
  // OpenMP threads spin at barriers; on a loaded CI machine passive waiting keeps this run short.
  r = test::run_command("OMP_WAIT_POLICY=PASSIVE " + shell_quote(OSTEON_CLI_PATH) + " " + base +
                        " --nondeterministic --out " + shell_quote(dir_->file("nondet_mesh.ply")));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j["options"]["deterministic"], false);
  EXPECT_EQ(j["engine"]["threads"], 2);
  ASSERT_FALSE(j["diagnostics"].empty());
  EXPECT_EQ(j["diagnostics"].back()["code"], "recon.poisson.nondeterministic");
  EXPECT_EQ(j["mesh"]["topology"]["closed"], true);
  r = run_osteon("poisson " + shell_quote(dir_->file("sphere.ply")) + " --out " +
                 shell_quote(dir_->file("m.ply")) + " --threads -1");
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("--threads"), std::string::npos) << r.err;
}

TEST_F(CliPoisson, SeveralCloudsAreReconstructedTogether) {
  const auto r = run_osteon("poisson " + shell_quote(dir_->file("lower.ply")) + " " +
                            shell_quote(dir_->file("upper.ply")) + " --out " +
                            shell_quote(dir_->file("halves_mesh.ply")) + " --depth 5");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("2 clouds"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("closed, manifold, 1 component"), std::string::npos) << r.out;
}

TEST_F(CliPoisson, BadInputNamesTheProblem) {
  auto r = run_osteon("poisson " + shell_quote(dir_->file("bare.ply")) + " --out " +
                      shell_quote(dir_->file("bare_mesh.ply")));
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("bare.ply"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("has no normals"), std::string::npos) << r.err;
  r = run_osteon("poisson " + shell_quote(dir_->file("sphere.ply")) + " --out " +
                 shell_quote(dir_->file("m.ply")) + " --depth 1");
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("--depth must be an integer in [2, 16], got 1"), std::string::npos) << r.err;
  r = run_osteon("poisson " + shell_quote(dir_->file("sphere.ply")) + " --out " +
                 shell_quote(dir_->file("m.stl")));
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("writes PLY"), std::string::npos) << r.err;
  r = run_osteon("poisson " + shell_quote(dir_->file("sphere.ply")) + " --out " +
                 shell_quote(dir_->file("sphere.ply")));
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("is an input cloud"), std::string::npos) << r.err;
}

}  // namespace
}  // namespace osteon
