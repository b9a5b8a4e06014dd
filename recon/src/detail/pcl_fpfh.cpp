// FPFH by PCL, in the module osteon_recon_pcl (detail/pcl_module.h): with pcl_plane.cpp the only
// files of recon that include PCL headers.
#include "detail/pcl_module.h"

#include <pcl/features/fpfh.h>
#include <pcl/point_cloud.h>
#include <pcl/point_types.h>
#include <pcl/search/kdtree.h>

#include <cmath>

namespace osteon::recon::pcl_module {

using detail::FpfhFeatures;

FpfhFeatures fpfh_features(const Points3& P, const Points3& N, double radius_mm, int min_neighbours) {
  FpfhFeatures out;
  const Eigen::Index n = P.rows();
  out.H.resize(n, 33);
  out.valid.assign(static_cast<std::size_t>(n), 0);
  if (n == 0) return out;
  auto cloud = pcl::make_shared<pcl::PointCloud<pcl::PointXYZ>>();
  auto normals = pcl::make_shared<pcl::PointCloud<pcl::Normal>>();
  cloud->resize(static_cast<std::size_t>(n));
  normals->resize(static_cast<std::size_t>(n));
  for (Eigen::Index i = 0; i < n; ++i) {
    auto& p = (*cloud)[static_cast<std::size_t>(i)];
    p.x = static_cast<float>(P(i, 0));
    p.y = static_cast<float>(P(i, 1));
    p.z = static_cast<float>(P(i, 2));
    auto& q = (*normals)[static_cast<std::size_t>(i)];
    q.normal_x = static_cast<float>(N(i, 0));
    q.normal_y = static_cast<float>(N(i, 1));
    q.normal_z = static_cast<float>(N(i, 2));
    q.curvature = 0;
  }
  cloud->is_dense = true;
  normals->is_dense = true;
  auto tree = pcl::make_shared<pcl::search::KdTree<pcl::PointXYZ>>(true);  // sorted results
  pcl::FPFHEstimation<pcl::PointXYZ, pcl::Normal, pcl::FPFHSignature33> estimation;
  estimation.setInputCloud(cloud);
  estimation.setInputNormals(normals);
  estimation.setSearchMethod(tree);
  estimation.setRadiusSearch(radius_mm);
  pcl::PointCloud<pcl::FPFHSignature33> features;
  estimation.compute(features);

  // Support: the number of neighbours within the radius (the same tree, already built).
  pcl::Indices found;
  std::vector<float> d_sq;
  for (Eigen::Index i = 0; i < n; ++i) {
    const auto& h = features[static_cast<std::size_t>(i)].histogram;
    bool finite = true;
    float sum = 0;
    for (int k = 0; k < 33; ++k) {
      out.H(i, k) = h[k];
      finite = finite && std::isfinite(h[k]);
      sum += h[k];
    }
    const int neighbours = tree->radiusSearch((*cloud)[static_cast<std::size_t>(i)], radius_mm, found, d_sq) - 1;
    out.valid[static_cast<std::size_t>(i)] = finite && sum > 0 && neighbours >= min_neighbours;
    if (!out.valid[static_cast<std::size_t>(i)]) out.H.row(i).setZero();
  }
  return out;
}

}  // namespace osteon::recon::pcl_module
