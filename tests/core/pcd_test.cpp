// PCD through PCL: ascii, binary and binary_compressed bodies, field conversion, round trips
// (float32 coordinates), content detection and the bad-input corpus (each refused before PCL
// sees it).
#include "osteon/core/atomic_file.h"
#include "osteon/core/error.h"
#include "osteon/core/io.h"
#include "bad_file_test.h"
#include "test_paths.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <stdexcept>
#include <string>
#include <vector>

namespace osteon {
namespace {

bool has_diagnostic(const GeometryData& data, const std::string& code) {
  for (const Diagnostic& d : data.diagnostics) {
    if (d.code == code) return true;
  }
  return false;
}

const ScalarField& scalar(const TriMesh& mesh, const std::string& name) {
  const ScalarField* field = find_scalar(mesh.scalars, name);
  if (!field) throw std::runtime_error("no scalar field " + name);
  return *field;
}

template <typename T>
void put(std::string& out, T value) {
  char raw[sizeof(T)];
  std::memcpy(raw, &value, sizeof(T));  // PCD binary is little-endian, as this machine is
  out.append(raw, sizeof(T));
}

// A valid LZF stream made only of literal runs (control byte n-1, then n <= 32 bytes): enough for
// PCL's decompressor, and independent of PCL's compressor.
std::string lzf_literals(const std::string& data) {
  std::string out;
  for (std::size_t pos = 0; pos < data.size(); pos += 32) {
    const std::size_t n = std::min<std::size_t>(32, data.size() - pos);
    out += static_cast<char>(n - 1);
    out.append(data, pos, n);
  }
  return out;
}

GeometryData read_pcd_text(const test::TempDir& dir, const std::string& name, const std::string& bytes) {
  test::write_text(dir.file(name), bytes);
  return read_geometry(dir.file(name));
}

PointCloud sample_cloud() {
  PointCloud cloud;
  cloud.P.resize(3, 3);
  cloud.P << 0.1, 1.0 / 3.0, -2.5e-7, 481.83712345678901, -88.4, 176.6, 0, 7, 12345.678901234567;
  return cloud;
}

TEST(PcdRoundTrip, BinaryPointNormalToFloat32Precision) {
  PointCloud cloud = sample_cloud();
  cloud.N.resize(3, 3);
  cloud.N << 0, 0, 1, 0.6, 0.8, 0, 0.2672612419124244, 0.5345224838248488, 0.8017837257372732;
  test::TempDir dir;
  write_point_cloud(dir.file("scan.pcd"), cloud);
  const std::string bytes = read_file(dir.file("scan.pcd"));
  EXPECT_NE(bytes.find("\nFIELDS x y z normal_x normal_y normal_z\n"), std::string::npos);
  EXPECT_NE(bytes.find("\nDATA binary\n"), std::string::npos);
  const GeometryData data = read_geometry(dir.file("scan.pcd"));
  EXPECT_EQ(data.info.format, FileFormat::Pcd);
  EXPECT_EQ(data.info.encoding, Encoding::BinaryLittleEndian);
  ASSERT_EQ(data.mesh.n_vertices(), 3);
  ASSERT_TRUE(data.mesh.has_normals());
  for (Eigen::Index i = 0; i < 3; ++i) {
    for (int k = 0; k < 3; ++k) {
      EXPECT_EQ(data.mesh.V(i, k), static_cast<double>(static_cast<float>(cloud.P(i, k))));
      EXPECT_EQ(data.mesh.N(i, k), static_cast<double>(static_cast<float>(cloud.N(i, k))));
    }
  }
  EXPECT_TRUE(data.mesh.scalars.empty());
  ASSERT_EQ(data.info.elements.size(), 1u);
  EXPECT_EQ(data.info.elements[0].count, 3);
  EXPECT_EQ(data.info.elements[0].properties[0].type, "float32");
}

TEST(PcdRoundTrip, AsciiKeepsColoursAndScalarsExactly) {
  PointCloud cloud = sample_cloud();
  cloud.C.resize(3, 3);
  cloud.C << 255, 0, 0, 1, 2, 3, 0, 0, 255;
  cloud.scalars.push_back({"scan_pass", Eigen::Vector3d(0, 1, 2)});
  cloud.scalars.push_back({"distance mm", Eigen::Vector3d(1.0 / 3.0, -1e-300, 12345.678901234567)});
  test::TempDir dir;
  WriteOptions options;
  options.encoding = Encoding::Ascii;
  write_point_cloud(dir.file("scan.pcd"), cloud, options);
  const std::string text = read_file(dir.file("scan.pcd"));
  EXPECT_NE(text.find("\nFIELDS x y z rgb scan_pass distance_mm\n"), std::string::npos);
  EXPECT_NE(text.find("\nDATA ascii\n"), std::string::npos);
  const GeometryData data = read_geometry(dir.file("scan.pcd"));
  EXPECT_EQ(data.info.encoding, Encoding::Ascii);
  ASSERT_TRUE(data.mesh.has_colors());
  EXPECT_EQ(data.mesh.C, cloud.C);
  EXPECT_EQ(scalar(data.mesh, "scan_pass").values, cloud.scalars[0].values);
  EXPECT_EQ(scalar(data.mesh, "distance_mm").values, cloud.scalars[1].values);
  EXPECT_EQ(data.mesh.V(1, 0), static_cast<double>(481.83712345678901f));
  // Binary too.
  write_point_cloud(dir.file("scan_b.pcd"), cloud);
  const GeometryData binary = read_geometry(dir.file("scan_b.pcd"));
  EXPECT_EQ(binary.mesh.C, cloud.C);
  EXPECT_EQ(scalar(binary.mesh, "distance_mm").values, cloud.scalars[1].values);
}

TEST(PcdRoundTrip, EmptyCloud) {
  test::TempDir dir;
  write_point_cloud(dir.file("empty.pcd"), PointCloud{});
  const GeometryData data = read_geometry(dir.file("empty.pcd"));
  EXPECT_EQ(data.mesh.n_vertices(), 0);
  EXPECT_TRUE(has_diagnostic(data, "pcd.no_points"));
}

TEST(PcdReader, HandWrittenAsciiWithPackedFloatRgbAndIntensity) {
  // rgb 0x00FF8000 stored as a float, the PointXYZRGB convention: its bits are the colour.
  const std::uint32_t bits = 0x00FF8000u;
  float packed = 0;
  std::memcpy(&packed, &bits, 4);
  char packed_text[64];
  std::snprintf(packed_text, sizeof packed_text, "%.9g", static_cast<double>(packed));
  test::TempDir dir;
  const GeometryData data = read_pcd_text(
      dir, "hand.pcd",
      "# .PCD v0.7 - Point Cloud Data file format\nVERSION 0.7\nFIELDS x y z rgb intensity\nSIZE 4 4 4 4 2\n"
      "TYPE F F F F U\nCOUNT 1 1 1 1 1\nWIDTH 2\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS 2\nDATA ascii\n"
      "1.5 2.5 3.5 " + std::string(packed_text) + " 700\n"
      "4 5 6 0 65535\n");
  ASSERT_EQ(data.mesh.n_vertices(), 2);
  EXPECT_EQ(data.mesh.V.row(0), Eigen::RowVector3d(1.5, 2.5, 3.5));
  ASSERT_TRUE(data.mesh.has_colors());
  EXPECT_EQ(data.mesh.C.row(0), (Eigen::Matrix<std::uint8_t, 1, 3>(255, 128, 0)));
  EXPECT_EQ(scalar(data.mesh, "intensity").values[1], 65535);
  EXPECT_EQ(data.info.comments, std::vector<std::string>{".PCD v0.7 - Point Cloud Data file format"});
  EXPECT_EQ(data.info.elements[0].properties[4].type, "uint16");
  EXPECT_FALSE(has_diagnostic(data, "pcd.viewpoint_ignored"));
}

TEST(PcdReader, BinaryCompressed) {
  // Compressed bodies are stored field by field: all x, then all y, then all z.
  const std::vector<float> x = {1, 2, 3}, y = {4, 5, 6}, z = {7, 8, 9.5f};
  std::string plain;
  for (const auto* column : {&x, &y, &z}) {
    for (float v : *column) put(plain, v);
  }
  const std::string compressed = lzf_literals(plain);
  std::string file =
      "VERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\nWIDTH 3\nHEIGHT 1\nPOINTS 3\n"
      "DATA binary_compressed\n";
  put(file, static_cast<std::uint32_t>(compressed.size()));
  put(file, static_cast<std::uint32_t>(plain.size()));
  file += compressed;
  test::TempDir dir;
  const GeometryData data = read_pcd_text(dir, "packed.pcd", file);
  ASSERT_EQ(data.mesh.n_vertices(), 3);
  EXPECT_EQ(data.mesh.V.row(2), Eigen::RowVector3d(3, 6, 9.5));
  EXPECT_EQ(data.info.encoding, Encoding::BinaryLittleEndian);
  EXPECT_TRUE(has_diagnostic(data, "pcd.binary_compressed"));
}

TEST(PcdReader, OrganisedCloudNanPointsAreDropped) {
  test::TempDir dir;
  const GeometryData data = read_pcd_text(
      dir, "organised.pcd",
      "VERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\nWIDTH 2\nHEIGHT 2\nPOINTS 4\nDATA ascii\n"
      "0 0 0\nnan nan nan\n1 1 1\n2 2 inf\n");
  ASSERT_EQ(data.mesh.n_vertices(), 2);
  EXPECT_EQ(data.mesh.V.row(1), Eigen::RowVector3d(1, 1, 1));
  EXPECT_TRUE(has_diagnostic(data, "pcd.nan_points_dropped"));
}

TEST(PcdReader, DoubleCoordinatesIntegerFieldsAndMultiValueFields) {
  std::string file =
      "VERSION 0.7\nFIELDS x y z label ring hist\nSIZE 8 8 8 1 2 4\nTYPE F F F U I F\nCOUNT 1 1 1 1 1 3\n"
      "WIDTH 2\nHEIGHT 1\nVIEWPOINT 1 2 3 1 0 0 0\nPOINTS 2\nDATA binary\n";
  for (int i = 0; i < 2; ++i) {
    put(file, 0.1 * (i + 1));
    put(file, 1.0 / 3.0);
    put(file, 481.83712345678901);
    put(file, static_cast<std::uint8_t>(200 + i));
    put(file, static_cast<std::int16_t>(-7 * (i + 1)));
    for (int k = 0; k < 3; ++k) put(file, 1.0f);
  }
  test::TempDir dir;
  const GeometryData data = read_pcd_text(dir, "doubles.pcd", file);
  ASSERT_EQ(data.mesh.n_vertices(), 2);
  EXPECT_EQ(data.mesh.V.row(1), Eigen::RowVector3d(0.2, 1.0 / 3.0, 481.83712345678901));  // lossless F8
  EXPECT_EQ(scalar(data.mesh, "label").values[1], 201);
  EXPECT_EQ(scalar(data.mesh, "ring").values[1], -14);
  EXPECT_EQ(find_scalar(data.mesh.scalars, "hist"), nullptr);
  EXPECT_TRUE(has_diagnostic(data, "pcd.multi_value_fields_skipped"));
  EXPECT_TRUE(has_diagnostic(data, "pcd.viewpoint_ignored"));
  EXPECT_EQ(data.info.elements[0].properties[5].type, "float32[3]");
}

TEST(PcdReader, NonFiniteNormalsAreDropped) {
  test::TempDir dir;
  const GeometryData data = read_pcd_text(
      dir, "normals.pcd",
      "FIELDS x y z normal_x normal_y normal_z\nSIZE 4 4 4 4 4 4\nTYPE F F F F F F\nWIDTH 2\nPOINTS 2\n"
      "DATA ascii\n0 0 0 0 0 1\n1 1 1 nan nan nan\n");
  EXPECT_EQ(data.mesh.n_vertices(), 2);
  EXPECT_FALSE(data.mesh.has_normals());
  EXPECT_TRUE(has_diagnostic(data, "pcd.normals_not_finite"));
}

TEST(PcdDetection, PcdWithAnotherExtension) {
  test::TempDir dir;
  write_point_cloud(dir.file("scan.pcd"), sample_cloud());
  std::filesystem::rename(dir.file("scan.pcd"), dir.file("scan.dat"));
  const GeometryData data = read_geometry(dir.file("scan.dat"));
  EXPECT_EQ(data.info.format, FileFormat::Pcd);
  EXPECT_EQ(data.mesh.n_vertices(), 3);
}

TEST(PcdWriter, RefusesBigEndianAndCollidingNames) {
  test::TempDir dir;
  WriteOptions big;
  big.encoding = Encoding::BinaryBigEndian;
  EXPECT_THROW(write_point_cloud(dir.file("a.pcd"), sample_cloud(), big), InvalidInput);
  PointCloud cloud = sample_cloud();
  cloud.scalars.push_back({"x", Eigen::Vector3d::Zero()});
  EXPECT_THROW(write_point_cloud(dir.file("b.pcd"), cloud), InvalidInput);
  EXPECT_FALSE(std::filesystem::exists(dir.file("b.pcd")));
}

// ---- bad input -------------------------------------------------------------------------

using test::BadFileTest;

INSTANTIATE_TEST_SUITE_P(
    Pcd, BadFileTest,
    ::testing::Values(
        test::BadFile{"pcd_points_exceed_bytes.pcd", "byte 109",
                "POINTS 1000000 × 12-byte records need 12000000 bytes of binary data, but only 36 bytes follow"},
        test::BadFile{"pcd_ascii_points_exceed_bytes.pcd", "line 9",
                "POINTS 1000000 with 3 values each need at least 5999999 bytes, but only 6 follow"},
        test::BadFile{"pcd_missing_fields.pcd", "", "the header has no FIELDS line"},
        test::BadFile{"pcd_no_xyz.pcd", "", "FIELDS has no single-valued 'z' coordinate (found: x y intensity)"},
        test::BadFile{"pcd_size_count_mismatch.pcd", "line 3", "SIZE lists 2 values for 3 FIELDS"},
        test::BadFile{"pcd_bad_type.pcd", "line 4", "field 'z' has TYPE 'X' with SIZE 4"},
        test::BadFile{"pcd_count_zero.pcd", "line 5", "field 'z' has COUNT 0"},
        test::BadFile{"pcd_width_height_mismatch.pcd", "line 9", "WIDTH × HEIGHT (3 × 2) differs from POINTS (5)"},
        test::BadFile{"pcd_negative_points.pcd", "line 8", "POINTS -1 is out of range"},
        test::BadFile{"pcd_unknown_data_kind.pcd", "line 9", "unknown DATA kind 'binary_lzma'"},
        test::BadFile{"pcd_data_without_kind.pcd", "line 9", "DATA needs one of ascii, binary, binary_compressed"},
        test::BadFile{"pcd_no_data_line.pcd", "", "the header has no DATA line"},
        test::BadFile{"pcd_unknown_header_line.pcd", "line 6", "unknown PCD header line 'COLOR'"},
        test::BadFile{"pcd_blank_header_line.pcd", "line 3", "a header line holds only blanks"},
        test::BadFile{"pcd_ascii_short_line.pcd", "line 11", "2 values, but FIELDS and COUNT declare 3 per point"},
        test::BadFile{"pcd_ascii_truncated.pcd", "line 11", "the file ends after 2 of 3 points (truncated?)"},
        test::BadFile{"pcd_ascii_garbage.pcd", "line 10", "field 'z': expected a number, found 'abc'"},
        test::BadFile{"pcd_compressed_size_exceeds.pcd", "byte 108", "the compressed block claims 1000000 bytes, but only 4 follow"},
        test::BadFile{"pcd_compressed_size_mismatch.pcd", "byte 112",
                "the uncompressed size 24 differs from POINTS × record size (36)"},
        test::BadFile{"pcd_body_looks_like_header.pcd", "byte 97",
                "the data after the DATA line begins with 'POINTS', which PCL would read as another header line"}),
    test::bad_file_test_name);

}  // namespace
}  // namespace osteon
