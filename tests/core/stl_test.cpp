// STL reading and writing: ascii and binary, exact welding, round trips (binary to float32
// precision), content detection and the bad-input corpus.
#include "osteon/core/atomic_file.h"
#include "osteon/core/error.h"
#include "osteon/core/io.h"
#include "bad_file_test.h"
#include "test_paths.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <cstring>
#include <limits>
#include <string>
#include <vector>

namespace osteon {
namespace {

using Tri = std::array<std::array<float, 3>, 3>;

void put_u32(std::string& out, std::uint32_t v) {
  for (int shift = 0; shift < 32; shift += 8) out += static_cast<char>((v >> shift) & 0xffu);
}

void put_f32(std::string& out, float f) {
  std::uint32_t bits = 0;
  std::memcpy(&bits, &f, 4);
  put_u32(out, bits);
}

float get_f32(const std::string& bytes, std::size_t at) {
  std::uint32_t bits = 0;
  for (int k = 0; k < 4; ++k) bits |= std::uint32_t{static_cast<unsigned char>(bytes[at + k])} << (8 * k);
  float f = 0;
  std::memcpy(&f, &bits, 4);
  return f;
}

// A binary STL of the given facets (stored normal (0,0,1) unless given), header padded with NULs.
std::string binary_stl(const std::vector<Tri>& facets, const std::string& header = "test",
                       std::array<float, 3> normal = {0, 0, 1}, std::uint16_t attribute = 0) {
  std::string out = header;
  out.resize(80, '\0');
  put_u32(out, static_cast<std::uint32_t>(facets.size()));
  for (const Tri& t : facets) {
    for (float n : normal) put_f32(out, n);
    for (const auto& p : t) {
      for (float c : p) put_f32(out, c);
    }
    out += static_cast<char>(attribute & 0xff);
    out += static_cast<char>(attribute >> 8);
  }
  return out;
}

// The four faces of a tetrahedron, outward, as facets with their own corners.
std::vector<Tri> tetra_facets() {
  const std::array<float, 3> a{0, 0, 0}, b{1, 0, 0}, c{0, 1, 0}, d{0, 0, 1};
  return {Tri{a, c, b}, Tri{a, b, d}, Tri{a, d, c}, Tri{b, c, d}};
}

GeometryData read_stl_bytes(const std::string& bytes, const std::string& name = "memory.stl") {
  return read_geometry_from_memory(bytes, name);
}

bool has_diagnostic(const GeometryData& data, const std::string& code) {
  for (const Diagnostic& d : data.diagnostics) {
    if (d.code == code) return true;
  }
  return false;
}

TEST(StlReader, BinaryWeldsSharedCornersInOrderOfFirstAppearance) {
  const GeometryData data = read_stl_bytes(binary_stl(tetra_facets()));
  EXPECT_EQ(data.info.format, FileFormat::Stl);
  EXPECT_EQ(data.info.encoding, Encoding::BinaryLittleEndian);
  ASSERT_EQ(data.mesh.n_vertices(), 4);  // 12 corners, 4 distinct positions
  ASSERT_EQ(data.mesh.n_faces(), 4);
  // First appearance: a, c, b (facet 0), then d (facet 1).
  EXPECT_EQ(data.mesh.V.row(0), Eigen::RowVector3d(0, 0, 0));
  EXPECT_EQ(data.mesh.V.row(1), Eigen::RowVector3d(0, 1, 0));
  EXPECT_EQ(data.mesh.V.row(2), Eigen::RowVector3d(1, 0, 0));
  EXPECT_EQ(data.mesh.V.row(3), Eigen::RowVector3d(0, 0, 1));
  EXPECT_EQ(data.mesh.F.row(0), (Eigen::Matrix<std::int32_t, 1, 3>(0, 1, 2)));
  EXPECT_EQ(data.mesh.F.row(3), (Eigen::Matrix<std::int32_t, 1, 3>(2, 1, 3)));
  EXPECT_FALSE(data.mesh.has_normals());  // facet normals are per face: not vertex normals
  ASSERT_EQ(data.info.elements.size(), 2u);
  EXPECT_EQ(data.info.elements[0].name, "facet");
  EXPECT_EQ(data.info.elements[0].count, 4);
  EXPECT_EQ(data.info.elements[1].name, "vertex");
  EXPECT_EQ(data.info.elements[1].count, 4);
  ASSERT_EQ(data.info.comments.size(), 1u);
  EXPECT_EQ(data.info.comments[0], "test");
}

TEST(StlReader, WeldingIsExactNotTolerant) {
  // Binary: one float32 ulp apart at 1.0 (1.19e-7) stays two vertices.
  const float one_up = std::nextafter(1.0f, 2.0f);
  const std::vector<Tri> facets = {Tri{{{0, 0, 0}, {1, 0, 0}, {0, 1, 0}}}, Tri{{{one_up, 0, 0}, {1, 1, 0}, {0, 1, 0}}}};
  EXPECT_EQ(read_stl_bytes(binary_stl(facets)).mesh.n_vertices(), 5);

  // Ascii keeps doubles: vertices 1e-7 apart stay two.
  const std::string ascii =
      "solid t\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 0\nvertex 0 1 0\nendloop\nendfacet\n"
      "facet normal 0 0 1\nouter loop\nvertex 1.0000001 0 0\nvertex 1 1 0\nvertex 0 1 0\nendloop\nendfacet\n"
      "endsolid t\n";
  const GeometryData data = read_stl_bytes(ascii);
  ASSERT_EQ(data.mesh.n_vertices(), 5);
  EXPECT_EQ(data.mesh.V(3, 0), 1.0000001);
  // ... and equal text is one vertex: 0 1 0 is shared.
  EXPECT_EQ(data.mesh.F(1, 2), data.mesh.F(0, 2));
}

TEST(StlReader, NegativeZeroWeldsWithZero) {
  const std::vector<Tri> facets = {Tri{{{0, 0, 0}, {1, 0, 0}, {0, 1, 0}}},
                                   Tri{{{-0.0f, 0, -0.0f}, {0, 1, 0}, {-1, 0, 0}}}};
  const GeometryData data = read_stl_bytes(binary_stl(facets));
  EXPECT_EQ(data.mesh.n_vertices(), 4);
  EXPECT_EQ(data.mesh.F(1, 0), 0);
  EXPECT_FALSE(std::signbit(data.mesh.V(0, 0)));
}

TEST(StlReader, AsciiToleratesCaseWhitespaceAndSeveralSolids) {
  const std::string ascii =
      "  SOLID Part One\r\n"
      "\tFacet Normal 0 0 -1\r\n"
      "  OUTER   LOOP\r\n"
      "vertex 0 0 0\r\n\r\n"
      "     VERTEX\t0 1 0\r\n"
      "vertex 1 0 0\r\n"
      "ENDLOOP\r\n ENDFACET\r\n"
      "EndSolid Part One\r\n"
      "solid second\n"
      "facet normal 0 0 1 outer loop vertex 0 0 0 vertex 1 0 0 vertex 0 0 1 endloop endfacet\n"
      "endsolid\n";
  const GeometryData data = read_stl_bytes(ascii, "parts.txt");  // the content, not .txt, decides
  EXPECT_EQ(data.info.format, FileFormat::Stl);
  EXPECT_EQ(data.info.encoding, Encoding::Ascii);
  ASSERT_EQ(data.mesh.n_faces(), 2);
  EXPECT_EQ(data.mesh.n_vertices(), 4);
  EXPECT_EQ(data.info.comments, (std::vector<std::string>{"solid Part One", "solid second"}));
}

TEST(StlReader, AsciiPolygonLoopsAreFanned) {
  const std::string ascii =
      "solid q\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 0\nvertex 1 1 0\nvertex 0 1 0\n"
      "endloop\nendfacet\nendsolid q\n";
  const GeometryData data = read_stl_bytes(ascii);
  ASSERT_EQ(data.mesh.n_faces(), 2);
  EXPECT_EQ(data.info.n_polygons_triangulated, 1);
  EXPECT_EQ(data.mesh.F.row(1), (Eigen::Matrix<std::int32_t, 1, 3>(0, 2, 3)));
}

TEST(StlReader, BinaryWhoseHeaderSaysSolidIsBinary) {
  const std::string bytes = binary_stl(tetra_facets(), "solid exported by CAD facet");
  const GeometryData data = read_stl_bytes(bytes, "cad.bin");
  EXPECT_EQ(data.info.encoding, Encoding::BinaryLittleEndian);
  EXPECT_EQ(data.mesh.n_faces(), 4);
}

TEST(StlReader, AttributeByteCountIsIgnored) {
  const GeometryData plain = read_stl_bytes(binary_stl(tetra_facets()));
  const GeometryData coloured = read_stl_bytes(binary_stl(tetra_facets(), "x", {0, 0, 1}, 0x7c1f));
  EXPECT_EQ(plain.mesh.V, coloured.mesh.V);
  EXPECT_EQ(plain.mesh.F, coloured.mesh.F);
}

TEST(StlReader, ReportsStoredNormalsAgainstTheWinding) {
  // The tetra's facet 0 (a, c, b) winds to -z; facet 1 (a, b, d) to -y: a stored +z disagrees
  // with facet 0 only (facet 1 and 2 are perpendicular to +z, facet 3 agrees).
  const GeometryData data = read_stl_bytes(binary_stl(tetra_facets()));
  ASSERT_TRUE(has_diagnostic(data, "stl.normals_disagree_with_winding"));
  for (const Diagnostic& d : data.diagnostics) {
    if (d.code == "stl.normals_disagree_with_winding") {
      EXPECT_EQ(d.message.rfind("memory.stl: 1 of 4", 0), 0u);
    }
  }
  const GeometryData zero = read_stl_bytes(binary_stl(tetra_facets(), "x", {0, 0, 0}));
  EXPECT_FALSE(has_diagnostic(zero, "stl.normals_disagree_with_winding"));
}

TEST(StlReader, ZeroFacetsIsAnEmptyMeshWithANote) {
  const GeometryData data = read_stl_bytes(binary_stl({}));
  EXPECT_EQ(data.mesh.n_vertices(), 0);
  EXPECT_TRUE(has_diagnostic(data, "stl.no_facets"));
}

TriMesh random_mesh() {
  TriMesh mesh;
  mesh.V.resize(5, 3);
  mesh.V << 0.1, 0.2, 0.3, 481.83712345678901, -88.4, 176.6, 1.0 / 3.0, 2.0 / 3.0, -1e-3, 10, 20, 30, -5, 6, 7;
  mesh.F.resize(4, 3);
  mesh.F << 0, 1, 2, 0, 2, 3, 3, 2, 4, 1, 4, 2;  // vertex order = order of first appearance
  return mesh;
}

std::string written(const TriMesh& mesh, const std::string& name, Encoding encoding, std::vector<std::string> comments = {}) {
  test::TempDir dir;
  WriteOptions options;
  options.encoding = encoding;
  options.comments = std::move(comments);
  write_mesh(dir.file(name), mesh, options);
  return read_file(dir.file(name));
}

TEST(StlRoundTrip, BinaryKeepsTopologyAndFloat32Positions) {
  const TriMesh mesh = random_mesh();
  const std::string bytes = written(mesh, "r.stl", Encoding::BinaryLittleEndian);
  const GeometryData back = read_stl_bytes(bytes);
  ASSERT_EQ(back.mesh.n_vertices(), mesh.n_vertices());
  EXPECT_EQ(back.mesh.F, mesh.F);
  for (Eigen::Index i = 0; i < mesh.n_vertices(); ++i) {
    for (int k = 0; k < 3; ++k) {
      EXPECT_EQ(back.mesh.V(i, k), static_cast<double>(static_cast<float>(mesh.V(i, k))));
    }
  }
  // float32 is not lossless: 481.837123456789 moves by about 1e-5 mm.
  EXPECT_NE(back.mesh.V(1, 0), mesh.V(1, 0));
  EXPECT_NEAR(back.mesh.V(1, 0), mesh.V(1, 0), 3.1e-5);
}

TEST(StlRoundTrip, AsciiIsLossless) {
  const TriMesh mesh = random_mesh();
  const GeometryData back = read_stl_bytes(written(mesh, "r.stl", Encoding::Ascii, {"femur L"}));
  EXPECT_EQ(back.info.encoding, Encoding::Ascii);
  EXPECT_EQ(back.mesh.V, mesh.V);
  EXPECT_EQ(back.mesh.F, mesh.F);
  EXPECT_EQ(back.info.comments, (std::vector<std::string>{"solid femur L"}));
  EXPECT_FALSE(has_diagnostic(back, "stl.normals_disagree_with_winding"));
}

TEST(StlWriter, BinaryLayoutHeaderAndWindingNormals) {
  TriMesh mesh;
  mesh.V.resize(3, 3);
  mesh.V << 0, 0, 0, 2, 0, 0, 0, 0, 3;  // winding normal (b-a)x(c-a) = (0,-6,0) -> (0,-1,0)
  mesh.F.resize(1, 3);
  mesh.F << 0, 1, 2;
  const std::string bytes = written(mesh, "one.stl", Encoding::BinaryLittleEndian, {"solid-looking comment"});
  ASSERT_EQ(bytes.size(), 84u + 50u);
  EXPECT_EQ(bytes.substr(0, 8), "osteon: ");  // never "solid...": naive readers would take it for ascii
  EXPECT_EQ(bytes[80], 1);
  EXPECT_EQ(get_f32(bytes, 84), 0.0f);
  EXPECT_EQ(get_f32(bytes, 88), -1.0f);
  EXPECT_EQ(get_f32(bytes, 92), 0.0f);
  EXPECT_EQ(get_f32(bytes, 84 + 12 + 3 * 4), 2.0f);  // second vertex's x
  EXPECT_EQ(bytes.substr(132, 2), std::string(2, '\0'));

  const std::string ascii = written(mesh, "one.stl", Encoding::Ascii);
  EXPECT_NE(ascii.find("facet normal 0 -1 0\n"), std::string::npos);
  EXPECT_EQ(ascii.rfind("solid osteon\n", 0), 0u);
}

TEST(StlWriter, DegenerateFacetGetsZeroNormal) {
  TriMesh mesh;
  mesh.V.resize(3, 3);
  mesh.V << 0, 0, 0, 1, 1, 1, 2, 2, 2;
  mesh.F.resize(1, 3);
  mesh.F << 0, 1, 2;
  const std::string bytes = written(mesh, "flat.stl", Encoding::BinaryLittleEndian);
  for (int k = 0; k < 3; ++k) EXPECT_EQ(get_f32(bytes, 84 + 4 * k), 0.0f);
}

TEST(StlWriter, RefusesCoordinatesBeyondFloat32AndBigEndian) {
  TriMesh mesh = random_mesh();
  mesh.V(0, 0) = 1e39;
  test::TempDir dir;
  EXPECT_THROW(write_mesh(dir.file("huge.stl"), mesh), InvalidInput);
  WriteOptions big;
  big.encoding = Encoding::BinaryBigEndian;
  EXPECT_THROW(write_mesh(dir.file("big.stl"), random_mesh(), big), InvalidInput);
}

// ---- bad input -------------------------------------------------------------------------

using test::BadFileTest;

INSTANTIATE_TEST_SUITE_P(
    Stl, BadFileTest,
    ::testing::Values(
        test::BadFile{"stl_truncated.stl", "byte 80",
                "header claims 2 facets, which need 184 bytes, but the file has 159 (truncated"},
        test::BadFile{"stl_claims_huge_count.stl", "byte 80",
                "header claims 4294967295 facets, which need 214748364834 bytes, but the file has 134"},
        test::BadFile{"stl_trailing_bytes.stl", "byte 80", "but the file has 140 (trailing data"},
        test::BadFile{"stl_too_short.stl", "", "too short for a binary STL (40 bytes"},
        test::BadFile{"stl_nan_vertex.stl", "byte 124", "facet 0: vertex coordinate is NaN or infinite"},
        test::BadFile{"stl_ascii_truncated.stl", "line 6", "file ends inside a facet's loop, before 'endloop' (truncated?)"},
        test::BadFile{"stl_ascii_no_endsolid.stl", "line 9", "file ends inside solid 'cube' without 'endsolid'"},
        test::BadFile{"stl_ascii_garbage_number.stl", "line 5", "expected a number for the vertex coordinates, found '1.0.0'"},
        test::BadFile{"stl_ascii_two_vertex_loop.stl", "line 6", "a facet needs 3 vertices, its loop has 2"},
        test::BadFile{"stl_ascii_inf_vertex.stl", "line 4", "vertex coordinate is NaN or infinite"},
        test::BadFile{"stl_ascii_missing_loop.stl", "line 3", "expected 'outer' in a facet, found 'vertex'"}),
    test::bad_file_test_name);

}  // namespace
}  // namespace osteon
