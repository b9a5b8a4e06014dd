#include "osteon/recon/align.h"

#include <Eigen/Eigenvalues>
#include <Eigen/Geometry>  // Eigen::umeyama (pulls in SVD and LU)

#include <algorithm>
#include <cstdio>

#include <cmath>
#include <map>
#include <string>

#include "osteon/core/error.h"

namespace osteon::recon {
namespace {

std::string number(double value) {
  char text[32];
  std::snprintf(text, sizeof text, "%.6g", value);
  return text;
}

std::string joined(const std::vector<std::string>& names) {
  if (names.empty()) return "none";
  std::string out;
  for (const std::string& name : names) out += (out.empty() ? "'" : ", '") + name + "'";
  return out;
}

void check_set(const LandmarkSet& set, const std::string& name) {
  if (set.P.rows() != static_cast<Eigen::Index>(set.names.size())) {
    throw InvalidInput("recon::align_landmarks: " + name + " has " + std::to_string(set.names.size()) +
                       " names but " + std::to_string(set.P.rows()) + " positions");
  }
  if (!set.P.allFinite()) throw InvalidInput("recon::align_landmarks: " + name + " has a non-finite coordinate");
}

// Largest distance of the rows of X from their least-squares line [mm] (the line through the
// mean along the principal axis of the 3×3 scatter matrix).
double max_distance_from_line(const Points3& X) {
  const Eigen::RowVector3d mean = X.colwise().mean();
  Eigen::Matrix3d scatter = Eigen::Matrix3d::Zero();
  for (Eigen::Index i = 0; i < X.rows(); ++i) {
    const Eigen::Vector3d d = (X.row(i) - mean).transpose();
    scatter += d * d.transpose();
  }
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> solver(scatter);
  const Eigen::Vector3d axis = solver.eigenvectors().col(2);  // largest eigenvalue last
  double worst = 0;
  for (Eigen::Index i = 0; i < X.rows(); ++i) {
    const Eigen::Vector3d d = (X.row(i) - mean).transpose();
    worst = std::max(worst, (d - d.dot(axis) * axis).norm());
  }
  return worst;
}

}  // namespace

Eigen::Isometry3d rigid_from_correspondences(const Eigen::Ref<const Points3>& moving,
                                             const Eigen::Ref<const Points3>& fixed) {
  if (moving.rows() != fixed.rows()) {
    throw InvalidInput("recon::rigid_from_correspondences: " + std::to_string(moving.rows()) + " moving and " +
                       std::to_string(fixed.rows()) + " fixed points (rows must correspond)");
  }
  if (moving.rows() < 3) {
    throw InvalidInput("recon::rigid_from_correspondences: " + std::to_string(moving.rows()) +
                       " point pairs; at least 3 are needed");
  }
  if (!moving.allFinite() || !fixed.allFinite())
    throw InvalidInput("recon::rigid_from_correspondences: a coordinate is not finite");
  // umeyama wants one point per column; it recentres on the means itself.
  const Eigen::Matrix3Xd src = moving.transpose();
  const Eigen::Matrix3Xd dst = fixed.transpose();
  const Eigen::Matrix4d T = Eigen::umeyama(src, dst, false);
  Eigen::Isometry3d out = Eigen::Isometry3d::Identity();
  out.linear() = T.topLeftCorner<3, 3>();
  out.translation() = T.topRightCorner<3, 1>();
  return out;
}

LandmarkAlignResult align_landmarks(const LandmarkSet& moving, const LandmarkSet& fixed,
                                    const LandmarkAlignOptions& options, const std::string& moving_name,
                                    const std::string& fixed_name) {
  if (!(std::isfinite(options.min_distance_from_line_mm) && options.min_distance_from_line_mm > 0)) {
    throw InvalidInput("LandmarkAlignOptions::min_distance_from_line_mm must be a finite number > 0, got " +
                       number(options.min_distance_from_line_mm));
  }
  check_set(moving, "'" + moving_name + "'");
  check_set(fixed, "'" + fixed_name + "'");
  std::map<std::string, Eigen::Index> fixed_row;
  for (std::size_t i = 0; i < fixed.names.size(); ++i) {
    if (!fixed_row.emplace(fixed.names[i], static_cast<Eigen::Index>(i)).second)
      throw InvalidInput("recon::align_landmarks: '" + fixed_name + "' names landmark '" + fixed.names[i] + "' twice");
  }
  LandmarkAlignResult r;
  std::vector<std::pair<Eigen::Index, Eigen::Index>> pairs;
  std::map<std::string, bool> seen;
  for (std::size_t i = 0; i < moving.names.size(); ++i) {
    if (!seen.emplace(moving.names[i], true).second)
      throw InvalidInput("recon::align_landmarks: '" + moving_name + "' names landmark '" + moving.names[i] +
                         "' twice");
    const auto it = fixed_row.find(moving.names[i]);
    if (it == fixed_row.end()) {
      r.only_in_moving.push_back(moving.names[i]);
    } else {
      pairs.emplace_back(static_cast<Eigen::Index>(i), it->second);
      r.names.push_back(moving.names[i]);
    }
  }
  for (const std::string& name : fixed.names)
    if (!seen.count(name)) r.only_in_fixed.push_back(name);
  if (pairs.size() < 3) {
    throw InvalidInput("recon::align_landmarks: '" + moving_name + "' and '" + fixed_name + "' have " +
                       std::to_string(pairs.size()) + " landmark names in common (" + joined(r.names) +
                       "); at least 3 are needed (only in '" + moving_name + "': " + joined(r.only_in_moving) +
                       "; only in '" + fixed_name + "': " + joined(r.only_in_fixed) + ")");
  }
  Points3 M(static_cast<Eigen::Index>(pairs.size()), 3), F(static_cast<Eigen::Index>(pairs.size()), 3);
  for (std::size_t k = 0; k < pairs.size(); ++k) {
    M.row(static_cast<Eigen::Index>(k)) = moving.P.row(pairs[k].first);
    F.row(static_cast<Eigen::Index>(k)) = fixed.P.row(pairs[k].second);
  }
  for (const auto& [X, name] : {std::pair<const Points3&, const std::string&>(M, moving_name),
                                std::pair<const Points3&, const std::string&>(F, fixed_name)}) {
    const double spread = max_distance_from_line(X);
    if (spread < options.min_distance_from_line_mm) {
      throw InvalidInput("recon::align_landmarks: the " + std::to_string(pairs.size()) + " matched landmarks of '" +
                         name + "' (" + joined(r.names) + ") are collinear: all within " + number(spread) +
                         " mm of one line (min_distance_from_line_mm " +
                         number(options.min_distance_from_line_mm) +
                         "), so the rotation about it is undetermined; add a landmark off that line");
    }
  }
  r.fixed_from_moving = rigid_from_correspondences(M, F);
  r.residuals_mm.resize(M.rows());
  double sum_sq = 0;
  for (Eigen::Index i = 0; i < M.rows(); ++i) {
    const Eigen::Vector3d m = M.row(i).transpose(), f = F.row(i).transpose();
    r.residuals_mm[i] = (r.fixed_from_moving * m - f).norm();
    sum_sq += r.residuals_mm[i] * r.residuals_mm[i];
    r.max_mm = std::max(r.max_mm, r.residuals_mm[i]);
  }
  r.rms_mm = std::sqrt(sum_sq / static_cast<double>(M.rows()));
  if (!r.only_in_moving.empty() || !r.only_in_fixed.empty()) {
    r.diagnostics.push_back({"recon.align.unmatched_landmarks",
                             "landmarks without a partner were not used: only in '" + moving_name +
                                 "': " + joined(r.only_in_moving) + "; only in '" + fixed_name +
                                 "': " + joined(r.only_in_fixed)});
  }
  return r;
}

LandmarkAlignResult align_landmark_files(const std::string& moving_csv, const std::string& fixed_csv,
                                         const LandmarkAlignOptions& options) {
  return align_landmarks(read_landmarks_csv(moving_csv), read_landmarks_csv(fixed_csv), options, moving_csv,
                         fixed_csv);
}

}  // namespace osteon::recon
