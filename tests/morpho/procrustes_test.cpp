// Generalized Procrustes analysis and shape PCA, against independent computations:
// - similarity copies of one shape: zero distances, rotations consistent with the known ones;
// - invariance of the mean shape, distances, eigenvalues and scores to per-specimen similarity
//   transforms of the input;
// - two configurations: the ordinary Procrustes solution by Horn's closed-form unit-quaternion
//   method (Horn 1987, J. Opt. Soc. Am. A 4:629; an eigenvector method, independent of the SVD
//   the library uses) and the full Procrustes distance sqrt(1 − λ²) (Dryden & Mardia 2016,
//   Statistical Shape Analysis, 2nd ed., eq. 4.10), with the mean half-way on the geodesic;
// - PCA: a set deformed along one known direction recovers it (|cos| > 0.999) with the
//   predicted eigenvalue and variance share.
#include "osteon/morpho/procrustes.h"

#include "osteon/core/error.h"

#include <Eigen/Eigenvalues>
#include <Eigen/Geometry>
#include <Eigen/QR>
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <random>
#include <string>
#include <vector>

namespace osteon::morpho {
namespace {

using Eigen::MatrixXd;
using Eigen::VectorXd;

MatrixXd random_shape(std::mt19937_64& rng, int k, double extent_mm) {
  std::uniform_real_distribution<double> u(-extent_mm, extent_mm);
  MatrixXd X(k, 3);
  for (int j = 0; j < k; ++j) X.row(j) << u(rng), u(rng), u(rng);
  return X;
}

Eigen::Matrix3d random_rotation(std::mt19937_64& rng) {
  std::normal_distribution<double> n(0, 1);
  Eigen::Quaterniond q(n(rng), n(rng), n(rng), n(rng));
  q.normalize();
  return q.toRotationMatrix();
}

// Row vectors: x -> s x Qᵀ + t, i.e. X Qᵀ for a rotation Q acting on column vectors.
MatrixXd similarity(const MatrixXd& X, double s, const Eigen::Matrix3d& Q, const Eigen::RowVector3d& t) {
  return (s * X * Q.transpose()).rowwise() + t;
}

MatrixXd centred_unit(const MatrixXd& X) {
  const MatrixXd C = X.rowwise() - X.colwise().mean();
  return C / C.norm();
}

// Horn (1987): for centred a, b (k × 3), the rotation R (column-vector convention) maximising
// Σ b_j · R a_j is the unit quaternion of the largest eigenvalue of the 4 × 4 matrix N built
// from M = Σ a_j b_jᵀ; the eigenvalue is that maximum.
struct HornResult {
  Eigen::Matrix3d R;  // b ≈ R a
  double lambda;
};
HornResult horn(const MatrixXd& a, const MatrixXd& b) {
  const Eigen::Matrix3d M = a.transpose() * b;
  const double Sxx = M(0, 0), Sxy = M(0, 1), Sxz = M(0, 2), Syx = M(1, 0), Syy = M(1, 1), Syz = M(1, 2),
               Szx = M(2, 0), Szy = M(2, 1), Szz = M(2, 2);
  Eigen::Matrix4d N;
  N << Sxx + Syy + Szz, Syz - Szy, Szx - Sxz, Sxy - Syx,  //
      Syz - Szy, Sxx - Syy - Szz, Sxy + Syx, Szx + Sxz,  //
      Szx - Sxz, Sxy + Syx, -Sxx + Syy - Szz, Syz + Szy,  //
      Sxy - Syx, Szx + Sxz, Syz + Szy, -Sxx - Syy + Szz;
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix4d> eig(N);
  const Eigen::Vector4d q = eig.eigenvectors().col(3);
  return {Eigen::Quaterniond(q[0], q[1], q[2], q[3]).normalized().toRotationMatrix(), eig.eigenvalues()[3]};
}

std::vector<Configuration> named(const std::vector<MatrixXd>& shapes) {
  std::vector<Configuration> out;
  for (std::size_t i = 0; i < shapes.size(); ++i) out.push_back({"s" + std::to_string(i), shapes[i]});
  return out;
}

TEST(Procrustes, SimilarityCopiesHaveZeroDistanceAndKnownRotations) {
  std::mt19937_64 rng(11);
  const MatrixXd base = random_shape(rng, 8, 40);
  const double base_size = (base.rowwise() - base.colwise().mean()).norm();
  std::vector<MatrixXd> shapes;
  std::vector<Eigen::Matrix3d> Q;
  std::vector<double> s;
  std::uniform_real_distribution<double> scale(0.5, 3), shift(-500, 500);
  for (int i = 0; i < 6; ++i) {
    Q.push_back(random_rotation(rng));
    s.push_back(scale(rng));
    shapes.push_back(similarity(base, s.back(), Q.back(), Eigen::RowVector3d(shift(rng), shift(rng), shift(rng))));
  }
  const ProcrustesResult r = generalized_procrustes(named(shapes));
  EXPECT_TRUE(r.converged);
  EXPECT_EQ(r.dimension, 3);
  EXPECT_EQ(r.eigenvalues.size(), 0) << "identical shapes have no shape variation";
  EXPECT_NEAR(r.mean.norm(), 1.0, 1e-14);
  EXPECT_LT(r.mean.colwise().sum().norm(), 1e-14);
  for (int i = 0; i < 6; ++i) {
    EXPECT_NEAR(r.centroid_size_mm[i], s[i] * base_size, 1e-12 * s[i] * base_size);
    EXPECT_LT(r.full_procrustes_distance[i], 1e-7);  // sqrt of a rounding-level 1 − S²
    EXPECT_LT(r.partial_procrustes_distance[i], 1e-7);
    EXPECT_LT((r.aligned[i] - r.mean).cwiseAbs().maxCoeff(), 1e-13);
    EXPECT_NEAR(r.rotations[i].determinant(), 1.0, 1e-13);
    // unit_i = unit_0 Q_0⁻¹... in row form unit_i = u Q_iᵀ, so aligned_i = u Q_iᵀ R_i is the same
    // for every i: Q_iᵀ R_i = Q_0ᵀ R_0.
    EXPECT_LT((Q[i].transpose() * r.rotations[i] - Q[0].transpose() * r.rotations[0]).cwiseAbs().maxCoeff(), 1e-12);
  }
}

// A cloud of shapes around a base, and the same cloud with every specimen moved, turned and
// scaled differently: the same analysis up to one overall rotation of the mean.
TEST(Procrustes, InvariantToPerSpecimenSimilarityTransforms) {
  std::mt19937_64 rng(5);
  const MatrixXd base = random_shape(rng, 10, 30);
  std::normal_distribution<double> noise(0, 1.5);
  std::vector<MatrixXd> shapes, moved;
  std::uniform_real_distribution<double> scale(0.2, 5), shift(-800, 800);
  for (int i = 0; i < 12; ++i) {
    MatrixXd X = base;
    for (Eigen::Index j = 0; j < X.size(); ++j) X.data()[j] += noise(rng);
    shapes.push_back(X);
    moved.push_back(similarity(X, scale(rng), random_rotation(rng), Eigen::RowVector3d(shift(rng), shift(rng), shift(rng))));
  }
  const ProcrustesResult a = generalized_procrustes(named(shapes));
  const ProcrustesResult b = generalized_procrustes(named(moved));
  ASSERT_TRUE(a.converged && b.converged);
  // Mean shapes: the same shape (Horn: best rotation of one onto the other leaves nothing).
  const HornResult h = horn(a.mean, b.mean);
  EXPECT_NEAR(h.lambda, 1.0, 1e-12);
  EXPECT_LT((a.mean * h.R.transpose() - b.mean).cwiseAbs().maxCoeff(), 1e-9);
  for (int i = 0; i < 12; ++i) {
    EXPECT_NEAR(a.full_procrustes_distance[i], b.full_procrustes_distance[i], 1e-9);
    EXPECT_NEAR(a.partial_procrustes_distance[i], b.partial_procrustes_distance[i], 1e-9);
  }
  ASSERT_EQ(a.eigenvalues.size(), 11);  // n − 1 < 3k − 7 = 23
  ASSERT_EQ(b.eigenvalues.size(), 11);
  for (Eigen::Index c = 0; c < 11; ++c) {
    EXPECT_NEAR(a.eigenvalues[c], b.eigenvalues[c], 1e-9 * a.eigenvalues[0]);
    // The sign rule depends on the scores only, so the scores agree with their signs.
    for (int i = 0; i < 12; ++i) EXPECT_NEAR(a.scores(i, c), b.scores(i, c), 1e-7) << "PC" << c + 1 << " specimen " << i;
  }
  EXPECT_NEAR(a.variance_share.sum(), 1.0, 1e-12);
  // Deterministic: the same input gives the same bits.
  const ProcrustesResult again = generalized_procrustes(named(moved));
  EXPECT_EQ(again.mean, b.mean);
  EXPECT_EQ(again.scores, b.scores);
}

TEST(Procrustes, TwoConfigurationsEqualOrdinaryProcrustes) {
  std::mt19937_64 rng(3);
  for (int trial = 0; trial < 5; ++trial) {
    const MatrixXd A = random_shape(rng, 7, 20);
    MatrixXd B = similarity(random_shape(rng, 7, 20) * 0.3 + A, 2.0, random_rotation(rng), Eigen::RowVector3d(100, -50, 7));
    if (trial == 4) B.col(0) *= -1;  // a mirror image: must stay mirrored (no reflection allowed)
    const ProcrustesResult r = generalized_procrustes(named({A, B}));
    ASSERT_TRUE(r.converged);
    const MatrixXd a = centred_unit(A), b = centred_unit(B);
    const HornResult h = horn(b, a);  // a ≈ R b
    // The rotation GPA applies to B relative to A: b R_1 R_0ᵀ lands on a's frame.
    const Eigen::Matrix3d relative = r.rotations[1] * r.rotations[0].transpose();
    EXPECT_LT((relative.transpose() - h.R).cwiseAbs().maxCoeff(), 1e-9) << "trial " << trial;
    // The full Procrustes distance between the two, from the definition min_{β,R} |a − β b R|
    // (β = λ at the optimum) and from sqrt(1 − λ²).
    const double between = std::sqrt(1 - h.lambda * h.lambda);
    EXPECT_NEAR((a - h.lambda * b * h.R.transpose()).norm(), between, 1e-9);
    // The mean is half-way on the great circle: ρ to each is half of arccos λ, and the full
    // distance to each is sin(ρ/2).
    const double rho = std::acos(h.lambda);
    for (int i = 0; i < 2; ++i) {
      EXPECT_NEAR(r.procrustes_rho[i], rho / 2, 1e-9);
      EXPECT_NEAR(r.full_procrustes_distance[i], std::sin(rho / 2), 1e-9);
      EXPECT_NEAR(r.partial_procrustes_distance[i], std::sqrt(2 - 2 * std::cos(rho / 2)), 1e-9);
    }
    EXPECT_NEAR((r.aligned[0] - r.aligned[1]).norm(), std::sqrt(2 - 2 * h.lambda), 1e-9);
    if (trial == 4) {
      EXPECT_GT(between, 0.05) << "a reflection would have matched the mirror image";
    }
    EXPECT_EQ(r.eigenvalues.size(), 1);  // two specimens: one direction of difference
    EXPECT_NEAR(r.variance_share[0], 1.0, 1e-12);
  }
}

TEST(Procrustes, FirstPcRecoversAKnownDeformation) {
  std::mt19937_64 rng(2026);
  const int k = 12, n = 60;
  MatrixXd base = centred_unit(random_shape(rng, k, 1));
  // A deformation direction D (k × 3, unit norm) orthogonal to what GPA removes at the base:
  // translations, infinitesimal rotations (a × p_j) and scale (the base itself).
  MatrixXd removed(3 * k, 7);
  for (int c = 0; c < 3; ++c) {
    MatrixXd T = MatrixXd::Zero(k, 3);
    T.col(c).setOnes();
    MatrixXd Rot(k, 3);
    for (int j = 0; j < k; ++j) Rot.row(j) = Eigen::Vector3d::Unit(c).cross(Eigen::Vector3d(base.row(j))).transpose();
    removed.col(c) = Eigen::Map<const VectorXd>(MatrixXd(T.transpose()).data(), 3 * k);
    removed.col(3 + c) = Eigen::Map<const VectorXd>(MatrixXd(Rot.transpose()).data(), 3 * k);
  }
  removed.col(6) = Eigen::Map<const VectorXd>(MatrixXd(base.transpose()).data(), 3 * k);
  const MatrixXd basis = Eigen::HouseholderQR<MatrixXd>(removed).householderQ() * MatrixXd::Identity(3 * k, 7);
  std::normal_distribution<double> normal(0, 1);
  VectorXd d(3 * k);
  for (int i = 0; i < 3 * k; ++i) d[i] = normal(rng);
  d -= basis * (basis.transpose() * d);
  d.normalize();
  const MatrixXd D = Eigen::Map<const Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor>>(d.data(), k, 3);

  const double amplitude = 0.02, sigma = 0.001;
  std::vector<MatrixXd> shapes;
  std::vector<double> t;
  std::uniform_real_distribution<double> scale(50, 200), shift(-500, 500);
  for (int i = 0; i < n; ++i) {
    t.push_back(amplitude * normal(rng));
    MatrixXd X = base + t.back() * D;
    for (Eigen::Index j = 0; j < X.size(); ++j) X.data()[j] += sigma * normal(rng);
    shapes.push_back(similarity(X, scale(rng), random_rotation(rng), Eigen::RowVector3d(shift(rng), shift(rng), shift(rng))));
  }
  const ProcrustesResult r = generalized_procrustes(named(shapes));
  ASSERT_TRUE(r.converged);
  ASSERT_GE(r.eigenvalues.size(), 2);
  // PC1 in the base's frame: the mean is the base shape up to a rotation (Horn).
  const HornResult h = horn(r.mean, base);  // base ≈ mean Rᵀ
  const VectorXd pc = r.pc_directions.col(0);
  const MatrixXd P = Eigen::Map<const Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>>(pc.data(), k, 3);
  const double cosine = (P * h.R.transpose()).cwiseProduct(D).sum();
  EXPECT_GT(std::abs(cosine), 0.999) << "cos = " << cosine;
  // Predicted variances: along D the sample variance of t plus the noise's share σ²; the noise
  // fills the 3k − 7 = 29 tangent dimensions with σ² each.
  double mean_t = 0, var_t = 0;
  for (double x : t) mean_t += x / n;
  for (double x : t) var_t += (x - mean_t) * (x - mean_t) / (n - 1);
  EXPECT_NEAR(r.eigenvalues[0], var_t + sigma * sigma, 0.02 * var_t);
  const double predicted_total = var_t + (3 * k - 7) * sigma * sigma;
  EXPECT_NEAR(r.total_variance, predicted_total, 0.02 * predicted_total);
  EXPECT_NEAR(r.variance_share[0], (var_t + sigma * sigma) / predicted_total, 0.01);
  EXPECT_LT(r.variance_share[1], 0.01);
  std::printf("  PC1: |cos| with the deformation %.6f; eigenvalue %.4g (predicted %.4g); share %.4f (predicted %.4f)\n",
              std::abs(cosine), r.eigenvalues[0], var_t + sigma * sigma, r.variance_share[0],
              (var_t + sigma * sigma) / predicted_total);
  // Scores along PC1 follow t (up to the sign rule) and the sign rule holds.
  double st = 0, ss = 0, tt = 0;
  for (int i = 0; i < n; ++i) {
    st += r.scores(i, 0) * (t[i] - mean_t);
    ss += r.scores(i, 0) * r.scores(i, 0);
    tt += (t[i] - mean_t) * (t[i] - mean_t);
  }
  EXPECT_GT(std::abs(st) / std::sqrt(ss * tt), 0.99);
  for (Eigen::Index c = 0; c < r.eigenvalues.size(); ++c) {
    Eigen::Index farthest = 0;
    r.scores.col(c).cwiseAbs().maxCoeff(&farthest);
    EXPECT_GT(r.scores(farthest, c), 0) << "PC" << c + 1;
    EXPECT_NEAR(r.pc_directions.col(c).norm(), 1.0, 1e-12);
  }
}

TEST(Procrustes, PlanarInputIsTwoDimensionalAndNotReflected) {
  // Two 2D triangles-plus-one, mirror images in the plane: a 3D rotation could flip the plane and
  // match them; the 2D analysis must not.
  MatrixXd A(4, 3), B(4, 3);
  A << 0, 0, 0, 4, 0, 0, 1, 3, 0, 3, 1, 0;
  B = A;
  B.col(0) *= -1;
  const ProcrustesResult r = generalized_procrustes(named({A, B}));
  EXPECT_EQ(r.dimension, 2);
  EXPECT_EQ(r.mean.cols(), 2);
  EXPECT_GT(r.full_procrustes_distance[0], 0.05);
  EXPECT_NEAR(r.rotations[0].determinant(), 1.0, 1e-12);
  // Shape space of 4 planar landmarks: 2·4 − 4 = 4 dimensions; n − 1 = 1 PC.
  EXPECT_EQ(r.eigenvalues.size(), 1);
}

TEST(Procrustes, BadInputIsRefusedWithTheSpecimenNamed) {
  MatrixXd A(3, 3);
  A << 0, 0, 0, 1, 0, 0, 0, 1, 0;
  EXPECT_THROW(generalized_procrustes(named({A})), InvalidInput);
  MatrixXd two(2, 3);
  two << 0, 0, 0, 1, 1, 1;
  EXPECT_THROW(generalized_procrustes(named({two, two})), InvalidInput);
  MatrixXd same = MatrixXd::Constant(3, 3, 7.0);
  try {
    generalized_procrustes(named({A, same}));
    FAIL();
  } catch (const InvalidInput& e) {
    EXPECT_NE(std::string(e.what()).find("s1"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("coincide"), std::string::npos) << e.what();
  }
  MatrixXd bad = A;
  bad(1, 1) = std::nan("");
  EXPECT_THROW(generalized_procrustes(named({A, bad})), InvalidInput);
  MatrixXd four(4, 3);
  four << 0, 0, 0, 1, 0, 0, 0, 1, 0, 0, 0, 1;
  EXPECT_THROW(generalized_procrustes(named({A, four})), InvalidInput);

  LandmarkList list;
  list.landmarks = {{"nasion", Eigen::Vector3d(0, 0, 0), ""}, {"bregma", std::nullopt, ""}, {"inion", Eigen::Vector3d(1, 2, 3), ""}};
  try {
    configuration_from(list, {"nasion", "bregma", "inion"}, "skulls.tps: specimen 'S7'");
    FAIL();
  } catch (const InvalidInput& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("S7"), std::string::npos) << m;
    EXPECT_NE(m.find("'bregma' is missing"), std::string::npos) << m;
  }
  EXPECT_THROW(configuration_from(list, {"nasion", "inion"}, "x"), InvalidInput);            // extra landmark
  EXPECT_THROW(configuration_from(list, {"nasion", "bregma", "opisthion"}, "x"), InvalidInput);  // absent one
}

}  // namespace
}  // namespace osteon::morpho
