// Generalized Procrustes analysis and tangent-space shape PCA (procrustes.h; docs/morpho.md,
// "Procrustes and shape PCA").
#include "osteon/morpho/procrustes.h"

#include <Eigen/Eigenvalues>
#include <Eigen/LU>
#include <Eigen/SVD>

#include <algorithm>
#include <cmath>
#include <limits>
#include <set>
#include <string>
#include <vector>

#include "osteon/core/error.h"

namespace osteon::morpho {
namespace {

using Eigen::MatrixXd;
using Eigen::VectorXd;

// Row-major flattening x1 y1 z1 x2 ... (the order geomorph's two.d.array uses).
VectorXd flatten(const MatrixXd& X) {
  VectorXd v(X.size());
  for (Eigen::Index j = 0; j < X.rows(); ++j) {
    for (Eigen::Index c = 0; c < X.cols(); ++c) v[j * X.cols() + c] = X(j, c);
  }
  return v;
}

MatrixXd centred(const MatrixXd& X) { return X.rowwise() - X.colwise().mean(); }

}  // namespace

MatrixXd optimal_rotation(const MatrixXd& A, const MatrixXd& B, double* S) {
  const Eigen::Index d = A.cols();
  const MatrixXd M = A.transpose() * B;  // d × d
  Eigen::JacobiSVD<MatrixXd> svd(M, Eigen::ComputeFullU | Eigen::ComputeFullV);
  VectorXd sign = VectorXd::Ones(d);
  // A proper rotation only: when U Vᵀ is a reflection, the smallest singular direction flips.
  if ((svd.matrixU() * svd.matrixV().transpose()).determinant() < 0) sign[d - 1] = -1;
  if (S) *S = sign.dot(svd.singularValues());
  return svd.matrixU() * sign.asDiagonal() * svd.matrixV().transpose();
}

Configuration configuration_from(const LandmarkList& list, const std::vector<std::string>& names,
                                 const std::string& what) {
  Configuration c;
  c.name = what;
  c.points.resize(static_cast<Eigen::Index>(names.size()), 3);
  for (std::size_t i = 0; i < names.size(); ++i) {
    const auto index = list.find(names[i]);
    if (!index) throw InvalidInput(what + ": has no landmark '" + names[i] + "' (every specimen needs the same landmarks)");
    const Landmark& lm = list.landmarks[*index];
    if (lm.is_missing()) {
      throw InvalidInput(what + ": landmark '" + names[i] +
                         "' is missing; Procrustes analysis needs every landmark in every specimen (place or "
                         "estimate it, or remove that landmark from every specimen)");
    }
    c.points.row(static_cast<Eigen::Index>(i)) = lm.position_mm->transpose();
  }
  for (const Landmark& lm : list.landmarks) {
    if (std::find(names.begin(), names.end(), lm.name) == names.end()) {
      throw InvalidInput(what + ": has landmark '" + lm.name +
                         "' that the first specimen has not (every specimen needs the same landmarks)");
    }
  }
  return c;
}

ProcrustesResult generalized_procrustes(const std::vector<Configuration>& configurations,
                                        const std::vector<std::string>& landmark_names,
                                        const ProcrustesOptions& options) {
  if (!(options.tolerance > 0) || !std::isfinite(options.tolerance)) {
    throw InvalidInput("ProcrustesOptions::tolerance must be a finite number > 0");
  }
  if (options.max_iterations < 1) throw InvalidInput("ProcrustesOptions::max_iterations must be >= 1");
  if (!(options.min_relative_eigenvalue >= 0 && options.min_relative_eigenvalue < 1)) {
    throw InvalidInput("ProcrustesOptions::min_relative_eigenvalue must be in [0, 1)");
  }
  const std::size_t n = configurations.size();
  if (n < 2) throw InvalidInput("Procrustes analysis needs at least 2 specimens, got " + std::to_string(n));
  const Eigen::Index k = configurations.front().points.rows();
  const Eigen::Index d_in = configurations.front().points.cols();
  auto label = [&](std::size_t i) {
    return configurations[i].name.empty() ? "specimen " + std::to_string(i + 1) : configurations[i].name;
  };
  if (k < 3) throw InvalidInput(label(0) + ": Procrustes analysis needs at least 3 landmarks, got " + std::to_string(k));
  if (d_in != 2 && d_in != 3) throw InvalidInput(label(0) + ": landmarks must have 2 or 3 coordinates");
  if (!landmark_names.empty() && static_cast<Eigen::Index>(landmark_names.size()) != k) {
    throw InvalidInput("generalized_procrustes: " + std::to_string(landmark_names.size()) + " landmark names for " +
                       std::to_string(k) + " landmarks");
  }
  bool planar = true;
  for (std::size_t i = 0; i < n; ++i) {
    const MatrixXd& X = configurations[i].points;
    if (X.rows() != k || X.cols() != d_in) {
      throw InvalidInput(label(i) + ": " + std::to_string(X.rows()) + " landmarks × " + std::to_string(X.cols()) +
                         " coordinates, but " + label(0) + " has " + std::to_string(k) + " × " + std::to_string(d_in));
    }
    if (!X.allFinite()) throw InvalidInput(label(i) + ": a landmark coordinate is not a finite number");
    if (d_in == 3) planar = planar && (X.col(2).array() == 0).all();
  }

  ProcrustesResult r;
  // Planar data (2D TPS files read with z = 0) are analysed in 2D: a 3D rotation could flip the
  // plane over, which is a reflection of the 2D shape.
  const Eigen::Index d = (d_in == 2 || planar) ? 2 : 3;
  r.dimension = static_cast<int>(d);
  for (Eigen::Index j = 0; j < k; ++j) {
    r.landmark_names.push_back(landmark_names.empty() ? std::to_string(j + 1) : landmark_names[static_cast<std::size_t>(j)]);
  }

  // Centre and scale to unit centroid size.
  std::vector<MatrixXd> unit(n);
  r.centroid_size_mm.resize(static_cast<Eigen::Index>(n));
  for (std::size_t i = 0; i < n; ++i) {
    r.specimen_names.push_back(label(i));
    const MatrixXd C = centred(configurations[i].points.leftCols(d));
    const double size = C.norm();
    // Relative to the coordinates' magnitude: landmarks that coincide to rounding have no shape.
    const double magnitude = configurations[i].points.cwiseAbs().maxCoeff();
    if (!(size > 1e-12 * std::max(1.0, magnitude))) {
      throw InvalidInput(label(i) + ": all landmarks coincide (centroid size 0): no shape to align");
    }
    r.centroid_size_mm[static_cast<Eigen::Index>(i)] = size;
    unit[i] = C / size;
    Eigen::JacobiSVD<MatrixXd> svd(unit[i]);
    if (svd.singularValues()[1] < 1e-9) {
      r.diagnostics.push_back({"procrustes.collinear",
                               label(i) + ": the landmarks are collinear; the rotation about their line is not "
                                          "defined by them"});
    }
  }

  // Iterate: rotate every configuration to the current mean, recompute the mean (unit size),
  // until the mean moves by less than the tolerance. The criterion is on the mean itself: a
  // criterion on the decrease of Σ d² would stop while the mean is still ~sqrt(tolerance) away.
  MatrixXd mean = unit.front();
  r.aligned.assign(n, MatrixXd());
  r.rotations.assign(n, MatrixXd::Identity(d, d));
  for (int iteration = 1; iteration <= options.max_iterations; ++iteration) {
    double sum = 0;
    for (std::size_t i = 0; i < n; ++i) {
      r.rotations[i] = optimal_rotation(unit[i], mean);
      r.aligned[i] = unit[i] * r.rotations[i];
      sum += (r.aligned[i] - mean).squaredNorm();
    }
    r.iterations = iteration;
    r.sum_squared_distances = sum;
    MatrixXd next = MatrixXd::Zero(k, d);
    for (const MatrixXd& A : r.aligned) next += A;
    const double next_size = next.norm();
    if (!(next_size > 1e-12)) {
      throw InvalidInput("Procrustes analysis: the aligned specimens average to a point (mean shape undefined)");
    }
    next /= next_size;
    r.final_mean_change = (next - mean).norm();
    if (r.final_mean_change < options.tolerance) {
      r.converged = true;  // keep `mean`: the aligned configurations were rotated to it
      break;
    }
    mean = next;
  }
  if (!r.converged) {
    r.diagnostics.push_back({"procrustes.not_converged",
                             "Procrustes analysis did not converge in " + std::to_string(options.max_iterations) +
                                 " iterations (the mean still moved by " + std::to_string(r.final_mean_change) + ")"});
  }
  r.mean = mean;

  // Distances to the mean, from the singular values (independent of the iteration's residual).
  r.partial_procrustes_distance.resize(static_cast<Eigen::Index>(n));
  r.full_procrustes_distance.resize(static_cast<Eigen::Index>(n));
  r.procrustes_rho.resize(static_cast<Eigen::Index>(n));
  for (std::size_t i = 0; i < n; ++i) {
    double S = 0;
    optimal_rotation(unit[i], mean, &S);
    S = std::clamp(S, -1.0, 1.0);
    const auto ii = static_cast<Eigen::Index>(i);
    r.partial_procrustes_distance[ii] = std::sqrt(std::max(0.0, 2 - 2 * S));
    r.full_procrustes_distance[ii] = std::sqrt(std::max(0.0, 1 - S * S));
    r.procrustes_rho[ii] = std::acos(S);
  }

  // Tangent space at the mean: orthogonal projection v = x − (x·μ) μ.
  const VectorXd mu = flatten(mean);
  const Eigen::Index p = k * d;
  r.tangent.resize(static_cast<Eigen::Index>(n), p);
  for (std::size_t i = 0; i < n; ++i) {
    const VectorXd x = flatten(r.aligned[i]);
    r.tangent.row(static_cast<Eigen::Index>(i)) = (x - x.dot(mu) * mu).transpose();
  }
  const MatrixXd Z = r.tangent.rowwise() - r.tangent.colwise().mean();
  // SVD of the centred data (n × kd) rather than the kd × kd covariance: exact for few specimens
  // and many landmarks; eigenvalues σ²/(n − 1).
  Eigen::JacobiSVD<MatrixXd> svd(Z, Eigen::ComputeThinV);
  const VectorXd all = svd.singularValues().array().square() / static_cast<double>(n - 1);
  r.total_variance = all.sum();
  // Shape space dimension: kd minus translation (d), rotation (d(d−1)/2) and scale (1).
  const Eigen::Index shape_dims = p - d - d * (d - 1) / 2 - 1;
  const Eigen::Index max_pcs = std::min<Eigen::Index>(static_cast<Eigen::Index>(n) - 1, shape_dims);
  // Also an absolute floor: configurations of unit size that agree to rounding (~1e-16) leave
  // eigenvalues ~1e-32, which a relative test alone would report as shape variation.
  const double floor = std::max(options.min_relative_eigenvalue * r.total_variance, 1e-24);
  Eigen::Index m = 0;
  while (m < std::min<Eigen::Index>(max_pcs, all.size()) && all[m] > floor) {
    ++m;
  }
  r.eigenvalues = all.head(m);
  r.variance_share = r.total_variance > 0 ? VectorXd(r.eigenvalues / r.total_variance) : VectorXd(VectorXd::Zero(m));
  r.pc_directions = svd.matrixV().leftCols(m);
  r.scores = Z * r.pc_directions;
  for (Eigen::Index c = 0; c < m; ++c) {
    // The specimen farthest along the PC scores positive: invariant to the input frames (scores
    // are), unlike a rule on the direction's coordinates.
    const double largest = r.scores.col(c).cwiseAbs().maxCoeff();
    Eigen::Index pick = 0;
    while (std::abs(r.scores(pick, c)) < largest * (1 - 1e-9)) ++pick;
    if (r.scores(pick, c) < 0) {
      r.scores.col(c) *= -1;
      r.pc_directions.col(c) *= -1;
    }
  }
  return r;
}

}  // namespace osteon::morpho
