#include "osteon/core/topology.h"

#include "osteon/core/error.h"
#include "osteon/core/io.h"
#include "test_paths.h"

#include <gtest/gtest.h>

#include <cmath>

namespace osteon {
namespace {

TriMesh make(std::initializer_list<std::array<double, 3>> vertices,
             std::initializer_list<std::array<int, 3>> faces) {
  TriMesh mesh;
  mesh.V.resize(static_cast<Eigen::Index>(vertices.size()), 3);
  Eigen::Index i = 0;
  for (const auto& v : vertices) mesh.V.row(i++) << v[0], v[1], v[2];
  mesh.F.resize(static_cast<Eigen::Index>(faces.size()), 3);
  i = 0;
  for (const auto& f : faces) mesh.F.row(i++) << f[0], f[1], f[2];
  return mesh;
}

TriMesh tetrahedron() {
  return make({{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {0, 0, 1}}, {{0, 2, 1}, {0, 1, 3}, {0, 3, 2}, {1, 2, 3}});
}

// A torus as an nu×nv quad grid with wrap-around (genus 1, Euler characteristic 0).
TriMesh grid_torus(int nu, int nv) {
  TriMesh mesh;
  mesh.V.resize(nu * nv, 3);
  mesh.F.resize(2 * nu * nv, 3);
  for (int i = 0; i < nu; ++i) {
    for (int j = 0; j < nv; ++j) {
      const double u = 2 * M_PI * i / nu, v = 2 * M_PI * j / nv;
      mesh.V.row(i * nv + j) << (3 + std::cos(v)) * std::cos(u), (3 + std::cos(v)) * std::sin(u), std::sin(v);
      const int a = i * nv + j, b = ((i + 1) % nu) * nv + j, c = ((i + 1) % nu) * nv + (j + 1) % nv,
                d = i * nv + (j + 1) % nv;
      mesh.F.row(2 * (i * nv + j)) << a, b, c;
      mesh.F.row(2 * (i * nv + j) + 1) << a, c, d;
    }
  }
  return mesh;
}

TEST(MeshTopology, TetrahedronIsAClosedOrientedSphere) {
  const MeshTopology t = mesh_topology(tetrahedron());
  EXPECT_EQ(t.n_vertices, 4);
  EXPECT_EQ(t.n_edges, 6);
  EXPECT_EQ(t.n_faces, 4);
  EXPECT_EQ(t.euler_characteristic, 2);
  EXPECT_TRUE(t.is_closed);
  EXPECT_TRUE(t.is_manifold);
  EXPECT_TRUE(t.is_oriented);
  ASSERT_TRUE(t.has_genus);
  EXPECT_EQ(t.genus, 0);
  EXPECT_EQ(t.n_components, 1);
  EXPECT_EQ(t.n_boundary_edges, 0);
  EXPECT_EQ(t.n_boundary_loops, 0);
}

TEST(MeshTopology, TorusHasGenusOne) {
  const MeshTopology t = mesh_topology(grid_torus(12, 8));
  EXPECT_EQ(t.euler_characteristic, 0);
  EXPECT_TRUE(t.is_closed);
  EXPECT_TRUE(t.is_oriented);
  ASSERT_TRUE(t.has_genus);
  EXPECT_EQ(t.genus, 1);
}

TEST(MeshTopology, TwoComponentsSumTheirGenera) {
  TriMesh a = grid_torus(10, 6), b = tetrahedron();
  TriMesh both;
  both.V.resize(a.V.rows() + b.V.rows(), 3);
  both.V << a.V, b.V;
  both.F.resize(a.F.rows() + b.F.rows(), 3);
  both.F << a.F, (b.F.array() + static_cast<int>(a.V.rows())).matrix();
  const MeshTopology t = mesh_topology(both);
  EXPECT_EQ(t.n_components, 2);
  EXPECT_EQ(t.euler_characteristic, 2);
  ASSERT_TRUE(t.has_genus);
  EXPECT_EQ(t.genus, 1);
}

TEST(MeshTopology, OpenSquareHasOneBoundaryLoopOfFourEdges) {
  const TriMesh square = make({{0, 0, 0}, {1, 0, 0}, {1, 1, 0}, {0, 1, 0}}, {{0, 1, 2}, {0, 2, 3}});
  const MeshTopology t = mesh_topology(square);
  EXPECT_EQ(t.n_edges, 5);
  EXPECT_EQ(t.n_boundary_edges, 4);
  EXPECT_EQ(t.n_boundary_loops, 1);
  ASSERT_EQ(t.boundary_loops.size(), 1u);
  EXPECT_EQ(t.boundary_loops[0], (std::vector<std::int32_t>{0, 1, 2, 3}));
  EXPECT_FALSE(t.is_closed);
  EXPECT_TRUE(t.is_manifold);
  EXPECT_FALSE(t.has_genus);
  EXPECT_EQ(t.euler_characteristic, 1);
}

TEST(MeshTopology, TetrahedronWithTwoHolesHasTwoLoops) {
  TriMesh mesh = grid_torus(12, 8);
  // Remove two faces far apart: each leaves a triangular hole.
  TriMesh holed = mesh;
  holed.F.resize(mesh.F.rows() - 2, 3);
  Eigen::Index out = 0;
  for (Eigen::Index f = 0; f < mesh.F.rows(); ++f) {
    if (f == 0 || f == 100) continue;
    holed.F.row(out++) = mesh.F.row(f);
  }
  const MeshTopology t = mesh_topology(holed);
  EXPECT_EQ(t.n_boundary_edges, 6);
  EXPECT_EQ(t.n_boundary_loops, 2);
  EXPECT_FALSE(t.is_closed);
}

TEST(MeshTopology, FlippedFaceMakesThreeInconsistentEdges) {
  TriMesh mesh = tetrahedron();
  mesh.F.row(3) << 1, 3, 2;  // reversed winding
  const MeshTopology t = mesh_topology(mesh);
  EXPECT_EQ(t.n_inconsistent_edges, 3);
  EXPECT_FALSE(t.is_oriented);
  EXPECT_TRUE(t.is_closed);
  EXPECT_FALSE(t.has_genus);
}

TEST(MeshTopology, ThreeFacesOnOneEdgeIsNonManifold) {
  const TriMesh fin = make({{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {0, -1, 0}, {0, 0, 1}},
                           {{0, 1, 2}, {1, 0, 3}, {0, 1, 4}});
  const MeshTopology t = mesh_topology(fin);
  EXPECT_EQ(t.n_non_manifold_edges, 1);
  EXPECT_FALSE(t.is_manifold);
  EXPECT_FALSE(t.is_closed);
}

TEST(MeshTopology, TwoTetrahedraTouchingAtAVertexMakeAPinch) {
  TriMesh a = tetrahedron();
  TriMesh both;
  both.V.resize(7, 3);
  both.V.topRows(4) = a.V;
  both.V.bottomRows(3) << -1, 0, 0, 0, -1, 0, 0, 0, -1;  // second tetrahedron shares vertex 0
  both.F.resize(8, 3);
  both.F.topRows(4) = a.F;
  both.F.bottomRows(4) << 0, 4, 5, 0, 6, 4, 0, 5, 6, 4, 6, 5;
  const MeshTopology t = mesh_topology(both);
  EXPECT_EQ(t.n_non_manifold_vertices, 1);
  EXPECT_EQ(t.n_non_manifold_edges, 0);
  EXPECT_TRUE(t.is_closed);
  EXPECT_FALSE(t.is_manifold);
  EXPECT_EQ(t.n_components, 1);
}

TEST(MeshTopology, DegenerateDuplicateZeroAreaAndIsolated) {
  TriMesh mesh = make({{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {2, 0, 0}, {9, 9, 9}},
                      {{0, 1, 2}, {0, 0, 2}, {2, 1, 0}, {0, 1, 3}});
  const MeshTopology t = mesh_topology(mesh);
  EXPECT_EQ(t.n_degenerate_faces, 1);   // {0,0,2}
  EXPECT_EQ(t.n_duplicate_faces, 1);    // {2,1,0} repeats {0,1,2}
  EXPECT_EQ(t.n_zero_area_faces, 1);    // {0,1,3}: collinear
  EXPECT_EQ(t.n_isolated_vertices, 1);  // vertex 4
  EXPECT_EQ(t.n_referenced_vertices, 4);
}

TEST(MeshTopology, InvariantUnderFacePermutation) {
  TriMesh mesh = grid_torus(9, 7);
  const MeshTopology before = mesh_topology(mesh);
  mesh.F.colwise().reverseInPlace();
  const MeshTopology after = mesh_topology(mesh);
  EXPECT_EQ(before.n_edges, after.n_edges);
  EXPECT_EQ(before.genus, after.genus);
  EXPECT_EQ(before.is_oriented, after.is_oriented);
}

TEST(MeshTopology, OutOfRangeIndexThrows) {
  TriMesh mesh = tetrahedron();
  mesh.F(0, 0) = 17;
  EXPECT_THROW(mesh_topology(mesh), InvalidInput);
}

TEST(MeshTopology, EmptyMeshIsNotClosed) {
  const MeshTopology t = mesh_topology(TriMesh{});
  EXPECT_EQ(t.n_faces, 0);
  EXPECT_FALSE(t.is_closed);
  EXPECT_EQ(t.n_components, 0);
}

// The shared bones' SOURCES.md lists counts from an independent script; ours must agree.
struct BoneExpectation {
  const char* file;
  std::int64_t vertices, faces, components, non_manifold_edges, duplicate_faces, euler;
  bool closed;
};

void PrintTo(const BoneExpectation& e, std::ostream* os) { *os << e.file; }

class RealBoneTopology : public ::testing::TestWithParam<BoneExpectation> {};

TEST_P(RealBoneTopology, AgreesWithSources) {
  const BoneExpectation& e = GetParam();
  OSTEON_REQUIRE_SHARED_DATA(path, std::string("bones/") + e.file);
  const MeshTopology t = mesh_topology(read_mesh(path));
  EXPECT_EQ(t.n_vertices, e.vertices);
  EXPECT_EQ(t.n_faces, e.faces);
  EXPECT_EQ(t.n_components, e.components);
  EXPECT_EQ(t.n_non_manifold_edges, e.non_manifold_edges);
  EXPECT_EQ(t.n_boundary_edges, 0);
  EXPECT_EQ(t.n_duplicate_faces, e.duplicate_faces);
  EXPECT_EQ(t.euler_characteristic, e.euler);
  EXPECT_EQ(t.is_closed, e.closed);
}

INSTANTIATE_TEST_SUITE_P(
    SharedBones, RealBoneTopology,
    ::testing::Values(BoneExpectation{"tibia_L_VHF.ply", 29730, 59456, 1, 0, 0, 2, true},
                      BoneExpectation{"femur_L_athens.ply", 7502, 15000, 1, 2, 2, 4, false},
                      BoneExpectation{"phalanges_foot_L_VHF.ply", 17470, 34940, 5, 0, 4, 0, true},
                      BoneExpectation{"femur_R_opensim.ply", 456, 908, 1, 0, 0, 2, true}),
    [](const auto& param_info) {
      std::string name = param_info.param.file;
      return name.substr(0, name.find('.'));
    });

}  // namespace
}  // namespace osteon
