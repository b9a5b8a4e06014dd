#include "osteon/core/validate.h"

#include "osteon/core/error.h"

#include <gtest/gtest.h>

#include <limits>

namespace osteon {
namespace {

TriMesh triangle() {
  TriMesh mesh;
  mesh.V.resize(3, 3);
  mesh.V << 0, 0, 0, 1, 0, 0, 0, 1, 0;
  mesh.F.resize(1, 3);
  mesh.F << 0, 1, 2;
  return mesh;
}

std::string message_of(const TriMesh& mesh) {
  try {
    validate(mesh, "test mesh");
  } catch (const InvalidInput& e) {
    return e.what();
  }
  return "";
}

TEST(Validate, AcceptsAGoodMesh) { EXPECT_EQ(message_of(triangle()), ""); }

TEST(Validate, RejectsNaNAndInfNamingTheRow) {
  TriMesh mesh = triangle();
  mesh.V(1, 2) = std::numeric_limits<double>::quiet_NaN();
  EXPECT_EQ(message_of(mesh), "test mesh: vertex row 1 is not finite (NaN or Inf)");
  mesh.V(1, 2) = std::numeric_limits<double>::infinity();
  EXPECT_NE(message_of(mesh).find("vertex row 1"), std::string::npos);
}

TEST(Validate, RejectsOutOfRangeAndNegativeIndices) {
  TriMesh mesh = triangle();
  mesh.F(0, 2) = 3;
  EXPECT_EQ(message_of(mesh), "test mesh: face 0 refers to vertex 3, outside [0, 3)");
  mesh.F(0, 2) = -1;
  EXPECT_EQ(message_of(mesh), "test mesh: face 0 refers to vertex -1, outside [0, 3)");
}

TEST(Validate, RejectsAttributeShapeMismatch) {
  TriMesh mesh = triangle();
  mesh.N = Points3::Zero(2, 3);
  EXPECT_NE(message_of(mesh).find("normals has 2 rows, expected 3"), std::string::npos);
  mesh = triangle();
  mesh.scalars.push_back({"quality", Eigen::VectorXd::Zero(4)});
  EXPECT_NE(message_of(mesh).find("scalar field 'quality' has 4 rows"), std::string::npos);
  mesh = triangle();
  mesh.face_scalars.push_back({"label", Eigen::VectorXd::Zero(2)});
  EXPECT_NE(message_of(mesh).find("one per face"), std::string::npos);
}

TEST(Validate, PointCloudRejectsNonFinite) {
  PointCloud cloud;
  cloud.P = Points3::Zero(2, 3);
  EXPECT_NO_THROW(validate(cloud, "cloud"));
  cloud.P(0, 0) = std::numeric_limits<double>::quiet_NaN();
  EXPECT_THROW(validate(cloud, "cloud"), InvalidInput);
}

}  // namespace
}  // namespace osteon
