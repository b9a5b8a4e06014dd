#include "osteon/recon/clean.h"

#include <Eigen/Eigenvalues>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <string>

#include "detail/kd_tree.h"
#include "detail/pcl_plane.h"
#include "osteon/core/error.h"
#include "osteon/core/validate.h"

namespace osteon::recon {
namespace {

using Clock = std::chrono::steady_clock;

double seconds_since(Clock::time_point start) {
  return std::chrono::duration<double>(Clock::now() - start).count();
}

std::string number(double value) {
  std::string text = std::to_string(value);
  if (text.find('.') != std::string::npos) {
    text.erase(text.find_last_not_of('0') + 1);
    if (text.back() == '.') text.pop_back();
  }
  return text;
}

[[noreturn]] void bad_option(const char* name, const std::string& expected, const std::string& got) {
  throw InvalidInput(std::string("CleanOptions::") + name + " must be " + expected + ", got " + got);
}

void require(bool ok, const char* name, const std::string& expected, double got) {
  if (!ok) bad_option(name, expected, number(got));
}

Eigen::Vector3d row(const Points3& P, std::int64_t i) {
  return P.row(static_cast<Eigen::Index>(i)).transpose();
}

// Least-squares plane through the rows `rows` of P (recentred on their mean: the covariance of
// points hundreds of mm from the origin would otherwise lose digits). Returns false when the
// points do not span a plane.
bool fit_plane(const Points3& P, const std::vector<std::int64_t>& rows, Eigen::Vector3d& normal, double& offset_mm) {
  if (rows.size() < 3) return false;
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  for (std::int64_t i : rows) mean += row(P, i);
  mean /= static_cast<double>(rows.size());
  Eigen::Matrix3d covariance = Eigen::Matrix3d::Zero();
  for (std::int64_t i : rows) {
    const Eigen::Vector3d d = row(P, i) - mean;
    covariance += d * d.transpose();
  }
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> solver(covariance);
  if (solver.info() != Eigen::Success || !(solver.eigenvalues()[1] > 0)) return false;
  Eigen::Vector3d n = solver.eigenvectors().col(0);  // smallest eigenvalue first
  // Keep the RANSAC normal's side so that "up" is decided once, below.
  if (n.dot(normal) < 0) n = -n;
  normal = n.normalized();
  offset_mm = normal.dot(mean);
  return true;
}

// True when growth may cross from point p (normal np) to its neighbour q (normal nq): a smooth
// continuation, or a convex bend that is not too sharp. A concave crease (two surfaces facing
// each other, as plasticine meets the underside of the bone) has (np - nq)·(p - q) < 0.
// Stein et al. 2014 (LCCP) use the same convexity test between surface patches.
bool connects(const Eigen::Vector3d& p, const Eigen::Vector3d& np, const Eigen::Vector3d& q,
              const Eigen::Vector3d& nq, double cos_smooth, double cos_convex) {
  const double cos_angle = np.dot(nq);
  if (cos_angle >= cos_smooth) return true;
  if (cos_angle < cos_convex) return false;
  return (np - nq).dot(p - q) > 0;
}


// Euclidean clusters (Rusu 2009, section 6.2: points closer than `tolerance` are connected;
// clusters are the connected components) of the rows `rows` of P, by union-find on a grid of
// cells of side tolerance / sqrt(3): the points of one cell are all within tolerance of each
// other, and two neighbouring cells need their point pairs checked only until one pair
// connects them, or not at all when they are already connected. Returns per row the cluster id
// (numbered in order of the first row of each cluster) and the cluster sizes.
struct Clusters {
  std::vector<std::int32_t> id;
  std::vector<std::int64_t> size;
};

std::uint32_t find_root(std::vector<std::uint32_t>& parent, std::uint32_t x) {
  while (parent[x] != x) {
    parent[x] = parent[parent[x]];
    x = parent[x];
  }
  return x;
}

Clusters euclidean_clusters(const Points3& P, const std::vector<std::int64_t>& rows, double tolerance) {
  Clusters out;
  const std::size_t m = rows.size();
  out.id.assign(m, -1);
  if (m == 0) return out;
  const double cell = tolerance / std::sqrt(3.0) * (1 - 1e-12);
  Eigen::Vector3d lo = row(P, rows[0]);
  for (std::int64_t i : rows) lo = lo.cwiseMin(row(P, i));
  auto key_of = [&](std::int64_t ix, std::int64_t iy, std::int64_t iz) {
    return (static_cast<std::uint64_t>(ix) << 42) | (static_cast<std::uint64_t>(iy) << 21) |
           static_cast<std::uint64_t>(iz);
  };
  std::vector<std::array<std::int64_t, 3>> coord(m);
  std::vector<std::pair<std::uint64_t, std::uint32_t>> keyed(m);
  for (std::size_t k = 0; k < m; ++k) {
    const Eigen::Vector3d c = (row(P, rows[k]) - lo) / cell;
    for (int d = 0; d < 3; ++d) coord[k][d] = static_cast<std::int64_t>(std::floor(c[d])) + 2;
    if (coord[k][0] >= (1 << 21) - 3 || coord[k][1] >= (1 << 21) - 3 || coord[k][2] >= (1 << 21) - 3) {
      throw InvalidInput("recon::clean_scan: the points span more than 2^21 cluster cells of " + number(cell) +
                         " mm; raise cluster_tolerance_mm or crop the cloud");
    }
    keyed[k] = {key_of(coord[k][0], coord[k][1], coord[k][2]), static_cast<std::uint32_t>(k)};
  }
  std::sort(keyed.begin(), keyed.end());
  // Cells: runs of equal keys, looked up by key (binary search on the sorted unique keys).
  std::vector<std::uint64_t> cell_key;
  std::vector<std::size_t> cell_begin;
  for (std::size_t k = 0; k < m; ++k) {
    if (k == 0 || keyed[k].first != keyed[k - 1].first) {
      cell_key.push_back(keyed[k].first);
      cell_begin.push_back(k);
    }
  }
  cell_begin.push_back(m);
  std::vector<std::uint32_t> parent(m);
  for (std::size_t k = 0; k < m; ++k) parent[k] = static_cast<std::uint32_t>(k);
  auto unite = [&](std::uint32_t a, std::uint32_t b) {
    a = find_root(parent, a);
    b = find_root(parent, b);
    if (a != b) parent[std::max(a, b)] = std::min(a, b);
  };
  for (std::size_t c = 0; c < cell_key.size(); ++c)
    for (std::size_t k = cell_begin[c] + 1; k < cell_begin[c + 1]; ++k) unite(keyed[cell_begin[c]].second, keyed[k].second);
  const double tolerance_sq = tolerance * tolerance;
  for (std::size_t c = 0; c < cell_key.size(); ++c) {
    const auto& base = coord[keyed[cell_begin[c]].second];
    for (int dx = -2; dx <= 2; ++dx)
      for (int dy = -2; dy <= 2; ++dy)
        for (int dz = -2; dz <= 2; ++dz) {
          const std::uint64_t key = key_of(base[0] + dx, base[1] + dy, base[2] + dz);
          if (key <= cell_key[c]) continue;  // each pair of cells once
          const auto it = std::lower_bound(cell_key.begin(), cell_key.end(), key);
          if (it == cell_key.end() || *it != key) continue;
          const std::size_t other = static_cast<std::size_t>(it - cell_key.begin());
          if (find_root(parent, keyed[cell_begin[c]].second) == find_root(parent, keyed[cell_begin[other]].second))
            continue;
          bool joined = false;
          for (std::size_t a = cell_begin[c]; a < cell_begin[c + 1] && !joined; ++a) {
            const Eigen::Vector3d pa = row(P, rows[keyed[a].second]);
            for (std::size_t b = cell_begin[other]; b < cell_begin[other + 1]; ++b) {
              if ((row(P, rows[keyed[b].second]) - pa).squaredNorm() <= tolerance_sq) {
                unite(keyed[a].second, keyed[b].second);
                joined = true;
                break;
              }
            }
          }
        }
  }
  for (std::size_t k = 0; k < m; ++k) {
    const std::uint32_t root = find_root(parent, static_cast<std::uint32_t>(k));
    if (out.id[root] < 0) {
      out.id[root] = static_cast<std::int32_t>(out.size.size());
      out.size.push_back(0);
    }
    out.id[k] = out.id[root];
    ++out.size[static_cast<std::size_t>(out.id[k])];
  }
  return out;
}

}  // namespace

std::string_view to_string(CleanRule rule) {
  switch (rule) {
    case CleanRule::Kept: return "kept";
    case CleanRule::Crop: return "crop";
    case CleanRule::SlabBand: return "slab_band";
    case CleanRule::BelowSlab: return "below_slab";
    case CleanRule::Plasticine: return "plasticine";
    case CleanRule::SmallCluster: return "small_cluster";
  }
  return "unknown";
}

void check_options(const CleanOptions& o) {
  if (o.crop_box) {
    const CropBox& box = *o.crop_box;
    if (!box.min_mm.allFinite() || !box.max_mm.allFinite() || (box.min_mm.array() > box.max_mm.array()).any()) {
      bad_option("crop_box", "finite with min_mm <= max_mm on every axis",
                 "min (" + number(box.min_mm.x()) + ", " + number(box.min_mm.y()) + ", " + number(box.min_mm.z()) +
                     ") max (" + number(box.max_mm.x()) + ", " + number(box.max_mm.y()) + ", " +
                     number(box.max_mm.z()) + ")");
    }
  }
  const std::string positive = "a finite number > 0";
  require(std::isfinite(o.plane_threshold_mm) && o.plane_threshold_mm > 0, "plane_threshold_mm", positive,
          o.plane_threshold_mm);
  if (o.ransac_max_iterations < 1)
    bad_option("ransac_max_iterations", ">= 1", std::to_string(o.ransac_max_iterations));
  require(o.ransac_probability > 0 && o.ransac_probability < 1, "ransac_probability", "in (0, 1)",
          o.ransac_probability);
  if (o.ransac_max_points < 3) bad_option("ransac_max_points", ">= 3", std::to_string(o.ransac_max_points));
  require(std::isfinite(o.slab_margin_mm) && o.slab_margin_mm >= 0, "slab_margin_mm", "a finite number >= 0",
          o.slab_margin_mm);
  require(o.min_slab_fraction >= 0 && o.min_slab_fraction <= 1, "min_slab_fraction", "in [0, 1]",
          o.min_slab_fraction);
  require(o.min_footprint_fraction >= 0 && o.min_footprint_fraction <= 1, "min_footprint_fraction", "in [0, 1]",
          o.min_footprint_fraction);
  require(std::isfinite(o.foot_height_mm) && o.foot_height_mm > o.slab_margin_mm, "foot_height_mm",
          "a finite number > slab_margin_mm (" + number(o.slab_margin_mm) + ")", o.foot_height_mm);
  if (o.min_foot_points < 1) bad_option("min_foot_points", ">= 1", std::to_string(o.min_foot_points));
  require(std::isfinite(o.growth_radius_mm) && o.growth_radius_mm > 0, "growth_radius_mm", positive,
          o.growth_radius_mm);
  const double pi = 3.14159265358979323846;
  require(o.smooth_angle_rad > 0 && o.smooth_angle_rad < pi, "smooth_angle_rad", "in (0, pi)", o.smooth_angle_rad);
  require(o.convex_angle_rad > 0 && o.convex_angle_rad < pi, "convex_angle_rad", "in (0, pi)", o.convex_angle_rad);
  require(std::isfinite(o.max_plasticine_height_mm) && o.max_plasticine_height_mm > o.foot_height_mm,
          "max_plasticine_height_mm", "a finite number > foot_height_mm (" + number(o.foot_height_mm) + ")",
          o.max_plasticine_height_mm);
  require(o.max_blob_fraction > 0 && o.max_blob_fraction <= 1, "max_blob_fraction", "in (0, 1]",
          o.max_blob_fraction);
  require(std::isfinite(o.cluster_tolerance_mm) && o.cluster_tolerance_mm > 0, "cluster_tolerance_mm", positive,
          o.cluster_tolerance_mm);
  require(o.min_cluster_fraction >= 0 && o.min_cluster_fraction <= 1, "min_cluster_fraction", "in [0, 1]",
          o.min_cluster_fraction);
  if (o.min_bone_points < 1) bad_option("min_bone_points", ">= 1", std::to_string(o.min_bone_points));
}

CleanResult clean_scan(const PointCloud& cloud, const CleanOptions& o) {
  const Clock::time_point start = Clock::now();
  check_options(o);
  validate(cloud, "recon::clean_scan: cloud");
  const std::int64_t n = cloud.n_points();
  if (n == 0) throw InvalidInput("recon::clean_scan: the cloud is empty (0 points)");
  const Points3& P = cloud.P;
  const bool need_normals = o.remove_slab && o.remove_plasticine;
  Points3 N;
  if (need_normals) {
    if (!cloud.has_normals()) {
      throw InvalidInput("recon::clean_scan: plasticine removal needs normals (the cloud has " + std::to_string(n) +
                         " points and no normals); give scanner normals or set remove_plasticine = false");
    }
    N = cloud.N;
    for (Eigen::Index i = 0; i < N.rows(); ++i) {
      const double length = N.row(i).norm();
      if (!(length > 0)) {
        throw InvalidInput("recon::clean_scan: normal of point " + std::to_string(i) + " has zero length");
      }
      N.row(i) /= length;
    }
  }

  CleanResult r;
  r.n_input = n;
  r.removed_by.assign(static_cast<std::size_t>(n), static_cast<std::uint8_t>(CleanRule::Kept));
  auto rule_of = [&](std::int64_t i) { return static_cast<CleanRule>(r.removed_by[static_cast<std::size_t>(i)]); };
  auto remove = [&](std::int64_t i, CleanRule rule) { r.removed_by[static_cast<std::size_t>(i)] = static_cast<std::uint8_t>(rule); };

  // 1. Crop.
  Clock::time_point t = Clock::now();
  std::vector<std::int64_t> active;
  active.reserve(static_cast<std::size_t>(n));
  for (std::int64_t i = 0; i < n; ++i) {
    if (o.crop_box) {
      const Eigen::Vector3d p = row(P, i);
      if ((p.array() < o.crop_box->min_mm.array()).any() || (p.array() > o.crop_box->max_mm.array()).any()) {
        remove(i, CleanRule::Crop);
        continue;
      }
    }
    active.push_back(i);
  }
  r.crop_s = seconds_since(t);
  if (active.empty()) {
    throw InvalidInput("recon::clean_scan: no bone found: none of the " + std::to_string(n) +
                       " points is inside the crop box");
  }

  // 2. The support slab.
  t = Clock::now();
  std::vector<double> height;  // above the support plane [mm], per input point (slab found)
  if (o.remove_slab) {
    const std::int64_t n_active = static_cast<std::int64_t>(active.size());
    const std::int64_t stride = (n_active + o.ransac_max_points - 1) / o.ransac_max_points;
    Eigen::Vector3d centre = Eigen::Vector3d::Zero();
    std::vector<std::int64_t> sample;
    for (std::int64_t k = 0; k < n_active; k += stride) sample.push_back(active[static_cast<std::size_t>(k)]);
    for (std::int64_t i : sample) centre += row(P, i);
    centre /= static_cast<double>(sample.size());
    Points3 Q(static_cast<Eigen::Index>(sample.size()), 3);
    for (std::size_t k = 0; k < sample.size(); ++k)
      Q.row(static_cast<Eigen::Index>(k)) = P.row(static_cast<Eigen::Index>(sample[k])) - centre.transpose();
    r.n_ransac_points = static_cast<std::int64_t>(sample.size());
    const detail::RansacPlane found =
        detail::ransac_plane(Q, o.plane_threshold_mm, o.ransac_max_iterations, o.ransac_probability, o.seed);
    r.ransac_iterations = found.iterations;
    Eigen::Vector3d normal = found.normal;
    double offset = found.offset_mm + normal.dot(centre);
    std::vector<std::int64_t> inliers;
    if (found.found) {
      // Least-squares refinement on every point (in double); twice, as the inlier set moves
      // with the plane.
      for (int pass = 0; pass < 3; ++pass) {
        inliers.clear();
        for (std::int64_t i : active) {
          if (std::abs(normal.dot(row(P, i)) - offset) <= o.plane_threshold_mm) inliers.push_back(i);
        }
        if (pass == 2 || !fit_plane(P, inliers, normal, offset)) break;
      }
    }
    const double fraction = static_cast<double>(inliers.size()) / static_cast<double>(n_active);
    // A support reaches under the whole bone; a flat face of the bone does not. The share of
    // the points off the plane whose projection falls inside the inliers' extent (a box on
    // their principal axes in the plane) tells them apart.
    double under = 0;
    if (found.found && inliers.size() >= 3) {
      Eigen::Vector3d mean = Eigen::Vector3d::Zero();
      for (std::int64_t i : inliers) mean += row(P, i);
      mean /= static_cast<double>(inliers.size());
      Eigen::Matrix3d covariance = Eigen::Matrix3d::Zero();
      for (std::int64_t i : inliers) covariance += (row(P, i) - mean) * (row(P, i) - mean).transpose();
      const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> solver(covariance);
      const Eigen::Vector3d u = solver.eigenvectors().col(2), v = solver.eigenvectors().col(1);
      Eigen::Vector2d lo(std::numeric_limits<double>::infinity(), std::numeric_limits<double>::infinity());
      Eigen::Vector2d hi = -lo;
      for (std::int64_t i : inliers) {
        const Eigen::Vector2d q(u.dot(row(P, i) - mean), v.dot(row(P, i) - mean));
        lo = lo.cwiseMin(q);
        hi = hi.cwiseMax(q);
      }
      std::int64_t off = 0, inside = 0;
      for (std::int64_t i : active) {
        const Eigen::Vector3d d = row(P, i) - mean;
        if (std::abs(normal.dot(d)) <= o.slab_margin_mm) continue;
        ++off;
        const Eigen::Vector2d q(u.dot(d), v.dot(d));
        inside += (q.array() >= lo.array()).all() && (q.array() <= hi.array()).all();
      }
      under = off == 0 ? 1.0 : static_cast<double>(inside) / static_cast<double>(off);
    }
    r.slab_footprint_fraction = under;
    r.n_slab_inliers = static_cast<std::int64_t>(inliers.size());
    if (!found.found || inliers.size() < 3 || fraction < o.min_slab_fraction || under < o.min_footprint_fraction) {
      r.diagnostics.push_back({"recon.clean.no_slab",
                               "no support plane: the best plane holds " + std::to_string(inliers.size()) + " of " +
                                   std::to_string(n_active) + " points within " + number(o.plane_threshold_mm) +
                                   " mm (min_slab_fraction " + number(o.min_slab_fraction) + ") and " +
                                   number(100 * under) + "% of the points off it lie over it (min_footprint_fraction " +
                                   number(o.min_footprint_fraction) + "); slab and plasticine rules skipped"});
    } else {
      r.slab_found = true;
      // Up is the side holding most of the points off the plane (the bone).
      std::int64_t above = 0, below = 0;
      for (std::int64_t i : active) {
        const double h = normal.dot(row(P, i)) - offset;
        if (h > o.slab_margin_mm) ++above;
        if (h < -o.slab_margin_mm) ++below;
      }
      if (below > above) {
        normal = -normal;
        offset = -offset;
        std::swap(above, below);
      }
      if (above == 0) {
        throw InvalidInput("recon::clean_scan: no bone found: all " + std::to_string(n_active) +
                           " points lie within " + number(o.slab_margin_mm) +
                           " mm of the support plane or beyond it (an all-slab scan?)");
      }
      r.slab_normal = normal;
      r.slab_offset_mm = offset;
      double sum_sq = 0;
      for (std::int64_t i : inliers) {
        const double d = normal.dot(row(P, i)) - offset;
        sum_sq += d * d;
      }
      r.slab_rms_mm = std::sqrt(sum_sq / static_cast<double>(inliers.size()));
      height.assign(static_cast<std::size_t>(n), std::numeric_limits<double>::quiet_NaN());
      std::vector<std::int64_t> left;
      left.reserve(static_cast<std::size_t>(above));
      for (std::int64_t i : active) {
        const double h = normal.dot(row(P, i)) - offset;
        height[static_cast<std::size_t>(i)] = h;
        if (h < -o.slab_margin_mm) {
          remove(i, CleanRule::BelowSlab);
        } else if (h < o.slab_margin_mm) {
          remove(i, CleanRule::SlabBand);
        } else {
          left.push_back(i);
        }
      }
      active.swap(left);
    }
  }
  r.slab_s = seconds_since(t);

  // One k-d tree over the points left serves both the plasticine growth and the clusters.
  t = Clock::now();
  const detail::RadiusIndex index(P, active);
  const std::size_t m = index.size();
  std::vector<std::uint32_t> found;

  // 3. Plasticine: grow from each blob's foot.
  if (r.slab_found && o.remove_plasticine) {
    const double cos_smooth = std::cos(o.smooth_angle_rad), cos_convex = std::cos(o.convex_angle_rad);
    auto h_of = [&](std::uint32_t k) { return height[static_cast<std::size_t>(index.row(k))]; };
    // State per indexed position: 0 free, 1 foot (unclaimed), 2 in the blob being grown,
    // 3 removed plasticine, 4 part of a leak (never entered again).
    std::vector<std::uint8_t> state(m, 0);
    for (std::uint32_t k = 0; k < m; ++k)
      if (h_of(k) <= o.foot_height_mm) state[k] = 1;
    const std::int64_t max_blob_points =
        static_cast<std::int64_t>(std::floor(o.max_blob_fraction * static_cast<double>(m)));
    std::int64_t n_small_feet = 0, largest_small_foot = 0;  // for the diagnostic below
    for (std::uint32_t first = 0; first < m; ++first) {
      if (state[first] != 1) continue;
      // The foot: foot points connected within growth_radius_mm.
      std::vector<std::uint32_t> foot = {first};
      state[first] = 2;
      for (std::size_t head = 0; head < foot.size(); ++head) {
        index.within(row(P, index.row(foot[head])), o.growth_radius_mm, found);
        for (std::uint32_t k : found) {
          if (state[k] == 1) {
            state[k] = 2;
            foot.push_back(k);
          }
        }
      }
      if (static_cast<std::int64_t>(foot.size()) < o.min_foot_points) {
        for (std::uint32_t k : foot) state[k] = 0;  // stray points near the slab: left to the clusters
        ++n_small_feet;
        largest_small_foot = std::max(largest_small_foot, static_cast<std::int64_t>(foot.size()));
        continue;
      }
      std::vector<std::uint32_t> blob = foot;
      for (std::size_t head = 0; head < blob.size(); ++head) {
        const std::int64_t ip = index.row(blob[head]);
        const Eigen::Vector3d p = row(P, ip), np = row(N, ip);
        index.within(p, o.growth_radius_mm, found);
        for (std::uint32_t k : found) {
          if (state[k] >= 2) continue;
          const std::int64_t iq = index.row(k);
          if (height[static_cast<std::size_t>(iq)] > o.max_plasticine_height_mm) continue;
          if (!connects(p, np, row(P, iq), row(N, iq), cos_smooth, cos_convex)) continue;
          state[k] = 2;
          blob.push_back(k);
        }
      }
      CleanBlob info;
      info.n_foot_points = static_cast<std::int64_t>(foot.size());
      info.n_points = static_cast<std::int64_t>(blob.size());
      for (std::uint32_t k : blob) info.max_height_mm = std::max(info.max_height_mm, h_of(k));
      info.leaked = info.n_points > max_blob_points;
      for (std::uint32_t k : blob) state[k] = info.leaked ? 4 : 3;
      if (info.leaked) {
        r.diagnostics.push_back(
            {"recon.clean.plasticine_leak",
             "a plasticine region grown from a foot of " + std::to_string(info.n_foot_points) + " points reached " +
                 std::to_string(info.n_points) + " of the " + std::to_string(m) +
                 " points above the slab (more than max_blob_fraction " + number(o.max_blob_fraction) +
                 "): it has leaked into the bone and was kept"});
      }
      r.blobs.push_back(info);
    }
    for (std::uint32_t k = 0; k < m; ++k)
      if (state[k] == 3) remove(index.row(k), CleanRule::Plasticine);
    // Not silent: on a sparse scan every foot can fall under min_foot_points, and plasticine
    // that touches the bone then stays (only the clusters can still remove detached blobs).
    if (r.blobs.empty() && n_small_feet > 0) {
      r.diagnostics.push_back(
          {"recon.clean.no_plasticine_foot",
           "no plasticine foot had min_foot_points " + std::to_string(o.min_foot_points) + " points (" +
               std::to_string(n_small_feet) + " candidate feet, the largest " + std::to_string(largest_small_foot) +
               "): plasticine touching the bone, if any, was kept; lower min_foot_points for a sparse scan"});
    }
  }
  r.plasticine_s = seconds_since(t);

  // 4. Euclidean clusters of what is left; the largest is the bone.
  t = Clock::now();
  std::vector<std::int64_t> left;
  for (std::int64_t i : active)
    if (rule_of(i) == CleanRule::Kept) left.push_back(i);
  const Clusters clusters = euclidean_clusters(P, left, o.cluster_tolerance_mm);
  const std::vector<std::int64_t>& cluster_size = clusters.size;
  r.n_clusters = static_cast<int>(cluster_size.size());
  const std::int64_t largest =
      cluster_size.empty() ? 0 : *std::max_element(cluster_size.begin(), cluster_size.end());
  if (largest < o.min_bone_points) {
    throw InvalidInput("recon::clean_scan: no bone found: the largest cluster left has " + std::to_string(largest) +
                       " points (min_bone_points " + std::to_string(o.min_bone_points) + "; " +
                       std::to_string(left.size()) + " of " + std::to_string(n) + " points left)");
  }
  r.n_bone_cluster_points = largest;
  const double min_size = o.min_cluster_fraction * static_cast<double>(largest);
  for (std::size_t k = 0; k < left.size(); ++k) {
    const std::int64_t size = cluster_size[static_cast<std::size_t>(clusters.id[k])];
    if (size != largest && static_cast<double>(size) < min_size) remove(left[k], CleanRule::SmallCluster);
  }
  r.cluster_s = seconds_since(t);

  // The kept points, in input order.
  for (std::int64_t i = 0; i < n; ++i) {
    ++r.n_by_rule[r.removed_by[static_cast<std::size_t>(i)]];
    if (rule_of(i) == CleanRule::Kept) r.kept.push_back(i);
  }
  r.n_kept = static_cast<std::int64_t>(r.kept.size());
  r.cloud = select_points(cloud, r.kept);
  r.total_s = seconds_since(start);
  return r;
}

}  // namespace osteon::recon
