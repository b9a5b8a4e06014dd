// RANSAC planes by PCL's sample consensus, in the module osteon_recon_pcl (detail/pcl_module.h).
#include "detail/pcl_module.h"

#include <pcl/point_cloud.h>
#include <pcl/point_types.h>
#include <pcl/sample_consensus/ransac.h>
#include <pcl/sample_consensus/sac_model_plane.h>

#include <cmath>

#include "osteon/core/rng.h"

namespace osteon::recon::pcl_module {

using detail::RansacPlane;

namespace {

// PCL's models draw their samples from a protected boost::mt19937 that the constructor seeds
// with 12345 (or the time); SACSegmentation offers no way to set it. Reseeding it here is the
// only change: the model is otherwise PCL's precompiled SampleConsensusModelPlane<PointXYZ>.
class SeededPlaneModel : public pcl::SampleConsensusModelPlane<pcl::PointXYZ> {
 public:
  SeededPlaneModel(const pcl::PointCloud<pcl::PointXYZ>::ConstPtr& cloud, std::uint64_t seed)
      : pcl::SampleConsensusModelPlane<pcl::PointXYZ>(cloud, false) {
    rng_alg_.seed(static_cast<unsigned>(splitmix64(seed) >> 32));
  }
};

// RandomSampleConsensus keeps its iteration count protected; this exposes it for the report.
class CountingRansac : public pcl::RandomSampleConsensus<pcl::PointXYZ> {
 public:
  using pcl::RandomSampleConsensus<pcl::PointXYZ>::RandomSampleConsensus;
  int iterations() const { return iterations_; }
};

}  // namespace

RansacPlane ransac_plane(const Points3& P, double threshold_mm, int max_iterations, double probability,
                         std::uint64_t seed) {
  RansacPlane out;
  if (P.rows() < 3) return out;
  auto cloud = pcl::make_shared<pcl::PointCloud<pcl::PointXYZ>>();
  cloud->resize(static_cast<std::size_t>(P.rows()));
  for (Eigen::Index i = 0; i < P.rows(); ++i) {
    (*cloud)[static_cast<std::size_t>(i)] =
        pcl::PointXYZ(static_cast<float>(P(i, 0)), static_cast<float>(P(i, 1)), static_cast<float>(P(i, 2)));
  }
  auto model = pcl::make_shared<SeededPlaneModel>(cloud, seed);
  CountingRansac ransac(model, threshold_mm);
  ransac.setMaxIterations(max_iterations);
  ransac.setProbability(probability);
  ransac.setNumberOfThreads(-1);  // OpenMP off: the sample draws must stay in one order
  if (!ransac.computeModel()) return out;
  Eigen::VectorXf c;
  ransac.getModelCoefficients(c);
  if (c.size() != 4) return out;
  const Eigen::Vector3d n(c[0], c[1], c[2]);
  const double norm = n.norm();
  if (!(norm > 0) || !std::isfinite(norm)) return out;
  out.found = true;
  out.normal = n / norm;
  out.offset_mm = -static_cast<double>(c[3]) / norm;
  out.iterations = ransac.iterations();
  pcl::Indices inliers;
  ransac.getInliers(inliers);
  out.n_inliers = static_cast<std::int64_t>(inliers.size());
  return out;
}

}  // namespace osteon::recon::pcl_module
