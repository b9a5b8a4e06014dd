// Text point lists (XYZ / ASC / PTS / CSV): separators, headers, column guesses, PTS counts,
// round trips, content detection and the bad-input corpus.
#include "osteon/core/atomic_file.h"
#include "osteon/core/error.h"
#include "osteon/core/io.h"
#include "bad_file_test.h"
#include "test_paths.h"

#include <gtest/gtest.h>

#include <string>
#include <vector>

namespace osteon {
namespace {

GeometryData read_xyz_text(const std::string& text, const std::string& name = "memory.xyz") {
  return read_geometry_from_memory(text, name);
}

bool has_diagnostic(const GeometryData& data, const std::string& code) {
  for (const Diagnostic& d : data.diagnostics) {
    if (d.code == code) return true;
  }
  return false;
}

std::vector<std::string> scalar_names(const GeometryData& data) {
  std::vector<std::string> names;
  for (const ScalarField& f : data.mesh.scalars) names.push_back(f.name);
  return names;
}

FileError xyz_error(const std::string& text, const std::string& name = "bad.xyz") {
  try {
    read_xyz_text(text, name);
  } catch (const FileError& e) {
    return e;
  }
  ADD_FAILURE() << "no FileError for:\n" << text;
  return FileError(name, "", "no error");
}

TEST(XyzReader, ThreeColumnsWithAnySeparator) {
  const GeometryData data = read_xyz_text("1 2 3\n4\t5\t6\n7,8,9\n10;11;12\n 13 ,\t14 ; 15 \r\n");
  EXPECT_EQ(data.info.format, FileFormat::Xyz);
  EXPECT_EQ(data.info.encoding, Encoding::Ascii);
  ASSERT_EQ(data.mesh.n_vertices(), 5);
  EXPECT_EQ(data.mesh.n_faces(), 0);
  EXPECT_EQ(data.mesh.V.row(4), Eigen::RowVector3d(13, 14, 15));
  EXPECT_TRUE(data.mesh.scalars.empty());
  EXPECT_FALSE(has_diagnostic(data, "xyz.columns_guessed"));
  ASSERT_EQ(data.info.elements.size(), 1u);
  EXPECT_EQ(data.info.elements[0].count, 5);
}

TEST(XyzReader, SixColumnsAreNormals) {
  const GeometryData data = read_xyz_text("0 0 0 0 0 1\n1 0 0 0 1.5 0\n");  // 1.5: not a colour
  ASSERT_TRUE(data.mesh.has_normals());
  EXPECT_EQ(data.mesh.N.row(1), Eigen::RowVector3d(0, 1, 0));  // normalised
  EXPECT_FALSE(data.mesh.has_colors());
}

TEST(XyzReader, SixIntegerColumnsThatAreNotUnitVectorsAreColours) {
  const GeometryData data = read_xyz_text("0 0 0 255 0 0\n1 0 0 0 128 64\n");
  EXPECT_FALSE(data.mesh.has_normals());
  ASSERT_TRUE(data.mesh.has_colors());
  EXPECT_EQ(data.mesh.C.row(1), (Eigen::Matrix<std::uint8_t, 1, 3>(0, 128, 64)));
  EXPECT_TRUE(has_diagnostic(data, "xyz.columns_guessed"));
}

TEST(XyzReader, FourColumnsIntensityAndSevenColumnPts) {
  const GeometryData four = read_xyz_text("1 2 3 0.5\n4 5 6 0.25\n");
  ASSERT_EQ(scalar_names(four), std::vector<std::string>{"intensity"});
  EXPECT_EQ(four.mesh.scalars[0].values[1], 0.25);

  // Leica PTS: a count line, then x y z intensity r g b.
  const GeometryData pts = read_xyz_text("2\n1 2 3 -1024 10 20 30\n4 5 6 512 40 50 60\n", "scan.pts");
  ASSERT_EQ(pts.mesh.n_vertices(), 2);
  ASSERT_EQ(scalar_names(pts), std::vector<std::string>{"intensity"});
  EXPECT_EQ(pts.mesh.scalars[0].values[0], -1024);
  ASSERT_TRUE(pts.mesh.has_colors());
  EXPECT_EQ(pts.mesh.C.row(1), (Eigen::Matrix<std::uint8_t, 1, 3>(40, 50, 60)));
  EXPECT_FALSE(has_diagnostic(pts, "xyz.pts_count_mismatch"));
}

TEST(XyzReader, PtsSectionsAndWrongCounts) {
  const GeometryData sections = read_xyz_text("2\n1 2 3\n4 5 6\n1\n7 8 9\n", "two_scans.pts");
  EXPECT_EQ(sections.mesh.n_vertices(), 3);
  EXPECT_FALSE(has_diagnostic(sections, "xyz.pts_count_mismatch"));
  const GeometryData wrong = read_xyz_text("5\n1 2 3\n4 5 6\n", "wrong.pts");
  EXPECT_EQ(wrong.mesh.n_vertices(), 2);
  EXPECT_TRUE(has_diagnostic(wrong, "xyz.pts_count_mismatch"));
  // A lone integer where no scan ends is a damaged line, not a count.
  const FileError damaged = xyz_error("1 2 3\n4\n7 8 9\n");
  EXPECT_EQ(damaged.location(), "line 2");
  EXPECT_NE(damaged.problem().find("1 columns, but the first data line (line 1) has 3"), std::string::npos);
}

TEST(XyzReader, HeaderLineMapsColumnsByName) {
  const GeometryData data = read_xyz_text(
      "Intensity,Z,Y,X,NZ,NY,NX,Red,Green,Blue\n"
      "0.5,3,2,1,1,0,0,255,0,0\n"
      "0.7,6,5,4,0,1,0,0,255,0\n",
      "scan.csv");
  ASSERT_EQ(data.mesh.n_vertices(), 2);
  EXPECT_EQ(data.mesh.V.row(0), Eigen::RowVector3d(1, 2, 3));
  ASSERT_TRUE(data.mesh.has_normals());
  EXPECT_EQ(data.mesh.N.row(0), Eigen::RowVector3d(0, 0, 1));
  ASSERT_TRUE(data.mesh.has_colors());
  EXPECT_EQ(data.mesh.C.row(1), (Eigen::Matrix<std::uint8_t, 1, 3>(0, 255, 0)));
  EXPECT_EQ(scalar_names(data), std::vector<std::string>{"Intensity"});
  EXPECT_FALSE(has_diagnostic(data, "xyz.columns_guessed"));
  ASSERT_EQ(data.info.elements[0].properties.size(), 10u);
  EXPECT_EQ(data.info.elements[0].properties[3].name, "X");
}

TEST(XyzReader, CloudCompareCommentHeader) {
  const GeometryData data =
      read_xyz_text("//X,Y,Z,R,G,B,Nx,Ny,Nz,Scalar_field\n1,2,3,10,20,30,0,0,1,7.5\n4,5,6,40,50,60,0,1,0,8.5\n");
  ASSERT_TRUE(data.mesh.has_colors());
  ASSERT_TRUE(data.mesh.has_normals());
  EXPECT_EQ(data.mesh.C.row(0), (Eigen::Matrix<std::uint8_t, 1, 3>(10, 20, 30)));
  EXPECT_EQ(data.mesh.N.row(1), Eigen::RowVector3d(0, 1, 0));
  EXPECT_EQ(scalar_names(data), std::vector<std::string>{"Scalar_field"});
  // A comment that does not match the column count is just a comment.
  const GeometryData plain = read_xyz_text("# x y z nx ny nz\n1 2 3\n");
  EXPECT_FALSE(plain.mesh.has_normals());
  EXPECT_EQ(plain.info.comments, std::vector<std::string>{"x y z nx ny nz"});
}

TEST(XyzReader, IncompleteNormalOrColourGroupsAreScalars) {
  const GeometryData data = read_xyz_text("x y z nx r\n1 2 3 0.5 9\n");
  EXPECT_FALSE(data.mesh.has_normals());
  EXPECT_FALSE(data.mesh.has_colors());
  EXPECT_EQ(scalar_names(data), (std::vector<std::string>{"nx", "r"}));
}

TEST(XyzReader, OtherWidthsBecomeNumberedColumns) {
  const GeometryData five = read_xyz_text("1 2 3 4 5\n");
  EXPECT_EQ(scalar_names(five), (std::vector<std::string>{"column_4", "column_5"}));
  EXPECT_TRUE(has_diagnostic(five, "xyz.columns_guessed"));
  const GeometryData nine = read_xyz_text("1 2 3 0 0 1 7 8 9\n4 5 6 1 0 0 7 8 9\n");
  ASSERT_TRUE(nine.mesh.has_normals());
  EXPECT_EQ(scalar_names(nine), (std::vector<std::string>{"column_7", "column_8", "column_9"}));
  const GeometryData eight = read_xyz_text("1 2 3 4 5 6 7 8\n");
  EXPECT_FALSE(eight.mesh.has_normals());
  EXPECT_EQ(eight.mesh.scalars.size(), 5u);
}

TEST(XyzReader, CommentsBlankLinesAndNanScalars) {
  const GeometryData data = read_xyz_text("# scanner export\n// second\n\n1 2 3 nan\n  \n4 5 6 1\n");
  ASSERT_EQ(data.mesh.n_vertices(), 2);
  EXPECT_TRUE(std::isnan(data.mesh.scalars[0].values[0]));  // a missing scalar is not an error
  EXPECT_EQ(data.info.comments, (std::vector<std::string>{"scanner export", "second"}));
}

TEST(XyzReader, DecimalCommasAreRefused) {
  const FileError spaces = xyz_error("1,5 2,5 3,5\n");
  EXPECT_EQ(spaces.location(), "line 1");
  EXPECT_NE(spaces.problem().find("decimal commas (e.g. '1,5')"), std::string::npos);
  EXPECT_NE(xyz_error("1,5;2,25;3,0\n").problem().find("decimal commas"), std::string::npos);
  EXPECT_EQ(read_xyz_text("1,5,2\n").mesh.V.row(0), Eigen::RowVector3d(1, 5, 2));  // plain CSV
}

TEST(XyzRoundTrip, PositionsAndNormalsAreExact) {
  PointCloud cloud;
  cloud.P.resize(3, 3);
  cloud.P << 0.1, 1.0 / 3.0, -2.5e-7, 481.83712345678901, -88.4, 1e-300, 0, 7, 12345.678901234567;
  cloud.N.resize(3, 3);
  cloud.N << 0, 0, 1, 0.6, 0.8, 0, 0.2672612419124244, 0.5345224838248488, 0.8017837257372732;
  test::TempDir dir;
  WriteOptions options;
  options.comments = {"pass 1"};
  write_point_cloud(dir.file("scan.xyz"), cloud, options);
  const std::string text = read_file(dir.file("scan.xyz"));
  EXPECT_EQ(text.rfind("# pass 1\n# x y z nx ny nz\n", 0), 0u);
  const PointCloud back = read_point_cloud(dir.file("scan.xyz"));
  EXPECT_EQ(back.P, cloud.P);
  EXPECT_EQ(back.N, cloud.N);

  cloud.N.resize(0, 3);
  write_point_cloud(dir.file("plain.asc"), cloud);
  EXPECT_EQ(read_file(dir.file("plain.asc")).rfind("# x y z\n0.1 ", 0), 0u);
  EXPECT_EQ(read_point_cloud(dir.file("plain.asc")).P, cloud.P);
}

TEST(XyzDetection, ContentAndExtension) {
  // Numbers alone are recognised whatever the name; a header needs a text-point extension.
  EXPECT_EQ(read_xyz_text("1 2 3\n", "points.dat").info.format, FileFormat::Xyz);
  EXPECT_EQ(read_xyz_text("x;y;z\n1;2;3\n", "points.csv").info.format, FileFormat::Xyz);
  EXPECT_EQ(read_xyz_text("12\n1 2 3\n", "scan.pts").mesh.n_vertices(), 1);
  EXPECT_THROW(read_xyz_text("x y z\n1 2 3\n", "points.dat"), FileError);
}

// ---- bad input -------------------------------------------------------------------------

using test::BadFileTest;

INSTANTIATE_TEST_SUITE_P(
    Xyz, BadFileTest,
    ::testing::Values(
        test::BadFile{"xyz_ragged_columns.xyz", "line 4",
                "4 columns, but the first data line (line 2) has 3: every line must have the same number of columns"},
        test::BadFile{"xyz_nan.xyz", "line 3", "x, y or z is NaN or infinite"},
        test::BadFile{"xyz_inf.asc", "line 2", "x, y or z is NaN or infinite"},
        test::BadFile{"xyz_nan_with_header.csv", "line 3", "'z' is NaN or infinite"},
        test::BadFile{"xyz_garbage.xyz", "line 3", "column 2: expected a number, found '2.0f'"},
        test::BadFile{"xyz_two_columns.xyz", "line 1", "a point needs at least 3 columns (x y z), found 2"},
        test::BadFile{"xyz_header_without_xyz.csv", "line 1",
                "expected numbers or a header line naming the x, y and z columns, found 'a'"},
        test::BadFile{"xyz_header_count_mismatch.csv", "line 2", "4 columns, but the header (line 1) names 3"},
        test::BadFile{"xyz_duplicate_column.csv", "line 2", "the header names the column 'x' twice"},
        test::BadFile{"xyz_nan_normal.xyz", "", "the normal of point 2 (the data line of that number) is NaN or infinite"},
        test::BadFile{"xyz_decimal_commas.asc", "line 1", "decimal commas"},
        test::BadFile{"xyz_only_comments.xyz", "", "no data lines: the file holds no points"}),
    test::bad_file_test_name);

}  // namespace
}  // namespace osteon
