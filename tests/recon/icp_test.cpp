#include "osteon/recon/icp.h"

#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <functional>
#include <limits>
#include <memory>
#include <string>
#include <vector>

#include "osteon/core/error.h"
#include "osteon/core/io.h"
#include "osteon/core/rng.h"
#include "osteon/recon/align.h"
#include "osteon/recon/pipeline.h"
#include "osteon/sim/analytic_shapes.h"
#include "osteon/sim/virtual_scanner.h"
#include "pose_error.h"
#include "test_paths.h"

namespace osteon::recon {
namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kSpacingMm = 1.0;

using test::rotation_error_deg;

double translation_error_mm(const Eigen::Isometry3d& a, const Eigen::Isometry3d& b) {
  return (a.translation() - b.translation()).norm();
}

// The VHF tibia, two passes (turned 0 and 180 degrees, 35 um noise, outliers, slab, plasticine,
// random pass poses) at a coarse spacing, with four landmarks (extreme vertices) carried into
// each pass frame; simulated once per test program.
struct Scene {
  sim::ScanSimResult scan;
  LandmarkSet marks;
  PointCloud bone[2];  // the bone-labelled points of each pass (truth labels), with normals
};

PointCloud bone_points(const sim::ScanPass& pass) {
  std::vector<Eigen::Index> rows;
  for (std::size_t i = 0; i < pass.truth.label.size(); ++i)
    if (pass.truth.label[i] == static_cast<std::uint8_t>(sim::ScanLabel::Bone)) rows.push_back(static_cast<Eigen::Index>(i));
  PointCloud out;
  out.P.resize(static_cast<Eigen::Index>(rows.size()), 3);
  out.N.resize(static_cast<Eigen::Index>(rows.size()), 3);
  for (std::size_t k = 0; k < rows.size(); ++k) {
    out.P.row(static_cast<Eigen::Index>(k)) = pass.cloud.P.row(rows[k]);
    out.N.row(static_cast<Eigen::Index>(k)) = pass.cloud.N.row(rows[k]);
  }
  return out;
}

const Scene& scene() {
  static std::unique_ptr<Scene> s;
  if (!s) {
    s = std::make_unique<Scene>();
    const TriMesh mesh = read_mesh(test::fixture_path("bones/tibia_L_VHF.ply"));
    Eigen::Index i_min_z, i_max_z, i_min_x, i_max_y;
    mesh.V.col(2).minCoeff(&i_min_z);
    mesh.V.col(2).maxCoeff(&i_max_z);
    mesh.V.col(0).minCoeff(&i_min_x);
    mesh.V.col(1).maxCoeff(&i_max_y);
    s->marks.names = {"distal", "proximal", "medial", "anterior"};
    s->marks.P.resize(4, 3);
    s->marks.P << mesh.V.row(i_min_z), mesh.V.row(i_max_z), mesh.V.row(i_min_x), mesh.V.row(i_max_y);
    sim::ScanSimOptions o;
    o.seed = 17;
    o.spacing_mm = kSpacingMm;
    s->scan = sim::simulate_scan(mesh, o, s->marks);
    for (int k = 0; k < 2; ++k) s->bone[k] = bone_points(s->scan.passes[static_cast<std::size_t>(k)]);
  }
  return *s;
}

// x_pass1 = truth * x_pass2.
Eigen::Isometry3d first_pass_from_second(const Scene& s) {
  return s.scan.passes[0].pass_from_mesh * s.scan.passes[1].mesh_from_pass;
}

PointCloud moved(const PointCloud& c, const Eigen::Isometry3d& T) {
  PointCloud out;
  out.P = (c.P * T.linear().transpose()).rowwise() + T.translation().transpose();
  out.N = c.N * T.linear().transpose();
  return out;
}

void print(const char* what, const IcpResult& r, double rot, double trans) {
  std::printf("[ icp      ] %s: rotation error %.3g deg, translation error %.3g mm, %d iterations, RMS %.4g mm, "
              "overlap %.3f, %lld/%lld inliers, scale %.3g mm, spacing %.3g mm, %.2f s\n",
              what, rot, trans, r.iterations, r.rms_mm, r.overlap_fraction, static_cast<long long>(r.n_inliers),
              static_cast<long long>(r.n_moving_used), r.robust_scale_mm, r.fixed_spacing_mm, r.time_s);
}

TEST(Icp, RefinesANoisyLandmarkPoseBetweenTwoPassesToTheTruth) {
  const Scene& s = scene();
  const Eigen::Isometry3d truth = first_pass_from_second(s);
  // Landmarks picked with 0.75 mm noise in each pass.
  Rng rng(3);
  LandmarkSet picked[2];
  for (int k = 0; k < 2; ++k) {
    picked[k] = {s.marks.names, s.scan.passes[static_cast<std::size_t>(k)].landmarks_pass_mm};
    for (Eigen::Index i = 0; i < picked[k].P.rows(); ++i)
      picked[k].P.row(i) += 0.75 * Eigen::RowVector3d(rng.normal(), rng.normal(), rng.normal());
  }
  const LandmarkAlignResult start = align_landmarks(picked[1], picked[0]);
  const double rot0 = rotation_error_deg(start.fixed_from_moving, truth);
  const double trans0 = translation_error_mm(start.fixed_from_moving, truth);
  std::printf("[ icp      ] landmark start: rotation error %.3g deg, translation error %.3g mm\n", rot0, trans0);
  EXPECT_GT(rot0, 0.05);  // a start worth refining

  IcpOptions o;
  o.moving_step = 2;
  const IcpResult r = refine_icp(s.bone[1], s.bone[0], start.fixed_from_moving, o);
  const double rot = rotation_error_deg(r.pose, truth), trans = translation_error_mm(r.pose, truth);
  print("pass 2 -> pass 1 from noisy landmarks", r, rot, trans);
  // The translation error of the pose is measured at the pass 2 origin, ~370 mm from the bone
  // (random pass poses), where the rotation error's lever arm dominates it; at the bone's
  // centroid it is the displacement error of the bone itself.
  const Eigen::Vector3d c2 = s.bone[1].P.colwise().mean().transpose();
  const double centroid_error = (r.pose * c2 - truth * c2).norm();
  std::printf("[ icp      ] bone centroid %.1f mm from the pass 2 origin; translation error at the centroid %.3g mm\n",
              c2.norm(), centroid_error);
  ASSERT_TRUE(r.converged) << (r.diagnostics.empty() ? "" : r.diagnostics[0].message);
  EXPECT_TRUE(r.diagnostics.empty());
  EXPECT_LT(rot, 0.01);
  EXPECT_LT(centroid_error, 0.005);  // 0.0018 mm with symmetric normals (0.0079 with the fixed normal only)
  EXPECT_LT(trans, 0.025);
  // The symmetric objective is what removes the fixed side's bias: with the fixed normal alone
  // the bone lands measurably farther from the truth.
  IcpOptions fixed_only = o;
  fixed_only.symmetric_normals = false;
  const IcpResult one_sided = refine_icp(s.bone[1], s.bone[0], start.fixed_from_moving, fixed_only);
  ASSERT_TRUE(one_sided.converged);
  const double one_sided_error = (one_sided.pose * c2 - truth * c2).norm();
  std::printf("[ icp      ] fixed normal only: translation error at the centroid %.3g mm\n", one_sided_error);
  EXPECT_LT(one_sided_error, 0.01);
  EXPECT_LT(centroid_error, 0.5 * one_sided_error);
  // The residual is the scanner's noise (35 um along the beam, two clouds), not a misfit.
  EXPECT_LT(r.rms_mm, 0.1);
  EXPECT_GT(r.overlap_fraction, 0.15);
  EXPECT_EQ(static_cast<std::size_t>(r.iterations), r.history.size());
  EXPECT_LE(r.n_inliers, r.n_moving_used);
  EXPECT_NEAR(r.pose.linear().determinant(), 1.0, 1e-12);

  // From the true pose perturbed by 1.5 degrees and 2 mm (about the bone's centre).
  const Eigen::Vector3d centre = s.bone[0].P.colwise().mean().transpose();
  Eigen::Isometry3d nudge = Eigen::Isometry3d::Identity();
  nudge.linear() = Eigen::AngleAxisd(1.5 * kPi / 180, Eigen::Vector3d(1, 2, 3).normalized()).toRotationMatrix();
  nudge.translation() = centre - nudge.linear() * centre + Eigen::Vector3d(2, 0, 0);
  const IcpResult r2 = refine_icp(s.bone[1], s.bone[0], nudge * truth, o);
  const double rot2 = rotation_error_deg(r2.pose, truth), trans2 = translation_error_mm(r2.pose, truth);
  print("pass 2 -> pass 1 from truth + 1.5 deg, 2 mm", r2, rot2, trans2);
  ASSERT_TRUE(r2.converged) << (r2.diagnostics.empty() ? "" : r2.diagnostics[0].message);
  EXPECT_LT(rot2, 0.01);
  EXPECT_LT((r2.pose * c2 - truth * c2).norm(), 0.01);
  EXPECT_LT(trans2, 0.025);
}

TEST(Icp, ACloudAndAMovedCopyOfItselfGiveTheExactInverse) {
  const Scene& s = scene();
  const PointCloud& cloud = s.bone[0];
  const Eigen::Vector3d centre = cloud.P.colwise().mean().transpose();
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = Eigen::AngleAxisd(1.0 * kPi / 180, Eigen::Vector3d(-2, 1, 0.5).normalized()).toRotationMatrix();
  T.translation() = centre - T.linear() * centre + Eigen::Vector3d(1.0, -1.5, 0.8);
  const PointCloud copy = moved(cloud, T);
  IcpOptions o;
  o.moving_step = 3;
  o.max_correspondence_distance_mm = 10.0;
  const IcpResult r = refine_icp(copy, cloud, Eigen::Isometry3d::Identity(), o);
  const Eigen::Isometry3d expected = T.inverse();
  const double rot = rotation_error_deg(r.pose, expected), trans = translation_error_mm(r.pose, expected);
  print("moved copy -> original", r, rot, trans);
  ASSERT_TRUE(r.converged) << (r.diagnostics.empty() ? "" : r.diagnostics[0].message);
  EXPECT_LT(rot, 1e-9);
  EXPECT_LT(trans, 1e-9);
  EXPECT_LT(r.rms_mm, 1e-9);
  EXPECT_NEAR(r.overlap_fraction, 1.0, 1e-12);
}

TEST(Icp, CloudsOneMetreApartFailClearly) {
  const Scene& s = scene();
  Eigen::Isometry3d far = Eigen::Isometry3d::Identity();
  far.translation() = Eigen::Vector3d(1000, 0, 0);
  IcpOptions o;
  o.moving_step = 8;
  const IcpResult r = refine_icp(moved(s.bone[0], far), s.bone[0], Eigen::Isometry3d::Identity(), o);
  EXPECT_FALSE(r.converged);
  ASSERT_FALSE(r.diagnostics.empty());
  EXPECT_EQ(r.diagnostics[0].code, "recon.icp.no_overlap");
  EXPECT_NE(r.diagnostics[0].message.find("do not overlap"), std::string::npos) << r.diagnostics[0].message;
  EXPECT_EQ(r.iterations, 0);

  // A too tight iteration budget is a failure too, not a pose.
  IcpOptions one = o;
  one.max_iterations = 1;
  const Eigen::Isometry3d truth = first_pass_from_second(s);
  Eigen::Isometry3d nudge = Eigen::Isometry3d::Identity();
  nudge.translation() = Eigen::Vector3d(0, 2, 0);
  const IcpResult r1 = refine_icp(s.bone[1], s.bone[0], nudge * truth, one);
  EXPECT_FALSE(r1.converged);
  ASSERT_FALSE(r1.diagnostics.empty());
  EXPECT_EQ(r1.diagnostics[0].code, "recon.icp.not_converged");
}

TEST(Icp, IsDeterministic) {
  const Scene& s = scene();
  const Eigen::Isometry3d truth = first_pass_from_second(s);
  Eigen::Isometry3d nudge = Eigen::Isometry3d::Identity();
  nudge.linear() = Eigen::AngleAxisd(0.5 * kPi / 180, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  for (const IcpLoss loss : {IcpLoss::Tukey, IcpLoss::Huber}) {
    IcpOptions o;
    o.moving_step = 6;
    o.loss = loss;
    o.trim_fraction = 0.1;
    o.max_correspondence_distance_mm = 10;
    const IcpResult a = refine_icp(s.bone[1], s.bone[0], nudge * truth, o);
    const IcpResult b = refine_icp(s.bone[1], s.bone[0], nudge * truth, o);
    ASSERT_TRUE(a.converged) << to_string(loss);
    EXPECT_EQ(std::memcmp(a.pose.matrix().data(), b.pose.matrix().data(), sizeof(double) * 16), 0);
    EXPECT_EQ(a.iterations, b.iterations);
    EXPECT_EQ(std::memcmp(&a.rms_mm, &b.rms_mm, sizeof(double)), 0);
    EXPECT_EQ(a.n_inliers, b.n_inliers);
    ASSERT_EQ(a.history.size(), b.history.size());
    for (std::size_t k = 0; k < a.history.size(); ++k)
      EXPECT_EQ(std::memcmp(&a.history[k].rotation_step_rad, &b.history[k].rotation_step_rad, sizeof(double)), 0);
    std::printf("[ icp      ] %s, trim 0.1, step 6: rotation error %.3g deg, translation error %.3g mm, %d iterations\n",
                std::string(to_string(loss)).c_str(), rotation_error_deg(a.pose, truth),
                translation_error_mm(a.pose, truth), a.iterations);
  }
}

std::string error_of(const std::function<void()>& f) {
  try {
    f();
  } catch (const InvalidInput& e) {
    return e.what();
  } catch (const std::exception& e) {
    return std::string("(wrong exception) ") + e.what();
  }
  return "(no error thrown)";
}

TEST(Icp, BadInputGetsClearMessages) {
  PointCloud good;
  good.P = Points3::Random(100, 3) * 10;
  good.N = Points3::Zero(100, 3);
  good.N.col(2).setOnes();
  const Eigen::Isometry3d I = Eigen::Isometry3d::Identity();
  const auto expect_message = [&](const std::function<void()>& f, const std::string& part) {
    const std::string message = error_of(f);
    EXPECT_NE(message.find(part), std::string::npos) << message;
  };
  expect_message([&] { refine_icp(PointCloud{}, good, I); }, "moving cloud is empty");
  expect_message([&] { refine_icp(good, PointCloud{}, I); }, "fixed cloud is empty");
  PointCloud no_normals = good;
  no_normals.N.resize(0, 3);
  expect_message([&] { refine_icp(good, no_normals, I); }, "fixed cloud has no normals");
  PointCloud nan_point = good;
  nan_point.P(7, 1) = std::numeric_limits<double>::quiet_NaN();
  expect_message([&] { refine_icp(nan_point, good, I); }, "moving cloud has a non-finite coordinate at point 7");
  PointCloud nan_normal = good;
  nan_normal.N(3, 0) = std::numeric_limits<double>::infinity();
  expect_message([&] { refine_icp(good, nan_normal, I); }, "fixed cloud has a non-finite normal at point 3");
  PointCloud zero_normal = good;
  zero_normal.N.row(5).setZero();
  expect_message([&] { refine_icp(good, zero_normal, I); }, "zero normal at point 5");
  PointCloud short_normals = good;
  short_normals.N.conservativeResize(50, 3);
  expect_message([&] { refine_icp(good, short_normals, I); }, "50 normals for 100 points");
  Eigen::Isometry3d bad_pose = I;
  bad_pose.translation().x() = std::numeric_limits<double>::quiet_NaN();
  expect_message([&] { refine_icp(good, good, bad_pose); }, "initial pose is not finite");
  Eigen::Isometry3d scaled = I;
  scaled.linear() *= 2;
  expect_message([&] { refine_icp(good, good, scaled); }, "not a rigid motion");
  IcpOptions o;
  o.max_correspondence_distance_mm = 0;
  expect_message([&] { refine_icp(good, good, I, o); },
                 "IcpOptions::max_correspondence_distance_mm must be a finite number > 0, got 0");
  o = {};
  o.moving_step = 0;
  expect_message([&] { refine_icp(good, good, I, o); }, "IcpOptions::moving_step");
  o = {};
  o.trim_fraction = 0.95;
  expect_message([&] { refine_icp(good, good, I, o); }, "IcpOptions::trim_fraction");
  EXPECT_THROW(refine_icp(PointCloud{}, good, I), InvalidInput);
}

// The creep of tests/sample/run_test.cpp (docs/recon.md, ICP "Stop"): three cleaned passes of a
// triaxial ellipsoid (20, 13, 10 mm) at 1.2 mm spacing, ICP from the true poses. With the robust
// scale re-estimated freely every iteration, pass 2's scale flipped between 0.032550 and
// 0.032582 mm and its pose with it by 1.6e-5 rad a step; capped by the previous scale, both settle.
TEST(Icp, TheRobustScaleCannotCreep) {
  const TriMesh bone = sim::make_ellipsoid(20, 13, 10, 5);
  sim::ScanSimOptions o;
  o.seed = 11;
  o.spacing_mm = 1.2;
  o.n_passes = 3;
  const sim::ScanSimResult scan = sim::simulate_scan(bone, o);
  std::vector<PointCloud> passes;
  PipelineOptions po;
  po.reconstruct = false;
  po.filter_outliers = false;
  po.joint_refinement = false;
  po.clean_options.min_foot_points = 3;
  for (int k = 0; k < 3; ++k) {
    passes.push_back(scan.passes[static_cast<std::size_t>(k)].cloud);
    po.initial_poses.push_back(scan.passes[0].pass_from_mesh * scan.passes[static_cast<std::size_t>(k)].mesh_from_pass);
  }
  po.initial_poses[0] = Eigen::Isometry3d::Identity();
  const PipelineResult pr = run_pipeline(passes, po);
  ASSERT_TRUE(pr.failed_stage.empty()) << pr.failure;
  for (std::size_t k = 1; k < 3; ++k) {
    ASSERT_TRUE(pr.alignment[k].icp.has_value());
    const IcpResult& r = *pr.alignment[k].icp;
    std::printf("[ icp      ] ellipsoid pass %zu from the truth: %d iterations, cycle period %d, last step %.3g rad, "
                "scale %.6f mm, rotation error %.4f deg\n",
                k + 1, r.iterations, r.cycle_period, r.history.back().rotation_step_rad, r.robust_scale_mm,
                rotation_error_deg(r.pose, po.initial_poses[k]));
    ASSERT_TRUE(r.converged);
    EXPECT_LT(r.iterations, 20);
    // The scale never grows, and the step that ends the run (or the cycle's amplitude) is far
    // below the 1.6e-5 rad of the free scale.
    for (std::size_t i = 1; i < r.history.size(); ++i)
      EXPECT_LE(r.history[i].robust_scale_mm, r.history[i - 1].robust_scale_mm) << "iteration " << i;
    for (std::size_t i = r.history.size() - std::min<std::size_t>(r.history.size(), 3); i < r.history.size(); ++i)
      EXPECT_LT(r.history[i].rotation_step_rad, 5e-6) << "iteration " << i;
  }
}

}  // namespace
}  // namespace osteon::recon
