#include "osteon/recon/clean.h"

#include <gtest/gtest.h>

#include <array>
#include <cmath>
#include <cstdio>
#include <functional>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "osteon/core/error.h"
#include "osteon/core/io.h"
#include "osteon/core/rng.h"
#include "osteon/sim/virtual_scanner.h"
#include "test_paths.h"

namespace osteon::recon {
namespace {

constexpr double kPi = 3.14159265358979323846;

// Two passes of a bundled bone through the virtual scanner (defaults but the spacing: coarse
// enough for a test that takes seconds), simulated once per test program.
const sim::ScanSimResult& scan_of(const std::string& bone, double spacing_mm) {
  static std::map<std::string, std::unique_ptr<sim::ScanSimResult>> cache;
  const std::string key = bone + "@" + std::to_string(spacing_mm);
  auto& slot = cache[key];
  if (!slot) {
    const TriMesh mesh = read_mesh(test::fixture_path("bones/" + bone + ".ply"));
    sim::ScanSimOptions o;
    o.seed = 11;
    o.spacing_mm = spacing_mm;
    slot = std::make_unique<sim::ScanSimResult>(sim::simulate_scan(mesh, o));
  }
  return *slot;
}

// The clean options the tests use at a coarse point spacing: neighbourhoods of about
// 3 spacings.
CleanOptions options_for(double spacing_mm) {
  CleanOptions o;
  o.growth_radius_mm = std::max(1.5, 2.5 * spacing_mm);
  o.cluster_tolerance_mm = std::max(1.5, 2.5 * spacing_mm);
  return o;
}

// Per truth label (bone, slab, plasticine, outlier): points in the pass and points removed.
struct LabelTally {
  std::array<std::int64_t, 4> total{}, removed{};
  std::array<std::array<std::int64_t, kCleanRuleCount>, 4> by_rule{};
  double removed_fraction(sim::ScanLabel label) const {
    const int l = static_cast<int>(label);
    return total[l] == 0 ? 0.0 : static_cast<double>(removed[l]) / static_cast<double>(total[l]);
  }
};

LabelTally tally(const sim::ScanPass& pass, const CleanResult& r) {
  LabelTally t;
  for (std::size_t i = 0; i < pass.truth.label.size(); ++i) {
    const int l = pass.truth.label[i];
    ++t.total[l];
    if (r.removed_by[i] != static_cast<std::uint8_t>(CleanRule::Kept)) ++t.removed[l];
    ++t.by_rule[l][r.removed_by[i]];
  }
  return t;
}

std::string describe(const LabelTally& t, const CleanResult& r) {
  std::string out;
  const char* names[4] = {"bone", "slab", "plasticine", "outlier"};
  for (int l = 0; l < 4; ++l) {
    out += std::string(names[l]) + " " + std::to_string(t.removed[l]) + "/" + std::to_string(t.total[l]) + " removed (";
    for (int k = 1; k < kCleanRuleCount; ++k)
      out += std::string(to_string(static_cast<CleanRule>(k))) + " " + std::to_string(t.by_rule[l][k]) + " ";
    out += "); ";
  }
  out += std::to_string(r.blobs.size()) + " blobs; times slab " + std::to_string(r.slab_s) + " s, plasticine " +
         std::to_string(r.plasticine_s) + " s, clusters " + std::to_string(r.cluster_s) + " s, total " +
         std::to_string(r.total_s) + " s; RANSAC " + std::to_string(r.ransac_iterations) + " iterations; footprint " +
         std::to_string(r.slab_footprint_fraction);
  for (const Diagnostic& d : r.diagnostics) out += "; " + d.code + ": " + d.message;
  return out;
}

double angle_deg(const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  return std::atan2(a.cross(b).norm(), a.dot(b)) * 180.0 / kPi;
}

// The issue's acceptance bar: >= 99.9% of slab and plasticine removed, < 0.1% of bone lost.
void expect_clean(const std::string& bone, double spacing_mm) {
  const sim::ScanSimResult& scan = scan_of(bone, spacing_mm);
  for (const sim::ScanPass& pass : scan.passes) {
    const CleanResult r = clean_scan(pass.cloud, options_for(spacing_mm));
    const LabelTally t = tally(pass, r);
    const std::string what = bone + " pass " + std::to_string(pass.index + 1) + ": " + describe(t, r);
    std::printf("[ clean    ] %s\n", what.c_str());
    ASSERT_TRUE(r.slab_found) << what;
    ASSERT_GT(t.total[1], 1000) << what;
    ASSERT_GT(t.total[2], 200) << what;
    EXPECT_GE(t.removed_fraction(sim::ScanLabel::Slab), 0.999) << what;
    EXPECT_GE(t.removed_fraction(sim::ScanLabel::Plasticine), 0.999) << what;
    EXPECT_LT(t.removed_fraction(sim::ScanLabel::Bone), 0.001) << what;
    // The plane is the true slab plane, its normal toward the bone.
    EXPECT_LT(angle_deg(r.slab_normal, pass.slab_normal_pass), 0.01) << what;
    EXPECT_NEAR(r.slab_offset_mm, pass.slab_offset_mm, 0.005) << what;
    EXPECT_LT(r.slab_rms_mm, 0.1) << what;
    EXPECT_GE(r.slab_footprint_fraction, 0.99) << what;
    // No grown region leaked into the bone. (A blob whose junction with the bone is hidden
    // under it is a cluster of its own, removed by the small-cluster rule, not grown.)
    EXPECT_LE(r.blobs.size(), pass.blobs.size()) << what;
    for (const CleanBlob& blob : r.blobs) EXPECT_FALSE(blob.leaked) << what;
  }
}

TEST(CleanScan, TibiaPassesLoseNoBoneAndKeepNoSupport) {
  expect_clean("tibia_L_VHF", 1.0);
}

TEST(CleanScan, TalusPassesLoseNoBoneAndKeepNoSupport) {
  expect_clean("talus_L_VHF", 0.5);
}

// The scanner's default density (0.5 mm, about 1 million points per tibia pass) with the
// default options: the numbers docs/recon.md quotes. Slow for a unit test (about 10 s with the
// simulation), so run on demand: --gtest_also_run_disabled_tests.
TEST(CleanScan, DISABLED_TibiaAtDefaultDensityWithDefaultOptions) {
  const sim::ScanSimResult& scan = scan_of("tibia_L_VHF", 0.5);
  for (const sim::ScanPass& pass : scan.passes) {
    const CleanResult r = clean_scan(pass.cloud);
    const LabelTally t = tally(pass, r);
    const std::string what = "tibia_L_VHF (0.5 mm) pass " + std::to_string(pass.index + 1) + ": " + describe(t, r);
    std::printf("[ clean    ] %s\n", what.c_str());
    EXPECT_GE(t.removed_fraction(sim::ScanLabel::Slab), 0.999) << what;
    EXPECT_GE(t.removed_fraction(sim::ScanLabel::Plasticine), 0.999) << what;
    EXPECT_LT(t.removed_fraction(sim::ScanLabel::Bone), 0.001) << what;
  }
}

TEST(CleanScan, ReportsEveryRuleAndTheKeptPoints) {
  const sim::ScanPass& pass = scan_of("talus_L_VHF", 0.5).passes[0];
  PointCloud cloud = pass.cloud;
  cloud.scalars.push_back({"index", Eigen::VectorXd::LinSpaced(cloud.n_points(), 0, cloud.n_points() - 1)});
  const CleanResult r = clean_scan(cloud, options_for(0.5));
  EXPECT_EQ(r.n_input, cloud.n_points());
  std::int64_t sum = 0;
  for (std::int64_t count : r.n_by_rule) sum += count;
  EXPECT_EQ(sum, r.n_input);
  EXPECT_EQ(r.n_by_rule[0], r.n_kept);
  EXPECT_GT(r.n_by_rule[static_cast<int>(CleanRule::SlabBand)], 0);
  EXPECT_GT(r.n_by_rule[static_cast<int>(CleanRule::Plasticine)], 0);
  EXPECT_EQ(r.n_by_rule[static_cast<int>(CleanRule::Crop)], 0);
  ASSERT_EQ(r.kept.size(), static_cast<std::size_t>(r.n_kept));
  EXPECT_TRUE(std::is_sorted(r.kept.begin(), r.kept.end()));
  ASSERT_EQ(r.cloud.n_points(), r.n_kept);
  ASSERT_EQ(r.cloud.N.rows(), r.n_kept);
  ASSERT_EQ(r.cloud.scalars.size(), 1u);
  for (std::size_t k = 0; k < r.kept.size(); k += 97) {
    const Eigen::Index i = static_cast<Eigen::Index>(r.kept[k]);
    EXPECT_EQ(r.cloud.P.row(static_cast<Eigen::Index>(k)), cloud.P.row(i));
    EXPECT_EQ(r.cloud.scalars[0].values[static_cast<Eigen::Index>(k)], static_cast<double>(i));
  }
  EXPECT_GT(r.n_slab_inliers, pass.n_points_by_label[1] * 99 / 100);
  EXPECT_GT(r.ransac_iterations, 0);
  EXPECT_GE(r.n_clusters, 1);
  EXPECT_GE(r.n_bone_cluster_points, r.n_kept / 2);
  EXPECT_GE(r.total_s, r.slab_s);
  EXPECT_TRUE(r.diagnostics.empty());
}

TEST(CleanScan, IsDeterministicAndSeedInsensitive) {
  const sim::ScanPass& pass = scan_of("talus_L_VHF", 0.5).passes[1];
  CleanOptions o = options_for(0.5);
  const CleanResult a = clean_scan(pass.cloud, o);
  const CleanResult b = clean_scan(pass.cloud, o);
  EXPECT_EQ(a.removed_by, b.removed_by);
  EXPECT_EQ(a.slab_normal, b.slab_normal);
  EXPECT_EQ(a.slab_offset_mm, b.slab_offset_mm);
  EXPECT_EQ(a.ransac_iterations, b.ransac_iterations);
  EXPECT_EQ(a.n_by_rule, b.n_by_rule);
  // Another RANSAC seed draws other samples; the refined plane is the same to far below the noise.
  o.seed = 12345;
  const CleanResult c = clean_scan(pass.cloud, o);
  EXPECT_LT(angle_deg(a.slab_normal, c.slab_normal), 1e-3);
  EXPECT_NEAR(a.slab_offset_mm, c.slab_offset_mm, 1e-4);
  std::int64_t differ = 0;
  for (std::size_t i = 0; i < a.removed_by.size(); ++i) differ += a.removed_by[i] != c.removed_by[i];
  EXPECT_LE(differ, 5);
}

TEST(CleanScan, CropBoxRemovesWhatIsOutside) {
  const sim::ScanPass& pass = scan_of("talus_L_VHF", 0.5).passes[0];
  // A box around the bone in the pass frame: the bone's truth points, grown by 10 mm (so that
  // it holds some slab around the bone).
  BoundingBox bone_box;
  Points3 bone_points(pass.n_points_by_label[0], 3);
  Eigen::Index k = 0;
  for (std::size_t i = 0; i < pass.truth.label.size(); ++i)
    if (pass.truth.label[i] == 0) bone_points.row(k++) = pass.cloud.P.row(static_cast<Eigen::Index>(i));
  bone_box = bounding_box(bone_points);
  CleanOptions o = options_for(0.5);
  o.crop_box = CropBox{bone_box.min_mm.array() - 10.0, bone_box.max_mm.array() + 10.0};
  const CleanResult r = clean_scan(pass.cloud, o);
  std::int64_t outside = 0;
  for (Eigen::Index i = 0; i < pass.cloud.n_points(); ++i) {
    const Eigen::Vector3d p = pass.cloud.P.row(i).transpose();
    const bool out = (p.array() < o.crop_box->min_mm.array()).any() || (p.array() > o.crop_box->max_mm.array()).any();
    outside += out;
    if (out) {
      EXPECT_EQ(r.removed_by[static_cast<std::size_t>(i)], static_cast<std::uint8_t>(CleanRule::Crop));
    }
  }
  EXPECT_GT(outside, 0);
  EXPECT_EQ(r.n_by_rule[static_cast<int>(CleanRule::Crop)], outside);
  const LabelTally t = tally(pass, r);
  EXPECT_LT(t.removed_fraction(sim::ScanLabel::Bone), 0.001) << describe(t, r);
  EXPECT_GE(t.removed_fraction(sim::ScanLabel::Plasticine), 0.999) << describe(t, r);
}

TEST(CleanScan, ABoneOnlyCloudHasNoSlabAndKeepsTheBone) {
  const sim::ScanPass& pass = scan_of("talus_L_VHF", 0.5).passes[0];
  PointCloud bone;
  std::vector<Eigen::Index> rows;
  for (std::size_t i = 0; i < pass.truth.label.size(); ++i)
    if (pass.truth.label[i] == 0) rows.push_back(static_cast<Eigen::Index>(i));
  bone.P.resize(static_cast<Eigen::Index>(rows.size()), 3);
  bone.N.resize(static_cast<Eigen::Index>(rows.size()), 3);
  for (std::size_t k = 0; k < rows.size(); ++k) {
    bone.P.row(static_cast<Eigen::Index>(k)) = pass.cloud.P.row(rows[k]);
    bone.N.row(static_cast<Eigen::Index>(k)) = pass.cloud.N.row(rows[k]);
  }
  // Its flattest face holds more than min_slab_fraction of the points, but does not reach under
  // the bone.
  const CleanResult r = clean_scan(bone, options_for(0.5));
  EXPECT_FALSE(r.slab_found) << r.n_slab_inliers << " inliers, footprint " << r.slab_footprint_fraction;
  EXPECT_LT(r.slab_footprint_fraction, 0.6);
  std::printf("[ clean    ] bone-only talus: best plane %lld inliers, footprint fraction %g\n",
              static_cast<long long>(r.n_slab_inliers), r.slab_footprint_fraction);
  ASSERT_FALSE(r.diagnostics.empty());
  EXPECT_EQ(r.diagnostics[0].code, "recon.clean.no_slab");
  EXPECT_GE(r.n_kept, bone.n_points() * 999 / 1000);
}

std::string invalid_input_of(const std::function<void()>& f) {
  try {
    f();
  } catch (const InvalidInput& e) {
    return e.what();
  }
  return "(no InvalidInput thrown)";
}

TEST(CleanScan, BadInputGetsClearErrors) {
  PointCloud empty;
  EXPECT_NE(invalid_input_of([&] { clean_scan(empty); }).find("empty"), std::string::npos);

  // A slab with noise and nothing on it: no bone.
  PointCloud slab;
  slab.P.resize(40000, 3);
  slab.N.resize(40000, 3);
  Rng rng(3);
  for (Eigen::Index i = 0; i < slab.P.rows(); ++i) {
    slab.P.row(i) = Eigen::RowVector3d(rng.uniform(-100, 100), rng.uniform(-50, 50), 0.03 * rng.normal());
    slab.N.row(i) = Eigen::RowVector3d(0, 0, 1);
  }
  EXPECT_NE(invalid_input_of([&] { clean_scan(slab); }).find("no bone found"), std::string::npos);
  // The same with a few stray points above it: still no bone (the largest cluster is tiny).
  for (Eigen::Index i = 0; i < 20; ++i) slab.P(i * 1000, 2) = 5.0 + static_cast<double>(i);
  const std::string stray = invalid_input_of([&] { clean_scan(slab); });
  EXPECT_NE(stray.find("no bone found"), std::string::npos) << stray;
  EXPECT_NE(stray.find("min_bone_points"), std::string::npos) << stray;

  const sim::ScanPass& pass = scan_of("talus_L_VHF", 0.5).passes[0];
  PointCloud nan = pass.cloud;
  nan.P(17, 1) = std::nan("");
  EXPECT_NE(invalid_input_of([&] { clean_scan(nan); }).find("not finite"), std::string::npos);
  PointCloud no_normals = pass.cloud;
  no_normals.N.resize(0, 3);
  EXPECT_NE(invalid_input_of([&] { clean_scan(no_normals); }).find("needs normals"), std::string::npos);
  CleanOptions without = options_for(0.5);
  without.remove_plasticine = false;
  EXPECT_EQ(invalid_input_of([&] { clean_scan(no_normals, without); }), "(no InvalidInput thrown)");

  struct Case {
    const char* name;
    std::function<void(CleanOptions&)> spoil;
  };
  const std::vector<Case> cases = {
      {"plane_threshold_mm", [](CleanOptions& o) { o.plane_threshold_mm = 0; }},
      {"ransac_max_iterations", [](CleanOptions& o) { o.ransac_max_iterations = 0; }},
      {"ransac_probability", [](CleanOptions& o) { o.ransac_probability = 1; }},
      {"slab_margin_mm", [](CleanOptions& o) { o.slab_margin_mm = std::nan(""); }},
      {"foot_height_mm", [](CleanOptions& o) { o.foot_height_mm = 0.1; }},
      {"growth_radius_mm", [](CleanOptions& o) { o.growth_radius_mm = -1; }},
      {"smooth_angle_rad", [](CleanOptions& o) { o.smooth_angle_rad = 4; }},
      {"max_blob_fraction", [](CleanOptions& o) { o.max_blob_fraction = 0; }},
      {"cluster_tolerance_mm", [](CleanOptions& o) { o.cluster_tolerance_mm = 0; }},
      {"crop_box", [](CleanOptions& o) { o.crop_box = CropBox{Eigen::Vector3d(1, 0, 0), Eigen::Vector3d::Zero()}; }},
  };
  for (const Case& c : cases) {
    CleanOptions o;
    c.spoil(o);
    const std::string message = invalid_input_of([&] { clean_scan(pass.cloud, o); });
    EXPECT_NE(message.find(std::string("CleanOptions::") + c.name), std::string::npos) << message;
  }
}


}  // namespace
}  // namespace osteon::recon
