// osteon::morpho: generalized Procrustes analysis (GPA) of landmark configurations across a set
// of specimens, and the shape PCA of the aligned configurations in the tangent space of the mean
// (docs/morpho.md, "Procrustes and shape PCA").
//
// GPA as Gower (1975) and Rohlf & Slice (1990): every configuration is centred and scaled to
// unit centroid size, then rotated (proper rotations only, no reflection) to the mean, the mean
// recomputed and rescaled to unit size, until the sum of squared Procrustes distances to the
// mean stops decreasing by more than the tolerance. The aligned coordinates are projected
// orthogonally onto the tangent space at the mean (Rohlf 1999, geomorph's orthogonal projection)
// and their covariance is diagonalised.
#pragma once

#include <Eigen/Core>

#include <string>
#include <vector>

#include "osteon/core/diagnostic.h"
#include "osteon/morpho/landmark.h"

namespace osteon::morpho {

struct ProcrustesOptions {
  /// Stop when the mean shape (unit centroid size) moves by less than this between two
  /// iterations: |μ_new − μ_old|, the partial Procrustes distance between successive means
  /// (dimensionless; 1e-12 is ~1e4 rounding units of a unit vector).
  double tolerance = 1e-12;
  /// Iterations of "rotate all to the mean, recompute the mean"; not converged after this many:
  /// a procrustes.not_converged diagnostic (the last alignment is still returned).
  int max_iterations = 1000;
  /// An eigenvalue of the tangent-space covariance below this fraction of their sum is rounding
  /// noise, not shape variation: that PC is not reported (nor one below 1e-24, dimensionless,
  /// whatever the sum: identical shapes).
  double min_relative_eigenvalue = 1e-12;
};

/// One configuration: k landmarks, in millimetres (any frame), every landmark defined.
struct Configuration {
  std::string name;         ///< names the specimen in messages and outputs ("file.tps: ID")
  Eigen::MatrixXd points;   ///< k × d (d = 2 or 3) [mm]
};

struct ProcrustesResult {
  int dimension = 3;                       ///< d: 3, or 2 when every input z is exactly 0
  std::vector<std::string> landmark_names; ///< k, the first specimen's order
  std::vector<std::string> specimen_names; ///< n, input order
  /// The mean shape (k × d), centred, unit centroid size, in the orientation of the first
  /// specimen (the iteration starts from it; the mean of rotated inputs is the same shape,
  /// differently rotated).
  Eigen::MatrixXd mean;
  /// Aligned configurations (k × d each): centred, unit centroid size, rotated to the mean
  /// ("partial Procrustes fit"): aligned[i] = (X_i − 1 c_iᵀ) / centroid_size_i · rotations[i].
  std::vector<Eigen::MatrixXd> aligned;
  std::vector<Eigen::MatrixXd> rotations;  ///< d × d, det +1, acting on row vectors from the right
  Eigen::VectorXd centroid_size_mm;        ///< sqrt(Σ_j |x_j − c|²) of each input [mm]
  /// Distances of each aligned specimen to the mean, dimensionless (unit centroid size);
  /// with S = Σ of the singular values of meanᵀ X_i, the last one negated when the rotation
  /// would otherwise be a reflection (S = cos ρ):
  Eigen::VectorXd partial_procrustes_distance;  ///< |aligned − mean| = sqrt(2 − 2 S)
  Eigen::VectorXd full_procrustes_distance;     ///< sqrt(1 − S²) (Dryden & Mardia 2016, eq. 4.10)
  Eigen::VectorXd procrustes_rho;               ///< Riemannian distance ρ = arccos S [rad]
  int iterations = 0;
  bool converged = false;
  double sum_squared_distances = 0;        ///< Σ partial distance² at the end (what GPA minimises)
  double final_mean_change = 0;            ///< |μ_new − μ_old| of the last iteration

  // Shape PCA of the tangent coordinates v_i = x_i − (x_i · μ) μ (x_i, μ: aligned and mean
  // flattened row by row, x1 y1 z1 x2 ...), centred on their average; covariance with divisor n − 1.
  Eigen::MatrixXd tangent;        ///< n × kd tangent coordinates (before centring)
  Eigen::VectorXd eigenvalues;    ///< m, decreasing; m ≤ min(n − 1, kd − d(d+1)/2 − 1)
  Eigen::VectorXd variance_share; ///< eigenvalue / sum of all eigenvalues (the total shape variance)
  double total_variance = 0;      ///< trace of the tangent covariance
  /// kd × m, unit columns (the PC directions, flattened like the tangent coordinates). Sign
  /// rule: the specimen with the largest |score| on a PC scores positive on it (the lowest index
  /// among scores equal to 1e-9 relative), so signs do not depend on the input frames.
  Eigen::MatrixXd pc_directions;
  Eigen::MatrixXd scores;         ///< n × m: (v_i − v̄) · direction

  Diagnostics diagnostics;        ///< procrustes.not_converged, procrustes.collinear
};

/// GPA and shape PCA of `configurations` (n ≥ 2, each k × d with the same k ≥ 3 and d = 2 or 3,
/// the landmarks in the same homologous order). `landmark_names` (k, or empty: "1".."k") names
/// the rows. Throws InvalidInput naming the specimen for fewer than 2 specimens, fewer than 3
/// landmarks, mismatched shapes, non-finite coordinates or a configuration whose landmarks all
/// coincide (centroid size 0).
ProcrustesResult generalized_procrustes(const std::vector<Configuration>& configurations,
                                        const std::vector<std::string>& landmark_names = {},
                                        const ProcrustesOptions& options = {});

/// A landmark list as a configuration in the order of `names` (every name must be in the list
/// exactly once, the list must hold no other name, and none may be missing). Throws InvalidInput
/// "<what>: ..." naming the landmark otherwise; the message for a missing landmark says that GPA
/// needs every landmark in every specimen.
Configuration configuration_from(const LandmarkList& list, const std::vector<std::string>& names,
                                 const std::string& what);

/// The optimal rotation R (d × d, det +1) minimising |A R − B| for centred A, B (k × d), and
/// S = Σ of the singular values of Aᵀ B with the last negated when needed for det +1 (Kabsch;
/// Umeyama 1991). Used by GPA; exposed for tests and callers that align two configurations.
Eigen::MatrixXd optimal_rotation(const Eigen::MatrixXd& A, const Eigen::MatrixXd& B, double* S = nullptr);

}  // namespace osteon::morpho
