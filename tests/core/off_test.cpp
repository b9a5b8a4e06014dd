// OFF reading and writing: the Geomview header variants, polygons, comments, round trips,
// content detection and the bad-input corpus.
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

GeometryData read_off_text(const std::string& text, const std::string& name = "memory.off") {
  return read_geometry_from_memory(text, name);
}

bool has_diagnostic(const GeometryData& data, const std::string& code) {
  for (const Diagnostic& d : data.diagnostics) {
    if (d.code == code) return true;
  }
  return false;
}

FileError off_error(const std::string& text) {
  try {
    read_off_text(text, "bad.off");
  } catch (const FileError& e) {
    return e;
  }
  ADD_FAILURE() << "no FileError for:\n" << text;
  return FileError("bad.off", "", "no error");
}

TEST(OffReader, PlainOffWithCommentsAnywhere) {
  const std::string text =
      "# a tetrahedron\n"
      "OFF # keyword\n"
      "\n"
      "# counts follow\n"
      "4 4 6\n"
      "0 0 0   # origin\n"
      "1 0 0\n"
      "0 1 0\n"
      "0 0 1\n"
      "3 0 2 1\n"
      "3 0 1 3\n"
      "# between faces\n"
      "3 0 3 2\n"
      "3 1 2 3\n";
  const GeometryData data = read_off_text(text);
  EXPECT_EQ(data.info.format, FileFormat::Off);
  EXPECT_EQ(data.info.encoding, Encoding::Ascii);
  ASSERT_EQ(data.mesh.n_vertices(), 4);
  ASSERT_EQ(data.mesh.n_faces(), 4);
  EXPECT_EQ(data.mesh.V.row(3), Eigen::RowVector3d(0, 0, 1));
  EXPECT_EQ(data.mesh.F.row(2), (Eigen::Matrix<std::int32_t, 1, 3>(0, 3, 2)));
  EXPECT_FALSE(data.mesh.has_normals());
  EXPECT_FALSE(data.mesh.has_colors());
  ASSERT_EQ(data.info.elements.size(), 2u);
  EXPECT_EQ(data.info.elements[1].count, 4);
}

TEST(OffReader, CountsOnTheKeywordLineAndWithoutEdgeCount) {
  const GeometryData same_line = read_off_text("OFF 3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n");
  EXPECT_EQ(same_line.mesh.n_faces(), 1);
  const GeometryData two_counts = read_off_text("OFF\r\n3 1\r\n0 0 0\r\n1 0 0\r\n0 1 0\r\n3 0 1 2\r\n");
  EXPECT_EQ(two_counts.mesh.n_faces(), 1);
  const GeometryData n_dim = read_off_text("nOFF\n3\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n");
  EXPECT_EQ(n_dim.mesh.n_faces(), 1);
}

TEST(OffReader, PolygonsAreFannedAndFaceColoursIgnored) {
  const GeometryData data = read_off_text(
      "OFF\n5 2 0\n0 0 0\n1 0 0\n2 1 0\n1 2 0\n0 1 0\n"
      "5 0 1 2 3 4 255 0 0\n"
      "4 0 1 2 3 0.5 0.5 0.5 1\n");
  ASSERT_EQ(data.mesh.n_faces(), 5);
  EXPECT_EQ(data.info.n_polygons_triangulated, 2);
  EXPECT_EQ(data.mesh.F.row(2), (Eigen::Matrix<std::int32_t, 1, 3>(0, 3, 4)));
  EXPECT_TRUE(has_diagnostic(data, "off.face_colours_ignored"));
}

TEST(OffReader, CoffIntegerAndFloatColours) {
  // MeshLab: 0..255 integers with alpha.
  const GeometryData ints = read_off_text("COFF\n3 1 0\n0 0 0 255 0 0 255\n1 0 0 0 128 0 255\n0 1 0 0 0 7 255\n3 0 1 2\n");
  ASSERT_TRUE(ints.mesh.has_colors());
  EXPECT_EQ(ints.mesh.C.row(1), (Eigen::Matrix<std::uint8_t, 1, 3>(0, 128, 0)));
  EXPECT_EQ(ints.mesh.C.row(2), (Eigen::Matrix<std::uint8_t, 1, 3>(0, 0, 7)));
  // Geomview: 0..1 floats, alpha optional.
  const GeometryData floats = read_off_text("COFF\n3 1 0\n0 0 0 1 0 0\n1 0 0 0 0.5 0 1\n0 1 0 0 0 1\n3 0 1 2\n");
  ASSERT_TRUE(floats.mesh.has_colors());
  EXPECT_EQ(floats.mesh.C.row(0), (Eigen::Matrix<std::uint8_t, 1, 3>(255, 0, 0)));
  EXPECT_EQ(floats.mesh.C.row(1), (Eigen::Matrix<std::uint8_t, 1, 3>(0, 128, 0)));
}

TEST(OffReader, NoffAndCnoffNormals) {
  const GeometryData noff = read_off_text("NOFF\n3 1 0\n0 0 0 0 0 2\n1 0 0 0 0 1\n0 1 0 0 0 1\n3 0 1 2\n");
  ASSERT_TRUE(noff.mesh.has_normals());
  EXPECT_EQ(noff.mesh.N.row(0), Eigen::RowVector3d(0, 0, 1));  // normalised
  const GeometryData cnoff =
      read_off_text("CNOFF\n3 1 0\n0 0 0 0 0 1 10 20 30 255\n1 0 0 0 1 0 1 2 3 255\n0 1 0 1 0 0 4 5 6 255\n3 0 1 2\n");
  ASSERT_TRUE(cnoff.mesh.has_normals());
  ASSERT_TRUE(cnoff.mesh.has_colors());
  EXPECT_EQ(cnoff.mesh.N.row(1), Eigen::RowVector3d(0, 1, 0));
  EXPECT_EQ(cnoff.mesh.C.row(0), (Eigen::Matrix<std::uint8_t, 1, 3>(10, 20, 30)));
  const GeometryData st = read_off_text("STOFF\n3 1 0\n0 0 0 0 0\n1 0 0 1 0\n0 1 0 0 1\n3 0 1 2\n");
  EXPECT_EQ(st.mesh.n_faces(), 1);
  EXPECT_TRUE(has_diagnostic(st, "off.texture_ignored"));
}

TEST(OffReader, KeywordIsOptional) {
  // Geomview allows omitting "OFF"; such a file starts like a point list, so ".off" decides.
  const std::string text = "3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n";
  const GeometryData data = read_off_text(text, "bare.off");
  EXPECT_EQ(data.info.format, FileFormat::Off);
  EXPECT_EQ(data.mesh.n_faces(), 1);
  EXPECT_TRUE(has_diagnostic(data, "off.no_header_keyword"));
}

TEST(OffReader, RefusesVariantsItCannotRead) {
  EXPECT_NE(off_error("4OFF\n1 0 0\n0 0 0 1\n").problem().find("4-dimensional OFF"), std::string::npos);
  EXPECT_NE(off_error("nOFF\n4\n1 0 0\n0 0 0 0\n").problem().find("dimension 4 is not supported"), std::string::npos);
  EXPECT_NE(off_error("OFF BINARY\n").problem().find("binary OFF"), std::string::npos);
  const FileError colour = off_error("OFF\n3 1 0\n0 0 0 1 0 0\n1 0 0\n0 1 0\n3 0 1 2\n");
  EXPECT_EQ(colour.location(), "line 3");
  EXPECT_NE(colour.problem().find("found 6 numbers"), std::string::npos);
}

TEST(OffReader, TrailingDataIsReported) {
  const GeometryData data = read_off_text("OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n3 0 1 2\n");
  EXPECT_EQ(data.mesh.n_faces(), 1);
  EXPECT_TRUE(has_diagnostic(data, "off.trailing_data"));
}

TriMesh sample_mesh() {
  TriMesh mesh;
  mesh.V.resize(4, 3);
  mesh.V << 0.1, 1.0 / 3.0, -2.5e-7, 481.83712345678901, -88.4, 1e-300, 0, 7, 12345.678901234567, 3, 2, 1;
  mesh.F.resize(2, 3);
  mesh.F << 0, 1, 2, 0, 2, 3;
  return mesh;
}

std::string written(const TriMesh& mesh) {
  test::TempDir dir;
  WriteOptions options;
  options.comments = {"osteon test"};
  write_mesh(dir.file("out.off"), mesh, options);
  return read_file(dir.file("out.off"));
}

TEST(OffRoundTrip, EveryVariantIsExact) {
  TriMesh mesh = sample_mesh();
  for (int variant = 0; variant < 4; ++variant) {
    mesh.N.resize(0, 3);
    mesh.C.resize(0, 3);
    if (variant & 1) {
      mesh.N.resize(4, 3);
      mesh.N << 0, 0, 1, 0.6, 0.8, 0, 1, 0, 0, 0, -1, 0;
    }
    if (variant & 2) {
      // Colours of 0 and 1 only: the written alpha 255 keeps them from reading as 0..1 floats.
      mesh.C.resize(4, 3);
      mesh.C << 0, 1, 0, 1, 1, 1, 0, 0, 0, 1, 0, 1;
    }
    const std::string text = written(mesh);
    const char* keyword[] = {"OFF\n", "NOFF\n", "COFF\n", "CNOFF\n"};
    EXPECT_EQ(text.rfind(keyword[variant], 0), 0u) << text;
    const GeometryData back = read_off_text(text);
    EXPECT_EQ(back.mesh.V, mesh.V);
    EXPECT_EQ(back.mesh.F, mesh.F);
    EXPECT_EQ(back.mesh.N, mesh.N);
    EXPECT_EQ(back.mesh.C, mesh.C);
  }
}

TEST(OffDetection, OffSavedAsTxtIsOff) {
  test::TempDir dir;
  test::write_text(dir.file("mesh.txt"), "# comment first\nOFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n");
  EXPECT_EQ(read_geometry(dir.file("mesh.txt")).info.format, FileFormat::Off);
}

// ---- bad input -------------------------------------------------------------------------

using test::BadFileTest;

INSTANTIATE_TEST_SUITE_P(
    Off, BadFileTest,
    ::testing::Values(
        test::BadFile{"off_nan_vertex.off", "line 4", "vertex coordinate is NaN or infinite"},
        test::BadFile{"off_counts_exceed_bytes.off", "line 2",
                "header claims 1000000000 vertices and 2000000000 faces, which need at least 21999999999 bytes, "
                "but only 26 bytes follow"},
        test::BadFile{"off_truncated.off", "line 8", "file ends after 1 of 2 faces (truncated?)"},
        test::BadFile{"off_truncated_vertices.off", "line 5", "file ends after 2 of 3 vertices (truncated?)"},
        test::BadFile{"off_index_out_of_range.off", "line 6", "vertex index 3 is out of range [0, 3)"},
        test::BadFile{"off_negative_count.off", "line 2", "vertex count -3 is out of range"},
        test::BadFile{"off_face_two_corners.off", "line 6", "a face needs at least 3 vertices, found 2"},
        test::BadFile{"off_face_short_line.off", "line 6", "face declares 4 vertices but the line ends after 3"},
        test::BadFile{"off_garbage_coordinate.off", "line 3", "expected a vertex coordinate, found 'O.5'"},
        test::BadFile{"off_bad_keyword.off", "line 1", "expected an OFF header ('OFF', 'COFF', 'NOFF', 'CNOFF', ...), found 'OFX'"},
        test::BadFile{"off_normals_missing.off", "line 3", "a NOFF vertex line holds x y z nx ny nz, found 3 numbers"},
        test::BadFile{"off_empty_of_content.off", "", "no OFF header: the file holds only blanks and comments"}),
    test::bad_file_test_name);

}  // namespace
}  // namespace osteon
