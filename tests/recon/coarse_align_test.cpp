#include "osteon/recon/coarse_align.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <map>
#include <sstream>
#include <memory>
#include <string>

#include "osteon/core/error.h"
#include "osteon/core/io.h"
#include "osteon/core/range_grid.h"
#include "osteon/recon/icp.h"
#include "osteon/sim/virtual_scanner.h"
#include "pose_error.h"
#include "test_paths.h"

namespace osteon::recon {
namespace {

constexpr double kPi = 3.14159265358979323846;

using test::rotation_error_deg;

PointCloud bone_points(const sim::ScanPass& pass) {
  std::vector<std::int64_t> rows;
  for (std::size_t i = 0; i < pass.truth.label.size(); ++i)
    if (pass.truth.label[i] == static_cast<std::uint8_t>(sim::ScanLabel::Bone)) rows.push_back(static_cast<std::int64_t>(i));
  PointCloud out = select_points(pass.cloud, rows);
  out.C.resize(0, 3);
  out.scalars.clear();
  return out;
}

// The VHF tibia, two passes (turned 0 and 180 degrees about its long axis, 35 um noise, random
// pass poses up to 300 mm and any rotation apart), at 1.5 mm spacing, bone points only (truth
// labels: the cleaning stage's job is tested elsewhere); simulated once per test program.
struct Scene {
  sim::ScanSimResult scan;
  PointCloud bone[2];
  TriMesh mesh;
};

const Scene& scene() {
  static std::unique_ptr<Scene> s;
  if (!s) {
    s = std::make_unique<Scene>();
    s->mesh = read_mesh(test::fixture_path("bones/tibia_L_VHF.ply"));
    sim::ScanSimOptions o;
    o.seed = 23;
    o.spacing_mm = 1.5;
    s->scan = sim::simulate_scan(s->mesh, o);
    for (int k = 0; k < 2; ++k) s->bone[k] = bone_points(s->scan.passes[static_cast<std::size_t>(k)]);
  }
  return *s;
}

// x_pass1 = truth * x_pass2.
Eigen::Isometry3d first_pass_from_second(const Scene& s) {
  return s.scan.passes[0].pass_from_mesh * s.scan.passes[1].mesh_from_pass;
}

TEST(CoarseAlign, FindsTheTibiaPassPoseWithoutLandmarksAndIcpFinishesIt) {
  const Scene& s = scene();
  const Eigen::Isometry3d truth = first_pass_from_second(s);
  const Eigen::Vector3d c2 = s.bone[1].P.colwise().mean().transpose();
  std::printf("[ coarse   ] true pose: rotation %.1f deg, bone centroid moved %.1f mm\n",
              Eigen::AngleAxisd(truth.linear()).angle() * 180 / kPi, (truth * c2 - c2).norm());
  const CoarseAlignResult c = align_coarse(s.bone[1], s.bone[0], {});
  const double coarse_rot = rotation_error_deg(c.fixed_from_moving, truth);
  const double coarse_trans = (c.fixed_from_moving * c2 - truth * c2).norm();
  std::printf("[ coarse   ] %lld+%lld samples at %.3g mm voxels, %lld %s matches, %lld/%lld prerejected, best %lld "
              "match inliers, overlap %.3f (second %.3f), RMS %.3g mm, %.2f s: rotation error %.3g deg, %.3g mm at "
              "the centroid\n",
              static_cast<long long>(c.n_moving_samples), static_cast<long long>(c.n_fixed_samples), c.voxel_mm,
              static_cast<long long>(c.n_matches), c.mutual_matches ? "mutual" : "one-way",
              static_cast<long long>(c.n_prerejected), static_cast<long long>(c.n_iterations),
              static_cast<long long>(c.best_match_inliers), c.inlier_fraction, c.second_inlier_fraction, c.rms_mm,
              c.seconds, coarse_rot, coarse_trans);
  ASSERT_TRUE(c.converged) << (c.diagnostics.empty() ? "" : c.diagnostics[0].message);
  EXPECT_TRUE(c.diagnostics.empty());
  // In ICP's basin: a fraction of the voxel.
  EXPECT_LT(coarse_rot, 2.0);
  EXPECT_LT(coarse_trans, 2.0 * c.voxel_mm);

  IcpOptions o;
  o.moving_step = 2;
  const IcpResult r = refine_icp(s.bone[1], s.bone[0], c.fixed_from_moving, o);
  ASSERT_TRUE(r.converged) << (r.diagnostics.empty() ? "" : r.diagnostics[0].message);
  const double rot = rotation_error_deg(r.pose, truth), trans = (r.pose * c2 - truth * c2).norm();
  std::printf("[ coarse   ] + icp: %d iterations, RMS %.4g mm, overlap %.3f: rotation error %.3g deg, %.3g mm at the "
              "centroid\n",
              r.iterations, r.rms_mm, r.overlap_fraction, rot, trans);
  EXPECT_LT(rot, 0.01);
  EXPECT_LT(trans, 0.01);
}

TEST(CoarseAlign, IsDeterministic) {
  const Scene& s = scene();
  CoarseAlignOptions o;
  o.max_iterations = 20000;
  o.seed = 5;
  const CoarseAlignResult a = align_coarse(s.bone[1], s.bone[0], o);
  const CoarseAlignResult b = align_coarse(s.bone[1], s.bone[0], o);
  ASSERT_TRUE(a.converged) << (a.diagnostics.empty() ? "" : a.diagnostics[0].message);
  EXPECT_EQ(std::memcmp(a.fixed_from_moving.matrix().data(), b.fixed_from_moving.matrix().data(), sizeof(double) * 16), 0);
  EXPECT_EQ(std::memcmp(&a.inlier_fraction, &b.inlier_fraction, sizeof(double)), 0);
  EXPECT_EQ(a.best_match_inliers, b.best_match_inliers);
  EXPECT_EQ(a.n_prerejected, b.n_prerejected);
  // Another seed draws other triples but lands on the same pose (within the voxel).
  o.seed = 6;
  const CoarseAlignResult c = align_coarse(s.bone[1], s.bone[0], o);
  ASSERT_TRUE(c.converged);
  const Eigen::Vector3d c2 = s.bone[1].P.colwise().mean().transpose();
  EXPECT_LT(rotation_error_deg(a.fixed_from_moving, c.fixed_from_moving), 1.0);
  EXPECT_LT((a.fixed_from_moving * c2 - c.fixed_from_moving * c2).norm(), a.voxel_mm);
}

// A box of 120 x 60 x 40 mm sampled on its surface every 1.5 mm, with outward normals.
PointCloud box_surface() {
  std::vector<Eigen::Vector3d> P, N;
  const Eigen::Vector3d half(60, 30, 20);
  const double h = 1.5;
  for (int axis = 0; axis < 3; ++axis) {
    const int u = (axis + 1) % 3, v = (axis + 2) % 3;
    for (const double side : {-1.0, 1.0}) {
      for (double a = -half[u]; a <= half[u]; a += h) {
        for (double b = -half[v]; b <= half[v]; b += h) {
          Eigen::Vector3d p, n = Eigen::Vector3d::Zero();
          p[axis] = side * half[axis];
          p[u] = a;
          p[v] = b;
          n[axis] = side;
          P.push_back(p);
          N.push_back(n);
        }
      }
    }
  }
  PointCloud c;
  c.P.resize(static_cast<Eigen::Index>(P.size()), 3);
  c.N.resize(static_cast<Eigen::Index>(P.size()), 3);
  for (std::size_t i = 0; i < P.size(); ++i) {
    c.P.row(static_cast<Eigen::Index>(i)) = P[i].transpose();
    c.N.row(static_cast<Eigen::Index>(i)) = N[i].transpose();
  }
  return c;
}

TEST(CoarseAlign, AnUnrelatedShapeFailsClearly) {
  const Scene& s = scene();
  const CoarseAlignResult r = align_coarse(box_surface(), s.bone[0], {});
  std::printf("[ coarse   ] box onto tibia: converged %d, %lld matches, best %lld match inliers, overlap %.3f (second "
              "%.3f)\n",
              r.converged, static_cast<long long>(r.n_matches), static_cast<long long>(r.best_match_inliers),
              r.inlier_fraction, r.second_inlier_fraction);
  EXPECT_FALSE(r.converged);
  ASSERT_FALSE(r.diagnostics.empty());
  std::printf("[ coarse   ] %s: %s\n", r.diagnostics[0].code.c_str(), r.diagnostics[0].message.c_str());
  EXPECT_EQ(r.diagnostics[0].code.rfind("recon.coarse.", 0), 0u);
  EXPECT_TRUE(r.fixed_from_moving.matrix().isIdentity());
}

TEST(CoarseAlign, PassesWithoutOverlapFailClearly) {
  // The distal third of pass 1 against the proximal third of pass 2: the same bone, no common surface.
  const Scene& s = scene();
  const Eigen::Isometry3d to_mesh1 = s.scan.passes[0].mesh_from_pass, to_mesh2 = s.scan.passes[1].mesh_from_pass;
  const double z_lo = s.mesh.V.col(2).minCoeff(), z_hi = s.mesh.V.col(2).maxCoeff();
  const double third = (z_hi - z_lo) / 3;
  std::vector<std::int64_t> distal, proximal;
  for (Eigen::Index i = 0; i < s.bone[0].P.rows(); ++i)
    if ((to_mesh1 * Eigen::Vector3d(s.bone[0].P.row(i).transpose())).z() < z_lo + third) distal.push_back(i);
  for (Eigen::Index i = 0; i < s.bone[1].P.rows(); ++i)
    if ((to_mesh2 * Eigen::Vector3d(s.bone[1].P.row(i).transpose())).z() > z_hi - third) proximal.push_back(i);
  const CoarseAlignResult r = align_coarse(select_points(s.bone[1], proximal), select_points(s.bone[0], distal), {});
  std::printf("[ coarse   ] proximal onto distal: converged %d, best %lld match inliers, overlap %.3f (second %.3f)\n",
              r.converged, static_cast<long long>(r.best_match_inliers), r.inlier_fraction, r.second_inlier_fraction);
  EXPECT_FALSE(r.converged);
  ASSERT_FALSE(r.diagnostics.empty());
  std::printf("[ coarse   ] %s: %s\n", r.diagnostics[0].code.c_str(), r.diagnostics[0].message.c_str());
  EXPECT_EQ(r.diagnostics[0].code.rfind("recon.coarse.", 0), 0u);
}

// The real check (slow: ~40k points a pass, so DISABLED_; run with
// --gtest_also_run_disabled_tests --gtest_filter='*Bunny*'): neighbouring Stanford bunny range
// scans aligned without landmarks (coarse + ICP) against the registration published in bun.conf,
// whose lines are "bmesh FILE tx ty tz qx qy qz qw" in metres with p_world = R(q)^T p + t
// (../shared/data/scans/SOURCES.md). Errors: the rotation of the relative pose, and the
// displacement of the moving scan's centroid.
TEST(CoarseAlign, DISABLED_BunnyNeighbouringScansAgreeWithBunConf) {
  OSTEON_REQUIRE_SHARED_DATA(conf_path, "scans/stanford_bunny/bun.conf");
  const std::string dir = conf_path.substr(0, conf_path.rfind('/') + 1);
  std::map<std::string, Eigen::Isometry3d> world_from_scan;
  std::ifstream conf(conf_path);
  for (std::string line; std::getline(conf, line);) {
    std::istringstream in(line);
    std::string kind, file;
    double tx, ty, tz, qx, qy, qz, qw;
    if (!(in >> kind >> file >> tx >> ty >> tz >> qx >> qy >> qz >> qw) || kind != "bmesh") continue;
    Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
    T.linear() = Eigen::Quaterniond(qw, qx, qy, qz).normalized().toRotationMatrix().transpose();
    T.translation() = 1000.0 * Eigen::Vector3d(tx, ty, tz);  // mm
    world_from_scan[file.substr(0, file.rfind('.'))] = T;
  }
  ASSERT_EQ(world_from_scan.size(), 10u);
  std::map<std::string, PointCloud> scans;
  const auto scan = [&](const std::string& name) -> const PointCloud& {
    auto it = scans.find(name);
    if (it != scans.end()) return it->second;
    ReadOptions read;
    read.scale_to_mm = 1000;  // metres
    GeometryData data = read_geometry(dir + name + ".ply", read);
    PointCloud c;
    c.N = triangulate_range_grid(data.mesh.V, *data.range_grid).N;
    c.P = std::move(data.mesh.V);
    return scans[name] = std::move(c);
  };
  const std::vector<std::pair<std::string, std::string>> pairs = {
      {"bun045", "bun000"}, {"bun090", "bun045"}, {"bun180", "bun090"}, {"bun270", "bun180"},
      {"bun315", "bun270"}, {"bun000", "bun315"}, {"chin", "bun000"},   {"ear_back", "bun180"},
      {"top2", "bun000"},   {"top3", "bun000"}};
  std::printf("| moving -> fixed | coarse overlap (next) | coarse rot err deg | coarse err mm | ICP RMS mm | ICP overlap "
              "| rot err deg | err at centroid mm | time s |\n|---|---|---|---|---|---|---|---|---|\n");
  for (const auto& [m, f] : pairs) {
    const PointCloud& moving = scan(m);
    const PointCloud& fixed = scan(f);
    const Eigen::Isometry3d truth = world_from_scan[f].inverse() * world_from_scan[m];
    const Eigen::Vector3d c = moving.P.colwise().mean().transpose();
    const CoarseAlignResult coarse = align_coarse(moving, fixed, {});
    if (!coarse.converged) {
      std::printf("| %s -> %s | failed: %s | | | | | | | %.1f |\n", m.c_str(), f.c_str(),
                  coarse.diagnostics.empty() ? "" : coarse.diagnostics[0].message.c_str(), coarse.seconds);
      ADD_FAILURE() << m << " -> " << f << ": coarse alignment failed";
      continue;
    }
    IcpOptions o;
    o.max_correspondence_distance_mm = 5.0;
    o.trim_fraction = 0.0;
    const IcpResult r = refine_icp(moving, fixed, coarse.fixed_from_moving, o);
    const double rot = rotation_error_deg(r.pose, truth), trans = (r.pose * c - truth * c).norm();
    std::printf("| %s -> %s | %.3f (%.3f) | %.3f | %.3f | %.4f | %.3f | %.4f | %.4f | %.1f |\n", m.c_str(), f.c_str(),
                coarse.inlier_fraction, coarse.second_inlier_fraction,
                rotation_error_deg(coarse.fixed_from_moving, truth), (coarse.fixed_from_moving * c - truth * c).norm(),
                r.rms_mm, r.overlap_fraction, rot, trans, coarse.seconds + r.time_s);
    EXPECT_TRUE(r.converged) << m << " -> " << f;
    EXPECT_LT(trans, 1.0) << m << " -> " << f;
  }
}

TEST(CoarseAlign, BadInputGetsClearMessages) {
  PointCloud good;
  good.P = Points3::Random(100, 3) * 10;
  const auto message_of = [](const auto& f) -> std::string {
    try {
      f();
    } catch (const InvalidInput& e) {
      return e.what();
    }
    return "(no error thrown)";
  };
  EXPECT_NE(message_of([&] { align_coarse(PointCloud{}, good); }).find("moving cloud is empty"), std::string::npos);
  EXPECT_NE(message_of([&] { align_coarse(good, PointCloud{}); }).find("fixed cloud is empty"), std::string::npos);
  PointCloud nan = good;
  nan.P(7, 1) = std::nan("");
  EXPECT_NE(message_of([&] { align_coarse(good, nan); }).find("non-finite coordinate at point 7"), std::string::npos);
  PointCloud short_normals = good;
  short_normals.N = Points3::Ones(5, 3);
  EXPECT_NE(message_of([&] { align_coarse(short_normals, good); }).find("5 normals for 100 points"), std::string::npos);
  CoarseAlignOptions o;
  o.voxel_mm = -1;
  EXPECT_NE(message_of([&] { align_coarse(good, good, o); }).find("CoarseAlignOptions::voxel_mm must be"),
            std::string::npos);
  o = {};
  o.edge_similarity = 1;
  EXPECT_NE(message_of([&] { check_options(o); }).find("edge_similarity"), std::string::npos);
}

}  // namespace
}  // namespace osteon::recon
