// NOT YET RUN (helper ran out of time at 04:03 UTC: compiled, never executed); run before trusting.
#include "osteon/recon/pipeline.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <memory>
#include <string>
#include <vector>

#include "osteon/core/error.h"
#include "osteon/core/io.h"
#include "osteon/core/topology.h"
#include "osteon/sim/virtual_scanner.h"
#include "pose_error.h"
#include "test_paths.h"

namespace osteon::recon {
namespace {

using test::rotation_error_deg;

// The VHF tibia, two virtual-scanner passes at 1 mm spacing (as tests/recon/icp_test.cpp: slab,
// plasticine, outliers, 35 um noise, random pass poses) with four landmarks carried into each
// pass frame; pass 2's landmarks moved by a fixed pattern of about 0.1 mm per axis (picking
// noise). Simulated once per test program.
struct Scene {
  sim::ScanSimResult scan;
  std::vector<PointCloud> passes;
  std::vector<LandmarkSet> marks;
  Eigen::Isometry3d truth;  // x_pass1 = truth * x_pass2
};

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
    LandmarkSet marks;
    marks.names = {"distal", "proximal", "medial", "anterior"};
    marks.P.resize(4, 3);
    marks.P << mesh.V.row(i_min_z), mesh.V.row(i_max_z), mesh.V.row(i_min_x), mesh.V.row(i_max_y);
    sim::ScanSimOptions o;
    o.seed = 17;
    o.spacing_mm = 1.0;
    s->scan = sim::simulate_scan(mesh, o, marks);
    for (int k = 0; k < 2; ++k) {
      const sim::ScanPass& pass = s->scan.passes[static_cast<std::size_t>(k)];
      s->passes.push_back(pass.cloud);
      s->marks.push_back({marks.names, pass.landmarks_pass_mm});
    }
    Points3 noise(4, 3);
    noise << 0.10, -0.05, 0.08, -0.07, 0.12, -0.03, 0.04, 0.06, -0.11, -0.09, -0.08, 0.05;
    s->marks[1].P += noise;
    s->truth = s->scan.passes[0].pass_from_mesh * s->scan.passes[1].mesh_from_pass;
  }
  return *s;
}

PipelineOptions alignment_only() {
  PipelineOptions o;
  o.reconstruct = false;
  o.pass_names = {"pass1.ply", "pass2.ply"};
  o.landmarks = scene().marks;
  return o;
}

struct PipelineRun {
  PipelineResult result;
  std::vector<std::pair<std::string, double>> progress;
  std::vector<std::string> stages;
};

// Landmarks + ICP, no surface: shared by the tests that only look at the alignment.
const PipelineRun& aligned() {
  static std::unique_ptr<PipelineRun> run;
  if (!run) {
    run = std::make_unique<PipelineRun>();
    PipelineRun& r = *run;
    r.result = run_pipeline(
        scene().passes, alignment_only(),
        [&r](std::string_view stage, double fraction) { r.progress.emplace_back(std::string(stage), fraction); },
        [&r](std::string_view stage, const PipelineResult&) { r.stages.emplace_back(stage); });
  }
  return *run;
}

TEST(Pipeline, TwoTibiaPassesWithLandmarksLandInTheFrameOfPassOne) {
  const Scene& s = scene();
  const PipelineRun& run = aligned();
  const PipelineResult& r = run.result;
  ASSERT_TRUE(r.failed_stage.empty()) << r.failure;
  ASSERT_EQ(r.alignment.size(), 2u);
  EXPECT_EQ(r.alignment[0].source, "reference");
  EXPECT_TRUE(r.alignment[0].first_from_pass.matrix().isIdentity(0));
  const PassAlignment& a = r.alignment[1];
  EXPECT_EQ(a.source, "landmarks");
  ASSERT_TRUE(a.converged);
  ASSERT_TRUE(a.landmarks && a.icp);
  EXPECT_EQ(a.landmarks->names.size(), 4u);
  // The bar: 0.01 degrees, and 0.01 mm at the bone (pass 2's cleaned centroid; the pose's
  // translation itself is measured at the pass origin, ~370 mm away, where the rotation's lever
  // arm dominates).
  const double rot = rotation_error_deg(a.first_from_pass, s.truth);
  const Eigen::Vector3d c2 = r.clean[1].cloud.P.colwise().mean().transpose();
  const double at_bone = (a.first_from_pass * c2 - s.truth * c2).norm();
  const double landmark_rot = rotation_error_deg(a.initial_pose, s.truth);
  std::printf("[ pipeline ] pass 2: landmarks %.3g deg off, after ICP %.3g deg and %.3g mm at the bone; ICP RMS %.4f mm, "
              "overlap %.3f, %d iterations\n",
              landmark_rot, rot, at_bone, a.icp->rms_mm, a.icp->overlap_fraction, a.icp->iterations);
  EXPECT_LT(rot, 0.01);
  EXPECT_LT(at_bone, 0.01);
  EXPECT_GT(landmark_rot, rot);  // ICP did refine

  // The merged cloud is both cleaned passes, pass 2 moved by its pose.
  ASSERT_EQ(r.merged_pass_sizes.size(), 2u);
  EXPECT_EQ(r.merged_pass_sizes[0], r.clean[0].n_kept);
  EXPECT_EQ(r.merged_pass_sizes[1], r.clean[1].n_kept);
  EXPECT_EQ(r.merged.n_points(), r.clean[0].n_kept + r.clean[1].n_kept);
  EXPECT_EQ(r.merged.P.row(0), r.clean[0].cloud.P.row(0));
  const Eigen::Vector3d moved = a.first_from_pass * Eigen::Vector3d(r.clean[1].cloud.P.row(0).transpose());
  EXPECT_LT((r.merged.P.row(r.clean[0].n_kept).transpose() - moved).norm(), 1e-12);
  // The filter removed a few outliers and fed the rest on.
  ASSERT_TRUE(r.outliers.has_value());
  EXPECT_GT(r.outliers->n_removed, 0);
  EXPECT_LT(r.outliers->n_removed, r.merged.n_points() / 50);
  EXPECT_EQ(r.cloud.n_points(), r.outliers->n_kept);
  EXPECT_FALSE(r.poisson.has_value());

  // Progress: every step announced once, fractions rising from 0 to 1, ending with "done".
  ASSERT_FALSE(run.progress.empty());
  EXPECT_EQ(run.progress.front().first, "clean pass 1");
  EXPECT_EQ(run.progress.front().second, 0.0);
  EXPECT_EQ(run.progress.back().first, "done");
  EXPECT_EQ(run.progress.back().second, 1.0);
  for (std::size_t i = 1; i < run.progress.size(); ++i) EXPECT_LT(run.progress[i - 1].second, run.progress[i].second);
  EXPECT_EQ(run.stages, (std::vector<std::string>{"clean", "align", "merge", "filter"}));
  EXPECT_EQ(r.timings.size(), 5u);  // clean x2, align pass 2, merge, filter
}

TEST(Pipeline, SameSeedSameResultWhateverTheThreadCount) {
  PipelineOptions o = alignment_only();
  o.threads = 1;
  const PipelineResult one = run_pipeline(scene().passes, o);
  const PipelineResult& two = aligned().result;
  ASSERT_TRUE(one.failed_stage.empty()) << one.failure;
  EXPECT_EQ(one.alignment[1].first_from_pass.matrix(), two.alignment[1].first_from_pass.matrix());
  EXPECT_EQ(one.cloud.P, two.cloud.P);
}

TEST(Pipeline, OnePassNeedsNoAlignment) {
  PipelineOptions o = alignment_only();
  o.landmarks.clear();
  o.filter_outliers = false;
  const std::vector<PointCloud> one = {scene().passes[0]};
  const PipelineResult r = run_pipeline(one, o);
  ASSERT_TRUE(r.failed_stage.empty()) << r.failure;
  ASSERT_EQ(r.alignment.size(), 1u);
  EXPECT_EQ(r.alignment[0].source, "reference");
  EXPECT_EQ(r.cloud.P, r.clean[0].cloud.P);
}

TEST(Pipeline, BadPassesAreNamed) {
  const Scene& s = scene();
  const auto message_of = [](const std::vector<PointCloud>& passes, const PipelineOptions& o) -> std::string {
    try {
      run_pipeline(passes, o);
    } catch (const InvalidInput& e) {
      return e.what();
    }
    return "no exception";
  };
  // A pass of support slab only (pass 1's slab points): cleaning leaves no bone.
  PointCloud slab;
  {
    const sim::ScanPass& pass = s.scan.passes[0];
    std::vector<std::int64_t> rows;
    for (std::size_t i = 0; i < pass.truth.label.size(); ++i)
      if (pass.truth.label[i] == static_cast<std::uint8_t>(sim::ScanLabel::Slab)) rows.push_back(static_cast<std::int64_t>(i));
    slab = select_points(pass.cloud, rows);
  }
  PipelineOptions o = alignment_only();
  std::string m = message_of({slab, s.passes[1]}, o);
  EXPECT_NE(m.find("pass 1 ('pass1.ply')"), std::string::npos) << m;
  EXPECT_NE(m.find("no bone found"), std::string::npos) << m;

  // No normals.
  PointCloud bare = s.passes[1];
  bare.N.resize(0, 3);
  m = message_of({s.passes[0], bare}, o);
  EXPECT_NE(m.find("pass 2 ('pass2.ply') has no normals"), std::string::npos) << m;

  // Landmark names that do not match pass 1's.
  o.landmarks[1].names = {"a", "b", "proximal", "d"};
  o.landmark_names = {"l1.csv", "l2.csv"};
  m = message_of(s.passes, o);
  EXPECT_NE(m.find("'l2.csv' and 'l1.csv' have 1 landmark names in common"), std::string::npos) << m;

  // Wrong counts.
  o = alignment_only();
  o.landmarks.pop_back();
  m = message_of(s.passes, o);
  EXPECT_NE(m.find("one landmark set per pass"), std::string::npos) << m;
  EXPECT_NE(message_of({}, alignment_only()).find("no scan passes"), std::string::npos);
}

TEST(Pipeline, PassesThatDoNotOverlapFailTheAlignNotAPose) {
  const Scene& s = scene();
  PipelineOptions o = alignment_only();
  o.landmarks.clear();
  Eigen::Isometry3d far = Eigen::Isometry3d::Identity();
  far.translation() = Eigen::Vector3d(1000, 0, 0);
  o.initial_poses = {Eigen::Isometry3d::Identity(), far};
  std::vector<std::string> stages;
  const PipelineResult r =
      run_pipeline(s.passes, o, {}, [&](std::string_view stage, const PipelineResult&) { stages.emplace_back(stage); });
  EXPECT_EQ(r.failed_stage, "align");
  EXPECT_NE(r.failure.find("pass 2 ('pass2.ply'): ICP onto pass 1 ('pass1.ply') failed"), std::string::npos) << r.failure;
  EXPECT_NE(r.failure.find("recon.icp.no_overlap"), std::string::npos) << r.failure;
  ASSERT_EQ(r.alignment.size(), 2u);
  EXPECT_FALSE(r.alignment[1].converged);
  EXPECT_EQ(r.merged.n_points(), 0);
  EXPECT_EQ(stages, (std::vector<std::string>{"clean"}));  // nothing after the clean stage was offered
}

}  // namespace
}  // namespace osteon::recon
