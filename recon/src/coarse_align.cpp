#include "detail/option_checks.h"
#include "osteon/recon/coarse_align.h"

#include <Eigen/Eigenvalues>
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <limits>
#include <string>
#include <vector>

#include "detail/kd_tree.h"
#include "detail/pcl_fpfh.h"
#include "osteon/core/error.h"
#include "osteon/core/rng.h"
#include "osteon/recon/align.h"
#include "osteon/recon/icp.h"

namespace osteon::recon {
namespace {

constexpr double kPi = 3.14159265358979323846;

using detail::number;

void require(bool ok, const char* name, const char* range, double value) {
  detail::require_option(ok, "CoarseAlignOptions", name, range, value);
}

void check_cloud(const PointCloud& cloud, const char* which) {
  const std::string prefix = std::string("recon::align_coarse: the ") + which + " cloud ";
  if (cloud.P.rows() == 0) throw InvalidInput(prefix + "is empty");
  for (Eigen::Index i = 0; i < cloud.P.rows(); ++i)
    if (!cloud.P.row(i).allFinite())
      throw InvalidInput(prefix + "has a non-finite coordinate at point " + std::to_string(i));
  if (cloud.has_normals()) {
    if (cloud.N.rows() != cloud.P.rows())
      throw InvalidInput(prefix + "has " + std::to_string(cloud.N.rows()) + " normals for " +
                         std::to_string(cloud.P.rows()) + " points");
    for (Eigen::Index i = 0; i < cloud.N.rows(); ++i)
      if (!cloud.N.row(i).allFinite())
        throw InvalidInput(prefix + "has a non-finite normal at point " + std::to_string(i));
  }
}

std::vector<std::int64_t> all_rows(Eigen::Index n) {
  std::vector<std::int64_t> rows(static_cast<std::size_t>(n));
  for (Eigen::Index i = 0; i < n; ++i) rows[static_cast<std::size_t>(i)] = i;
  return rows;
}

// The point spacing as refine_icp measures it: sqrt(pi / 8) times the median distance to the
// 8th nearest other point over up to 2000 evenly strided points.
double point_spacing(const Points3& P) {
  const detail::RadiusIndex index(P, all_rows(P.rows()));
  const Eigen::Index n = P.rows();
  const Eigen::Index stride = std::max<Eigen::Index>(1, n / 2000);
  std::vector<double> r8;
  std::vector<std::uint32_t> positions;
  std::vector<double> d_sq;
  for (Eigen::Index i = 0; i < n; i += stride) {
    index.nearest_k(P.row(i).transpose(), 9, positions, d_sq);
    if (d_sq.size() == 9) r8.push_back(std::sqrt(d_sq[8]));
  }
  if (r8.empty()) return 0;
  const std::size_t mid = r8.size() / 2;
  std::nth_element(r8.begin(), r8.begin() + static_cast<std::ptrdiff_t>(mid), r8.end());
  return std::sqrt(kPi / 8.0) * r8[mid];
}

// One downsampled cloud: voxel centroids (recentred on `origin` for PCL's float), unit normals.
struct Samples {
  Points3 P;  // [mm], in the input frame
  Points3 N;  // unit
  bool normals_from_scan = false;
  Eigen::Vector3d centroid = Eigen::Vector3d::Zero();
};

// Voxel grid of edge v anchored at the bounding box minimum: each occupied voxel gives the
// mean of its points and the normalised sum of their normals; voxels ordered by their integer
// key (deterministic, independent of the input order within a voxel up to float summation).
Samples voxel_downsample(const PointCloud& cloud, double v) {
  const Eigen::Index n = cloud.P.rows();
  const Eigen::RowVector3d lo = cloud.P.colwise().minCoeff();
  std::vector<std::array<std::int64_t, 4>> keys(static_cast<std::size_t>(n));
  for (Eigen::Index i = 0; i < n; ++i) {
    const Eigen::RowVector3d q = (cloud.P.row(i) - lo) / v;
    keys[static_cast<std::size_t>(i)] = {static_cast<std::int64_t>(std::floor(q.x())),
                                         static_cast<std::int64_t>(std::floor(q.y())),
                                         static_cast<std::int64_t>(std::floor(q.z())), i};
  }
  std::sort(keys.begin(), keys.end());
  Samples s;
  s.normals_from_scan = cloud.has_normals();
  std::vector<Eigen::Vector3d> P, N;
  for (std::size_t a = 0; a < keys.size();) {
    std::size_t b = a;
    Eigen::Vector3d sum = Eigen::Vector3d::Zero(), normal = Eigen::Vector3d::Zero();
    while (b < keys.size() && keys[b][0] == keys[a][0] && keys[b][1] == keys[a][1] && keys[b][2] == keys[a][2]) {
      const Eigen::Index i = keys[b][3];
      sum += cloud.P.row(i).transpose();
      if (s.normals_from_scan) {
        const Eigen::Vector3d m = cloud.N.row(i).transpose();
        const double length = m.norm();
        if (length > 1e-12) normal += m / length;
      }
      ++b;
    }
    if (!s.normals_from_scan || normal.norm() > 1e-9) {  // opposite normals in one voxel: drop it
      P.push_back(sum / static_cast<double>(b - a));
      N.push_back(s.normals_from_scan ? Eigen::Vector3d(normal.normalized()) : Eigen::Vector3d::Zero());
    }
    a = b;
  }
  s.P.resize(static_cast<Eigen::Index>(P.size()), 3);
  s.N.resize(static_cast<Eigen::Index>(P.size()), 3);
  for (std::size_t k = 0; k < P.size(); ++k) {
    s.P.row(static_cast<Eigen::Index>(k)) = P[k].transpose();
    s.N.row(static_cast<Eigen::Index>(k)) = N[k].transpose();
  }
  if (!P.empty()) s.centroid = s.P.colwise().mean().transpose();
  return s;
}

// PCA normals within radius_mm (at least the 8 nearest samples), oriented away from the centroid.
void estimate_normals(Samples& s, double radius_mm) {
  const detail::RadiusIndex index(s.P, all_rows(s.P.rows()));
  std::vector<std::uint32_t> found;
  std::vector<double> d_sq;
  for (Eigen::Index i = 0; i < s.P.rows(); ++i) {
    const Eigen::Vector3d p = s.P.row(i).transpose();
    index.within(p, radius_mm, found);
    if (found.size() < 9) index.nearest_k(p, 9, found, d_sq);
    Eigen::Vector3d mean = Eigen::Vector3d::Zero();
    for (const std::uint32_t j : found) mean += s.P.row(static_cast<Eigen::Index>(index.row(j))).transpose();
    mean /= static_cast<double>(found.size());
    Eigen::Matrix3d C = Eigen::Matrix3d::Zero();
    for (const std::uint32_t j : found) {
      const Eigen::Vector3d d = s.P.row(static_cast<Eigen::Index>(index.row(j))).transpose() - mean;
      C += d * d.transpose();
    }
    const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(C);
    Eigen::Vector3d n = eig.eigenvectors().col(0);
    if (n.dot(p - s.centroid) < 0) n = -n;
    s.N.row(i) = n.transpose();
  }
}

struct Match {
  std::int32_t m = 0, f = 0;  // rows of the moving and fixed samples
};

// Nearest neighbours in feature space (squared L2 over the 33 bins, float), brute force;
// ties go to the lower row. Each row is independent: the result does not depend on threads.
std::vector<std::int32_t> nearest_features(const detail::FpfhFeatures& from, const detail::FpfhFeatures& to) {
  const Eigen::Index n = from.H.rows(), m = to.H.rows();
  std::vector<std::int32_t> best(static_cast<std::size_t>(n), -1);
  tbb::parallel_for(tbb::blocked_range<Eigen::Index>(0, n, 64), [&](const tbb::blocked_range<Eigen::Index>& range) {
    for (Eigen::Index i = range.begin(); i < range.end(); ++i) {
      if (!from.valid[static_cast<std::size_t>(i)]) continue;
      float best_d = std::numeric_limits<float>::infinity();
      std::int32_t best_j = -1;
      for (Eigen::Index j = 0; j < m; ++j) {
        if (!to.valid[static_cast<std::size_t>(j)]) continue;
        const float d = (from.H.row(i) - to.H.row(j)).squaredNorm();
        if (d < best_d) {
          best_d = d;
          best_j = static_cast<std::int32_t>(j);
        }
      }
      best[static_cast<std::size_t>(i)] = best_j;
    }
  });
  return best;
}

double rotation_angle_deg(const Eigen::Matrix3d& R) {
  const double c = std::clamp((R.trace() - 1.0) / 2.0, -1.0, 1.0);
  return std::acos(c) * 180.0 / kPi;
}

struct Hypothesis {
  Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
  std::int64_t n_inliers = 0;   // matches explained
  std::int64_t iteration = 0;   // when it was drawn (tie-break)
  double overlap = 0, rms_mm = 0;  // after polishing
};

// The overlap of the moved moving samples with the fixed samples: the share within distance_mm
// of their nearest fixed sample with normals within 60 degrees, and their RMS distance.
void overlap(const Samples& moving, const Samples& fixed, const detail::RadiusIndex& fixed_index,
             const Eigen::Isometry3d& T, double distance_mm, double& fraction, double& rms_mm) {
  std::int64_t count = 0;
  double sum_sq = 0;
  const double max_sq = distance_mm * distance_mm;
  for (Eigen::Index i = 0; i < moving.P.rows(); ++i) {
    const Eigen::Vector3d p = T * Eigen::Vector3d(moving.P.row(i).transpose());
    std::uint32_t position = 0;
    double d_sq = 0;
    if (!fixed_index.nearest(p, position, d_sq) || d_sq > max_sq) continue;
    const Eigen::Vector3d n = T.linear() * Eigen::Vector3d(moving.N.row(i).transpose());
    if (n.dot(fixed.N.row(static_cast<Eigen::Index>(fixed_index.row(position)))) < 0.5) continue;
    ++count;
    sum_sq += d_sq;
  }
  fraction = static_cast<double>(count) / static_cast<double>(moving.P.rows());
  rms_mm = count > 0 ? std::sqrt(sum_sq / static_cast<double>(count)) : 0.0;
}

}  // namespace

void check_options(const CoarseAlignOptions& o) {
  const auto finite = [](double v) { return std::isfinite(v); };
  require(finite(o.voxel_mm) && o.voxel_mm >= 0, "voxel_mm", "a finite number >= 0", o.voxel_mm);
  require(finite(o.normal_radius_mm) && o.normal_radius_mm >= 0, "normal_radius_mm", "a finite number >= 0",
          o.normal_radius_mm);
  require(finite(o.feature_radius_mm) && o.feature_radius_mm >= 0, "feature_radius_mm", "a finite number >= 0",
          o.feature_radius_mm);
  require(o.max_iterations >= 1, "max_iterations", ">= 1", o.max_iterations);
  require(finite(o.inlier_distance_mm) && o.inlier_distance_mm >= 0, "inlier_distance_mm", "a finite number >= 0",
          o.inlier_distance_mm);
  require(o.target_points >= 100, "target_points", ">= 100", static_cast<double>(o.target_points));
  require(finite(o.edge_similarity) && o.edge_similarity > 0 && o.edge_similarity < 1, "edge_similarity",
          "in (0, 1)", o.edge_similarity);
  require(finite(o.min_overlap_fraction) && o.min_overlap_fraction >= 0 && o.min_overlap_fraction <= 1,
          "min_overlap_fraction", "in [0, 1]", o.min_overlap_fraction);
  require(finite(o.ambiguity_ratio) && o.ambiguity_ratio > 0 && o.ambiguity_ratio <= 1, "ambiguity_ratio",
          "in (0, 1]", o.ambiguity_ratio);
  require(finite(o.distinct_rotation_deg) && o.distinct_rotation_deg > 0, "distinct_rotation_deg",
          "a finite number > 0", o.distinct_rotation_deg);
  require(finite(o.distinct_distance_mm) && o.distinct_distance_mm >= 0, "distinct_distance_mm",
          "a finite number >= 0", o.distinct_distance_mm);
  require(o.n_hypotheses >= 1, "n_hypotheses", ">= 1", o.n_hypotheses);
  require(finite(o.min_match_fraction) && o.min_match_fraction >= 0 && o.min_match_fraction <= 1,
          "min_match_fraction", "in [0, 1]", o.min_match_fraction);
  require(finite(o.support_ambiguity_ratio) && o.support_ambiguity_ratio > 0 && o.support_ambiguity_ratio <= 1,
          "support_ambiguity_ratio", "in (0, 1]", o.support_ambiguity_ratio);
}

CoarseAlignResult align_coarse(const PointCloud& moving, const PointCloud& fixed, const CoarseAlignOptions& o) {
  const auto start = std::chrono::steady_clock::now();
  check_options(o);
  check_cloud(moving, "moving");
  check_cloud(fixed, "fixed");
  CoarseAlignResult result;
  const auto finish = [&]() -> CoarseAlignResult& {
    result.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    return result;
  };
  const auto fail = [&](const char* code, const std::string& message) -> CoarseAlignResult& {
    result.converged = false;
    result.fixed_from_moving = Eigen::Isometry3d::Identity();
    result.diagnostics.push_back({code, message});
    return finish();
  };
  if (moving.n_points() < 10 || fixed.n_points() < 10) {
    return fail("recon.coarse.too_few_points", "the moving cloud has " + std::to_string(moving.n_points()) +
                                                   " points and the fixed cloud " + std::to_string(fixed.n_points()) +
                                                   "; a coarse alignment needs at least 10 in each");
  }

  // Automatic scales: the voxel from the spacing and the (sampled) area of the larger cloud.
  result.moving_spacing_mm = point_spacing(moving.P);
  result.fixed_spacing_mm = point_spacing(fixed.P);
  const double s = std::max(result.moving_spacing_mm, result.fixed_spacing_mm);
  double v = o.voxel_mm;
  if (!(v > 0)) {
    const double area_mm2 = static_cast<double>(std::max(moving.n_points(), fixed.n_points())) * s * s;
    v = std::max(s, std::sqrt(area_mm2 / static_cast<double>(o.target_points)));
  }
  if (!(v > 0)) {
    return fail("recon.coarse.too_few_points", "the clouds have no measurable point spacing (all points coincide)");
  }

  Samples ms = voxel_downsample(moving, v), fs = voxel_downsample(fixed, v);
  if (!(o.voxel_mm > 0)) {
    // One correction: the area estimate n s^2 counts overlapping views twice.
    const double n_samples = static_cast<double>(std::max(ms.P.rows(), fs.P.rows()));
    const double corrected = std::max(s, v * std::sqrt(n_samples / static_cast<double>(o.target_points)));
    if (corrected != v) {
      v = corrected;
      ms = voxel_downsample(moving, v);
      fs = voxel_downsample(fixed, v);
    }
  }
  result.voxel_mm = v;
  result.normal_radius_mm = o.normal_radius_mm > 0 ? o.normal_radius_mm : 2.5 * v;
  result.feature_radius_mm = o.feature_radius_mm > 0 ? o.feature_radius_mm : 5.0 * v;
  result.inlier_distance_mm = o.inlier_distance_mm > 0 ? o.inlier_distance_mm : 1.5 * v;
  const double distinct_mm = o.distinct_distance_mm > 0 ? o.distinct_distance_mm : 5.0 * v;
  result.n_moving_samples = ms.P.rows();
  result.n_fixed_samples = fs.P.rows();
  if (ms.P.rows() < 10 || fs.P.rows() < 10) {
    return fail("recon.coarse.too_few_points",
                "after downsampling to " + number(v) + " mm voxels the moving cloud has " +
                    std::to_string(ms.P.rows()) + " samples and the fixed cloud " + std::to_string(fs.P.rows()) +
                    "; give a smaller CoarseAlignOptions::voxel_mm");
  }
  if (!ms.normals_from_scan) estimate_normals(ms, result.normal_radius_mm);
  if (!fs.normals_from_scan) estimate_normals(fs, result.normal_radius_mm);

  // FPFH on recentred samples (PCL computes in float).
  const Points3 mc = ms.P.rowwise() - ms.centroid.transpose();
  const Points3 fc = fs.P.rowwise() - fs.centroid.transpose();
  const detail::FpfhFeatures mf = detail::fpfh_features(mc, ms.N, result.feature_radius_mm, 5);
  const detail::FpfhFeatures ff = detail::fpfh_features(fc, fs.N, result.feature_radius_mm, 5);

  // Matches: mutual nearest neighbours in feature space, or one-way ones when too few are mutual.
  const std::vector<std::int32_t> m_to_f = nearest_features(mf, ff);
  const std::vector<std::int32_t> f_to_m = nearest_features(ff, mf);
  std::vector<Match> matches, one_way;
  for (std::size_t i = 0; i < m_to_f.size(); ++i) {
    const std::int32_t j = m_to_f[i];
    if (j < 0) continue;
    one_way.push_back({static_cast<std::int32_t>(i), j});
    if (f_to_m[static_cast<std::size_t>(j)] == static_cast<std::int32_t>(i))
      matches.push_back({static_cast<std::int32_t>(i), j});
  }
  constexpr std::size_t kMinMatches = 30;
  if (matches.size() < kMinMatches) {
    result.mutual_matches = false;
    matches = std::move(one_way);
  }
  result.n_matches = static_cast<std::int64_t>(matches.size());
  if (matches.size() < 3) {
    return fail("recon.coarse.too_few_matches",
                std::to_string(matches.size()) + " feature matches between " + std::to_string(ms.P.rows()) +
                    " moving and " + std::to_string(fs.P.rows()) + " fixed samples (FPFH radius " +
                    number(result.feature_radius_mm) + " mm): too few to propose a pose");
  }

  // RANSAC over triples of matches, with Buch et al.'s (2013) polygonal prerejection: the
  // triangle's edges must have the same lengths on both sides (a rigid motion keeps them) and
  // be longer than the inlier distance (a small triangle fixes no rotation).
  const double inlier_sq = result.inlier_distance_mm * result.inlier_distance_mm;
  const double min_edge = 2.0 * result.inlier_distance_mm;
  const double cos_normals = 0.5;  // the three matched normals agree within 60 degrees
  std::vector<Hypothesis> kept;  // distinct poses, best first
  const Eigen::Vector3d pivot = ms.centroid;
  const auto distinct = [&](const Eigen::Isometry3d& a, const Eigen::Isometry3d& b) {
    return rotation_angle_deg(a.linear() * b.linear().transpose()) > o.distinct_rotation_deg ||
           (a * pivot - b * pivot).norm() > distinct_mm;
  };
  const auto better = [](const Hypothesis& a, const Hypothesis& b) {
    return a.n_inliers > b.n_inliers || (a.n_inliers == b.n_inliers && a.iteration < b.iteration);
  };
  // Refit on every match the pose explains (least squares), then count again.
  const auto count_inliers = [&](const Eigen::Isometry3d& T, std::vector<std::int32_t>* which) {
    std::int64_t count = 0;
    for (std::size_t k = 0; k < matches.size(); ++k) {
      const Eigen::Vector3d p = T * Eigen::Vector3d(ms.P.row(matches[k].m).transpose());
      if ((p - fs.P.row(matches[k].f).transpose()).squaredNorm() <= inlier_sq) {
        ++count;
        if (which) which->push_back(static_cast<std::int32_t>(k));
      }
    }
    return count;
  };
  Rng rng(splitmix64(o.seed));
  const std::uint64_t n_matches = matches.size();
  Eigen::Matrix3d A, B;  // rows: the triple's moving and fixed points
  for (std::int64_t it = 0; it < o.max_iterations; ++it) {
    ++result.n_iterations;
    std::array<std::uint64_t, 3> k{};
    k[0] = rng.below(n_matches);
    k[1] = rng.below(n_matches);
    k[2] = rng.below(n_matches);
    if (k[0] == k[1] || k[0] == k[2] || k[1] == k[2]) {
      ++result.n_prerejected;
      continue;
    }
    for (int a = 0; a < 3; ++a) {
      A.row(a) = ms.P.row(matches[k[a]].m);
      B.row(a) = fs.P.row(matches[k[a]].f);
    }
    bool ok = true;
    for (int a = 0; a < 3 && ok; ++a) {
      const int b = (a + 1) % 3;
      const double dm = (A.row(a) - A.row(b)).norm(), df = (B.row(a) - B.row(b)).norm();
      ok = std::min(dm, df) >= min_edge && std::min(dm, df) >= o.edge_similarity * std::max(dm, df);
    }
    // Not (nearly) collinear: the triangle's smallest height above min_edge / 2.
    if (ok) {
      const double area2 = (A.row(1) - A.row(0)).cross(A.row(2) - A.row(0)).norm();
      double longest = 0;
      for (int a = 0; a < 3; ++a) longest = std::max(longest, (A.row(a) - A.row((a + 1) % 3)).norm());
      ok = area2 / longest >= 0.5 * min_edge;
    }
    if (!ok) {
      ++result.n_prerejected;
      continue;
    }
    const Eigen::Isometry3d T = rigid_from_correspondences(A, B);
    for (int a = 0; a < 3 && ok; ++a)
      ok = (T.linear() * ms.N.row(matches[k[a]].m).transpose()).dot(fs.N.row(matches[k[a]].f).transpose()) >=
           cos_normals;
    if (!ok) {
      ++result.n_prerejected;
      continue;
    }
    Hypothesis h;
    h.pose = T;
    h.iteration = it;
    h.n_inliers = count_inliers(T, nullptr);
    if (h.n_inliers < 3) continue;
    if (static_cast<int>(kept.size()) == o.n_hypotheses && !better(h, kept.back())) continue;
    // Least-squares refit on the explained matches (twice: the set may grow).
    for (int round = 0; round < 2; ++round) {
      std::vector<std::int32_t> which;
      count_inliers(h.pose, &which);
      if (which.size() < 3) break;
      Points3 X(static_cast<Eigen::Index>(which.size()), 3), Y(static_cast<Eigen::Index>(which.size()), 3);
      for (std::size_t q = 0; q < which.size(); ++q) {
        X.row(static_cast<Eigen::Index>(q)) = ms.P.row(matches[static_cast<std::size_t>(which[q])].m);
        Y.row(static_cast<Eigen::Index>(q)) = fs.P.row(matches[static_cast<std::size_t>(which[q])].f);
      }
      const Eigen::Isometry3d refit = rigid_from_correspondences(X, Y);
      const std::int64_t n = count_inliers(refit, nullptr);
      if (n < h.n_inliers) break;
      h.pose = refit;
      h.n_inliers = n;
    }
    // Keep the best hypothesis of each distinct pose.
    bool merged = false;
    for (std::size_t q = 0; q < kept.size(); ++q) {
      if (distinct(h.pose, kept[q].pose)) continue;
      if (better(h, kept[q])) kept[q] = h;
      merged = true;
      break;
    }
    if (!merged) kept.push_back(h);
    std::sort(kept.begin(), kept.end(), better);
    // Merging can leave two entries that are no longer distinct: keep the better.
    std::vector<Hypothesis> unique;
    for (const Hypothesis& x : kept) {
      bool close = false;
      for (const Hypothesis& y : unique) close = close || !distinct(x.pose, y.pose);
      if (!close) unique.push_back(x);
    }
    kept = std::move(unique);
    if (static_cast<int>(kept.size()) > o.n_hypotheses) kept.resize(static_cast<std::size_t>(o.n_hypotheses));
  }
  if (kept.empty()) {
    return fail("recon.coarse.no_hypothesis",
                "no triple of the " + std::to_string(matches.size()) + " feature matches passed the rigidity test in " +
                    std::to_string(result.n_iterations) + " iterations: the clouds share no recognisable shape");
  }
  result.best_match_inliers = kept.front().n_inliers;

  // Polish each distinct hypothesis by point-to-plane ICP on the samples and rank by overlap.
  const detail::RadiusIndex fixed_index(fs.P, all_rows(fs.P.rows()));
  PointCloud mcloud, fcloud;
  mcloud.P = ms.P;
  mcloud.N = ms.N;
  fcloud.P = fs.P;
  fcloud.N = fs.N;
  IcpOptions icp;
  icp.max_correspondence_distance_mm = 2.0 * result.inlier_distance_mm;
  icp.max_tangential_distance_mm = 2.0 * v;
  icp.min_robust_scale_mm = 0.05 * v;
  icp.max_iterations = 30;
  icp.min_overlap_fraction = 0;
  icp.min_inliers = 6;
  icp.rotation_tolerance_rad = 1e-6;
  icp.translation_tolerance_mm = 1e-4 * v;
  for (Hypothesis& h : kept) {
    const IcpResult r = refine_icp(mcloud, fcloud, h.pose, icp);
    // A pose ICP could not move (too few pairs, degenerate) is judged as it is.
    const bool moved_ok = r.iterations > 0 && r.pose.matrix().allFinite() &&
                          std::none_of(r.diagnostics.begin(), r.diagnostics.end(), [](const Diagnostic& d) {
                            return d.code == "recon.icp.degenerate" || d.code == "recon.icp.no_overlap";
                          });
    if (moved_ok) h.pose = r.pose;
    overlap(ms, fs, fixed_index, h.pose, result.inlier_distance_mm, h.overlap, h.rms_mm);
  }
  std::stable_sort(kept.begin(), kept.end(), [](const Hypothesis& a, const Hypothesis& b) {
    return a.overlap > b.overlap || (a.overlap == b.overlap && a.n_inliers > b.n_inliers);
  });
  const Hypothesis& best = kept.front();
  // The support of a polished pose: the most matches any hypothesis that polished to it explained.
  std::int64_t support = 0, rival_support = 0;
  for (const Hypothesis& h : kept) {
    if (!distinct(h.pose, best.pose)) {
      support = std::max(support, h.n_inliers);
    } else {
      rival_support = std::max(rival_support, h.n_inliers);
      result.second_inlier_fraction = std::max(result.second_inlier_fraction, h.overlap);
    }
  }
  result.best_match_inliers = support;
  result.second_match_inliers = rival_support;
  result.inlier_fraction = best.overlap;
  result.rms_mm = best.rms_mm;
  if (best.overlap < o.min_overlap_fraction) {
    return fail("recon.coarse.low_overlap",
                "the best pose found leaves " + number(100 * best.overlap) + " % of the " +
                    std::to_string(ms.P.rows()) + " moving samples within " + number(result.inlier_distance_mm) +
                    " mm of the fixed cloud (minimum " + number(100 * o.min_overlap_fraction) +
                    " %): the clouds do not overlap, or show different shapes");
  }
  const double min_support = std::max(10.0, o.min_match_fraction * static_cast<double>(matches.size()));
  if (static_cast<double>(support) < min_support) {
    return fail("recon.coarse.weak_support",
                "only " + std::to_string(support) + " of the " + std::to_string(matches.size()) +
                    " feature matches agree with the best pose (minimum " + number(min_support) +
                    "): the clouds show no common shape that the features recognise");
  }
  if (o.ambiguity_ratio < 1 && (result.second_inlier_fraction >= o.ambiguity_ratio * best.overlap ||
                                static_cast<double>(rival_support) >= o.support_ambiguity_ratio * static_cast<double>(support))) {
    return fail("recon.coarse.ambiguous",
                "two different poses explain the clouds about equally well (overlap " + number(100 * best.overlap) +
                    " % and " + number(100 * result.second_inlier_fraction) + " % of the moving samples, " +
                    std::to_string(support) + " and " + std::to_string(rival_support) + " agreeing matches" +
                    "): the shape is too symmetric or the overlap too small to choose; give landmarks or an initial pose");
  }
  result.converged = true;
  result.fixed_from_moving = best.pose;
  return finish();
}

}  // namespace osteon::recon
