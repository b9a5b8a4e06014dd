// Helpers on the geometry types (osteon/core/mesh.h).
#include "osteon/core/mesh.h"

#include <gtest/gtest.h>

namespace osteon {
namespace {

TEST(SelectPoints, KeepsEveryAttributeOfTheChosenRowsInTheGivenOrder) {
  PointCloud cloud;
  cloud.P.resize(4, 3);
  cloud.P << 0, 0, 0, 1, 1, 1, 2, 2, 2, 3, 3, 3;
  cloud.N = cloud.P * 0.5;
  cloud.C.resize(4, 3);
  for (int i = 0; i < 4; ++i) cloud.C.row(i) << 10 * i, 20 * i, 30 * i;
  cloud.scalars.push_back({"label", Eigen::Vector4d(7, 8, 9, 10)});
  const PointCloud picked = select_points(cloud, {3, 1, 1});
  ASSERT_EQ(picked.n_points(), 3);
  EXPECT_EQ(picked.P.row(0), cloud.P.row(3));
  EXPECT_EQ(picked.P.row(1), cloud.P.row(1));
  EXPECT_EQ(picked.P.row(2), cloud.P.row(1));
  EXPECT_EQ(picked.N.row(0), cloud.N.row(3));
  EXPECT_EQ(picked.C.row(0), cloud.C.row(3));
  ASSERT_EQ(picked.scalars.size(), 1u);
  EXPECT_EQ(picked.scalars[0].name, "label");
  EXPECT_EQ(picked.scalars[0].values, Eigen::Vector3d(10, 8, 8));
  // No normals or colours in, none out; no rows, an empty cloud with the same fields.
  PointCloud bare;
  bare.P = cloud.P;
  const PointCloud none = select_points(bare, {});
  EXPECT_EQ(none.n_points(), 0);
  EXPECT_FALSE(none.has_normals());
  EXPECT_FALSE(none.has_colors());
  EXPECT_EQ(select_points(cloud, {}).scalars.size(), 1u);
}

}  // namespace
}  // namespace osteon
