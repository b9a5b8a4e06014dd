// PLY reading and writing: round trips, every type and layout, real scans, and the bad-input corpus.
#include "osteon/core/atomic_file.h"
#include "osteon/core/error.h"
#include "osteon/core/io.h"
#include "osteon/core/rng.h"
#include "bad_file_test.h"
#include "test_paths.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <fstream>
#include <limits>
#include <string>
#include <vector>

namespace osteon {
namespace {

// ---- helpers ---------------------------------------------------------------------------

// Builds binary PLY bodies in either byte order.
class Bytes {
 public:
  explicit Bytes(bool big_endian) : big_endian_(big_endian) {}
  template <typename T>
  Bytes& put(T value) {
    char raw[sizeof(T)];
    std::memcpy(raw, &value, sizeof(T));
    if (big_endian_) std::reverse(raw, raw + sizeof(T));
    text.append(raw, sizeof(T));
    return *this;
  }
  std::string text;

 private:
  bool big_endian_;
};

// The bytes write_mesh produces (through a temporary file: the writer's public entry point).
std::string ply_bytes(const TriMesh& mesh, Encoding encoding, const std::vector<std::string>& comments) {
  test::TempDir dir;
  WriteOptions options;
  options.encoding = encoding;
  options.comments = comments;
  write_mesh(dir.file("out.ply"), mesh, options);
  return read_file(dir.file("out.ply"));
}

std::string shortest(double value) {
  char buffer[32];
  const auto result = std::to_chars(buffer, buffer + sizeof buffer, value);
  return std::string(buffer, result.ptr);
}

GeometryData read_bytes(const std::string& bytes, const std::string& name = "memory.ply") {
  return read_geometry_from_memory(bytes, name);
}

// The FileError that reading `bytes` throws; fails the test if none is thrown.
FileError error_of(const std::string& bytes, const std::string& name = "memory.ply") {
  try {
    read_bytes(bytes, name);
  } catch (const FileError& e) {
    return e;
  }
  ADD_FAILURE() << "no FileError for " << name;
  return FileError(name, "", "(none)");
}

bool has_diagnostic(const GeometryData& data, const std::string& code, const std::string& text = "") {
  return std::any_of(data.diagnostics.begin(), data.diagnostics.end(), [&](const Diagnostic& d) {
    return d.code == code && d.message.find(text) != std::string::npos;
  });
}

bool same_bits(double a, double b) { return std::memcmp(&a, &b, sizeof a) == 0; }

template <typename Matrix>
void expect_bit_identical(const Matrix& a, const Matrix& b, const char* what) {
  ASSERT_EQ(a.rows(), b.rows()) << what;
  ASSERT_EQ(a.cols(), b.cols()) << what;
  for (Eigen::Index i = 0; i < a.rows(); ++i) {
    for (Eigen::Index j = 0; j < a.cols(); ++j) {
      ASSERT_TRUE(same_bits(a(i, j), b(i, j))) << what << " (" << i << ", " << j << "): " << a(i, j)
                                               << " vs " << b(i, j);
    }
  }
}

// A mesh exercising every attribute, with values that break lossy writers: thirds,
// tiny and huge magnitudes, negative zero, the largest finite double.
TriMesh awkward_mesh() {
  Rng rng(7);
  TriMesh mesh;
  const int n = 50;
  mesh.V.resize(n, 3);
  mesh.N.resize(n, 3);
  mesh.C.resize(n, 3);
  for (int i = 0; i < n; ++i) {
    for (int k = 0; k < 3; ++k) mesh.V(i, k) = rng.uniform(-500, 500) / 3.0;
    const Eigen::Vector3d u(rng.normal(), rng.normal(), rng.normal());
    mesh.N.row(i) = u.normalized().transpose();
    for (int k = 0; k < 3; ++k) mesh.C(i, k) = static_cast<std::uint8_t>(rng.below(256));
  }
  mesh.V.row(0) << 1e-300, -0.0, std::numeric_limits<double>::max();
  mesh.V.row(1) << 0.1, 1.0 / 3.0, -std::numeric_limits<double>::denorm_min();
  ScalarField confidence{"confidence", Eigen::VectorXd(n)};
  ScalarField pass{"scan_pass", Eigen::VectorXd(n)};
  for (int i = 0; i < n; ++i) {
    confidence.values[i] = rng.uniform01();
    pass.values[i] = i % 2;
  }
  mesh.scalars = {confidence, pass};
  const int f = 40;
  mesh.F.resize(f, 3);
  ScalarField quality{"quality", Eigen::VectorXd(f)};
  for (int i = 0; i < f; ++i) {
    mesh.F.row(i) << i, i + 1, i + 2 + static_cast<int>(rng.below(8));
    quality.values[i] = rng.normal();
  }
  mesh.face_scalars = {quality};
  return mesh;
}

void expect_same_mesh(const TriMesh& a, const TriMesh& b) {
  expect_bit_identical(a.V, b.V, "V");
  expect_bit_identical(a.N, b.N, "N");
  ASSERT_EQ(a.C, b.C);
  ASSERT_EQ(a.F, b.F);
  ASSERT_EQ(a.scalars.size(), b.scalars.size());
  for (std::size_t s = 0; s < a.scalars.size(); ++s) {
    EXPECT_EQ(a.scalars[s].name, b.scalars[s].name);
    expect_bit_identical(a.scalars[s].values, b.scalars[s].values, a.scalars[s].name.c_str());
  }
  ASSERT_EQ(a.face_scalars.size(), b.face_scalars.size());
  for (std::size_t s = 0; s < a.face_scalars.size(); ++s) {
    EXPECT_EQ(a.face_scalars[s].name, b.face_scalars[s].name);
    expect_bit_identical(a.face_scalars[s].values, b.face_scalars[s].values, a.face_scalars[s].name.c_str());
  }
}

const std::string kTriangleVertices =
    "element vertex 3\nproperty float x\nproperty float y\nproperty float z\n";

// ---- round trips -------------------------------------------------------------------------

TEST(PlyWriter, RoundTripIsBitIdenticalInEveryEncoding) {
  const TriMesh mesh = awkward_mesh();
  test::TempDir dir;
  for (Encoding encoding : {Encoding::Ascii, Encoding::BinaryLittleEndian, Encoding::BinaryBigEndian}) {
    SCOPED_TRACE(std::string(to_string(encoding)));
    const std::string path = dir.file("mesh.ply");
    WriteOptions options;
    options.encoding = encoding;
    options.comments = {"unit mm", "made by ply_test"};
    write_mesh(path, mesh, options);
    const GeometryData data = read_geometry(path);
    EXPECT_EQ(data.info.format, FileFormat::Ply);
    EXPECT_EQ(data.info.encoding, encoding);
    EXPECT_EQ(data.info.comments, options.comments);
    expect_same_mesh(mesh, data.mesh);
  }
}

TEST(PlyWriter, BigEndianBytesAreBigEndian) {
  TriMesh mesh;
  mesh.V.resize(1, 3);
  mesh.V << 1.0, 2.0, -2.0;
  const std::string big = ply_bytes(mesh, Encoding::BinaryBigEndian, {});
  const std::string little = ply_bytes(mesh, Encoding::BinaryLittleEndian, {});
  const std::string body = big.substr(big.find("end_header\n") + 11);
  ASSERT_EQ(body.size(), 24u);
  // 1.0 is 3F F0 00 00 00 00 00 00 in IEEE 754 big-endian order.
  EXPECT_EQ(static_cast<unsigned char>(body[0]), 0x3F);
  EXPECT_EQ(static_cast<unsigned char>(body[1]), 0xF0);
  EXPECT_EQ(static_cast<unsigned char>(body[16]), 0xC0);  // -2.0: C0 00 ...
  const std::string little_body = little.substr(little.find("end_header\n") + 11);
  EXPECT_EQ(static_cast<unsigned char>(little_body[7]), 0x3F);
}

TEST(PlyWriter, PointCloudHasNoFaceElementAndCommentsRoundTrip) {
  PointCloud cloud;
  cloud.P.resize(2, 3);
  cloud.P << 1, 2, 3, 4, 5, 6;
  test::TempDir dir;
  WriteOptions options;
  options.encoding = Encoding::Ascii;
  options.comments = {"line one", "broken\nline", "obj_info num_cols 2"};
  write_point_cloud(dir.file("cloud.ply"), cloud, options);
  const std::string text = read_file(dir.file("cloud.ply"));
  EXPECT_EQ(text.find("element face"), std::string::npos);
  EXPECT_NE(text.find("comment broken line\n"), std::string::npos) << text;
  EXPECT_NE(text.find("\nobj_info num_cols 2\n"), std::string::npos) << text;
  const GeometryData data = read_geometry(dir.file("cloud.ply"));
  EXPECT_EQ(data.info.comments, (std::vector<std::string>{"line one", "broken line", "obj_info num_cols 2"}));
  EXPECT_EQ(data.mesh.V, cloud.P);
  EXPECT_EQ(data.mesh.F.rows(), 0);
}

TEST(PlyWriter, Float32WhenExactKeepsFloatScansFloatAndEverythingElseDouble) {
  PointCloud floats;
  floats.P.resize(3, 3);
  floats.P << 0.1f, 482.125f, -1e-3f, 1, 2, 3, 1e30f, -0.0, 7.5f;
  floats.N.resize(3, 3);
  floats.N << 0.6f, 0.8f, 0, 0, 0, 1, 1, 0, 0;
  floats.scalars.push_back({"distance", Eigen::VectorXd::Constant(3, 0.1)});  // scalars stay double
  test::TempDir dir;
  for (Encoding encoding : {Encoding::Ascii, Encoding::BinaryLittleEndian, Encoding::BinaryBigEndian}) {
    SCOPED_TRACE(std::string(to_string(encoding)));
    WriteOptions options;
    options.encoding = encoding;
    options.float32_when_exact = true;
    write_point_cloud(dir.file("floats.ply"), floats, options);
    const GeometryData data = read_geometry(dir.file("floats.ply"));
    ASSERT_EQ(data.info.elements.size(), 1u);
    const std::vector<PropertyInfo>& properties = data.info.elements[0].properties;
    ASSERT_EQ(properties.size(), 7u);
    for (int k = 0; k < 6; ++k) EXPECT_EQ(properties[static_cast<std::size_t>(k)].type, "float") << k;
    EXPECT_EQ(properties[6].type, "double");
    EXPECT_EQ(data.mesh.V, floats.P);  // bit for bit
    EXPECT_EQ(data.mesh.N, floats.N);
    ASSERT_EQ(data.mesh.scalars.size(), 1u);
    EXPECT_EQ(data.mesh.scalars[0].values, floats.scalars[0].values);
  }
  // One value that is not a float32 keeps all positions double (normals are decided alone).
  PointCloud mixed = floats;
  mixed.P(1, 1) = 0.1;
  WriteOptions options;
  options.float32_when_exact = true;
  write_point_cloud(dir.file("mixed.ply"), mixed, options);
  const GeometryData data = read_geometry(dir.file("mixed.ply"));
  EXPECT_EQ(data.info.elements[0].properties[0].type, "double");
  EXPECT_EQ(data.info.elements[0].properties[3].type, "float");
  EXPECT_EQ(data.mesh.V, mixed.P);
  // Without the option, doubles as always.
  write_point_cloud(dir.file("default.ply"), floats);
  EXPECT_EQ(read_geometry(dir.file("default.ply")).info.elements[0].properties[0].type, "double");
}

TEST(PlyWriter, RefusesWhatCannotBeReadBack) {
  TriMesh mesh;
  mesh.V.resize(1, 3);
  mesh.V << 0, 0, 0;
  mesh.scalars = {{"x", Eigen::VectorXd::Zero(1)}};
  EXPECT_THROW(ply_bytes(mesh, Encoding::Ascii, {}), InvalidInput);
  mesh.scalars = {{"two words", Eigen::VectorXd::Zero(1)}};
  EXPECT_THROW(ply_bytes(mesh, Encoding::Ascii, {}), InvalidInput);
  mesh.scalars = {{"a", Eigen::VectorXd::Zero(1)}, {"a", Eigen::VectorXd::Zero(1)}};
  EXPECT_THROW(ply_bytes(mesh, Encoding::Ascii, {}), InvalidInput);
  mesh.scalars = {{"a", Eigen::VectorXd::Zero(2)}};  // wrong length
  EXPECT_THROW(ply_bytes(mesh, Encoding::Ascii, {}), InvalidInput);
  mesh.scalars.clear();
  mesh.V(0, 1) = std::nan("");
  try {
    ply_bytes(mesh, Encoding::BinaryLittleEndian, {});
    FAIL() << "NaN written";
  } catch (const InvalidInput& e) {
    EXPECT_NE(std::string(e.what()).find("not finite"), std::string::npos) << e.what();
  }
}

TEST(PlyWriter, ParallelBinaryWriteMatchesAsciiContent) {
  // Above the parallel threshold (65536 records) in both elements.
  Rng rng(3);
  TriMesh mesh;
  const int n = 150000;
  mesh.V.resize(n, 3);
  for (int i = 0; i < n; ++i) mesh.V.row(i) << rng.normal(), rng.normal(), rng.normal();
  mesh.F.resize(n - 2, 3);
  for (int i = 0; i < n - 2; ++i) mesh.F.row(i) << i, i + 1, i + 2;
  const GeometryData binary = read_bytes(ply_bytes(mesh, Encoding::BinaryBigEndian, {}));
  const GeometryData ascii = read_bytes(ply_bytes(mesh, Encoding::Ascii, {}));
  expect_same_mesh(binary.mesh, mesh);
  expect_same_mesh(ascii.mesh, mesh);
}

// ---- types, layouts, attributes ----------------------------------------------------------

// One vertex property of every type name, with the extreme values of each type.
std::string every_type_header(const char* format) {
  return std::string("ply\nformat ") + format +
         " 1.0\nelement vertex 2\n"
         "property char p_char\nproperty int8 p_int8\nproperty uchar p_uchar\nproperty uint8 p_uint8\n"
         "property short p_short\nproperty int16 p_int16\nproperty ushort p_ushort\nproperty uint16 p_uint16\n"
         "property int p_int\nproperty int32 p_int32\nproperty uint p_uint\nproperty uint32 p_uint32\n"
         "property float x\nproperty float32 y\nproperty double z\nproperty float64 p_float64\n"
         "end_header\n";
}

void put_every_type(Bytes& b, int row) {
  if (row == 0) {
    b.put<std::int8_t>(-128).put<std::int8_t>(127).put<std::uint8_t>(255).put<std::uint8_t>(0);
    b.put<std::int16_t>(-32768).put<std::int16_t>(32767).put<std::uint16_t>(65535).put<std::uint16_t>(1);
    b.put<std::int32_t>(std::numeric_limits<std::int32_t>::min()).put<std::int32_t>(2147483647);
    b.put<std::uint32_t>(4294967295u).put<std::uint32_t>(7u);
    b.put<float>(0.1f).put<float>(-2.5f).put<double>(1.0 / 3.0).put<double>(-1e300);
  } else {
    b.put<std::int8_t>(1).put<std::int8_t>(2).put<std::uint8_t>(3).put<std::uint8_t>(4);
    b.put<std::int16_t>(5).put<std::int16_t>(6).put<std::uint16_t>(7).put<std::uint16_t>(8);
    b.put<std::int32_t>(9).put<std::int32_t>(10).put<std::uint32_t>(11u).put<std::uint32_t>(12u);
    b.put<float>(13).put<float>(14).put<double>(15).put<double>(16);
  }
}

void expect_every_type_values(const GeometryData& data) {
  const TriMesh& m = data.mesh;
  ASSERT_EQ(m.V.rows(), 2);
  const std::vector<std::pair<std::string, double>> expected = {
      {"p_char", -128},       {"p_int8", 127},       {"p_uchar", 255},          {"p_uint8", 0},
      {"p_short", -32768},    {"p_int16", 32767},    {"p_ushort", 65535},       {"p_uint16", 1},
      {"p_int", -2147483648.0}, {"p_int32", 2147483647}, {"p_uint", 4294967295.0}, {"p_uint32", 7},
      {"p_float64", -1e300}};
  for (const auto& [name, value] : expected) {
    const ScalarField* field = find_scalar(m.scalars, name);
    ASSERT_NE(field, nullptr) << name;
    EXPECT_EQ(field->values[0], value) << name;
  }
  EXPECT_EQ(m.V(0, 0), static_cast<double>(0.1f));
  EXPECT_EQ(m.V(0, 1), -2.5);
  EXPECT_EQ(m.V(0, 2), 1.0 / 3.0);
  EXPECT_EQ(m.V(1, 0), 13);
  EXPECT_EQ(find_scalar(m.scalars, "p_uint32")->values[1], 12);
  EXPECT_EQ(m.scalars.size(), 13u);  // x, y, z are coordinates, not scalars
}

TEST(PlyReader, EveryPropertyTypeInBothByteOrders) {
  for (bool big : {false, true}) {
    SCOPED_TRACE(big ? "big endian" : "little endian");
    Bytes b(big);
    put_every_type(b, 0);
    put_every_type(b, 1);
    const GeometryData data = read_bytes(every_type_header(big ? "binary_big_endian" : "binary_little_endian") + b.text);
    expect_every_type_values(data);
    ASSERT_EQ(data.info.elements.size(), 1u);
    EXPECT_EQ(data.info.elements[0].properties[1].type, "int8");  // types as written
    EXPECT_EQ(data.info.elements[0].properties[13].type, "float32");
  }
}

TEST(PlyReader, EveryPropertyTypeInAscii) {
  const std::string body =
      "-128 127 255 0 -32768 32767 65535 1 -2147483648 2147483647 4294967295 7 0.1 -2.5 "
      "0.33333333333333331 -1e300\n"
      "1 2 3 4 5 6 7 8 9 10 11 12 13 14 15 16\n";
  const GeometryData data = read_bytes(every_type_header("ascii") + body);
  // Ascii values are read as written: 0.1 is the double nearest 0.1, not the float.
  ASSERT_EQ(data.mesh.V.rows(), 2);
  EXPECT_EQ(data.mesh.V(0, 0), 0.1);
  EXPECT_EQ(data.mesh.V(0, 2), 1.0 / 3.0);
  EXPECT_EQ(find_scalar(data.mesh.scalars, "p_uint")->values[0], 4294967295.0);
  EXPECT_EQ(find_scalar(data.mesh.scalars, "p_int")->values[0], -2147483648.0);
}

TEST(PlyReader, AnyPropertyOrderAndExtraScalarsByName) {
  const std::string header =
      "ply\nformat binary_little_endian 1.0\nelement vertex 2\n"
      "property uchar blue\nproperty float nz\nproperty double z\nproperty float confidence\n"
      "property short y\nproperty float nx\nproperty uchar green\nproperty float x\nproperty float ny\n"
      "property uchar red\nproperty float intensity\nproperty uchar alpha\nend_header\n";
  Bytes b(false);
  for (int i = 0; i < 2; ++i) {
    b.put<std::uint8_t>(static_cast<std::uint8_t>(30 + i)).put<float>(0.0f).put<double>(3.5 + i);
    b.put<float>(0.25f * static_cast<float>(i + 1)).put<std::int16_t>(static_cast<std::int16_t>(-2 - i));
    b.put<float>(1.0f).put<std::uint8_t>(static_cast<std::uint8_t>(20 + i)).put<float>(1.5f + static_cast<float>(i));
    b.put<float>(0.0f).put<std::uint8_t>(static_cast<std::uint8_t>(10 + i)).put<float>(100.0f + static_cast<float>(i));
    b.put<std::uint8_t>(200);
  }
  const GeometryData data = read_bytes(header + b.text);
  const TriMesh& m = data.mesh;
  ASSERT_EQ(m.V.rows(), 2);
  EXPECT_EQ(m.V.row(1), Eigen::RowVector3d(2.5, -3, 4.5));
  ASSERT_TRUE(m.has_normals());
  EXPECT_EQ(m.N.row(0), Eigen::RowVector3d(1, 0, 0));
  ASSERT_TRUE(m.has_colors());
  EXPECT_EQ(m.C(1, 0), 11);
  EXPECT_EQ(m.C(1, 1), 21);
  EXPECT_EQ(m.C(1, 2), 31);
  ASSERT_EQ(m.scalars.size(), 3u);  // in file order
  EXPECT_EQ(m.scalars[0].name, "confidence");
  EXPECT_EQ(m.scalars[1].name, "intensity");
  EXPECT_EQ(m.scalars[2].name, "alpha");
  EXPECT_EQ(m.scalars[0].values[1], 0.5);
  EXPECT_EQ(m.scalars[1].values[0], 100);
  EXPECT_EQ(m.scalars[2].values[0], 200);
}

TEST(PlyReader, FloatColoursAreScaledAndClamped) {
  const GeometryData data = read_bytes(
      "ply\nformat ascii 1.0\nelement vertex 2\nproperty float x\nproperty float y\nproperty float z\n"
      "property float red\nproperty float green\nproperty float blue\nend_header\n"
      "0 0 0 1 0.5 0\n0 0 0 2 -1 nan\n");
  ASSERT_TRUE(data.mesh.has_colors());
  EXPECT_EQ(data.mesh.C(0, 0), 255);
  EXPECT_EQ(data.mesh.C(0, 1), 128);  // 127.5 rounds half away from zero
  EXPECT_EQ(data.mesh.C(0, 2), 0);
  EXPECT_EQ(data.mesh.C(1, 0), 255);
  EXPECT_EQ(data.mesh.C(1, 1), 0);
  EXPECT_EQ(data.mesh.C(1, 2), 0);
}

TEST(PlyReader, PartialNormalsStayScalars) {
  const GeometryData data = read_bytes("ply\nformat ascii 1.0\n" + kTriangleVertices +
                                       "property float nx\nend_header\n0 0 0 1\n1 0 0 1\n0 1 0 1\n");
  EXPECT_FALSE(data.mesh.has_normals());
  ASSERT_NE(find_scalar(data.mesh.scalars, "nx"), nullptr);
}

TEST(PlyReader, PclNormalNamesAreNormals) {
  const GeometryData data = read_bytes(
      "ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\nproperty float z\n"
      "property float normal_x\nproperty float normal_y\nproperty float normal_z\nend_header\n1 2 3 0 0 1\n");
  ASSERT_TRUE(data.mesh.has_normals());
  EXPECT_EQ(data.mesh.N.row(0), Eigen::RowVector3d(0, 0, 1));
}

TEST(PlyReader, FaceCountAndIndexTypes) {
  const std::vector<std::pair<std::string, std::string>> variants = {
      {"uchar", "int"}, {"uchar", "uint"}, {"int", "int"}, {"int", "uint"},
      {"uint8", "int32"}, {"ushort", "uint32"}, {"char", "short"}, {"uint", "uchar"}};
  for (bool big : {false, true}) {
    for (const auto& [count_type, index_type] : variants) {
      SCOPED_TRACE(count_type + " " + index_type + (big ? " BE" : " LE"));
      Bytes b(big);
      for (int i = 0; i < 3; ++i) b.put<float>(static_cast<float>(i)).put<float>(0).put<float>(0);
      auto put_int = [&](const std::string& type, std::int64_t v) {
        if (type == "uchar" || type == "uint8") b.put<std::uint8_t>(static_cast<std::uint8_t>(v));
        if (type == "char") b.put<std::int8_t>(static_cast<std::int8_t>(v));
        if (type == "short") b.put<std::int16_t>(static_cast<std::int16_t>(v));
        if (type == "ushort") b.put<std::uint16_t>(static_cast<std::uint16_t>(v));
        if (type == "int" || type == "int32") b.put<std::int32_t>(static_cast<std::int32_t>(v));
        if (type == "uint" || type == "uint32") b.put<std::uint32_t>(static_cast<std::uint32_t>(v));
      };
      put_int(count_type, 3);
      put_int(index_type, 2);
      put_int(index_type, 0);
      put_int(index_type, 1);
      const std::string header = std::string("ply\nformat ") + (big ? "binary_big_endian" : "binary_little_endian") +
                                 " 1.0\n" + kTriangleVertices + "element face 1\nproperty list " + count_type +
                                 " " + index_type + " vertex_indices\nend_header\n";
      const GeometryData data = read_bytes(header + b.text);
      ASSERT_EQ(data.mesh.F.rows(), 1);
      EXPECT_EQ(data.mesh.F.row(0), Eigen::RowVector3i(2, 0, 1));
      EXPECT_TRUE(data.diagnostics.empty()) << data.diagnostics.front().message;
    }
  }
}

TEST(PlyReader, PolygonsAreFanTriangulatedWithTheirScalars) {
  const std::string text =
      "ply\nformat ascii 1.0\nelement vertex 5\nproperty float x\nproperty float y\nproperty float z\n"
      "element face 3\nproperty list uchar int vertex_index\nproperty int label\nend_header\n"
      "0 0 0\n1 0 0\n1 1 0\n0 1 0\n0.5 1.5 0\n"
      "4 0 1 2 3 7\n5 0 1 2 4 3 8\n3 0 1 2 9\n";
  const GeometryData data = read_bytes(text);
  ASSERT_EQ(data.mesh.F.rows(), 2 + 3 + 1);
  EXPECT_EQ(data.info.n_polygons_triangulated, 2);
  EXPECT_EQ(data.mesh.F.row(0), Eigen::RowVector3i(0, 1, 2));
  EXPECT_EQ(data.mesh.F.row(1), Eigen::RowVector3i(0, 2, 3));
  EXPECT_EQ(data.mesh.F.row(4), Eigen::RowVector3i(0, 4, 3));
  const ScalarField* label = find_scalar(data.mesh.face_scalars, "label");
  ASSERT_NE(label, nullptr);
  ASSERT_EQ(label->values.size(), 6);
  EXPECT_EQ(label->values[0], 7);
  EXPECT_EQ(label->values[1], 7);
  EXPECT_EQ(label->values[2], 8);
  EXPECT_EQ(label->values[4], 8);
  EXPECT_EQ(label->values[5], 9);
}

TEST(PlyReader, BinaryPolygonsMixedWithTriangles) {
  for (bool big : {false, true}) {
    SCOPED_TRACE(big ? "BE" : "LE");
    Bytes b(big);
    for (int i = 0; i < 5; ++i) b.put<float>(static_cast<float>(i)).put<float>(static_cast<float>(i * i)).put<float>(0);
    b.put<std::uint8_t>(3).put<std::uint32_t>(0).put<std::uint32_t>(1).put<std::uint32_t>(2);
    b.put<std::uint8_t>(4).put<std::uint32_t>(0).put<std::uint32_t>(1).put<std::uint32_t>(2).put<std::uint32_t>(3);
    b.put<std::uint8_t>(3).put<std::uint32_t>(2).put<std::uint32_t>(3).put<std::uint32_t>(4);
    b.put<std::uint8_t>(5);
    for (std::uint32_t v : {4u, 3u, 2u, 1u, 0u}) b.put<std::uint32_t>(v);
    const std::string header = std::string("ply\nformat ") + (big ? "binary_big_endian" : "binary_little_endian") +
                               " 1.0\nelement vertex 5\nproperty float x\nproperty float y\nproperty float z\n"
                               "element face 4\nproperty list uchar uint vertex_indices\nend_header\n";
    const GeometryData data = read_bytes(header + b.text);
    EXPECT_EQ(data.info.n_polygons_triangulated, 2);
    ASSERT_EQ(data.mesh.F.rows(), 1 + 2 + 1 + 3);
    EXPECT_EQ(data.mesh.F.row(0), Eigen::RowVector3i(0, 1, 2));
    EXPECT_EQ(data.mesh.F.row(2), Eigen::RowVector3i(0, 2, 3));
    EXPECT_EQ(data.mesh.F.row(3), Eigen::RowVector3i(2, 3, 4));
    EXPECT_EQ(data.mesh.F.row(6), Eigen::RowVector3i(4, 1, 0));
    // An index out of range, in a triangle and in a polygon: named at its own byte.
    for (int corners : {3, 4}) {
      Bytes bad(big);
      for (int i = 0; i < 5; ++i) bad.put<float>(0).put<float>(0).put<float>(0);
      bad.put<std::uint8_t>(static_cast<std::uint8_t>(corners)).put<std::uint32_t>(0).put<std::uint32_t>(5);
      for (int k = 2; k < corners; ++k) bad.put<std::uint32_t>(1);
      const std::string one_face = header.substr(0, header.find("element face 4")) + "element face 1" +
                                   header.substr(header.find("element face 4") + 14);
      const FileError e = error_of(one_face + bad.text);
      EXPECT_EQ(e.location(), "byte " + std::to_string(one_face.size() + 5 * 12 + 1 + 4)) << e.what();
      EXPECT_EQ(e.problem(), "face 0: vertex index 5 is out of range [0, 5)");
    }
  }
}

TEST(PlyReader, UnknownElementsAreSkippedInBinary) {
  for (bool big : {false, true}) {
    SCOPED_TRACE(big ? "BE" : "LE");
    // An element with lists (walked record by record) and a fixed-size one (skipped by size),
    // between and after the elements that matter.
    const std::string header =
        std::string("ply\nformat ") + (big ? "binary_big_endian" : "binary_little_endian") +
        " 1.0\nelement material 2\nproperty list uchar float weights\nproperty int id\n"
        "property list ushort uchar name\n" +
        kTriangleVertices +
        "element edge 3\nproperty int vertex1\nproperty int vertex2\nproperty double crease\n"
        "element face 1\nproperty list uchar int vertex_indices\nproperty list uchar float texcoord\n"
        "element camera 1\nproperty float view_px\nend_header\n";
    Bytes b(big);
    b.put<std::uint8_t>(2).put<float>(0.5f).put<float>(0.5f).put<std::int32_t>(1).put<std::uint16_t>(3);
    b.put<std::uint8_t>('a').put<std::uint8_t>('b').put<std::uint8_t>('c');
    b.put<std::uint8_t>(0).put<std::int32_t>(2).put<std::uint16_t>(0);
    for (int i = 0; i < 3; ++i) b.put<float>(static_cast<float>(i)).put<float>(1).put<float>(2);
    for (int i = 0; i < 3; ++i) b.put<std::int32_t>(i).put<std::int32_t>((i + 1) % 3).put<double>(0.5);
    b.put<std::uint8_t>(3).put<std::int32_t>(0).put<std::int32_t>(1).put<std::int32_t>(2);
    b.put<std::uint8_t>(6);
    for (int i = 0; i < 6; ++i) b.put<float>(0.25f);
    b.put<float>(9.0f);
    const GeometryData data = read_bytes(header + b.text);
    EXPECT_EQ(data.mesh.V.row(2), Eigen::RowVector3d(2, 1, 2));
    ASSERT_EQ(data.mesh.F.rows(), 1);
    EXPECT_EQ(data.mesh.F.row(0), Eigen::RowVector3i(0, 1, 2));
    EXPECT_TRUE(has_diagnostic(data, "ply.element_skipped", "'material'"));
    EXPECT_TRUE(has_diagnostic(data, "ply.element_skipped", "'edge'"));
    EXPECT_TRUE(has_diagnostic(data, "ply.element_skipped", "'camera'"));
    EXPECT_TRUE(has_diagnostic(data, "ply.list_property_skipped", "texcoord"));
    EXPECT_FALSE(has_diagnostic(data, "ply.trailing_data"));
    ASSERT_EQ(data.info.elements.size(), 5u);
    EXPECT_EQ(data.info.elements[0].properties[0].list_count_type, "uchar");
  }
}

TEST(PlyReader, UnknownElementsAreSkippedInAscii) {
  const GeometryData data = read_bytes(
      "ply\nformat ascii 1.0\nelement material 2\nproperty list uchar float weights\nproperty int id\n" +
      kTriangleVertices +
      "element edge 1\nproperty int vertex1\nproperty int vertex2\nelement face 1\n"
      "property list uchar int vertex_indices\nend_header\n"
      "2 0.5 0.5 1\n0 2\n0 0 0\n1 0 0\n0 1 0\n0 1\n3 2 1 0\n");
  EXPECT_EQ(data.mesh.V.row(1), Eigen::RowVector3d(1, 0, 0));
  ASSERT_EQ(data.mesh.F.rows(), 1);
  EXPECT_EQ(data.mesh.F.row(0), Eigen::RowVector3i(2, 1, 0));
  EXPECT_TRUE(has_diagnostic(data, "ply.element_skipped", "'material'"));
  EXPECT_TRUE(has_diagnostic(data, "ply.element_skipped", "'edge'"));
}

TEST(PlyReader, VertexListPropertiesAreSkippedWithADiagnostic) {
  for (bool ascii : {true, false}) {
    std::string header = std::string("ply\nformat ") + (ascii ? "ascii" : "binary_little_endian") +
                         " 1.0\nelement vertex 2\nproperty float x\nproperty list uchar int neighbours\n"
                         "property float y\nproperty float z\nend_header\n";
    std::string body;
    if (ascii) {
      body = "1 2 7 8 2 3\n4 0 5 6\n";
    } else {
      Bytes b(false);
      b.put<float>(1).put<std::uint8_t>(2).put<std::int32_t>(7).put<std::int32_t>(8).put<float>(2).put<float>(3);
      b.put<float>(4).put<std::uint8_t>(0).put<float>(5).put<float>(6);
      body = b.text;
    }
    const GeometryData data = read_bytes(header + body);
    EXPECT_EQ(data.mesh.V.row(0), Eigen::RowVector3d(1, 2, 3));
    EXPECT_EQ(data.mesh.V.row(1), Eigen::RowVector3d(4, 5, 6));
    EXPECT_TRUE(has_diagnostic(data, "ply.list_property_skipped", "neighbours"));
  }
}

TEST(PlyReader, CrLfHeaderAndBody) {
  const std::string ascii =
      "ply\r\nformat ascii 1.0\r\ncomment windows\r\nelement vertex 3\r\nproperty float x\r\nproperty float y\r\n"
      "property float z\r\nelement face 1\r\nproperty list uchar int vertex_indices\r\nend_header\r\n"
      "0 0 0\r\n1 0 0\r\n0 1 0\r\n3 0 1 2\r\n";
  const GeometryData a = read_bytes(ascii);
  EXPECT_EQ(a.info.comments, std::vector<std::string>{"windows"});
  ASSERT_EQ(a.mesh.F.rows(), 1);
  EXPECT_FALSE(has_diagnostic(a, "ply.trailing_data"));
  Bytes b(false);
  b.put<float>(1).put<float>(2).put<float>(3);
  const GeometryData binary = read_bytes(
      "ply\r\nformat binary_little_endian 1.0\r\nelement vertex 1\r\nproperty float x\r\nproperty float y\r\n"
      "property float z\r\nend_header\r\n" + b.text);
  EXPECT_EQ(binary.mesh.V.row(0), Eigen::RowVector3d(1, 2, 3));
}

TEST(PlyReader, AsciiRecordsMayWrapLines) {
  const GeometryData data = read_bytes("ply\nformat ascii 1.0\n" + kTriangleVertices +
                                       "end_header\n0 0\n0\n\n1 0 0 0 1\n   0\n");
  EXPECT_EQ(data.mesh.V.row(2), Eigen::RowVector3d(0, 1, 0));
}

TEST(PlyReader, FileInfoDescribesTheHeader) {
  const GeometryData data = read_bytes(
      "ply\nformat ascii 1.0\ncomment  two spaces kept\nobj_info scanner arm\n" + kTriangleVertices +
      "element face 0\nproperty list uchar uint vertex_indices\nend_header\n0 0 0\n1 0 0\n0 1 0\n");
  EXPECT_EQ(data.info.format, FileFormat::Ply);
  EXPECT_EQ(data.info.encoding, Encoding::Ascii);
  EXPECT_EQ(data.info.comments, (std::vector<std::string>{" two spaces kept", "obj_info scanner arm"}));
  ASSERT_EQ(data.info.elements.size(), 2u);
  EXPECT_EQ(data.info.elements[0].name, "vertex");
  EXPECT_EQ(data.info.elements[0].count, 3);
  EXPECT_EQ(data.info.elements[1].properties[0].name, "vertex_indices");
  EXPECT_EQ(data.info.elements[1].properties[0].type, "uint");
  EXPECT_EQ(data.info.elements[1].properties[0].list_count_type, "uchar");
  EXPECT_EQ(data.mesh.F.rows(), 0);
}

TEST(PlyReader, EmptyElementsInEveryEncoding) {
  // Found by fuzzing: zero binary records once meant arithmetic on a null output pointer.
  for (const char* format : {"ascii", "binary_little_endian", "binary_big_endian"}) {
    SCOPED_TRACE(format);
    const GeometryData data = read_bytes(
        std::string("ply\nformat ") + format +
        " 1.0\nelement vertex 0\nproperty float x\nproperty float y\nproperty short z\nproperty float nx\n"
        "property float ny\nproperty float nz\nproperty uchar red\nproperty uchar green\nproperty uchar blue\n"
        "property float confidence\nelement face 0\nproperty list uchar int vertex_indices\nproperty int label\n"
        "element other 0\nproperty int a\nend_header\n");
    EXPECT_EQ(data.mesh.V.rows(), 0);
    EXPECT_EQ(data.mesh.F.rows(), 0);
    ASSERT_EQ(data.mesh.scalars.size(), 1u);
    EXPECT_EQ(data.mesh.scalars[0].values.size(), 0);
    ASSERT_EQ(data.mesh.face_scalars.size(), 1u);
  }
}

TEST(PlyReader, ParallelDecodeReportsTheFirstBadVertex) {
  // Above the parallel threshold; two bad vertices in different chunks: the lower one is named.
  const int n = 300000;
  Bytes b(false);
  for (int i = 0; i < n; ++i) {
    const float bad = std::numeric_limits<float>::quiet_NaN();
    b.put<float>(static_cast<float>(i)).put<float>(i == 250000 ? bad : 1.0f).put<float>(2);
    b.put<float>(0).put<float>(0).put<float>(i == 70001 ? std::numeric_limits<float>::infinity() : 1.0f);
  }
  const std::string header =
      "ply\nformat binary_little_endian 1.0\nelement vertex " + std::to_string(n) +
      "\nproperty float x\nproperty float y\nproperty float z\nproperty float nx\nproperty float ny\n"
      "property float nz\nend_header\n";
  const FileError e = error_of(header + b.text, "big.ply");
  EXPECT_EQ(e.problem(), "vertex 70001: normal is not finite (NaN or Inf)");
  EXPECT_EQ(e.location(), "byte " + std::to_string(header.size() + 70001 * 24));
}

TEST(PlyReader, PositionsOnlySkipsNormalsColoursAndScalars) {
  ReadOptions positions;
  positions.positions_only = true;
  // Binary with every kind of property in a scrambled order: the same coordinates as a full read.
  const std::string header =
      "ply\nformat binary_big_endian 1.0\nelement vertex 3\nproperty uchar red\nproperty float nx\n"
      "property double z\nproperty float quality\nproperty float ny\nproperty uchar green\nproperty float x\n"
      "property float nz\nproperty uchar blue\nproperty float y\nelement face 1\n"
      "property list uchar int vertex_indices\nend_header\n";
  Bytes b(true);
  for (int i = 0; i < 3; ++i) {
    b.put<std::uint8_t>(1).put<float>(0.6f).put<double>(0.5 * i).put<float>(7.0f).put<float>(0.8f);
    b.put<std::uint8_t>(2).put<float>(1.0f + static_cast<float>(i)).put<float>(0.0f).put<std::uint8_t>(3);
    b.put<float>(-2.0f * static_cast<float>(i));
  }
  b.put<std::uint8_t>(3).put<std::int32_t>(0).put<std::int32_t>(1).put<std::int32_t>(2);
  const GeometryData full = read_bytes(header + b.text);
  const GeometryData only = read_geometry_from_memory(header + b.text, "memory.ply", positions);
  ASSERT_TRUE(full.mesh.has_normals() && full.mesh.has_colors());
  ASSERT_EQ(full.mesh.scalars.size(), 1u);
  EXPECT_EQ(only.mesh.V, full.mesh.V);
  EXPECT_EQ(only.mesh.F, full.mesh.F);
  EXPECT_FALSE(only.mesh.has_normals());
  EXPECT_FALSE(only.mesh.has_colors());
  EXPECT_TRUE(only.mesh.scalars.empty());
  // ASCII, and a non-PLY format (dropped after reading): the same.
  const std::string ascii =
      "ply\nformat ascii 1.0\nelement vertex 2\nproperty float x\nproperty float y\nproperty float z\n"
      "property float nx\nproperty float ny\nproperty float nz\nproperty float confidence\nend_header\n"
      "1 2 3 0 0 1 0.5\n4 5 6 0 1 0 0.25\n";
  const GeometryData text = read_geometry_from_memory(ascii, "memory.ply", positions);
  EXPECT_EQ(text.mesh.V, read_bytes(ascii).mesh.V);
  EXPECT_FALSE(text.mesh.has_normals());
  EXPECT_TRUE(text.mesh.scalars.empty());
  const std::string obj = "v 1 2 3\nv 4 5 6\nv 7 8 10\nvn 0 0 1\nvn 0 0 1\nvn 0 0 1\nf 1//1 2//2 3//3\n";
  ASSERT_TRUE(read_bytes(obj, "memory.obj").mesh.has_normals());
  const GeometryData obj_only = read_geometry_from_memory(obj, "memory.obj", positions);
  EXPECT_EQ(obj_only.mesh.V.rows(), 3);
  EXPECT_EQ(obj_only.mesh.F.rows(), 1);
  EXPECT_FALSE(obj_only.mesh.has_normals());
  // Skipped normals are not checked, coordinates still are: in the file where vertex 70001's
  // normal is Inf and vertex 250000's y is NaN, a positions-only read names vertex 250000.
  const int n = 300000;
  Bytes big(false);
  for (int i = 0; i < n; ++i) {
    const float bad = std::numeric_limits<float>::quiet_NaN();
    big.put<float>(static_cast<float>(i)).put<float>(i == 250000 ? bad : 1.0f).put<float>(2);
    big.put<float>(0).put<float>(0).put<float>(i == 70001 ? std::numeric_limits<float>::infinity() : 1.0f);
  }
  const std::string big_header =
      "ply\nformat binary_little_endian 1.0\nelement vertex " + std::to_string(n) +
      "\nproperty float x\nproperty float y\nproperty float z\nproperty float nx\nproperty float ny\n"
      "property float nz\nend_header\n";
  try {
    read_geometry_from_memory(big_header + big.text, "big.ply", positions);
    ADD_FAILURE() << "no FileError";
  } catch (const FileError& e) {
    EXPECT_EQ(e.problem(), "vertex 250000: coordinate is not finite (NaN or Inf)");
  }
}

TEST(PlyReader, LargeBinaryMatchesAscii) {
  Rng rng(11);
  const int n = 100000;
  Bytes b(true);
  std::string ascii;
  for (int i = 0; i < n; ++i) {
    const float x = static_cast<float>(rng.normal()), y = static_cast<float>(rng.normal());
    const double z = rng.normal();
    b.put<float>(x).put<double>(z).put<std::uint8_t>(static_cast<std::uint8_t>(i % 251)).put<float>(y);
    std::string line;
    line += shortest(static_cast<double>(x)) + ' ' + shortest(z) + ' ' + std::to_string(i % 251) + ' ' +
            shortest(static_cast<double>(y));
    ascii += line + '\n';
  }
  const std::string element = "element vertex " + std::to_string(n) +
                              "\nproperty float x\nproperty double z\nproperty uchar quality\nproperty float y\n"
                              "end_header\n";
  const GeometryData binary = read_bytes("ply\nformat binary_big_endian 1.0\n" + element + b.text);
  const GeometryData text = read_bytes("ply\nformat ascii 1.0\n" + element + ascii);
  expect_same_mesh(binary.mesh, text.mesh);
  EXPECT_EQ(binary.mesh.scalars[0].values[250], 250 % 251);
}

TEST(PlyReader, TrailingDataIsADiagnostic) {
  // Not in fixtures/bad: every file there must be an error, and this one reads.
  const GeometryData data = read_bytes("ply\nformat ascii 1.0\n" + kTriangleVertices +
                                       "element face 1\nproperty list uchar int vertex_indices\nend_header\n"
                                       "0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n\nthis line is not part of any element\n");
  EXPECT_EQ(data.mesh.F.rows(), 1);
  EXPECT_TRUE(has_diagnostic(data, "ply.trailing_data", "line 15"));
  Bytes b(false);
  b.put<float>(1).put<float>(2).put<float>(3).put<std::uint32_t>(0xDEADBEEF);
  const GeometryData binary = read_bytes(
      "ply\nformat binary_little_endian 1.0\nelement vertex 1\nproperty float x\nproperty float y\n"
      "property float z\nend_header\n" + b.text);
  EXPECT_TRUE(has_diagnostic(binary, "ply.trailing_data", "4 bytes"));
}

// ---- range grids -------------------------------------------------------------------------

TEST(PlyReader, RangeGridCellsAndShape) {
  const GeometryData data = read_bytes(
      "ply\nformat ascii 1.0\nobj_info num_cols 3\nobj_info num_rows 2\n" + kTriangleVertices +
      "element range_grid 6\nproperty list uchar int vertex_indices\nend_header\n"
      "0 0 0\n1 0 0\n0 1 0\n1 2\n0\n0\n2 1 0\n0\n1 0\n");
  ASSERT_TRUE(data.range_grid);
  EXPECT_EQ(data.range_grid->n_cols, 3);
  EXPECT_EQ(data.range_grid->n_rows, 2);
  EXPECT_EQ(data.range_grid->vertex_of_cell, (std::vector<std::int32_t>{2, -1, -1, 1, -1, 0}));
  EXPECT_TRUE(has_diagnostic(data, "ply.range_grid_multiple_indices", "1 range_grid cells"));
  EXPECT_FALSE(has_diagnostic(data, "ply.element_skipped"));
}

TEST(PlyReader, RangeGridWhoseShapeDisagreesIsAnError) {
  const FileError e = error_of("ply\nformat ascii 1.0\nobj_info num_cols 3\nobj_info num_rows 3\n" +
                               kTriangleVertices + "element range_grid 6\nproperty list uchar int vertex_indices\n"
                               "end_header\n0 0 0\n1 0 0\n0 1 0\n0\n0\n0\n0\n0\n0\n");
  EXPECT_EQ(e.location(), "line 9");
  EXPECT_NE(e.problem().find("6 cells but obj_info says 3 x 3 = 9"), std::string::npos) << e.what();
}

// ---- real data ---------------------------------------------------------------------------

TEST(PlyReader, RealTibiaFixture) {
  const std::string path = test::fixture_path("bones/tibia_L_VHF.ply");
  const GeometryData data = read_geometry(path);
  EXPECT_EQ(data.info.encoding, Encoding::BinaryLittleEndian);
  EXPECT_EQ(data.mesh.V.rows(), 29730);
  EXPECT_EQ(data.mesh.F.rows(), 59456);
  EXPECT_EQ(data.info.n_polygons_triangulated, 0);
  EXPECT_GE(data.mesh.F.minCoeff(), 0);
  EXPECT_LT(data.mesh.F.maxCoeff(), 29730);
  // Extent from fixtures/README.md: 95.3 x 71.6 x 335.2 mm.
  const Eigen::Vector3d extent = bounding_box(data.mesh.V).extent_mm();
  EXPECT_NEAR(extent.x(), 95.3, 0.05);
  EXPECT_NEAR(extent.y(), 71.6, 0.05);
  EXPECT_NEAR(extent.z(), 335.2, 0.05);
  EXPECT_TRUE(data.diagnostics.empty());
  // Through the ascii and big-endian writers and back: still the same mesh.
  for (Encoding encoding : {Encoding::Ascii, Encoding::BinaryBigEndian}) {
    expect_same_mesh(read_bytes(ply_bytes(data.mesh, encoding, {})).mesh, data.mesh);
  }
}

TEST(PlyReader, EverySharedBoneReads) {
  OSTEON_REQUIRE_SHARED_DATA(folder, "bones");
  int files = 0;
  for (const auto& entry : std::filesystem::directory_iterator(folder)) {
    if (entry.path().extension() != ".ply") continue;
    SCOPED_TRACE(entry.path().string());
    const GeometryData data = read_geometry(entry.path().string());
    ASSERT_EQ(data.info.elements.size(), 2u);
    EXPECT_EQ(data.mesh.V.rows(), data.info.elements[0].count);
    EXPECT_EQ(data.mesh.F.rows(), data.info.elements[1].count);
    EXPECT_GT(data.mesh.F.rows(), 0);
    ++files;
  }
  EXPECT_GE(files, 11);
}

TEST(PlyReader, StanfordBunnyRangeScan) {
  OSTEON_REQUIRE_SHARED_DATA(path, "scans/stanford_bunny/bun000.ply");
  const GeometryData data = read_geometry(path);
  EXPECT_EQ(data.info.encoding, Encoding::Ascii);
  EXPECT_EQ(data.mesh.V.rows(), 40256);
  EXPECT_EQ(data.mesh.F.rows(), 0);
  ASSERT_TRUE(data.range_grid);
  EXPECT_EQ(data.range_grid->n_cols, 512);
  EXPECT_EQ(data.range_grid->n_rows, 400);
  const auto filled = std::count_if(data.range_grid->vertex_of_cell.begin(), data.range_grid->vertex_of_cell.end(),
                                    [](std::int32_t v) { return v >= 0; });
  EXPECT_EQ(filled, 40256);  // every vertex sits in exactly one cell
  EXPECT_NE(std::find(data.info.comments.begin(), data.info.comments.end(), "obj_info num_cols 512"),
            data.info.comments.end());
  // Metres (SOURCES.md): the unit guess warns.
  EXPECT_TRUE(std::any_of(data.diagnostics.begin(), data.diagnostics.end(),
                          [](const Diagnostic& d) { return d.message.find("--unit") != std::string::npos; }));
  // Bounding box from SOURCES.md: 0.1557 x 0.1522 x 0.1174 m.
  EXPECT_NEAR(bounding_box(data.mesh.V).extent_mm().x(), 0.1557, 0.0001);
}

TEST(PlyReader, StanfordBunnyReferenceSurfaceKeepsItsScalars) {
  OSTEON_REQUIRE_SHARED_DATA(path, "scans/stanford_bunny/bun_zipper.ply");
  const GeometryData data = read_geometry(path);
  EXPECT_EQ(data.mesh.V.rows(), 35947);
  EXPECT_EQ(data.mesh.F.rows(), 69451);
  ASSERT_NE(find_scalar(data.mesh.scalars, "confidence"), nullptr);
  ASSERT_NE(find_scalar(data.mesh.scalars, "intensity"), nullptr);
  EXPECT_EQ(find_scalar(data.mesh.scalars, "intensity")->values[0], 0.5);
}

// ---- the bad-input corpus (fixtures/bad/ply_*.ply) --------------------------------------

using test::BadFileTest;

INSTANTIATE_TEST_SUITE_P(
    Ply, BadFileTest,
    ::testing::Values(
        test::BadFile{"ply_empty.ply", "", "file is empty"},
        test::BadFile{"ply_wrong_magic.ply", "line 1", "not a PLY file: the first line must be 'ply', found 'plx'"},
        test::BadFile{"ply_unknown_format.ply", "line 2", "unknown PLY format 'binary_middle_endian'"},
        test::BadFile{"ply_unknown_type.ply", "line 4", "unknown PLY type 'float128'"},
        test::BadFile{"ply_property_before_element.ply", "line 3", "'property' before any 'element' line"},
        test::BadFile{"ply_missing_end_header.ply", "line 7", "(is end_header missing?)"},
        test::BadFile{"ply_header_ends_early.ply", "line 5", "missing end_header: the file ends inside the PLY header"},
        test::BadFile{"ply_huge_vertex_count.ply", "byte 1127",
                "element 'vertex' (header line 4) declares 1000000000000 records of at least 12 bytes each"},
        test::BadFile{"ply_huge_face_count_ascii.ply", "line 7", "element 'face' declares 1000000000000 records"},
        test::BadFile{"ply_truncated_binary.ply", "byte 147",
                "file is truncated or its header is corrupt: element 'vertex' (header line 3) declares 4 records "
                "of at least 12 bytes each from byte 115"},
        test::BadFile{"ply_truncated_faces.ply", "byte 218",
                "face 1: list count 3 for property 'vertex_indices' needs 12 bytes, only 5 remain"},
        test::BadFile{"ply_truncated_ascii.ply", "line 10", "file is truncated: the data ends in vertex 2 of 3"},
        test::BadFile{"ply_nan_coordinate.ply", "line 9", "vertex 1: coordinate is not finite"},
        test::BadFile{"ply_inf_normal_binary.ply", "byte 190", "vertex 1: normal is not finite"},
        test::BadFile{"ply_not_a_number.ply", "line 9", "vertex 1: expected a number for property 'y', found 'zero'"},
        test::BadFile{"ply_missing_z.ply", "line 3", "element 'vertex' has no scalar property 'z'"},
        test::BadFile{"ply_index_out_of_range.ply", "line 14", "face 1: vertex index 7 is out of range [0, 3)"},
        test::BadFile{"ply_negative_index.ply", "line 14", "face 1: vertex index -1 is out of range [0, 3)"},
        test::BadFile{"ply_face_two_corners.ply", "line 14", "face 1 has 2 corners; a face needs at least 3"},
        test::BadFile{"ply_negative_list_count.ply", "byte 217", "face 1: negative list count -1"},
        test::BadFile{"ply_list_count_too_large.ply", "byte 204", "face 0: list count 4294967295"},
        test::BadFile{"ply_float_list_count.ply", "line 8", "list count type 'float' must be an integer type"},
        test::BadFile{"ply_range_grid_without_shape.ply", "line 8", "needs 'obj_info num_cols N' and 'obj_info num_rows N'"}),
    test::bad_file_test_name);

TEST(PlyReader, HugeCountsInMemoryAreRefusedBeforeAllocating) {
  // Every element kind, with counts whose byte size overflows 64 bits when multiplied naively
  // (2^62 records of 25 bytes; the grid is (2^31-1)^2 cells), in a file of 1 KB.
  const std::string vertex = "element vertex 1\nproperty double x\nproperty double y\nproperty double z\n";
  const std::string list = "property list uchar int vertex_indices\n";
  const std::vector<std::pair<std::string, std::string>> cases = {
      {"vertex", "element vertex 4611686018427387904\nproperty double x\nproperty double y\nproperty double z\n"
                 "property uchar confidence\n"},
      {"face", vertex + "element face 4611686018427387904\n" + list},
      {"range_grid", "obj_info num_cols 2147483647\nobj_info num_rows 2147483647\n" + vertex +
                         "element range_grid 4611686014132420609\n" + list},
      {"thing", vertex + "element thing 4611686018427387904\nproperty double a\n" + list}};
  for (const auto& [name, elements] : cases) {
    SCOPED_TRACE(name);
    const std::string header = "ply\nformat binary_little_endian 1.0\n" + elements + "end_header\n";
    const FileError e = error_of(header + std::string(1000, '\0'));
    EXPECT_NE(e.problem().find("element '" + name + "' (header line"), std::string::npos) << e.what();
    EXPECT_NE(e.problem().find("records of at least"), std::string::npos) << e.what();
  }
  // Ascii: two bytes per value at the least.
  const FileError e = error_of("ply\nformat ascii 1.0\nelement vertex 9223372036854775807\nproperty float x\n"
                               "property float y\nproperty float z\nend_header\n" + std::string(1000, '1'));
  EXPECT_EQ(e.location(), "line 3");
  EXPECT_NE(e.problem().find("declares 9223372036854775807 records"), std::string::npos) << e.what();
}

TEST(PlyReader, HeaderProblems) {
  auto problem = [](const std::string& bytes) { return error_of(bytes).problem(); };
  EXPECT_NE(problem("ply\nelement vertex 1\n").find("'element' before the 'format' line"), std::string::npos);
  EXPECT_NE(problem("ply\nformat ascii 2.0\nend_header\n").find("unsupported PLY version '2.0'"), std::string::npos);
  EXPECT_NE(problem("ply\nformat ascii 1.0\nelement vertex -3\nend_header\n").find("invalid count '-3'"),
            std::string::npos);
  EXPECT_NE(problem("ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float x\nend_header\n")
                .find("property 'x' is declared twice"),
            std::string::npos);
  EXPECT_NE(problem("ply\nformat ascii 1.0\nelement face 0\nproperty list uchar int vertex_indices\nend_header\n")
                .find("declares no 'vertex' element"),
            std::string::npos);
  EXPECT_NE(problem("ply\nformat ascii 1.0\n" + kTriangleVertices + "element face 1\nproperty int x\nend_header\n")
                .find("element 'face' has no list property 'vertex_indices'"),
            std::string::npos);
  EXPECT_NE(problem("ply\nformat ascii 1.0\n" + kTriangleVertices +
                    "element face 1\nproperty list uchar float vertex_indices\nend_header\n")
                .find("vertex indices must be an integer type"),
            std::string::npos);
  // A binary file's bytes in place of a header line.
  EXPECT_NE(problem(std::string("ply\nformat ascii 1.0\n\x01\x02\xff\n", 26)).find("in the PLY header"),
            std::string::npos);
}

TEST(PlyReader, GarbageNeverCrashes) {
  // Random corruptions of a valid file in every encoding must give a result or a FileError.
  const TriMesh mesh = awkward_mesh();
  Rng rng(99);
  for (Encoding encoding : {Encoding::Ascii, Encoding::BinaryLittleEndian, Encoding::BinaryBigEndian}) {
    const std::string good = ply_bytes(mesh, encoding, {"c"});
    for (int trial = 0; trial < 300; ++trial) {
      std::string bad = good;
      const int edits = 1 + static_cast<int>(rng.below(4));
      for (int k = 0; k < edits; ++k) bad[rng.below(bad.size())] = static_cast<char>(rng.below(256));
      if (trial % 3 == 0) bad.resize(rng.below(bad.size()));
      try {
        const GeometryData data = read_geometry_from_memory(bad, "fuzz.ply", {FileFormat::Ply, 1.0});
        EXPECT_LE(data.mesh.V.rows(), static_cast<Eigen::Index>(bad.size()));
      } catch (const FileError& e) {
        EXPECT_EQ(e.path(), "fuzz.ply");
      }
    }
  }
}

}  // namespace
}  // namespace osteon
