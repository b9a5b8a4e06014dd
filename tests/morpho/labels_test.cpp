// Labels that outlive a mesh (issue 5): the canonical file, its bad-input rules, Slicer curve
// markups, and the transfer onto meshes checked against closed forms (a spherical cap's area
// 2 pi R h) and the issue's acceptance (round trip full resolution -> coarse -> full on the
// VHF tibia with the demo labels; rigid placement; complement by the seed).
#include <gtest/gtest.h>

#include <cmath>
#include <string>

#include "osteon/core/error.h"
#include "osteon/core/io.h"
#include "osteon/metrics/mesh_deviation.h"
#include "osteon/morpho/labels.h"
#include "osteon/morpho/pose.h"
#include "osteon/sim/analytic_shapes.h"
#include "test_paths.h"

namespace osteon::morpho {
namespace {

using test::fixture_path;

Points3 rows(std::initializer_list<Eigen::Vector3d> points) {
  Points3 P(static_cast<Eigen::Index>(points.size()), 3);
  Eigen::Index i = 0;
  for (const auto& p : points) P.row(i++) = p.transpose();
  return P;
}

SampleLabels awkward_labels() {
  SampleLabels s;
  s.sample_id = "S-1 \"quoted\" [x]";
  s.reference_surface = "tibia.ply, 59456 triangles";
  s.reference_file = "tibia.ply";
  s.reference_sha256 = "22f6df7b";
  s.reference_triangles = 59456;
  s.world_from_bone = Eigen::Translation3d(0.1, -1e-300, 12345.678901234567) *
                      Eigen::AngleAxisd(1.0 / 3.0, Eigen::Vector3d(1, 2, 3).normalized());
  Label lm;
  lm.name = "apex";
  lm.parent = "head";
  lm.notes = "unicode \xc3\xa9 and \"quotes\", [brackets] {braces}\nnew line";
  lm.point_bone_mm = {0.1, -0.0, 1.0 / 3.0};
  Label head;
  head.name = "head";
  head.kind = LabelKind::Region;
  head.loops_bone_mm.push_back(rows({{1, 0, 0}, {0, 1, 0}, {-1, 0, 1e-17}}));
  head.loops_bone_mm.push_back(rows({{5, 0, 0}, {0, 5, 0}, {-5, 0, 0}, {0, -5, 2.5e-8}}));
  head.seed_bone_mm = Eigen::Vector3d(0.3, 0.7, std::nextafter(1.0, 2.0));
  Label dmg;
  dmg.name = "damaged";
  dmg.kind = LabelKind::Region;
  dmg.damaged = true;
  dmg.parent = "head";
  dmg.loops_bone_mm.push_back(rows({{1, 1, 1}, {2, 1, 1}, {2, 2, 1}}));
  Label line;
  line.name = "crest";
  line.kind = LabelKind::Line;
  line.polyline_bone_mm = rows({{1e300, -1e-300, 0}, {4.9e-324, 2, 3}});
  s.labels = {lm, head, dmg, line};
  return s;
}

void expect_same(const SampleLabels& a, const SampleLabels& b) {
  EXPECT_EQ(a.sample_id, b.sample_id);
  EXPECT_EQ(a.reference_surface, b.reference_surface);
  EXPECT_EQ(a.reference_file, b.reference_file);
  EXPECT_EQ(a.reference_sha256, b.reference_sha256);
  EXPECT_EQ(a.reference_triangles, b.reference_triangles);
  EXPECT_TRUE(a.world_from_bone.matrix() == b.world_from_bone.matrix());
  ASSERT_EQ(a.labels.size(), b.labels.size());
  for (std::size_t i = 0; i < a.labels.size(); ++i) {
    const Label &x = a.labels[i], &y = b.labels[i];
    EXPECT_EQ(x.name, y.name);
    EXPECT_EQ(x.kind, y.kind);
    EXPECT_EQ(x.parent, y.parent);
    EXPECT_EQ(x.notes, y.notes);
    EXPECT_EQ(x.damaged, y.damaged);
    EXPECT_TRUE(x.point_bone_mm == y.point_bone_mm);
    EXPECT_EQ(std::signbit(x.point_bone_mm.y()), std::signbit(y.point_bone_mm.y()));
    ASSERT_EQ(x.loops_bone_mm.size(), y.loops_bone_mm.size());
    for (std::size_t k = 0; k < x.loops_bone_mm.size(); ++k) EXPECT_TRUE(x.loops_bone_mm[k] == y.loops_bone_mm[k]);
    EXPECT_EQ(x.seed_bone_mm.has_value(), y.seed_bone_mm.has_value());
    if (x.seed_bone_mm && y.seed_bone_mm) {
      EXPECT_TRUE(*x.seed_bone_mm == *y.seed_bone_mm);
    }
    EXPECT_TRUE(x.polyline_bone_mm == y.polyline_bone_mm);
  }
}

TEST(LabelsFile, RoundTripIsExact) {
  const SampleLabels s = awkward_labels();
  const std::string text = format_labels(s);
  const SampleLabels back = parse_labels(text, "mem.json");
  expect_same(s, back);
  EXPECT_EQ(format_labels(back), text);
  test::TempDir dir;
  write_labels(dir.file("l.json"), s);
  expect_same(s, read_labels(dir.file("l.json")));
}

// A minimal valid file with `label` spliced in as the only label.
std::string with_label(const std::string& label) {
  return R"({"schema": "osteon.labels/1", "world_from_bone": [[1,0,0,0],[0,1,0,0],[0,0,1,0],[0,0,0,1]], "labels": [)" +
         label + "]}";
}
const char* const kRegion = R"({"name": "r", "kind": "region", "loops_mm": [[[0,0,0],[1,0,0],[0,1,0]]]})";

struct BadCase {
  const char* what;
  std::string text;
  const char* location;  // the JSON pointer (or "byte") FileError must name
  const char* problem;   // a part of the message
};

TEST(LabelsFile, EveryBadInputNamesFileAndPointer) {
  const BadCase cases[] = {
      {"not JSON", "{\"schema\": ", "byte", "not valid JSON"},
      {"NaN token", with_label(R"({"name": "a", "kind": "landmark", "point_mm": [NaN, 0, 0]})"), "byte", "not valid JSON"},
      {"wrong schema", R"({"schema": "osteon.labels/2", "world_from_bone": [], "labels": []})", "/schema", "osteon.labels/1"},
      {"unknown top key", R"({"schema": "osteon.labels/1", "frame": 1, "labels": []})", "/frame", "unknown key"},
      {"no pose", R"({"schema": "osteon.labels/1", "labels": []})", "/world_from_bone", "missing"},
      {"non-rigid pose",
       R"({"schema": "osteon.labels/1", "world_from_bone": [[2,0,0,0],[0,1,0,0],[0,0,1,0],[0,0,0,1]], "labels": []})",
       "/world_from_bone", "rigid"},
      {"unknown label key", with_label(R"({"name": "a", "kind": "landmark", "point_mm": [0,0,0], "colour": 1})"),
       "/labels/0/colour", "unknown key"},
      {"landmark with loops", with_label(R"({"name": "a", "kind": "landmark", "point_mm": [0,0,0], "loops_mm": []})"),
       "/labels/0/loops_mm", "unknown key"},
      {"unknown kind", with_label(R"({"name": "a", "kind": "curve"})"), "/labels/0/kind", "unknown kind"},
      {"name not a string", with_label(R"({"name": 5, "kind": "landmark", "point_mm": [0,0,0]})"), "/labels/0/name",
       "must be a string"},
      {"empty name", with_label(R"({"name": "", "kind": "landmark", "point_mm": [0,0,0]})"), "/labels/0/name",
       "must not be empty"},
      {"point of 2", with_label(R"({"name": "a", "kind": "landmark", "point_mm": [0,0]})"), "/labels/0/point_mm",
       "[x, y, z]"},
      {"coordinate string", with_label(R"({"name": "a", "kind": "landmark", "point_mm": [0,"1",0]})"),
       "/labels/0/point_mm/1", "must be a number"},
      {"overflow to infinity", with_label(R"({"name": "a", "kind": "landmark", "point_mm": [0,0,1e999]})"),
       "", "not a finite double"},
      {"damaged not bool",
       with_label(R"({"name": "r", "kind": "region", "damaged": "yes", "loops_mm": [[[0,0,0],[1,0,0],[0,1,0]]]})"),
       "/labels/0/damaged", "true or false"},
      {"damaged region not damaged",
       with_label(R"({"name": "damaged", "kind": "region", "damaged": false, "loops_mm": [[[0,0,0],[1,0,0],[0,1,0]]]})"),
       "/labels/0/damaged", "always damaged"},
      {"loop of 2", with_label(R"({"name": "r", "kind": "region", "loops_mm": [[[0,0,0],[1,0,0]]]})"),
       "/labels/0/loops_mm/0", "at least 3 points"},
      {"closing repeat",
       with_label(R"({"name": "r", "kind": "region", "loops_mm": [[[0,0,0],[1,0,0],[0,1,0],[0,0,0]]]})"),
       "/labels/0/loops_mm/0", "repeat its first point"},
      {"no loops", with_label(R"({"name": "r", "kind": "region", "loops_mm": []})"), "/labels/0/loops_mm", "non-empty"},
      {"line of 1", with_label(R"({"name": "l", "kind": "line", "polyline_mm": [[0,0,0]]})"), "/labels/0/polyline_mm",
       "at least 2 points"},
      {"repeated name", with_label(std::string(kRegion) + ", " + kRegion), "/labels/1/name", "repeated"},
      {"unknown parent", with_label(R"({"name": "a", "kind": "landmark", "parent": "b", "point_mm": [0,0,0]})"),
       "/labels/0/parent", "not a label"},
      {"cyclic parents",
       with_label(R"({"name": "a", "kind": "landmark", "parent": "b", "point_mm": [0,0,0]},
                     {"name": "b", "kind": "landmark", "parent": "c", "point_mm": [0,0,0]},
                     {"name": "c", "kind": "landmark", "parent": "a", "point_mm": [0,0,0]})"),
       "/labels/0/parent", "cycle"},
      {"own parent", with_label(R"({"name": "a", "kind": "landmark", "parent": "a", "point_mm": [0,0,0]})"),
       "/labels/0/parent", "own parent"},
  };
  for (const BadCase& c : cases) {
    SCOPED_TRACE(c.what);
    try {
      parse_labels(c.text, "bad.json");
      ADD_FAILURE() << "accepted";
    } catch (const FileError& e) {
      EXPECT_EQ(e.path(), "bad.json");
      EXPECT_NE(e.location().find(c.location), std::string::npos) << e.what();
      EXPECT_NE(e.problem().find(c.problem), std::string::npos) << e.what();
    }
  }
  EXPECT_THROW(read_labels(fixture_path("no_such_labels.json")), FileError);
}

TEST(LabelsFile, WriteRefusesInvalidLabels) {
  SampleLabels s = awkward_labels();
  s.labels[0].parent = "nobody";
  test::TempDir dir;
  EXPECT_THROW(write_labels(dir.file("l.json"), s), InvalidInput);
  EXPECT_FALSE(std::filesystem::exists(dir.file("l.json")));
}

TEST(SlicerCurves, ReadsClosedAndOpenCurvesInLpsAndRas) {
  const std::string text = R"({"@schema": "https://raw.githubusercontent.com/slicer/slicer/master/Modules/Loadable/Markups/Resources/Schema/markups-schema-v1.0.3.json#",
    "markups": [
      {"type": "Fiducial", "coordinateSystem": "LPS", "controlPoints": [{"label": "p", "position": [1, 2, 3]}]},
      {"type": "ClosedCurve", "name": "loop", "coordinateSystem": "RAS",
       "controlPoints": [{"position": [1, 2, 3]}, {"position": [-4, 5, 6]}, {"position": [7, -8, 9], "positionStatus": "defined"}]},
      {"type": "Curve", "name": "crest", "coordinateUnits": "um", "controlPoints": [{"position": [1000, 2000, 3000]}, {"position": [0, 0, 0]}]}]})";
  const std::vector<SlicerCurve> curves = parse_slicer_curves(text, "c.mrk.json");
  ASSERT_EQ(curves.size(), 2u);
  EXPECT_EQ(curves[0].name, "loop");
  EXPECT_TRUE(curves[0].closed);
  // RAS -> osteon's frame (LPS): x and y negated, exactly.
  EXPECT_TRUE(curves[0].points_mm == rows({{-1, -2, 3}, {4, -5, 6}, {-7, 8, 9}}));
  EXPECT_FALSE(curves[1].closed);
  EXPECT_TRUE(curves[1].points_mm == rows({{1, 2, 3}, {0, 0, 0}}));  // LPS by default; um -> mm

  const auto fails = [](const std::string& t, const std::string& where) {
    try {
      parse_slicer_curves(t, "c.mrk.json");
      ADD_FAILURE() << "accepted " << t;
    } catch (const FileError& e) {
      EXPECT_EQ(e.path(), "c.mrk.json");
      EXPECT_NE(e.location().find(where), std::string::npos) << e.what();
    }
  };
  fails(R"({"markups": [{"type": "Fiducial", "controlPoints": []}]})", "");
  fails(R"({"markups": [{"type": "ClosedCurve", "controlPoints": [{"position": [0,0,0]}, {"position": [1,0,0]}]}]})",
        "/markups/0/controlPoints");
  fails(R"({"markups": [{"type": "Curve", "controlPoints": [{"position": [0,0,0]}, {"position": ""}]}]})",
        "/markups/0/controlPoints/1/position");
  fails(R"({"markups": [{"type": "Curve", "controlPoints": [{"position": [0,0,0]}, {"position": [1,1,1], "positionStatus": "missing"}]}]})",
        "/markups/0/controlPoints/1/positionStatus");
  fails(R"({"markups": [{"type": "Curve", "coordinateSystem": "XYZ", "controlPoints": []}]})",
        "/markups/0/coordinateSystem");
}

// A circle of latitude at height z0 on the sphere of radius R (n points) as a region's loop.
SampleLabels cap_labels(double R, double z0, int n, std::optional<Eigen::Vector3d> seed) {
  SampleLabels s;
  Label cap;
  cap.name = "cap";
  cap.kind = LabelKind::Region;
  const double rho = std::sqrt(R * R - z0 * z0);
  Points3 loop(n, 3);
  for (int i = 0; i < n; ++i) {
    // Off the icosphere's symmetry lines, so the curve crosses faces generically.
    const double t = 2 * M_PI * (i + 0.37) / n;
    loop.row(i) << rho * std::cos(t), rho * std::sin(t), z0;
  }
  cap.loops_bone_mm.push_back(loop);
  cap.seed_bone_mm = seed;
  Label pole;
  pole.name = "pole";
  pole.point_bone_mm = {0, 0, R};
  Label meridian;
  meridian.name = "meridian";
  meridian.kind = LabelKind::Line;
  Points3 m(9, 3);
  for (int i = 0; i < 9; ++i) {
    const double phi = M_PI * (0.1 + 0.8 * i / 8.0);
    m.row(i) << R * std::sin(phi) * std::cos(0.3), R * std::sin(phi) * std::sin(0.3), R * std::cos(phi);
  }
  meridian.polyline_bone_mm = m;
  s.labels = {pole, cap, meridian};
  return s;
}

TEST(LabelTransfer, SphericalCapAreaIsTwoPiRhAtEveryResolution) {
  const double R = 10, h = 3.7, z0 = R - h;
  const double exact = 2 * M_PI * R * h;
  // 400 loop points: the 400-gon's own area shortfall against the circle (1e-5) stays below
  // the tolerance; with 48 points it is 0.15 % (the label, not the transfer).
  for (int level : {5, 3, 2}) {
    SCOPED_TRACE("icosphere level " + std::to_string(level));
    const TriMesh mesh = sim::make_icosphere(R, level);
    const MeshLabels m = transfer_labels(cap_labels(R, z0, 400, std::nullopt), mesh);
    ASSERT_EQ(m.regions.size(), 1u);
    const MeshRegion& cap = m.regions[0];
    // The inscribed polyhedron has less area than the sphere (O(h^2)); its cap must have the
    // same share of it as the sphere's cap has of the sphere.
    const double deficit = m.surface_area_mm2 / (4 * M_PI * R * R);
    // Measured: 2e-5 (level 5, 20 480 faces), 5e-5 (level 3, 1 280), 1.7e-4 (level 2, 320);
    // the faces with half their area inside would be off by 0.07 %, 1.8 % and 1.6 %.
    EXPECT_NEAR(cap.area_mm2 / deficit, exact, 3e-4 * exact) << "area " << cap.area_mm2;
    EXPECT_NEAR(cap.area_mm2, exact, (1 - deficit) * exact + 3e-4 * exact);
    EXPECT_FALSE(cap.seeded);  // no seed: the smaller side, the cap (h < R)
    // Whole faces inside: their area is the cut area up to the boundary band.
    double whole = 0;
    for (auto f : cap.faces) {
      const Eigen::Vector3d a = mesh.V.row(mesh.F(f, 0)), b = mesh.V.row(mesh.F(f, 1)), c = mesh.V.row(mesh.F(f, 2));
      whole += 0.5 * (b - a).cross(c - a).norm();
      EXPECT_GT((a + b + c).z() / 3, z0 - 0.5 * R / (1 << level));
    }
    EXPECT_NEAR(whole, cap.area_mm2, 0.05 * exact);
    ASSERT_EQ(m.lines.size(), 1u);
    EXPECT_TRUE(m.lines[0].connected);
    EXPECT_NEAR(m.lines[0].length_mm, R * 0.8 * M_PI, 0.01 * R * M_PI);
    EXPECT_LT(m.landmarks[0].moved_mm, 0.02 * R);
    EXPECT_TRUE(m.diagnostics.empty()) << m.diagnostics.front().message;
  }
}

TEST(LabelTransfer, SeedOnTheOtherSideSelectsTheComplement) {
  const double R = 10, z0 = 4;
  const TriMesh mesh = sim::make_icosphere(R, 4);
  const MeshLabels cap = transfer_labels(cap_labels(R, z0, 40, Eigen::Vector3d(0, 0, R)), mesh);
  const MeshLabels rest = transfer_labels(cap_labels(R, z0, 40, Eigen::Vector3d(0, 0, -R)), mesh);
  const MeshRegion &a = cap.regions[0], &b = rest.regions[0];
  EXPECT_TRUE(a.seeded);
  EXPECT_LT(a.area_mm2, b.area_mm2);
  EXPECT_NEAR(a.area_mm2 + b.area_mm2, cap.surface_area_mm2, 1e-9 * cap.surface_area_mm2);
  // Faces partition the mesh except at exactly half-cut faces.
  std::vector<int> count(static_cast<std::size_t>(mesh.n_faces()), 0);
  for (auto f : a.faces) ++count[static_cast<std::size_t>(f)];
  for (auto f : b.faces) ++count[static_cast<std::size_t>(f)];
  for (int c : count) EXPECT_EQ(c, 1);
  EXPECT_NEAR(a.area_mm2 / cap.surface_area_mm2, (R - z0) / (2 * R), 2e-3);
}

TEST(LabelTransfer, TwoLoopsMakeAnAnnulusWithASeedAndTwoPatchesWithout) {
  const double R = 10;
  const TriMesh mesh = sim::make_icosphere(R, 4);
  SampleLabels s = cap_labels(R, 4, 40, Eigen::Vector3d(R, 0, 0));  // seed on the equator
  Label& band = s.labels[1];
  Points3 south = band.loops_bone_mm[0];
  south.col(2) *= -1;  // the circle at z = -4 (walked the other way round: orientation is free)
  band.loops_bone_mm.push_back(south);
  const MeshLabels annulus = transfer_labels(s, mesh);
  // The sphere's zone between z = -4 and 4 is 2 pi R 8, 40 % of the sphere.
  EXPECT_NEAR(annulus.regions[0].area_mm2 / annulus.surface_area_mm2, 0.4, 2e-3);
  band.seed_bone_mm.reset();
  const MeshLabels caps = transfer_labels(s, mesh);  // each loop's smaller side: the two caps
  EXPECT_NEAR(caps.regions[0].area_mm2 / caps.surface_area_mm2, 0.6, 2e-3);
  EXPECT_NEAR(caps.regions[0].area_mm2 + annulus.regions[0].area_mm2, caps.surface_area_mm2, 1e-9 * caps.surface_area_mm2);
}

TEST(LabelTransfer, RegionPointsFollowTheFaces) {
  const double R = 10;
  const TriMesh mesh = sim::make_icosphere(R, 3);
  const MeshLabels m = transfer_labels(cap_labels(R, 5, 40, std::nullopt), mesh);
  Points3 P(3, 3);
  P << 0, 0, 11, 0, 0, -11, 0.5, 0.5, 9.8;
  const auto in = region_points(m, mesh, P);
  ASSERT_EQ(in.size(), 1u);
  EXPECT_EQ(in[0], (std::vector<std::int64_t>{0, 2}));
}

// The demo labels onto the VHF tibia and a coarse remesh of it (the recon remesher at 4 mm,
// stored in fixtures/samples/tibia_demo/tibia_lod_4mm.ply by regenerate_labels.sh).
struct Tibia : ::testing::Test {
  static void SetUpTestSuite() {
    fine = new TriMesh(read_mesh(fixture_path("bones/tibia_L_VHF.ply")));
    coarse = new TriMesh(read_mesh(fixture_path("samples/tibia_demo/tibia_lod_4mm.ply")));
    labels = new SampleLabels(read_labels(fixture_path("samples/tibia_demo/labels.json")));
  }
  static void TearDownTestSuite() {
    delete fine;
    delete coarse;
    delete labels;
  }
  static TriMesh* fine;
  static TriMesh* coarse;
  static SampleLabels* labels;
};
TriMesh* Tibia::fine = nullptr;
TriMesh* Tibia::coarse = nullptr;
SampleLabels* Tibia::labels = nullptr;

TEST_F(Tibia, DemoLabelsSitOnTheTruthMesh) {
  const MeshLabels m = transfer_labels(*labels, *fine);
  EXPECT_TRUE(m.diagnostics.empty()) << m.diagnostics.front().message;
  for (const MeshLandmark& l : m.landmarks) EXPECT_LT(l.moved_mm, 1e-6) << l.name;
  for (const char* name : {"tibial_tuberosity", "medial_malleolus", "proximal_articular_surface", "damaged"}) {
    const MeshRegion* r = m.find_region(name);
    ASSERT_NE(r, nullptr) << name;
    EXPECT_GT(r->area_mm2, 50) << name;
    EXPECT_LT(r->area_mm2, 0.2 * m.surface_area_mm2) << name;
    EXPECT_EQ(r->damaged, std::string(name) == "damaged");
  }
  const MeshLine* crest = m.find_line("anterior_border");
  ASSERT_NE(crest, nullptr);
  EXPECT_TRUE(crest->connected);
  EXPECT_GT(crest->length_mm, 100);
}

TEST_F(Tibia, RoundTripThroughTheCoarsestLevel) {
  const MeshLabels on_fine = transfer_labels(*labels, *fine);
  const MeshLabels on_coarse = transfer_labels(*labels, *coarse);
  const SampleLabels anchored = anchor_labels(on_coarse, *coarse, *labels);
  const MeshLabels back = transfer_labels(anchored, *fine);

  // The sampled Hausdorff distance (a lower estimate of the true one: the stricter bound).
  metrics::MeshDeviationOptions dev;
  dev.sampling.sample_spacing_mm = 1.0;
  const double hausdorff = metrics::mesh_deviation(*fine, *coarse, dev).hausdorff_mm;
  EXPECT_GT(hausdorff, 0.1);  // 0.27 mm: the remesher's deviation (docs/morpho.md, "Labels")
  for (const MeshLandmark& l : on_fine.landmarks) {
    const MeshLandmark* b = back.find_landmark(l.name);
    ASSERT_NE(b, nullptr);
    EXPECT_LE((b->position_mm - l.position_mm).norm(), hausdorff) << l.name;
  }
  for (const MeshRegion& r : on_fine.regions) {
    const MeshRegion* b = back.find_region(r.name);
    const MeshRegion* c = on_coarse.find_region(r.name);
    ASSERT_NE(b, nullptr);
    EXPECT_LT(std::abs(b->area_mm2 - r.area_mm2), 0.02 * r.area_mm2) << r.name << ": " << r.area_mm2 << " -> "
                                                                       << c->area_mm2 << " -> " << b->area_mm2;
  }
  for (const MeshLine& l : back.lines) EXPECT_TRUE(l.connected) << l.name;
  for (const MeshLine& l : on_coarse.lines) EXPECT_TRUE(l.connected) << l.name;
}

TEST_F(Tibia, TargetPosePlacesARigidlyMovedMeshTheSame) {
  const Eigen::Isometry3d T = Eigen::Translation3d(-300, 120, 55) *
                              Eigen::AngleAxisd(2.1, Eigen::Vector3d(0.3, -0.8, 0.5).normalized());
  TriMesh moved = *coarse;
  for (Eigen::Index i = 0; i < moved.V.rows(); ++i) moved.V.row(i) = (T * Eigen::Vector3d(moved.V.row(i))).transpose();
  LabelTransferOptions o;
  o.placement = Placement::TargetPose;
  const MeshLabels a = transfer_labels(*labels, *coarse, o);
  const MeshLabels b = transfer_labels(*labels, moved, o);
  const double size = 340;
  for (std::size_t i = 0; i < a.landmarks.size(); ++i) {
    EXPECT_LT((T * a.landmarks[i].position_mm - b.landmarks[i].position_mm).norm(), 1e-6 * size) << a.landmarks[i].name;
  }
  for (std::size_t i = 0; i < a.regions.size(); ++i) {
    EXPECT_NEAR(a.regions[i].area_mm2, b.regions[i].area_mm2, 1e-6 * a.regions[i].area_mm2) << a.regions[i].name;
    EXPECT_EQ(a.regions[i].faces, b.regions[i].faces) << a.regions[i].name;
  }
  for (std::size_t i = 0; i < a.lines.size(); ++i) {
    EXPECT_NEAR(a.lines[i].length_mm, b.lines[i].length_mm, 1e-6 * a.lines[i].length_mm);
  }
  // In the sample frame, the coarse mesh (same frame as the labels) agrees with its own pose.
  const MeshLabels c = transfer_labels(*labels, *coarse);
  for (std::size_t i = 0; i < a.regions.size(); ++i) {
    EXPECT_NEAR(a.regions[i].area_mm2, c.regions[i].area_mm2, 0.02 * c.regions[i].area_mm2) << a.regions[i].name;
  }
}

}  // namespace
}  // namespace osteon::morpho
