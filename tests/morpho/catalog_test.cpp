// The osteometric catalog: closed-form values on analytic shapes (a capsule; a synthetic femur
// made of a capsule shaft, a sphere head and a box of "condyles"), refusals when a direction
// cannot be decided, and the real bones inside the Goldman range.
#include "osteon/morpho/catalog.h"
#include "osteon/morpho/reference_population.h"

#include "../metrics/measure_support.h"
#include "test_paths.h"

#include "osteon/core/error.h"
#include "osteon/core/io.h"
#include "osteon/sim/analytic_shapes.h"

#include <gtest/gtest.h>

#include <cmath>
#include <map>
#include <string>

namespace osteon::morpho {
namespace {

constexpr double kPi = 3.14159265358979323846;

std::map<std::string, CatalogMeasurement> by_id(const std::vector<CatalogMeasurement>& list) {
  std::map<std::string, CatalogMeasurement> out;
  for (const CatalogMeasurement& m : list) out[m.id] = m;
  return out;
}

bool has_code(const Diagnostics& diagnostics, const std::string& code) {
  for (const Diagnostic& d : diagnostics)
    if (d.code == code) return true;
  return false;
}

// Capsule shaft r 12 (128 segments, cylinder 200, z in [-112, 112]) + sphere head r 22 at
// z = 110 (top at the head's highest vertex) + a 76 x 56 x 30 box of "condyles" at z = -110
// (x = ML, y = AP). Mirror-symmetric in x and y: the frame's axes are x, y, z.
TriMesh synthetic_femur() {
  TriMesh shaft = sim::make_capsule(12, 200, 128);
  TriMesh head = test::transformed(sim::make_icosphere(22, 4), Eigen::Matrix3d::Identity(), Eigen::Vector3d(0, 0, 110));
  TriMesh condyles = test::make_box(76, 56, 30, Eigen::Vector3d(0, 0, -110));
  return test::merged(test::merged(shaft, head), condyles);
}

TEST(Catalog, EntriesAreWellFormed) {
  std::map<std::string, int> seen;
  for (const CatalogEntry& e : catalog_entries()) {
    EXPECT_EQ(seen[e.id]++, 0) << e.id;
    EXPECT_EQ(e.id.rfind(std::string(to_string(e.bone)) + ".", 0), 0u) << e.id;
    EXPECT_FALSE(e.definition.empty() || e.citation.empty() || e.method.empty()) << e.id;
    EXPECT_EQ(e.unit, "mm");
  }
  for (Bone b : {Bone::Femur, Bone::Tibia, Bone::Humerus}) EXPECT_GE(catalog_entries(b).size(), 6u);
  const auto femur = catalog_entries(Bone::Femur);
  EXPECT_EQ(femur[0].id, "femur.maximum_length");
  EXPECT_EQ(goldman_column(femur[0], Side::Left), "LFML");
  EXPECT_EQ(goldman_column(femur[0], Side::Right), "RFML");
  EXPECT_EQ(goldman_column(femur[0], Side::Unknown), "");
  EXPECT_EQ(parse_side("l"), Side::Left);
  EXPECT_EQ(parse_bone("Tibia"), Bone::Tibia);
  EXPECT_FALSE(parse_bone("ulna"));
}

// Capsule r 10, cylinder 40 (128 segments), rotated and shifted: maximum length 60, midshaft
// circumference the inscribed 128-gon (within 0.01 of 2 pi r), max/min diameters 2r. Both ends
// are hemispheres: the proximal end and the ML axis are undecidable, and everything that needs
// them is refused with a reason, not computed with a guessed direction.
TEST(Catalog, CapsuleClosedFormAndRefusals) {
  const double r = 10, L = 40;
  const int N = 128;
  const TriMesh capsule =
      test::transformed(sim::make_capsule(r, L, N), test::generic_rotation(), Eigen::Vector3d(-300, 150, 900));
  CatalogOptions options;
  options.bone = Bone::Humerus;
  const CatalogResult res = measure_catalog_detailed(capsule, options);
  auto m = by_id(res.measurements);
  ASSERT_TRUE(m["humerus.maximum_length"].value_mm);
  EXPECT_NEAR(*m["humerus.maximum_length"].value_mm, L + 2 * r, 1e-9);
  ASSERT_TRUE(m["humerus.midshaft_circumference"].value_mm);
  EXPECT_NEAR(*m["humerus.midshaft_circumference"].value_mm, 2 * N * r * std::sin(kPi / N), 1e-9);
  EXPECT_NEAR(*m["humerus.midshaft_circumference"].value_mm, 2 * kPi * r, 0.01);
  EXPECT_NEAR(*m["humerus.midshaft_maximum_diameter"].value_mm, 2 * r, 0.01);
  EXPECT_NEAR(*m["humerus.midshaft_minimum_diameter"].value_mm, 2 * r, 0.01);
  EXPECT_FALSE(res.frame.proximal_decided);
  EXPECT_FALSE(res.frame.ml_axis);
  EXPECT_TRUE(has_code(res.diagnostics, "catalog.proximal_undecided"));
  EXPECT_TRUE(has_code(res.diagnostics, "catalog.ml_undecided"));
  for (const char* id : {"humerus.head_diameter", "humerus.epicondylar_breadth", "humerus.midshaft_ml_diameter",
                         "humerus.midshaft_ap_diameter"}) {
    EXPECT_FALSE(m[id].value_mm) << id;
    EXPECT_FALSE(m[id].reason.empty()) << id;
  }
  EXPECT_NE(m["humerus.head_diameter"].reason.find("proximal end"), std::string::npos) << m["humerus.head_diameter"].reason;
  // As a tibia: the two ends are equally wide.
  options.bone = Bone::Tibia;
  auto t = by_id(measure_catalog(capsule, options));
  EXPECT_FALSE(t["tibia.proximal_breadth"].value_mm);
  EXPECT_NE(t["tibia.proximal_breadth"].reason.find("as wide"), std::string::npos) << t["tibia.proximal_breadth"].reason;
  EXPECT_FALSE(t["tibia.midshaft_ml_diameter"].value_mm);

  // Landmarks decide what the shape cannot: then the ML/AP diameters are defined (2r).
  const Eigen::Matrix3d R = test::generic_rotation();
  const Eigen::Vector3d t0(-300, 150, 900);
  LandmarkList lm;
  lm.landmarks = {{"proximal", Eigen::Vector3d(R * Eigen::Vector3d(0, 0, 30) + t0), ""},
                  {"medial_condyle", Eigen::Vector3d(R * Eigen::Vector3d(-10, 0, 20) + t0), ""},
                  {"lateral_condyle", Eigen::Vector3d(R * Eigen::Vector3d(10, 0, 20) + t0), ""}};
  options.landmarks = lm;
  const CatalogResult with = measure_catalog_detailed(capsule, options);
  EXPECT_TRUE(with.frame.proximal_decided);
  ASSERT_TRUE(with.frame.ml_axis);
  EXPECT_NEAR(std::abs(with.frame.ml_axis->dot(R.col(0))), 1, 1e-9);
  EXPECT_GT(with.frame.long_axis.dot(R.col(2)), 0.999999);  // points at the 'proximal' landmark
  t = by_id(with.measurements);
  EXPECT_NEAR(*t["tibia.midshaft_ml_diameter"].value_mm, 2 * r, 1e-9);  // ring vertices at 0 and 90 deg
  EXPECT_NEAR(*t["tibia.midshaft_ap_diameter"].value_mm, 2 * r, 1e-9);
  EXPECT_TRUE(t["tibia.proximal_breadth"].value_mm) << t["tibia.proximal_breadth"].reason;
}

// The synthetic femur: head diameter exact (icosphere vertices lie on the sphere), bicondylar
// length from the flat "condyle" plate to the head's top vertex, epicondylar breadth 76, midshaft
// ML / AP 24 and circumference the 128-gon.
TEST(Catalog, SyntheticFemurClosedForm) {
  const TriMesh femur0 = synthetic_femur();
  double top = -INFINITY;
  for (Eigen::Index i = 0; i < femur0.V.rows(); ++i) top = std::max(top, femur0.V(i, 2));
  const double bottom = -125;
  const Eigen::Matrix3d R = test::generic_rotation();
  const TriMesh femur = test::transformed(femur0, R, Eigen::Vector3d(40, -700, 250));
  CatalogOptions options;
  options.bone = Bone::Femur;
  options.side = Side::Right;
  const CatalogResult res = measure_catalog_detailed(femur, options);
  ASSERT_TRUE(res.frame.proximal_decided) << res.frame.proximal_rule;
  EXPECT_GT(res.frame.long_axis.dot(R.col(2)), 1 - 1e-9);
  ASSERT_TRUE(res.frame.ml_axis) << res.frame.ml_rule;
  EXPECT_NEAR(std::abs(res.frame.ml_axis->dot(R.col(0))), 1, 1e-9);
  auto m = by_id(res.measurements);
  for (const auto& [id, x] : m) EXPECT_TRUE(x.value_mm) << id << ": " << x.reason;
  EXPECT_NEAR(*m["femur.head_diameter"].value_mm, 44, 1e-6);  // the brief asks for 0.01 mm
  EXPECT_NEAR(res.frame.head_coverage, 1, 1e-6);              // the whole sphere is a component here
  EXPECT_NEAR(*m["femur.bicondylar_length"].value_mm, top - bottom, 1e-9);
  EXPECT_NEAR(*m["femur.epicondylar_breadth"].value_mm, 76, 1e-9);
  EXPECT_NEAR(*m["femur.midshaft_ml_diameter"].value_mm, 24, 1e-9);
  EXPECT_NEAR(*m["femur.midshaft_ap_diameter"].value_mm, 24, 1e-9);
  EXPECT_NEAR(*m["femur.midshaft_circumference"].value_mm, 2 * 128 * 12 * std::sin(kPi / 128), 1e-9);
  EXPECT_GE(*m["femur.maximum_length"].value_mm, top - bottom - 1e-9);  // turning never shortens it
  EXPECT_EQ(m["femur.maximum_length"].goldman_column, "RFML");
  // The same femur upside down (a different third-moment sign does not matter).
  const TriMesh flipped = test::transformed(femur0, Eigen::Matrix3d(Eigen::AngleAxisd(kPi, Eigen::Vector3d::UnitX())),
                                            Eigen::Vector3d::Zero());
  auto f = by_id(measure_catalog(flipped, options));
  EXPECT_NEAR(*f["femur.bicondylar_length"].value_mm, top - bottom, 1e-9);
  EXPECT_NEAR(*f["femur.head_diameter"].value_mm, 44, 1e-6);
}

TEST(Catalog, BadOptions) {
  CatalogOptions options;
  options.max_tilt_deg = 50;
  EXPECT_THROW(measure_catalog(sim::make_capsule(10, 40, 16), options), InvalidInput);
  TriMesh bad = sim::make_capsule(10, 40, 16);
  bad.V(0, 0) = NAN;
  EXPECT_THROW(measure_catalog(bad, CatalogOptions{}), InvalidInput);
}

// The VHF tibia under a rigid motion gives the same catalog (every value to 1e-6 mm); the same
// tibia in cm instead of mm is flagged implausible against Goldman (z < -3).
TEST(Catalog, TibiaRigidInvarianceAndWrongUnit) {
  const TriMesh tibia = read_geometry(test::fixture_path("bones/tibia_L_VHF.ply")).mesh;
  CatalogOptions options;
  options.bone = Bone::Tibia;
  options.side = Side::Left;
  const auto a = measure_catalog(tibia, options);
  const auto b = measure_catalog(test::transformed(tibia, test::generic_rotation(), Eigen::Vector3d(800, -300, 50)), options);
  ASSERT_EQ(a.size(), b.size());
  for (std::size_t i = 0; i < a.size(); ++i) {
    ASSERT_TRUE(a[i].value_mm && b[i].value_mm) << a[i].id << ": " << a[i].reason << b[i].reason;
    EXPECT_NEAR(*a[i].value_mm, *b[i].value_mm, 1e-6) << a[i].id;
  }
  OSTEON_REQUIRE_SHARED_DATA(goldman, "osteometry/Goldman.csv");
  const ReferencePopulation population = ReferencePopulation::read_csv(goldman);
  const auto cm = by_id(measure_catalog(test::scaled(tibia, 0.1), options));
  const auto c = population.compare("TML", Sex::Female, Side::Left, *cm.at("tibia.maximum_length").value_mm);
  ASSERT_TRUE(c);
  EXPECT_TRUE(c->implausible);
  EXPECT_LT(c->z, -3);
}

// Real bones (mm): every direction decided, every Goldman-mapped value within 3 SD of the
// both-sexes group of its side.
struct RealBone {
  const char* file;
  Bone bone;
  Side side;
  bool shared;  // under ../shared/data (else fixtures/)
};

class CatalogRealBone : public ::testing::TestWithParam<RealBone> {};

TEST_P(CatalogRealBone, DecidedAndInsideTheGoldmanRange) {
  const RealBone b = GetParam();
  OSTEON_REQUIRE_SHARED_DATA(goldman, "osteometry/Goldman.csv");
  std::string path = b.shared ? test::shared_data_path(std::string("bones/") + b.file)
                              : test::fixture_path(std::string("bones/") + b.file);
  if (path.empty()) GTEST_SKIP() << b.file << " not found";
  const ReferencePopulation population = ReferencePopulation::read_csv(goldman);
  const TriMesh mesh = read_geometry(path).mesh;
  CatalogOptions options;
  options.bone = b.bone;
  options.side = b.side;
  const CatalogResult res = measure_catalog_detailed(mesh, options);
  EXPECT_TRUE(res.frame.proximal_decided) << b.file << ": " << res.frame.proximal_rule;
  EXPECT_TRUE(res.frame.ml_axis) << b.file << ": " << res.frame.ml_rule;
  const auto entries = catalog_entries(b.bone);
  int n_compared = 0;
  for (std::size_t i = 0; i < entries.size(); ++i) {
    const CatalogMeasurement& m = res.measurements[i];
    ASSERT_TRUE(m.value_mm) << b.file << " " << m.id << ": " << m.reason;
    if (entries[i].goldman_column.empty()) continue;
    const auto c = population.compare(entries[i].goldman_column, Sex::Unknown, b.side, *m.value_mm);
    ASSERT_TRUE(c);
    EXPECT_LT(std::abs(c->z), 3) << b.file << " " << m.id << " = " << *m.value_mm << " mm, z " << c->z;
    ++n_compared;
  }
  EXPECT_GE(n_compared, 4);
}

INSTANTIATE_TEST_SUITE_P(Bones, CatalogRealBone,
                         ::testing::Values(RealBone{"tibia_L_VHF.ply", Bone::Tibia, Side::Left, false},
                                           RealBone{"tibia_L_athens.ply", Bone::Tibia, Side::Left, true},
                                           RealBone{"femur_R_opensim.ply", Bone::Femur, Side::Right, true},
                                           RealBone{"femur_L_athens.ply", Bone::Femur, Side::Left, true},
                                           RealBone{"humerus_L_athens.ply", Bone::Humerus, Side::Left, true}),
                         [](const ::testing::TestParamInfo<RealBone>& p) {
                           std::string name = p.param.file;
                           return name.substr(0, name.find('.'));
                         });

}  // namespace
}  // namespace osteon::morpho
