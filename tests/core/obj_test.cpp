// OBJ reading and writing: every face-corner form, relative indices, triangulation, normals per
// corner, colours, round trips, content detection and the bad-input corpus.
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

GeometryData read_obj_text(const std::string& text, const std::string& name = "memory.obj") {
  return read_geometry_from_memory(text, name);
}

bool has_diagnostic(const GeometryData& data, const std::string& code) {
  for (const Diagnostic& d : data.diagnostics) {
    if (d.code == code) return true;
  }
  return false;
}

std::string diagnostic_message(const GeometryData& data, const std::string& code) {
  for (const Diagnostic& d : data.diagnostics) {
    if (d.code == code) return d.message;
  }
  return {};
}

// The FileError thrown while reading `text`, or a failed test.
FileError obj_error(const std::string& text, const std::string& name = "bad.obj") {
  try {
    read_obj_text(text, name);
  } catch (const FileError& e) {
    return e;
  }
  ADD_FAILURE() << "no FileError for:\n" << text;
  return FileError(name, "", "no error");
}

TEST(ObjReader, ReadsVerticesAndTriangles) {
  const GeometryData data = read_obj_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 2 3\nf 1 3 4\n");
  EXPECT_EQ(data.info.format, FileFormat::Obj);
  EXPECT_EQ(data.info.encoding, Encoding::Ascii);
  ASSERT_EQ(data.mesh.n_vertices(), 4);
  ASSERT_EQ(data.mesh.n_faces(), 2);
  EXPECT_EQ(data.mesh.V.row(1), Eigen::RowVector3d(1, 0, 0));
  EXPECT_EQ(data.mesh.F.row(1), (Eigen::Matrix<std::int32_t, 1, 3>(0, 2, 3)));
  EXPECT_FALSE(data.mesh.has_normals());
  EXPECT_FALSE(data.mesh.has_colors());
  EXPECT_EQ(data.info.n_polygons_triangulated, 0);
  ASSERT_GE(data.info.elements.size(), 2u);
  EXPECT_EQ(data.info.elements.front().name, "vertex");
  EXPECT_EQ(data.info.elements.front().count, 4);
  EXPECT_EQ(data.info.elements.back().name, "face");
  EXPECT_EQ(data.info.elements.back().count, 2);
}

TEST(ObjReader, EveryFaceCornerForm) {
  const std::string text =
      "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\n"
      "vt 0 0\nvt 1 0\nvt 1 1\n"
      "vn 0 0 1\n"
      "f 1/1/1 2/2/1 3/3/1\n"  // i/t/n
      "f 1//1 3//1 4//1\n";    // i//n
  const GeometryData data = read_obj_text(text);
  ASSERT_EQ(data.mesh.n_faces(), 2);
  ASSERT_TRUE(data.mesh.has_normals());
  for (Eigen::Index v = 0; v < 4; ++v) EXPECT_EQ(data.mesh.N.row(v), Eigen::RowVector3d(0, 0, 1));

  const GeometryData plain = read_obj_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nf 1/1 2/1 3/1\nf 1 2 3\n");
  ASSERT_EQ(plain.mesh.n_faces(), 2);  // i/t and i
  EXPECT_EQ(plain.mesh.F.row(0), plain.mesh.F.row(1));
  EXPECT_FALSE(plain.mesh.has_normals());
}

TEST(ObjReader, NegativeIndicesAreRelative) {
  // -1 is the last vertex defined so far, whatever comes later.
  const GeometryData data = read_obj_text(
      "v 0 0 0\nv 1 0 0\nv 0 1 0\nf -3 -2 -1\n"
      "v 5 5 5\nv 6 5 5\nv 5 6 5\nvn 0 0 1\nf -3//-1 -2//-1 -1//-1\n");
  ASSERT_EQ(data.mesh.n_faces(), 2);
  EXPECT_EQ(data.mesh.F.row(0), (Eigen::Matrix<std::int32_t, 1, 3>(0, 1, 2)));
  EXPECT_EQ(data.mesh.F.row(1), (Eigen::Matrix<std::int32_t, 1, 3>(3, 4, 5)));
}

TEST(ObjReader, PolygonsAreFanTriangulated) {
  const GeometryData data = read_obj_text(
      "v 0 0 0\nv 1 0 0\nv 2 1 0\nv 1 2 0\nv 0 1 0\n"
      "f 1 2 3 4\n"     // quad -> 2 triangles
      "f 1 2 3 4 5\n"   // pentagon -> 3 triangles
      "f 1 2 3\n");
  ASSERT_EQ(data.mesh.n_faces(), 6);
  EXPECT_EQ(data.info.n_polygons_triangulated, 2);
  EXPECT_EQ(data.mesh.F.row(0), (Eigen::Matrix<std::int32_t, 1, 3>(0, 1, 2)));
  EXPECT_EQ(data.mesh.F.row(1), (Eigen::Matrix<std::int32_t, 1, 3>(0, 2, 3)));
  EXPECT_EQ(data.mesh.F.row(4), (Eigen::Matrix<std::int32_t, 1, 3>(0, 3, 4)));
  EXPECT_EQ(data.info.elements.back().count, 3);  // faces as written in the file
}

TEST(ObjReader, MeshLabVertexColours) {
  const GeometryData data = read_obj_text("v 0 0 0 1 0 0\nv 1 0 0 0 0.5 0\nv 0 1 0 0 0 1\nf 1 2 3\n");
  ASSERT_TRUE(data.mesh.has_colors());
  EXPECT_EQ(data.mesh.C.row(0), (Eigen::Matrix<std::uint8_t, 1, 3>(255, 0, 0)));
  EXPECT_EQ(data.mesh.C.row(1), (Eigen::Matrix<std::uint8_t, 1, 3>(0, 128, 0)));
  EXPECT_EQ(data.mesh.C.row(2), (Eigen::Matrix<std::uint8_t, 1, 3>(0, 0, 255)));
  EXPECT_FALSE(has_diagnostic(data, "obj.colours_0_255"));

  const GeometryData bytes = read_obj_text("v 0 0 0 255 10 0\nv 1 0 0 0 0 1\nv 0 1 0 0 0 0\nf 1 2 3\n");
  ASSERT_TRUE(bytes.mesh.has_colors());
  EXPECT_EQ(bytes.mesh.C.row(0), (Eigen::Matrix<std::uint8_t, 1, 3>(255, 10, 0)));
  EXPECT_EQ(bytes.mesh.C.row(1), (Eigen::Matrix<std::uint8_t, 1, 3>(0, 0, 1)));
  EXPECT_TRUE(has_diagnostic(bytes, "obj.colours_0_255"));

  const GeometryData partial = read_obj_text("v 0 0 0 1 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n");
  EXPECT_FALSE(partial.mesh.has_colors());
  EXPECT_TRUE(has_diagnostic(partial, "obj.colours_incomplete"));
}

TEST(ObjReader, IgnoresWhatAMeshCannotHold) {
  const GeometryData data = read_obj_text(
      "mtllib bone.mtl\no femur\ng shaft head\ns 1\nusemtl bone\n"
      "v 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0.5 0.5\n"
      "s off\nf 1 2 3\nl 1 2\nl 2 3\np 1\n");
  EXPECT_EQ(data.mesh.n_faces(), 1);
  ASSERT_TRUE(has_diagnostic(data, "obj.lines_points_ignored"));
  EXPECT_NE(diagnostic_message(data, "obj.lines_points_ignored").find("2 'l'"), std::string::npos);
  EXPECT_NE(diagnostic_message(data, "obj.lines_points_ignored").find("1 'p'"), std::string::npos);
  EXPECT_FALSE(has_diagnostic(data, "obj.freeform_ignored"));

  const GeometryData curves = read_obj_text("v 0 0 0\nv 1 0 0\nv 0 1 0\ncstype bspline\ndeg 3\ncurv 0 1 1 2 3\nend\nf 1 2 3\n");
  EXPECT_TRUE(has_diagnostic(curves, "obj.freeform_ignored"));
}

TEST(ObjReader, CommentsContinuationLinesAndCrlf) {
  const std::string text =
      "# exported by a scanner\n"
      "#  second header line\r\n"
      "v 0 0 0 # trailing comment\r\n"
      "v 1 \\\n"
      "  0 0\r\n"
      "v 0 1 0\n"
      "\n"
      "f 1 \\\r\n"
      "2 \\\n"
      "3\n";
  const GeometryData data = read_obj_text(text);
  ASSERT_EQ(data.mesh.n_vertices(), 3);
  EXPECT_EQ(data.mesh.V.row(1), Eigen::RowVector3d(1, 0, 0));
  ASSERT_EQ(data.mesh.n_faces(), 1);
  EXPECT_EQ(data.mesh.F.row(0), (Eigen::Matrix<std::int32_t, 1, 3>(0, 1, 2)));
  ASSERT_EQ(data.info.comments.size(), 2u);
  EXPECT_EQ(data.info.comments[0], "exported by a scanner");
  EXPECT_EQ(data.info.comments[1], "second header line");

  // Line numbers stay physical after a continued statement.
  const FileError late = obj_error("v 0 0 \\\n0\nv 1 0 0\nv x 0 0\n");
  EXPECT_EQ(late.location(), "line 4");
  // An error inside a continued statement names the line it starts on.
  const FileError inside = obj_error("v 0 0 0\nv 1 \\\n 0 \\\n zero\n");
  EXPECT_EQ(inside.location(), "line 2");
  EXPECT_NE(inside.problem().find("'zero'"), std::string::npos);
}

TEST(ObjReader, ConflictingCornerNormalsKeepTheFirstWithoutSplitting) {
  // A folded pair of triangles: the shared edge's vertices get different normals from each face.
  const std::string text =
      "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\n"
      "vn 0 0 1\nvn 0 1 0\n"
      "f 1//1 2//1 3//1\n"
      "f 1//2 4//2 2//2\n";
  const GeometryData data = read_obj_text(text);
  ASSERT_EQ(data.mesh.n_vertices(), 4);  // vertex identity kept: no split
  ASSERT_TRUE(data.mesh.has_normals());
  EXPECT_EQ(data.mesh.N.row(0), Eigen::RowVector3d(0, 0, 1));  // first seen wins
  EXPECT_EQ(data.mesh.N.row(1), Eigen::RowVector3d(0, 0, 1));
  EXPECT_EQ(data.mesh.N.row(3), Eigen::RowVector3d(0, 1, 0));
  ASSERT_TRUE(has_diagnostic(data, "obj.conflicting_normals"));
  EXPECT_EQ(diagnostic_message(data, "obj.conflicting_normals").rfind("memory.obj: 2 vertices", 0), 0u);
}

TEST(ObjReader, DuplicatedNormalValuesAreNotAConflict) {
  // Exporters often write one vn per corner: different indices, equal vectors.
  const GeometryData data = read_obj_text(
      "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 1 0\nvn 0 0 1\nvn 0 0 1\nvn 0 0 1\nvn 0 0 1\n"
      "f 1//1 2//2 3//3\nf 2//4 4//4 3//4\n");
  ASSERT_TRUE(data.mesh.has_normals());
  EXPECT_FALSE(has_diagnostic(data, "obj.conflicting_normals"));
}

TEST(ObjReader, NormalsMissingForSomeVerticesAreDropped) {
  const GeometryData data = read_obj_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nv 5 5 5\nvn 0 0 1\nf 1//1 2//1 3//1\n");
  EXPECT_FALSE(data.mesh.has_normals());
  ASSERT_TRUE(has_diagnostic(data, "obj.normals_incomplete"));
  EXPECT_EQ(diagnostic_message(data, "obj.normals_incomplete").rfind("memory.obj: 1 of 4", 0), 0u);
}

TEST(ObjReader, NormalsAreNormalised) {
  const GeometryData data = read_obj_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nvn 0 0 2\nvn 3 4 0\nf 1//1 2//2 3//1\n");
  ASSERT_TRUE(data.mesh.has_normals());
  EXPECT_EQ(data.mesh.N.row(0), Eigen::RowVector3d(0, 0, 1));
  EXPECT_NEAR(data.mesh.N(1, 0), 0.6, 1e-15);
  EXPECT_NEAR(data.mesh.N(1, 1), 0.8, 1e-15);
}

TEST(ObjReader, FacesMayReferToVerticesDefinedLater) {
  const GeometryData data = read_obj_text("f 1//1 2//1 3//1\nv 0 0 0\nv 1 0 0\nv 0 1 0\nvn 0 0 1\n");
  ASSERT_EQ(data.mesh.n_faces(), 1);
  ASSERT_TRUE(data.mesh.has_normals());
  EXPECT_EQ(data.mesh.N.row(2), Eigen::RowVector3d(0, 0, 1));
}

TEST(ObjReader, PointSetNormalsPairByPosition) {
  const GeometryData data = read_obj_text("v 0 0 0\nv 1 0 0\nvn 1 0 0\nvn 0 1 0\n");
  EXPECT_EQ(data.mesh.n_faces(), 0);
  ASSERT_TRUE(data.mesh.has_normals());
  EXPECT_EQ(data.mesh.N.row(1), Eigen::RowVector3d(0, 1, 0));
  EXPECT_TRUE(has_diagnostic(data, "obj.normals_by_position"));
}

TEST(ObjReader, HomogeneousWeightIsReported) {
  const GeometryData data = read_obj_text("v 0 0 0 1\nv 1 0 0 2\nv 0 1 0\nf 1 2 3\n");
  EXPECT_EQ(data.mesh.V.row(1), Eigen::RowVector3d(1, 0, 0));
  EXPECT_TRUE(has_diagnostic(data, "obj.vertex_weight_ignored"));
}

TriMesh sample_mesh() {
  TriMesh mesh;
  mesh.V.resize(4, 3);
  mesh.V << 0.1, 1.0 / 3.0, -2.5e-7, 481.83712345678901, -88.4, 1e-300, -0.0, 7, 12345.678901234567, 3, 2, 1;
  mesh.F.resize(2, 3);
  mesh.F << 0, 1, 2, 0, 2, 3;
  return mesh;
}

std::string written(const TriMesh& mesh, const std::string& name, const WriteOptions& options = {}) {
  test::TempDir dir;
  write_mesh(dir.file(name), mesh, options);
  return read_file(dir.file(name));
}

TEST(ObjRoundTrip, PositionsNormalsAndColoursAreExact) {
  TriMesh mesh = sample_mesh();
  mesh.N.resize(4, 3);
  mesh.N << 0, 0, 1, 0.6, 0.8, 0, 1, 0, 0, 0.2672612419124244, 0.5345224838248488, 0.8017837257372732;
  mesh.C.resize(4, 3);
  mesh.C << 255, 0, 0, 1, 2, 3, 128, 127, 254, 0, 0, 0;
  WriteOptions options;
  options.comments = {"osteon test", "two\nlines"};
  const std::string text = written(mesh, "round.obj", options);
  const GeometryData back = read_obj_text(text, "round.obj");
  EXPECT_EQ(back.mesh.V, mesh.V);
  EXPECT_EQ(back.mesh.F, mesh.F);
  EXPECT_EQ(back.mesh.N, mesh.N);
  EXPECT_EQ(back.mesh.C, mesh.C);
  EXPECT_FALSE(has_diagnostic(back, "obj.conflicting_normals"));
  EXPECT_EQ(back.info.comments, (std::vector<std::string>{"osteon test", "two", "lines"}));
}

TEST(ObjWriter, WritesVVnAndDoubleSlashFaces) {
  TriMesh mesh = sample_mesh();
  const std::string plain = written(mesh, "plain.obj");
  EXPECT_NE(plain.find("\nf 1 3 4\n"), std::string::npos);
  EXPECT_EQ(plain.find("vn"), std::string::npos);
  EXPECT_NE(plain.find("v 0.1 0.3333333333333333 -2.5e-07\n"), std::string::npos);
  mesh.N = Points3::Zero(4, 3);
  mesh.N.col(2).setOnes();
  const std::string with_normals = written(mesh, "normals.obj");
  EXPECT_NE(with_normals.find("\nvn 0 0 1\n"), std::string::npos);
  EXPECT_NE(with_normals.find("\nf 1//1 3//3 4//4\n"), std::string::npos);
}

TEST(ObjWriter, RefusesAnInvalidMesh) {
  TriMesh mesh = sample_mesh();
  mesh.F(1, 2) = 9;
  test::TempDir dir;
  EXPECT_THROW(write_mesh(dir.file("bad.obj"), mesh), InvalidInput);
}

TEST(ObjDetection, ContentWinsOverTheExtension) {
  const std::string text = "# no extension hint\nv 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n";
  EXPECT_EQ(read_obj_text(text, "mesh.txt").info.format, FileFormat::Obj);
  EXPECT_EQ(read_obj_text(text, "mesh").info.format, FileFormat::Obj);
  // A keyword alone on a CRLF line, and tabs after keywords, are still OBJ.
  EXPECT_EQ(read_obj_text("g\r\no part\r\nv 0 0 0\r\nv 1 0 0\r\nv 0 1 0\r\nf 1 2 3\r\n", "x.dat").info.format,
            FileFormat::Obj);
  EXPECT_EQ(read_obj_text("v\t0\t0\t0\nv\t1\t0\t0\nv\t0\t1\t0\nf\t1\t2\t3\n", "tabs.dat").mesh.n_faces(), 1);
  test::TempDir dir;
  test::write_text(dir.file("saved_as.txt"), text);
  const GeometryData data = read_geometry(dir.file("saved_as.txt"));
  EXPECT_EQ(data.info.format, FileFormat::Obj);
  EXPECT_EQ(data.mesh.n_faces(), 1);
}

// ---- bad input -------------------------------------------------------------------------

using test::BadFileTest;

INSTANTIATE_TEST_SUITE_P(
    Obj, BadFileTest,
    ::testing::Values(
        test::BadFile{"obj_index_out_of_range.obj", "line 5", "vertex index 7 is out of range: the file defines 3 vertices"},
        test::BadFile{"obj_zero_index.obj", "line 4", "vertex index 0 is invalid: OBJ indices start at 1"},
        test::BadFile{"obj_relative_index_before_start.obj", "line 3",
                "relative vertex index -3 points before the first vertex (2 defined so far)"},
        test::BadFile{"obj_normal_index_out_of_range.obj", "line 5", "normal index 2 is out of range: the file defines 1 normals"},
        test::BadFile{"obj_nan_vertex.obj", "line 2", "vertex coordinate is NaN or infinite"},
        test::BadFile{"obj_inf_vertex.obj", "line 3", "vertex coordinate is NaN or infinite"},
        test::BadFile{"obj_garbage_token.obj", "line 2", "expected a number on a 'v' line, found '0.5x'"},
        test::BadFile{"obj_face_two_corners.obj", "line 4", "a face needs at least 3 vertices, found 2"},
        test::BadFile{"obj_bad_face_index.obj", "line 4", "expected a vertex index, found 'one'"},
        test::BadFile{"obj_two_coordinates.obj", "line 1", "a 'v' line needs x y z, x y z w or x y z r g b, found 2 numbers"},
        test::BadFile{"obj_unknown_statement.obj", "line 3", "unknown OBJ statement 'vx'"},
        test::BadFile{"obj_binary_garbage.obj", "line 1", "unknown OBJ statement"}),
    test::bad_file_test_name);

}  // namespace
}  // namespace osteon
