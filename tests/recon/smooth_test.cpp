// Smoothing and normals (osteon/recon/smooth.h) on analytic shapes with exact truth: a noisy
// sphere (distance to the surface | |p| - R |, normal p / |p|) and a noisy cube (exact distance
// to the box surface; its 12 edges are the crests).
#include "osteon/recon/smooth.h"

#include <gtest/gtest.h>
#include <tbb/global_control.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <string>
#include <vector>

#include "osteon/core/error.h"
#include "osteon/core/rng.h"
#include "osteon/recon/pipeline.h"

namespace osteon::recon {
namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kRadius = 10.0;  // sphere [mm]
constexpr double kHalf = 10.0;    // cube half side [mm]

// n points evenly on the sphere (Fibonacci lattice), pushed along the normal by N(0, sigma);
// normals the true outward ones (as the virtual scanner gives them).
PointCloud noisy_sphere(int n, double sigma, std::uint64_t seed) {
  Rng rng(seed);
  PointCloud c;
  c.P.resize(n, 3);
  c.N.resize(n, 3);
  const double golden = kPi * (3.0 - std::sqrt(5.0));
  for (int i = 0; i < n; ++i) {
    const double z = 1.0 - (2.0 * i + 1.0) / n;
    const double r = std::sqrt(1.0 - z * z);
    const Eigen::Vector3d u(r * std::cos(golden * i), r * std::sin(golden * i), z);
    c.N.row(i) = u.transpose();
    c.P.row(i) = ((kRadius + sigma * rng.normal()) * u).transpose();
  }
  return c;
}

// The surface of the cube [-h, h]^3 on a grid of `spacing` per face (cell centres), pushed along
// the face normal by N(0, sigma); normals the face normals.
PointCloud noisy_cube(double spacing, double sigma, std::uint64_t seed) {
  Rng rng(seed);
  const int m = static_cast<int>(std::round(2 * kHalf / spacing));
  PointCloud c;
  c.P.resize(6 * m * m, 3);
  c.N.resize(6 * m * m, 3);
  Eigen::Index row = 0;
  for (int axis = 0; axis < 3; ++axis) {
    for (int side : {-1, 1}) {
      for (int a = 0; a < m; ++a) {
        for (int b = 0; b < m; ++b) {
          Eigen::Vector3d p, n = Eigen::Vector3d::Zero();
          p[axis] = side * (kHalf + sigma * rng.normal());
          p[(axis + 1) % 3] = -kHalf + (a + 0.5) * spacing;
          p[(axis + 2) % 3] = -kHalf + (b + 0.5) * spacing;
          n[axis] = side;
          c.P.row(row) = p.transpose();
          c.N.row(row) = n.transpose();
          ++row;
        }
      }
    }
  }
  return c;
}

// Signed distance to the cube's surface [mm], negative inside.
double cube_signed_distance(const Eigen::Vector3d& p) {
  const Eigen::Vector3d q = p.cwiseAbs() - Eigen::Vector3d::Constant(kHalf);
  if ((q.array() <= 0).all()) return q.maxCoeff();
  return q.cwiseMax(0.0).norm();
}

// Distance of the truth position of a cube sample to the nearest edge, from its two smallest
// face distances (|x| - h for the two coordinates closest to the boundary).
double edge_distance(const Eigen::Vector3d& p) {
  Eigen::Vector3d gaps = (Eigen::Vector3d::Constant(kHalf) - p.cwiseAbs()).cwiseAbs();
  std::sort(gaps.data(), gaps.data() + 3);
  return std::hypot(gaps[0], gaps[1]);
}

double sphere_rms(const Points3& P) {
  double sq = 0;
  for (Eigen::Index i = 0; i < P.rows(); ++i) sq += std::pow(P.row(i).norm() - kRadius, 2);
  return std::sqrt(sq / static_cast<double>(P.rows()));
}

struct CrestStats {
  double mean = 0, max = 0, signed_mean = 0, face_rms = 0, face_signed_mean = 0;
  int n = 0;
};

// Points whose noise-free position lies within `band` of an edge (and at least 2 mm from every
// corner): mean and max distance to the cube. face_rms: RMS over the points farther than 2 mm
// from every edge.
CrestStats crest_stats(const Points3& P, const Points3& truth, double band) {
  CrestStats s;
  double face_sq = 0;
  int n_face = 0;
  for (Eigen::Index i = 0; i < P.rows(); ++i) {
    const Eigen::Vector3d t = truth.row(i).transpose();
    const double e = edge_distance(t);
    const double sd = cube_signed_distance(P.row(i).transpose()), d = std::abs(sd);
    Eigen::Vector3d gaps = (Eigen::Vector3d::Constant(kHalf) - t.cwiseAbs()).cwiseAbs();
    std::sort(gaps.data(), gaps.data() + 3);
    if (e < band && gaps[2] > 2.0) {
      s.mean += d;
      s.signed_mean += sd;
      s.max = std::max(s.max, d);
      ++s.n;
    } else if (e > 2.0) {
      face_sq += d * d;
      s.face_signed_mean += sd;
      ++n_face;
    }
  }
  s.mean /= std::max(1, s.n);
  s.signed_mean /= std::max(1, s.n);
  s.face_signed_mean /= std::max(1, n_face);
  s.face_rms = std::sqrt(face_sq / std::max(1, n_face));
  return s;
}

// The cube's noise-free sample positions (same grid, no noise).
Points3 cube_truth(double spacing) { return noisy_cube(spacing, 0.0, 1).P; }

TEST(Smooth, NoisySphereRmsDistanceDrops) {
  const PointCloud c = noisy_sphere(8000, 0.05, 3);  // spacing about 0.4 mm
  const double before = sphere_rms(c.P);
  SmoothOptions jet;
  jet.method = SmoothMethod::Jet;
  const SmoothResult rj = smooth_point_cloud(c, jet);
  SmoothOptions bil;
  bil.method = SmoothMethod::Bilateral;
  const SmoothResult rb = smooth_point_cloud(c, bil);
  const double after_jet = sphere_rms(rj.cloud.P), after_bil = sphere_rms(rb.cloud.P);
  const auto signed_mean = [](const Points3& P) {
    double sum = 0;
    for (Eigen::Index i = 0; i < P.rows(); ++i) sum += P.row(i).norm() - kRadius;
    return sum / static_cast<double>(P.rows());
  };
  bil.iterations = 3;
  const SmoothResult rb3 = smooth_point_cloud(c, bil);
  std::printf("[ smooth   ] sphere R 10 mm, 8000 points, sigma 0.05 mm: RMS %.4f -> jet %.4f (x%.2f, bias %+.4f mm, "
              "%.3f s), bilateral %.4f (x%.2f, bias %+.4f mm, %.3f s), bilateral x3 %.4f (bias %+.4f mm); jet mean move "
              "%.4f mm, max %.4f mm\n",
              before, after_jet, before / after_jet, signed_mean(rj.cloud.P), rj.time_s, after_bil, before / after_bil,
              signed_mean(rb.cloud.P), rb.time_s, sphere_rms(rb3.cloud.P), signed_mean(rb3.cloud.P),
              rj.mean_displacement_mm, rj.max_displacement_mm);
  EXPECT_NEAR(before, 0.05, 0.003);
  // Measured x2.52 (jet, k 24) and x2.46 (bilateral, k 24, once).
  EXPECT_LT(after_jet, before / 2.2);
  EXPECT_LT(after_bil, before / 2.0);
  // Jet is unbiased on the sphere; bilateral projects onto the neighbours' tangent planes, which
  // lie outside a convex surface: it inflates by about mean d^2 / 2R per pass (measured +0.014
  // mm once, +0.043 mm after 3 passes at R 10 mm, k 24).
  EXPECT_LT(std::abs(signed_mean(rj.cloud.P)), 0.002);
  EXPECT_GT(signed_mean(rb.cloud.P), 0.005);
  EXPECT_GT(signed_mean(rb3.cloud.P), 2 * signed_mean(rb.cloud.P));
  EXPECT_EQ(rj.n_input, 8000);
  EXPECT_GT(rj.n_moved, 7900);
  EXPECT_NEAR(rj.mean_displacement_mm, 0.04, 0.01);  // E|N(0, 0.05)| = 0.0399
  EXPECT_GE(rj.max_displacement_mm, rj.mean_displacement_mm);
  // Jet leaves normals alone; bilateral's stay unit and outward.
  EXPECT_EQ(rj.cloud.N, c.N);
  for (Eigen::Index i = 0; i < rb3.cloud.N.rows(); ++i) {
    ASSERT_NEAR(rb3.cloud.N.row(i).norm(), 1.0, 1e-9);
    ASSERT_GT(rb3.cloud.N.row(i).dot(rb3.cloud.P.row(i).normalized()), 0.99);
  }
  EXPECT_EQ(rb3.iteration_mean_sq_move_mm2.size(), 3u);
}

// The crest test: the noisy cube with the true face normals (as the virtual scanner, and a
// scanner's range-grid normals, give them: sharp across an edge). The crest points are the
// samples 0.2 mm (half a spacing) from an edge, at least 2 mm from every corner.
TEST(Smooth, BilateralKeepsCubeCrestsWhereJetRoundsThem) {
  const double spacing = 0.4, sigma = 0.03;
  const PointCloud noisy = noisy_cube(spacing, sigma, 5);
  const Points3 truth = cube_truth(spacing);
  SmoothOptions jet;
  jet.method = SmoothMethod::Jet;
  const SmoothResult rj = smooth_point_cloud(noisy, jet);
  SmoothOptions bil;
  bil.method = SmoothMethod::Bilateral;
  const SmoothResult rb = smooth_point_cloud(noisy, bil);
  const double band = 0.3;
  const CrestStats s0 = crest_stats(noisy.P, truth, band), sj = crest_stats(rj.cloud.P, truth, band),
                   sb = crest_stats(rb.cloud.P, truth, band);
  // The same with normals re-estimated from the noisy points (PCA, k 18): blended across the
  // crest, they no longer separate the faces (printed, for docs/recon.md).
  NormalOptions no;
  no.method = NormalMethod::Pca;
  const SmoothResult rp = smooth_point_cloud(estimate_normals(noisy, no).cloud, bil);
  const CrestStats sp = crest_stats(rp.cloud.P, truth, band);
  std::printf("[ smooth   ] cube crests (%d points 0.2 mm from an edge): distance to the cube mean / signed mean / "
              "max [mm]: noisy %.4f / %+.4f / %.4f, jet %.4f / %+.4f / %.4f, bilateral %.4f / %+.4f / %.4f, bilateral "
              "on PCA normals %.4f / %+.4f / %.4f; faces RMS: %.4f, %.4f, %.4f, %.4f; %.3f s, %.3f s\n",
              s0.n, s0.mean, s0.signed_mean, s0.max, sj.mean, sj.signed_mean, sj.max, sb.mean, sb.signed_mean, sb.max,
              sp.mean, sp.signed_mean, sp.max, s0.face_rms, sj.face_rms, sb.face_rms, sp.face_rms, rj.time_s, rb.time_s);
  ASSERT_EQ(s0.n, 960);
  // Jet rounds the crest: its crest points move inside, on average, by several times what
  // bilateral leaves.
  EXPECT_LT(sj.signed_mean, -0.01);
  EXPECT_LT(std::abs(sb.signed_mean), 0.3 * std::abs(sj.signed_mean));
  // Bilateral keeps it: the crest points end nearer the cube than the noisy ones and than jet's.
  EXPECT_LT(sb.mean, 0.6 * s0.mean);
  EXPECT_LT(sb.mean, sj.mean);
  EXPECT_LT(sb.max, 0.6 * s0.max);
  // Both smooth the flat faces.
  EXPECT_LT(sj.face_rms, 0.5 * s0.face_rms);
  EXPECT_LT(sb.face_rms, 0.5 * s0.face_rms);
}

TEST(Normals, SphereEstimatedWithoutNormalsAreTrueAndOutward) {
  PointCloud c = noisy_sphere(6000, 0.02, 7);
  const Points3 truth = c.N;
  c.N.resize(0, 3);
  for (NormalMethod method : {NormalMethod::Pca, NormalMethod::Jet}) {
    NormalOptions o;
    o.method = method;
    const NormalResult r = estimate_normals(c, o);  // orientation auto -> mst, then outward
    double worst = 0, sum = 0;
    int inward = 0;
    for (Eigen::Index i = 0; i < c.P.rows(); ++i) {
      const double dot = r.cloud.N.row(i).dot(truth.row(i));
      if (dot < 0) ++inward;
      const double deg = std::acos(std::clamp(dot, -1.0, 1.0)) * 180.0 / kPi;
      worst = std::max(worst, deg);
      sum += deg;
    }
    std::printf("[ normals  ] sphere, %s + mst: mean %.3f deg, max %.3f deg from the truth, %d inward, %lld "
                "unoriented, flipped outward %d, %.3f s\n",
                std::string(to_string(method)).c_str(), sum / c.P.rows(), worst, inward,
                static_cast<long long>(r.n_unoriented), r.flipped_outward ? 1 : 0, r.time_s);
    EXPECT_EQ(inward, 0);
    EXPECT_EQ(r.n_unoriented, 0);
    EXPECT_LT(sum / c.P.rows(), 2.0);
    EXPECT_LT(worst, 8.0);
    EXPECT_TRUE(std::isnan(r.mean_change_deg));
  }
}

TEST(Normals, ExistingOrientationAndOutwardRule) {
  PointCloud c = noisy_sphere(3000, 0.02, 9);
  // Existing: re-estimated normals agree in sign with the given ones.
  NormalOptions o;
  o.method = NormalMethod::Pca;
  const NormalResult r = estimate_normals(c, o);
  for (Eigen::Index i = 0; i < c.P.rows(); ++i) ASSERT_GT(r.cloud.N.row(i).dot(c.N.row(i)), 0.9);
  EXPECT_FALSE(r.flipped_outward);
  EXPECT_LT(r.mean_change_deg, 3.0);
  EXPECT_EQ(r.n_changed_over_30_deg, 0);
  // Keep with every normal inward: the outward rule flips them all, and only with outward on.
  PointCloud inward = c;
  inward.N = -2.0 * c.N;  // not unit: normalised
  NormalOptions keep;
  const NormalResult k = estimate_normals(inward, keep);
  EXPECT_TRUE(k.flipped_outward);
  EXPECT_LT((k.cloud.N - c.N).cwiseAbs().maxCoeff(), 1e-12);
  keep.outward = false;
  const NormalResult k2 = estimate_normals(inward, keep);
  EXPECT_FALSE(k2.flipped_outward);
  EXPECT_LT((k2.cloud.N + c.N).cwiseAbs().maxCoeff(), 1e-12);
}

TEST(Smooth, SameResultForAnyThreadCount) {
  const PointCloud c = noisy_sphere(4000, 0.05, 11);
  PointCloud no_normals = c;
  no_normals.N.resize(0, 3);
  std::vector<SmoothResult> jet, bil;
  std::vector<NormalResult> mst;
  for (int threads : {1, 2, 4}) {
    tbb::global_control limit(tbb::global_control::max_allowed_parallelism, static_cast<std::size_t>(threads));
    SmoothOptions o;
    o.method = SmoothMethod::Jet;
    jet.push_back(smooth_point_cloud(c, o));
    o.method = SmoothMethod::Bilateral;
    o.iterations = 2;
    bil.push_back(smooth_point_cloud(c, o));
    NormalOptions no;
    no.method = NormalMethod::Jet;
    mst.push_back(estimate_normals(no_normals, no));
  }
  for (std::size_t i = 1; i < jet.size(); ++i) {
    EXPECT_EQ(jet[i].cloud.P, jet[0].cloud.P);
    EXPECT_EQ(bil[i].cloud.P, bil[0].cloud.P);
    EXPECT_EQ(bil[i].cloud.N, bil[0].cloud.N);
    EXPECT_EQ(mst[i].cloud.N, mst[0].cloud.N);
  }
}

template <class F>
void expect_invalid(F&& f, const std::string& needle) {
  try {
    f();
    ADD_FAILURE() << "no InvalidInput; expected one mentioning '" << needle << "'";
  } catch (const InvalidInput& e) {
    EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
  }
}

TEST(Smooth, BadOptionsAndInputNameTheProblem) {
  const PointCloud c = noisy_sphere(200, 0.05, 13);
  const auto smooth_with = [&](auto change) {
    SmoothOptions o;
    o.method = SmoothMethod::Jet;
    change(o);
    return [o, &c] { smooth_point_cloud(c, o); };
  };
  expect_invalid(smooth_with([](SmoothOptions& o) { o.k = 2; }), "SmoothOptions::k must be an integer >= 3, got 2");
  expect_invalid(smooth_with([](SmoothOptions& o) { o.k = 5; }), "SmoothOptions::k must be >= 6");
  expect_invalid(smooth_with([](SmoothOptions& o) { o.radius_mm = -1; }), "SmoothOptions::radius_mm");
  expect_invalid(smooth_with([](SmoothOptions& o) { o.radius_mm = std::nan(""); }), "SmoothOptions::radius_mm");
  expect_invalid(smooth_with([](SmoothOptions& o) { o.sharpness_angle_deg = 90; }), "SmoothOptions::sharpness_angle_deg");
  expect_invalid(smooth_with([](SmoothOptions& o) { o.sharpness_angle_deg = std::nan(""); }),
                 "SmoothOptions::sharpness_angle_deg");
  expect_invalid(smooth_with([](SmoothOptions& o) { o.iterations = 0; }), "SmoothOptions::iterations");
  expect_invalid(smooth_with([](SmoothOptions& o) { o.jet_degree = 5; }), "SmoothOptions::jet_degree");
  expect_invalid(smooth_with([](SmoothOptions& o) { o.k = 500; }), "fewer than k = 500");
  expect_invalid([] { smooth_point_cloud(PointCloud{}, SmoothOptions{}); }, "empty");
  expect_invalid([] { estimate_normals(PointCloud{}, NormalOptions{}); }, "empty");
  PointCloud bare = c;
  bare.N.resize(0, 3);
  SmoothOptions bil;
  bil.method = SmoothMethod::Bilateral;
  expect_invalid([&] { smooth_point_cloud(bare, bil); }, "needs oriented normals");
  PointCloud zero = c;
  zero.N.row(7).setZero();
  expect_invalid([&] { smooth_point_cloud(zero, bil); }, "point 7 has zero length");
  PointCloud nan = c;
  nan.P(3, 1) = std::nan("");
  expect_invalid([&] { smooth_point_cloud(nan, bil); }, "smooth_point_cloud");
  NormalOptions no;
  no.k = 2;
  expect_invalid([&] { estimate_normals(c, no); }, "NormalOptions::k must be an integer >= 3, got 2");
  expect_invalid([&] { estimate_normals(bare, NormalOptions{}); }, "keep needs normals");
  no.k = 18;
  no.method = NormalMethod::Pca;
  no.orientation = NormalOrientation::Existing;
  expect_invalid([&] { estimate_normals(bare, no); }, "orientation existing needs normals");
  // none: the cloud unchanged.
  const SmoothResult none = smooth_point_cloud(c, SmoothOptions{});
  EXPECT_EQ(none.cloud.P, c.P);
  EXPECT_EQ(none.n_moved, 0);
  SmoothOptions parsed;
  EXPECT_TRUE(parse_smooth_method("bilateral", parsed.method));
  EXPECT_EQ(parsed.method, SmoothMethod::Bilateral);
  EXPECT_FALSE(parse_smooth_method("mls", parsed.method));
}

// The pipeline's optional stage between the outlier filter and Poisson.
TEST(Smooth, PipelineRunsTheStageBeforePoisson) {
  const PointCloud c = noisy_sphere(3000, 0.05, 15);
  PipelineOptions o;
  o.clean = false;
  o.filter_outliers = false;
  o.reconstruct = false;
  std::vector<std::string> stages;
  const PipelineResult plain = run_pipeline({c}, o);
  EXPECT_FALSE(plain.smoothing.has_value());
  EXPECT_FALSE(plain.normals.has_value());
  EXPECT_EQ(plain.cloud.P, c.P);
  o.smooth_options.method = SmoothMethod::Jet;
  o.normal_options.method = NormalMethod::Pca;
  const PipelineResult r = run_pipeline({c}, o, {}, [&](std::string_view s, const PipelineResult&) { stages.emplace_back(s); });
  ASSERT_TRUE(r.smoothing.has_value());
  ASSERT_TRUE(r.normals.has_value());
  EXPECT_LT(sphere_rms(r.cloud.P), sphere_rms(c.P) / 2.0);
  EXPECT_EQ(r.cloud.P, r.normals->cloud.P);
  EXPECT_EQ(r.cloud.N, r.normals->cloud.N);
  EXPECT_EQ(stages, (std::vector<std::string>{"align", "merge", "filter", "smooth"}));
  o.smooth_options.k = 1;
  expect_invalid([&] { run_pipeline({c}, o); }, "SmoothOptions::k");
}

}  // namespace
}  // namespace osteon::recon
