// The osteometric catalog (docs/morpho.md, "Catalog"): standard femur, tibia and humerus
// measurements from the surface, with the anatomical directions decided from the shape (or
// landmarks) and refused when they cannot be.
#include "osteon/morpho/catalog.h"

#include "osteon/core/error.h"
#include "osteon/core/validate.h"
#include "convex_hull_2d.h"

#include <Eigen/Eigenvalues>
#include <Eigen/Geometry>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdint>
#include <limits>
#include <sstream>
#include <string>
#include <utility>
#include <vector>

namespace osteon::morpho {
namespace {

constexpr double kPi = 3.14159265358979323846;

// Fraction of the axial length that makes an end "slab" (the epiphysis and its neighbourhood):
// the femoral and humeral epicondyles and the tibial condyles lie within it for adult bones.
constexpr double kEndSlab = 0.15;
// The tibia's wider end is proximal only when it is clearly wider (adult ratio about 1.4-1.5).
constexpr double kMinEndWidthRatio = 1.15;
// The ML axis is decided only when the end's largest spread clearly dominates (ratio of the two
// standard deviations of the end's surface, projected across the long axis).
constexpr double kMinMlSpreadRatio = 1.1;
// Head search: seed cap radius around the apex, the shell tolerance for growing the region, and
// what counts as a head (a large part of a sphere, of an anatomical radius, fitted closely).
constexpr double kHeadSeedRadiusMm = 15;
constexpr double kHeadShellTolerance = 0.04;  // × radius
constexpr double kHeadMinRadiusMm = 8, kHeadMaxRadiusMm = 40;
constexpr double kHeadMinCoverage = 0.25;
constexpr double kHeadMaxRelativeRms = 0.05;
constexpr double kHeadCoverageRatio = 1.5;  // a head at both ends: the better one must win by this

std::string lower(std::string s) {
  for (char& c : s) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return s;
}

std::string fmt(double x, int digits = 2) {
  std::ostringstream s;
  s.setf(std::ios::fixed);
  s.precision(digits);
  s << x;
  return s.str();
}

CatalogEntry entry(const char* id, Bone bone, const char* name, const char* definition, const char* citation,
                   const char* column, const char* note, const char* method, bool proximal, bool ml) {
  CatalogEntry e;
  e.id = id;
  e.bone = bone;
  e.name = name;
  e.definition = definition;
  e.citation = citation;
  e.goldman_column = column;
  e.goldman_note = note;
  e.method = method;
  e.needs_proximal_end = proximal;
  e.needs_ml_axis = ml;
  return e;
}

const char* kBoard =
    "osteometric board: the largest distance between two parallel planes touching the surface, over plane "
    "normals within the tilt limit of pose axis 1 (morpho::board_length)";
const char* kCircumference =
    "tape: perimeter of the convex hull of the outer loop of the plane section perpendicular to pose axis 1 at "
    "50% of the axial length";
const char* kMidshaftMl =
    "caliper: extent along the ML axis of the outer loop of the plane section at 50% of the axial length";
const char* kMidshaftAp =
    "caliper: extent along the AP axis (long axis x ML) of the outer loop of the plane section at 50% of the "
    "axial length";
const char* kHead =
    "robust sphere fit (Ceres, Cauchy loss) to the head region, grown over the mesh from the proximal apex (or "
    "the 'head' landmark) through vertices within 4% of the radius of the sphere; diameter = 2 r";

std::vector<CatalogEntry> make_entries() {
  using B = Bone;
  std::vector<CatalogEntry> v;
  // Femur
  v.push_back(entry("femur.maximum_length", B::Femur, "Maximum length",
                    "Most proximal point of the head to the most distal point of either condyle, the bone parallel "
                    "to the board and turned to maximise the reading",
                    "Moore-Jansen et al. 1994 #60; Martin & Saller 1957 M1", "FML", "", kBoard, false, false));
  v.push_back(entry("femur.bicondylar_length", B::Femur, "Bicondylar (physiological) length",
                    "Most proximal point of the head to the plane touching the distal surfaces of both condyles "
                    "(both condyles against the end plate)",
                    "Moore-Jansen et al. 1994 #61; Martin & Saller 1957 M2", "FBL", "",
                    "end plate: the edge of the convex hull of the distal end projected onto the coronal plane "
                    "(long axis, ML) that spans the shaft, i.e. touches both condyles; value: the farthest surface "
                    "point from that plate along its normal",
                    true, true));
  v.push_back(entry("femur.epicondylar_breadth", B::Femur, "Epicondylar breadth",
                    "Distance between the most projecting points of the medial and lateral epicondyles",
                    "Moore-Jansen et al. 1994 #62; Martin & Saller 1957 M21", "FEB", "",
                    "caliper: extent along the ML axis of the distal 15% of the bone", true, true));
  v.push_back(entry("femur.head_diameter", B::Femur, "Head diameter",
                    "Maximum diameter of the femoral head, measured on the rim of the articular surface",
                    "Moore-Jansen et al. 1994 #63; Martin & Saller 1957 M18-19", "FHD",
                    "Goldman FHD is one caliper diameter (anteroposterior); the sphere fit gives the diameter of "
                    "the best-fitting sphere, equal for a spherical head, within its asphericity otherwise",
                    kHead, true, false));
  v.push_back(entry("femur.midshaft_ap_diameter", B::Femur, "Midshaft anteroposterior diameter",
                    "Anteroposterior diameter at the middle of the diaphysis",
                    "Moore-Jansen et al. 1994 #66; Martin & Saller 1957 M6", "FAPD",
                    "MJ#66 places the jaws at the linea aspera (its most prominent point); here the extent along "
                    "the frame's AP axis, at 50% of the length as in Goldman",
                    kMidshaftAp, false, true));
  v.push_back(entry("femur.midshaft_ml_diameter", B::Femur, "Midshaft mediolateral diameter",
                    "Mediolateral diameter at the middle of the diaphysis, perpendicular to the AP diameter",
                    "Moore-Jansen et al. 1994 #67; Martin & Saller 1957 M7", "FMLD", "", kMidshaftMl, false, true));
  v.push_back(entry("femur.midshaft_circumference", B::Femur, "Midshaft circumference",
                    "Circumference at the middle of the diaphysis (tape)",
                    "Moore-Jansen et al. 1994 #68; Martin & Saller 1957 M8", "",
                    "not in the Goldman data set", kCircumference, false, false));
  // Tibia
  v.push_back(entry("tibia.maximum_length", B::Tibia, "Maximum length",
                    "Greatest length of the tibia, from the intercondylar eminence to the tip of the medial "
                    "malleolus, on the board, maximised",
                    "Martin & Saller 1957 M1a; cf. Moore-Jansen et al. 1994 #69", "TML",
                    "Goldman labels TML 'maximum length' (includes the eminence, as here); MJ#69 (condylo-malleolar "
                    "length) starts at the lateral condyle's surface and is a few mm shorter",
                    kBoard, false, false));
  v.push_back(entry("tibia.proximal_breadth", B::Tibia, "Maximum proximal epiphyseal breadth",
                    "Distance between the most projecting points of the medial and lateral condyles",
                    "Moore-Jansen et al. 1994 #70; Martin & Saller 1957 M3", "TPB", "",
                    "caliper: extent along the ML axis of the proximal 15% of the bone", true, true));
  v.push_back(entry("tibia.distal_breadth", B::Tibia, "Maximum distal epiphyseal breadth",
                    "Most medial point of the medial malleolus to the lateral surface of the distal epiphysis",
                    "Moore-Jansen et al. 1994 #71; Martin & Saller 1957 M6", "", "not in the Goldman data set",
                    "caliper: extent along the ML axis of the distal 15% of the bone", true, true));
  v.push_back(entry("tibia.midshaft_ap_diameter", B::Tibia, "Midshaft anteroposterior diameter",
                    "Anteroposterior diameter at the middle of the diaphysis",
                    "Auerbach & Ruff 2004 (Goldman data set, 50% of length); cf. Moore-Jansen et al. 1994 #72 / "
                    "Martin & Saller 1957 M8",
                    "TAPD", "MJ#72 (M8) is the maximum diameter at the nutrient foramen, not at 50%", kMidshaftAp,
                    false, true));
  v.push_back(entry("tibia.midshaft_ml_diameter", B::Tibia, "Midshaft mediolateral diameter",
                    "Mediolateral diameter at the middle of the diaphysis",
                    "Auerbach & Ruff 2004 (Goldman data set, 50% of length); cf. Moore-Jansen et al. 1994 #73 / "
                    "Martin & Saller 1957 M9",
                    "TMLD", "MJ#73 (M9) is the transverse diameter at the nutrient foramen, not at 50%",
                    kMidshaftMl, false, true));
  v.push_back(entry("tibia.midshaft_circumference", B::Tibia, "Midshaft circumference",
                    "Circumference at the middle of the diaphysis (tape)",
                    "Martin & Saller 1957 M10; cf. Moore-Jansen et al. 1994 #74 (at the nutrient foramen)", "",
                    "not in the Goldman data set", kCircumference, false, false));
  // Humerus
  v.push_back(entry("humerus.maximum_length", B::Humerus, "Maximum length",
                    "Most superior point of the head to the most inferior point of the trochlea, on the board, "
                    "maximised",
                    "Moore-Jansen et al. 1994 #40; Martin & Saller 1957 M1", "HML", "", kBoard, false, false));
  v.push_back(entry("humerus.epicondylar_breadth", B::Humerus, "Epicondylar breadth",
                    "Most laterally projecting point of the lateral epicondyle to the most projecting point of the "
                    "medial epicondyle",
                    "Moore-Jansen et al. 1994 #41; Martin & Saller 1957 M4", "HEB", "",
                    "caliper: extent along the ML axis of the distal 15% of the bone", true, true));
  v.push_back(entry("humerus.head_diameter", B::Humerus, "Head diameter",
                    "Maximum vertical diameter of the head, most superior to most inferior point on the rim of the "
                    "articular surface",
                    "Moore-Jansen et al. 1994 #42; Martin & Saller 1957 M10", "HHD",
                    "MJ#42 is one caliper diameter on the rim; the sphere fit gives the diameter of the "
                    "best-fitting sphere (the humeral head is slightly ellipsoidal)",
                    kHead, true, false));
  v.push_back(entry("humerus.midshaft_maximum_diameter", B::Humerus, "Maximum midshaft diameter",
                    "Maximum diameter at the middle of the diaphysis, rotating the bone",
                    "Moore-Jansen et al. 1994 #43; Martin & Saller 1957 M5", "", "not in the Goldman data set",
                    "rotating calipers: largest width of the outer loop of the section at 50% of the axial length",
                    false, false));
  v.push_back(entry("humerus.midshaft_minimum_diameter", B::Humerus, "Minimum midshaft diameter",
                    "Minimum diameter at the middle of the diaphysis, rotating the bone",
                    "Moore-Jansen et al. 1994 #44; Martin & Saller 1957 M6", "", "not in the Goldman data set",
                    "rotating calipers: smallest width of the outer loop of the section at 50% of the axial length",
                    false, false));
  v.push_back(entry("humerus.midshaft_ap_diameter", B::Humerus, "Midshaft anteroposterior diameter",
                    "Anteroposterior diameter at the middle of the diaphysis",
                    "Auerbach & Ruff 2004 (Goldman data set, 50% of length)", "HAPD",
                    "MJ#43-44 give maximum / minimum diameters instead of AP / ML", kMidshaftAp, false, true));
  v.push_back(entry("humerus.midshaft_ml_diameter", B::Humerus, "Midshaft mediolateral diameter",
                    "Mediolateral diameter at the middle of the diaphysis",
                    "Auerbach & Ruff 2004 (Goldman data set, 50% of length)", "HMLD",
                    "MJ#43-44 give maximum / minimum diameters instead of AP / ML", kMidshaftMl, false, true));
  v.push_back(entry("humerus.midshaft_circumference", B::Humerus, "Midshaft circumference",
                    "Circumference at the middle of the diaphysis (tape)", "Martin & Saller 1957 M7a", "",
                    "not in the Goldman data set", kCircumference, false, false));
  return v;
}

// ---------------------------------------------------------------------------------------------
// Geometry helpers

using detail::convex_hull;
using detail::cross2;
using detail::Vec2;

double hull_diameter(const std::vector<Vec2>& hull) {
  double d = 0;
  for (std::size_t i = 0; i < hull.size(); ++i)
    for (std::size_t j = i + 1; j < hull.size(); ++j) d = std::max(d, (hull[i] - hull[j]).norm());
  return d;
}

// Solid angle of triangle (a, b, c) seen from the origin (Van Oosterom & Strackee 1983).
double solid_angle(const Eigen::Vector3d& a, const Eigen::Vector3d& b, const Eigen::Vector3d& c) {
  const double la = a.norm(), lb = b.norm(), lc = c.norm();
  const double num = a.dot(b.cross(c));
  const double den = la * lb * lc + a.dot(b) * lc + a.dot(c) * lb + b.dot(c) * la;
  return std::abs(2 * std::atan2(num, den));
}

struct Geometry {
  const TriMesh* mesh = nullptr;
  std::vector<bool> used;                   // vertex referenced by a face
  std::vector<std::vector<std::int32_t>> neighbours;
  Eigen::Vector3d centroid = Eigen::Vector3d::Zero();
  Eigen::Vector3d axis = Eigen::Vector3d::UnitZ();  // pose axis 1
  Eigen::VectorXd s;                                 // axis·(v − centroid) per vertex
  double smin = 0, smax = 0;
};

// Vertices of the end slab: within kEndSlab × length of the end `sign` (+1: the axis end).
std::vector<std::int32_t> slab(const Geometry& g, int sign) {
  const double L = g.smax - g.smin, w = kEndSlab * L;
  std::vector<std::int32_t> out;
  for (Eigen::Index i = 0; i < g.s.size(); ++i) {
    if (!g.used[static_cast<std::size_t>(i)]) continue;
    if ((sign > 0 && g.s[i] >= g.smax - w) || (sign < 0 && g.s[i] <= g.smin + w)) out.push_back(static_cast<std::int32_t>(i));
  }
  return out;
}

// An orthonormal pair spanning the plane ⊥ axis.
std::pair<Eigen::Vector3d, Eigen::Vector3d> plane_basis(const Eigen::Vector3d& axis) {
  const Eigen::Vector3d e1 = axis.unitOrthogonal();
  return {e1, axis.cross(e1).normalized()};
}

// Largest width of the end slab's projection across the long axis (hull diameter) [mm].
double end_width(const Geometry& g, int sign) {
  const auto [e1, e2] = plane_basis(g.axis);
  std::vector<Vec2> q;
  for (std::int32_t i : slab(g, sign)) {
    const Eigen::Vector3d v = g.mesh->V.row(i).transpose();
    q.emplace_back(e1.dot(v), e2.dot(v));
  }
  return hull_diameter(convex_hull(q));
}

// The end slab's surface (faces with their centroid in the slab), projected across the long
// axis: its 2D covariance, exact per triangle (∫ x xᵀ = A/12 (Σ v vᵀ + s sᵀ)).
struct Spread {
  Eigen::Vector3d major = Eigen::Vector3d::Zero();  // world direction of the largest spread
  double sd_major = 0, sd_minor = 0;
};
Spread end_spread(const Geometry& g, int sign) {
  const auto [e1, e2] = plane_basis(g.axis);
  const double L = g.smax - g.smin, w = kEndSlab * L;
  const TriMesh& m = *g.mesh;
  double area = 0;
  Vec2 first = Vec2::Zero();
  Eigen::Matrix2d second = Eigen::Matrix2d::Zero();
  for (Eigen::Index f = 0; f < m.F.rows(); ++f) {
    const Eigen::Index a = m.F(f, 0), b = m.F(f, 1), c = m.F(f, 2);
    const double sc = (g.s[a] + g.s[b] + g.s[c]) / 3;
    if (!((sign > 0 && sc >= g.smax - w) || (sign < 0 && sc <= g.smin + w))) continue;
    const Eigen::Vector3d A = m.V.row(a).transpose(), Bv = m.V.row(b).transpose(), C = m.V.row(c).transpose();
    const double t = 0.5 * (Bv - A).cross(C - A).norm();
    if (!(t > 0)) continue;
    // Relative to the centroid (small numbers: no cancellation far from the origin).
    const Vec2 p[3] = {Vec2(e1.dot(A - g.centroid), e2.dot(A - g.centroid)),
                       Vec2(e1.dot(Bv - g.centroid), e2.dot(Bv - g.centroid)),
                       Vec2(e1.dot(C - g.centroid), e2.dot(C - g.centroid))};
    const Vec2 sum = p[0] + p[1] + p[2];
    area += t;
    first += t * sum / 3;
    second += t / 12 * (p[0] * p[0].transpose() + p[1] * p[1].transpose() + p[2] * p[2].transpose() + sum * sum.transpose());
  }
  Spread s;
  if (!(area > 0)) return s;
  const Vec2 mean = first / area;
  const Eigen::Matrix2d cov = second / area - mean * mean.transpose();
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> eig(cov);
  s.sd_major = std::sqrt(std::max(0.0, eig.eigenvalues()[1]));
  s.sd_minor = std::sqrt(std::max(0.0, eig.eigenvalues()[0]));
  const Vec2 d = eig.eigenvectors().col(1);
  s.major = (d.x() * e1 + d.y() * e2).normalized();
  return s;
}

// The head sphere at one end: fitted to a cap around the apex (or a given seed vertex), then
// refitted to the region grown over the mesh edges through vertices close to the sphere.
struct HeadSearch {
  bool found = false;  // a fit exists (not yet judged as a head)
  SphereFitResult fit;
  double coverage = 0;
  std::size_t region_size = 0;
  std::string why;  // why it is not a head
  bool is_head() const { return found && why.empty(); }
};

HeadSearch search_head(const Geometry& g, int sign, std::optional<std::int32_t> seed_vertex) {
  HeadSearch h;
  const TriMesh& m = *g.mesh;
  std::int32_t apex = -1;
  if (seed_vertex) {
    apex = *seed_vertex;
  } else {
    double best = -std::numeric_limits<double>::infinity();
    for (Eigen::Index i = 0; i < g.s.size(); ++i) {
      if (g.used[static_cast<std::size_t>(i)] && sign * g.s[i] > best) {
        best = sign * g.s[i];
        apex = static_cast<std::int32_t>(i);
      }
    }
  }
  const Eigen::Vector3d apex_p = m.V.row(apex).transpose();
  std::vector<std::int32_t> region;
  for (Eigen::Index i = 0; i < m.V.rows(); ++i) {
    if (g.used[static_cast<std::size_t>(i)] && (m.V.row(i).transpose() - apex_p).norm() <= kHeadSeedRadiusMm)
      region.push_back(static_cast<std::int32_t>(i));
  }
  auto fit = [&](const std::vector<std::int32_t>& rows) -> bool {
    if (rows.size() < 8) {
      h.why = "only " + std::to_string(rows.size()) + " vertices near the apex";
      return false;
    }
    Points3 P(static_cast<Eigen::Index>(rows.size()), 3);
    for (std::size_t k = 0; k < rows.size(); ++k) P.row(static_cast<Eigen::Index>(k)) = m.V.row(rows[k]);
    try {
      h.fit = fit_sphere(P);
    } catch (const InvalidInput&) {
      h.why = "the apex region is flat (no sphere)";
      return false;
    }
    h.found = true;
    return true;
  };
  if (!fit(region)) return h;
  std::vector<char> in(static_cast<std::size_t>(m.V.rows()), 0);
  for (int iteration = 0; iteration < 8; ++iteration) {
    const Eigen::Vector3d c = h.fit.center_mm;
    const double r = h.fit.radius_mm, tol = std::max(0.05, kHeadShellTolerance * r);
    auto close = [&](std::int32_t i) { return std::abs((m.V.row(i).transpose() - c).norm() - r) <= tol; };
    std::fill(in.begin(), in.end(), 0);
    std::vector<std::int32_t> grown, stack;
    // Flood from every seed vertex on the shell (the apex may sit on a small bump).
    for (std::int32_t i : region) {
      if (close(i) && !in[static_cast<std::size_t>(i)]) {
        in[static_cast<std::size_t>(i)] = 1;
        stack.push_back(i);
      }
    }
    while (!stack.empty()) {
      const std::int32_t i = stack.back();
      stack.pop_back();
      grown.push_back(i);
      for (std::int32_t j : g.neighbours[static_cast<std::size_t>(i)]) {
        if (!in[static_cast<std::size_t>(j)] && close(j)) {
          in[static_cast<std::size_t>(j)] = 1;
          stack.push_back(j);
        }
      }
    }
    std::sort(grown.begin(), grown.end());  // fixed order: the fit is deterministic
    if (grown == region) break;
    region = std::move(grown);
    if (!fit(region)) return h;
  }
  h.region_size = region.size();
  // Coverage: the solid angle (from the centre) of the faces whose three vertices are in the region.
  std::fill(in.begin(), in.end(), 0);
  for (std::int32_t i : region) in[static_cast<std::size_t>(i)] = 1;
  double omega = 0;
  const Eigen::Vector3d c = h.fit.center_mm;
  for (Eigen::Index f = 0; f < m.F.rows(); ++f) {
    if (in[static_cast<std::size_t>(m.F(f, 0))] && in[static_cast<std::size_t>(m.F(f, 1))] &&
        in[static_cast<std::size_t>(m.F(f, 2))]) {
      omega += solid_angle(m.V.row(m.F(f, 0)).transpose() - c, m.V.row(m.F(f, 1)).transpose() - c,
                           m.V.row(m.F(f, 2)).transpose() - c);
    }
  }
  h.coverage = std::min(1.0, omega / (4 * kPi));
  const double r = h.fit.radius_mm;
  if (!(r >= kHeadMinRadiusMm && r <= kHeadMaxRadiusMm)) {
    h.why = "sphere radius " + fmt(r, 1) + " mm is outside [" + fmt(kHeadMinRadiusMm, 0) + ", " +
            fmt(kHeadMaxRadiusMm, 0) + "] mm";
  } else if (h.coverage < kHeadMinCoverage) {
    h.why = "the spherical region covers " + fmt(100 * h.coverage, 1) + "% of its sphere (a head covers at least " +
            fmt(100 * kHeadMinCoverage, 0) + "%)";
  } else if (h.fit.rms_residual_mm > kHeadMaxRelativeRms * r) {
    h.why = "rms residual " + fmt(h.fit.rms_residual_mm, 2) + " mm is more than 5% of the radius";
  }
  return h;
}

const Landmark* defined(const std::optional<LandmarkList>& list, const char* name) {
  if (!list) return nullptr;
  const auto i = list->find(name);
  if (!i || list->landmarks[*i].is_missing()) return nullptr;
  return &list->landmarks[*i];
}

std::int32_t nearest_vertex(const Geometry& g, const Eigen::Vector3d& x) {
  std::int32_t best = -1;
  double d2 = std::numeric_limits<double>::infinity();
  for (Eigen::Index i = 0; i < g.mesh->V.rows(); ++i) {
    if (!g.used[static_cast<std::size_t>(i)]) continue;
    const double e = (g.mesh->V.row(i).transpose() - x).squaredNorm();
    if (e < d2) {
      d2 = e;
      best = static_cast<std::int32_t>(i);
    }
  }
  return best;
}

}  // namespace

// ---------------------------------------------------------------------------------------------

const char* to_string(Bone bone) {
  switch (bone) {
    case Bone::Femur: return "femur";
    case Bone::Tibia: return "tibia";
    case Bone::Humerus: return "humerus";
  }
  return "?";
}

std::optional<Bone> parse_bone(const std::string& text) {
  const std::string t = lower(text);
  if (t == "femur") return Bone::Femur;
  if (t == "tibia") return Bone::Tibia;
  if (t == "humerus") return Bone::Humerus;
  return std::nullopt;
}

const char* to_string(Side side) {
  switch (side) {
    case Side::Unknown: return "unknown";
    case Side::Left: return "left";
    case Side::Right: return "right";
  }
  return "?";
}

std::optional<Side> parse_side(const std::string& text) {
  const std::string t = lower(text);
  if (t == "l" || t == "left") return Side::Left;
  if (t == "r" || t == "right") return Side::Right;
  return std::nullopt;
}

const std::vector<CatalogEntry>& catalog_entries() {
  static const std::vector<CatalogEntry> entries = make_entries();
  return entries;
}

std::vector<CatalogEntry> catalog_entries(Bone bone) {
  std::vector<CatalogEntry> out;
  for (const CatalogEntry& e : catalog_entries())
    if (e.bone == bone) out.push_back(e);
  return out;
}

std::string goldman_column(const CatalogEntry& entry, Side side) {
  if (entry.goldman_column.empty() || side == Side::Unknown) return "";
  return (side == Side::Left ? "L" : "R") + entry.goldman_column;
}

std::vector<CatalogMeasurement> measure_catalog(const TriMesh& bone, const CatalogOptions& options) {
  return measure_catalog_detailed(bone, options).measurements;
}

CatalogResult measure_catalog_detailed(const TriMesh& bone, const CatalogOptions& options) {
  const std::string what = "morpho::measure_catalog: " + (options.name.empty() ? std::string("mesh") : options.name);
  validate(bone, what);
  if (!(options.max_tilt_deg >= 0 && options.max_tilt_deg <= 45)) {
    throw InvalidInput(what + ": CatalogOptions::max_tilt_deg must be in [0, 45], got " +
                       std::to_string(options.max_tilt_deg));
  }
  CatalogResult result;
  CatalogFrame& frame = result.frame;
  PoseOptions pose_options;
  pose_options.name = options.name;
  frame.pose = mesh_pose(bone, pose_options);
  result.diagnostics = frame.pose.diagnostics;

  Geometry g;
  g.mesh = &bone;
  g.centroid = frame.pose.centroid_mm;
  g.axis = frame.pose.axes.row(0).transpose();
  g.used.assign(static_cast<std::size_t>(bone.V.rows()), false);
  g.neighbours.assign(static_cast<std::size_t>(bone.V.rows()), {});
  for (Eigen::Index f = 0; f < bone.F.rows(); ++f) {
    for (int k = 0; k < 3; ++k) {
      const std::int32_t i = bone.F(f, k), j = bone.F(f, (k + 1) % 3);
      g.used[static_cast<std::size_t>(i)] = true;
      g.neighbours[static_cast<std::size_t>(i)].push_back(j);
      g.neighbours[static_cast<std::size_t>(j)].push_back(i);
    }
  }
  for (auto& n : g.neighbours) {
    std::sort(n.begin(), n.end());
    n.erase(std::unique(n.begin(), n.end()), n.end());
  }
  g.s.resize(bone.V.rows());
  g.smin = std::numeric_limits<double>::infinity();
  g.smax = -g.smin;
  Points3 P(std::count(g.used.begin(), g.used.end(), true), 3);
  for (Eigen::Index i = 0, row = 0; i < bone.V.rows(); ++i) {
    g.s[i] = g.axis.dot(bone.V.row(i).transpose() - g.centroid);
    if (!g.used[static_cast<std::size_t>(i)]) continue;
    g.smin = std::min(g.smin, g.s[i]);
    g.smax = std::max(g.smax, g.s[i]);
    P.row(row++) = bone.V.row(i);
  }
  frame.axial_length_mm = g.smax - g.smin;
  frame.long_axis = g.axis;

  // --- Which end is proximal (+1: the pose axis points proximally).
  int proximal = 0;
  std::optional<HeadSearch> head;
  const bool has_head = options.bone != Bone::Tibia;
  const Landmark* head_landmark = has_head ? defined(options.landmarks, "head") : nullptr;
  const Landmark* proximal_landmark = defined(options.landmarks, "proximal");
  const double middle = 0.5 * (g.smin + g.smax);
  for (const auto& [landmark, label] : {std::pair{head_landmark, "head"}, std::pair{proximal_landmark, "proximal"}}) {
    if (!landmark || proximal != 0) continue;
    const double sl = g.axis.dot(*landmark->position_mm - g.centroid);
    if (std::abs(sl - middle) < 0.25 * frame.axial_length_mm) {
      frame.proximal_rule = std::string("landmark '") + label + "' lies near the middle of the bone: it does not tell the ends apart";
    } else {
      proximal = sl > middle ? 1 : -1;
      frame.proximal_rule = std::string("landmark '") + label + "'";
    }
  }
  if (has_head) {
    if (head_landmark && proximal != 0) {
      head = search_head(g, proximal, nearest_vertex(g, *head_landmark->position_mm));
    } else {
      HeadSearch plus = search_head(g, 1, std::nullopt), minus = search_head(g, -1, std::nullopt);
      if (proximal != 0) {
        head = proximal > 0 ? plus : minus;
      } else if (plus.is_head() && (!minus.is_head() || plus.coverage >= kHeadCoverageRatio * minus.coverage)) {
        proximal = 1;
        head = plus;
      } else if (minus.is_head() && (!plus.is_head() || minus.coverage >= kHeadCoverageRatio * plus.coverage)) {
        proximal = -1;
        head = minus;
      }
      if (proximal != 0) {
        frame.proximal_rule = "head_sphere (covers " + fmt(100 * head->coverage, 0) + "% of its sphere; other end " +
                              fmt(100 * (proximal > 0 ? minus : plus).coverage, 0) + "%)";
      } else if (plus.is_head() && minus.is_head()) {
        frame.proximal_rule = "both ends carry a sphere-like cap (" + fmt(100 * plus.coverage, 0) + "% and " +
                              fmt(100 * minus.coverage, 0) + "% of a sphere): the head cannot be told from the other end";
      } else {
        frame.proximal_rule = "no head at either end (" + plus.why + "; " + minus.why + ")";
      }
    }
  } else if (proximal == 0) {
    const double wp = end_width(g, 1), wm = end_width(g, -1);
    if (wp >= kMinEndWidthRatio * wm) {
      proximal = 1;
    } else if (wm >= kMinEndWidthRatio * wp) {
      proximal = -1;
    }
    const std::string widths = fmt(std::max(wp, wm), 1) + " vs " + fmt(std::min(wp, wm), 1) + " mm";
    frame.proximal_rule = proximal != 0 ? "wider_end (" + widths + ")"
                                        : "the two ends are about as wide (" + widths +
                                              "): the plateau cannot be told from the distal end";
  }
  frame.proximal_decided = proximal != 0;
  if (proximal != 0) frame.long_axis = proximal * g.axis;
  if (head && head->found) {
    frame.head = head->fit;
    frame.head_coverage = head->coverage;
  }
  if (!frame.proximal_decided) {
    result.diagnostics.push_back({"catalog.proximal_undecided", "proximal end not decided: " + frame.proximal_rule});
  }

  // --- ML axis.
  const char* med_name = options.bone == Bone::Tibia ? "medial_condyle" : "medial_epicondyle";
  const char* lat_name = options.bone == Bone::Tibia ? "lateral_condyle" : "lateral_epicondyle";
  const Landmark* med = defined(options.landmarks, med_name);
  const Landmark* lat = defined(options.landmarks, lat_name);
  if (med && lat) {
    Eigen::Vector3d d = *lat->position_mm - *med->position_mm;
    d -= g.axis.dot(d) * g.axis;
    if (d.norm() >= 5) {
      frame.ml_axis = d.normalized();
      frame.ml_rule = std::string("landmarks '") + med_name + "', '" + lat_name + "'";
    } else {
      frame.ml_rule = std::string("landmarks '") + med_name + "' and '" + lat_name +
                      "' are less than 5 mm apart across the long axis";
    }
  } else if (proximal != 0) {
    const int end = options.bone == Bone::Tibia ? proximal : -proximal;
    const Spread s = end_spread(g, end);
    const std::string where = options.bone == Bone::Tibia ? "proximal" : "distal";
    const double ratio = s.sd_minor > 0 ? s.sd_major / s.sd_minor : std::numeric_limits<double>::infinity();
    if (s.sd_major > 0 && ratio >= kMinMlSpreadRatio) {
      frame.ml_axis = s.major;
      frame.ml_rule = "widest_spread_" + where + " (spread ratio " + fmt(ratio, 2) + ")";
    } else {
      frame.ml_rule = "the " + where + " end has no dominant breadth (spread ratio " + fmt(ratio, 3) + " < " +
                      fmt(kMinMlSpreadRatio, 2) + ")";
    }
  } else {
    frame.ml_rule = "the end that defines the ML axis is not known (proximal end not decided) and the landmarks '" +
                    std::string(med_name) + "', '" + lat_name + "' are not given";
  }
  if (!frame.ml_axis) result.diagnostics.push_back({"catalog.ml_undecided", "ML axis not decided: " + frame.ml_rule});

  // --- Board length.
  BoardLengthOptions board;
  board.axis = g.axis;
  board.max_tilt_deg = options.max_tilt_deg;
  const BoardLengthResult length = board_length(P, g.centroid, board);
  if (length.at_tilt_limit) {
    result.diagnostics.push_back({"length.at_tilt_limit",
                                  "the maximum length lies at the tilt limit: pose axis 1 may not be the long axis"});
  }

  // --- Midshaft section at 50% of the axial length (the same plane from either end).
  const double level = g.smin + 0.5 * frame.axial_length_mm;
  const Eigen::Vector3d plane_point = g.centroid + level * g.axis;
  Eigen::Vector3d e1 = frame.ml_axis ? *frame.ml_axis : plane_basis(g.axis).first;
  e1 = (e1 - g.axis.dot(e1) * g.axis).normalized();
  const Eigen::Vector3d e2 = g.axis.cross(e1).normalized();
  const SectionResult section = plane_section(bone, plane_point, e1, e2);
  result.diagnostics.insert(result.diagnostics.end(), section.diagnostics.begin(), section.diagnostics.end());
  const bool has_section = section.outer >= 0;

  // --- Values.
  const std::string no_proximal = "the proximal end is not decided: " + frame.proximal_rule;
  const std::string no_ml = "the ML axis is not decided: " + frame.ml_rule;
  const std::string no_section = "no closed section loop at 50% of the length (the mesh has a hole there)";
  auto extent_along = [&](const std::vector<std::int32_t>& rows, const Eigen::Vector3d& d) {
    double lo = std::numeric_limits<double>::infinity(), hi = -lo;
    for (std::int32_t i : rows) {
      const double x = d.dot(bone.V.row(i).transpose());
      lo = std::min(lo, x);
      hi = std::max(hi, x);
    }
    return hi - lo;
  };

  for (const CatalogEntry& e : catalog_entries(options.bone)) {
    CatalogMeasurement m;
    m.id = e.id;
    m.name = e.name;
    m.unit = e.unit;
    m.method = e.method;
    m.definition = e.citation + ": " + e.definition;
    m.goldman_column = options.side == Side::Unknown ? e.goldman_column : goldman_column(e, options.side);
    auto set = [&](double v, const std::string& how) {
      m.value_mm = v;
      if (!how.empty()) m.method += "; " + how;
    };
    const std::string dirs = std::string(e.needs_proximal_end ? "proximal end: " + frame.proximal_rule : "") +
                             (e.needs_proximal_end && e.needs_ml_axis ? "; " : "") +
                             (e.needs_ml_axis ? "ML axis: " + frame.ml_rule : "");
    if (e.needs_proximal_end && !frame.proximal_decided) {
      m.reason = no_proximal;
    } else if (e.needs_ml_axis && !frame.ml_axis) {
      m.reason = no_ml;
    }
    const std::string suffix = e.id.substr(e.id.find('.') + 1);
    if (!m.reason.empty()) {
      // refused: no value
    } else if (suffix == "maximum_length") {
      set(length.maximum_length_mm, "turned " + fmt(length.tilt_deg, 2) + " deg of at most " +
                                        fmt(options.max_tilt_deg, 1) + "; axial length " +
                                        fmt(length.axial_length_mm, 2) + " mm");
    } else if (suffix == "midshaft_circumference" || suffix == "midshaft_maximum_diameter" ||
               suffix == "midshaft_minimum_diameter" || suffix == "midshaft_ml_diameter" ||
               suffix == "midshaft_ap_diameter") {
      if (!has_section) {
        m.reason = no_section;
      } else if (suffix == "midshaft_circumference") {
        set(section.hull_perimeter_mm, "contour perimeter " + fmt(section.perimeter_mm, 2) + " mm");
      } else if (suffix == "midshaft_maximum_diameter") {
        set(section.max_diameter_mm, "");
      } else if (suffix == "midshaft_minimum_diameter") {
        set(section.min_diameter_mm, "");
      } else if (suffix == "midshaft_ml_diameter") {
        set(section.diameter_e1_mm, dirs);
      } else {
        set(section.diameter_e2_mm, dirs);
      }
    } else if (suffix == "head_diameter") {
      if (!head || !head->found) {
        m.reason = "no sphere could be fitted at the proximal end" + (head ? ": " + head->why : std::string());
      } else if (!head->is_head()) {
        m.reason = "the proximal end carries no head: " + head->why;
      } else {
        set(head->fit.diameter_mm, "proximal end: " + frame.proximal_rule + "; " + std::to_string(head->fit.n_inliers) +
                                       " of " + std::to_string(head->region_size) + " region vertices, rms " +
                                       fmt(head->fit.rms_residual_mm, 3) + " mm, covers " +
                                       fmt(100 * head->coverage, 0) + "% of the sphere");
      }
    } else if (suffix == "epicondylar_breadth" || suffix == "distal_breadth") {
      set(extent_along(slab(g, -proximal), *frame.ml_axis), dirs);
    } else if (suffix == "proximal_breadth") {
      set(extent_along(slab(g, proximal), *frame.ml_axis), dirs);
    } else if (suffix == "bicondylar_length") {
      // Coronal projection: w along ML, u along the long axis (proximal +).
      const Eigen::Vector3d a = frame.long_axis, w_axis = *frame.ml_axis;
      std::vector<Vec2> q;
      for (std::int32_t i : slab(g, -proximal)) {
        const Eigen::Vector3d v = bone.V.row(i).transpose() - g.centroid;
        q.emplace_back(w_axis.dot(v), a.dot(v));
      }
      const std::vector<Vec2> hull = convex_hull(q);
      // The shaft's position across: the midshaft section's centre (or the centroid).
      double w0 = 0;
      if (has_section) {
        const auto& pts = section.loops[static_cast<std::size_t>(section.outer)].points_mm;
        for (const Eigen::Vector3d& p : pts) w0 += w_axis.dot(p - g.centroid);
        w0 /= static_cast<double>(pts.size());
      }
      int edge = -1;
      for (std::size_t k = 0; k < hull.size() && hull.size() >= 3; ++k) {
        const Vec2 p = hull[k], r = hull[(k + 1) % hull.size()];
        // Counter-clockwise hull: the bottom edges run in +w; the one spanning w0.
        if (p.x() <= w0 && r.x() > w0) edge = static_cast<int>(k);
      }
      if (edge < 0) {
        m.reason = "no edge of the distal outline spans the shaft";
      } else {
        const Vec2 p = hull[static_cast<std::size_t>(edge)], r = hull[(static_cast<std::size_t>(edge) + 1) % hull.size()];
        const Vec2 t = (r - p).normalized();
        const Vec2 n(-t.y(), t.x());  // inward (proximal) normal of a ccw bottom edge
        const double tilt = std::acos(std::clamp(n.y(), -1.0, 1.0)) * 180 / kPi;
        const double breadth = extent_along(slab(g, -proximal), w_axis);
        if (tilt > 30) {
          m.reason = "the edge touching the distal outline under the shaft is tilted " + fmt(tilt, 1) +
                     " deg from the long axis: it is not a plate on both condyles";
        } else if ((r - p).norm() < 0.25 * breadth) {
          m.reason = "the plate under the shaft touches the distal end over only " + fmt((r - p).norm(), 1) +
                     " mm: not on both condyles";
        } else {
          const Eigen::Vector3d d = n.x() * w_axis + n.y() * a;
          const double plate = n.dot(p);
          double far = -std::numeric_limits<double>::infinity();
          for (Eigen::Index i = 0; i < P.rows(); ++i) far = std::max(far, d.dot(P.row(i).transpose() - g.centroid));
          set(far - plate, dirs + "; plate tilted " + fmt(tilt, 2) + " deg from the long axis, condyle contacts " +
                               fmt((r - p).norm(), 1) + " mm apart");
        }
      }
    } else {
      m.reason = "not implemented";
    }
    result.measurements.push_back(std::move(m));
  }
  return result;
}

}  // namespace osteon::morpho
