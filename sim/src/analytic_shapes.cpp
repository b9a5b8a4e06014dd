#include "osteon/sim/analytic_shapes.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <string>
#include <unordered_map>
#include <utility>
#include <vector>

#include "osteon/core/error.h"

namespace osteon::sim {
namespace {

constexpr double kPi = 3.14159265358979323846264338327950288;

std::string number_text(double value) {
  char text[64];
  std::snprintf(text, sizeof text, "%.17g", value);
  return text;
}

void require_positive(double value, const char* what) {
  if (!(std::isfinite(value) && value > 0)) {
    throw InvalidInput(std::string(what) + " must be a finite number > 0, got " + number_text(value));
  }
}

void require_level(int level, const char* what) {
  // 20 * 4^9 = 5.2 million faces; level 10 would need 21 million and is never a test fixture.
  if (level < 0 || level > 9) {
    throw InvalidInput(std::string(what) + ": subdivision_level must be in [0, 9], got " +
                       std::to_string(level));
  }
}

SurfaceCurvature from_principal(double k1, double k2) {
  if (k1 < k2) std::swap(k1, k2);
  return {k1, k2, 0.5 * (k1 + k2), k1 * k2};
}

// ---- Ellipsoid closest point (Eberly 2013, "Distance from a point to an ellipse, an
// ellipsoid, or a hyperellipsoid", sections 2.9 and 3.9). Semi-axes e0 >= e1 (>= e2), query
// in the first octant (y >= 0); returns the closest point x (also in the first octant).

double robust_length(double a, double b) {
  const double m = std::max(std::abs(a), std::abs(b));
  if (m == 0) return 0;
  return m * std::hypot(a / m, b / m);
}

double robust_length(double a, double b, double c) {
  const double m = std::max({std::abs(a), std::abs(b), std::abs(c)});
  if (m == 0) return 0;
  const double x = a / m, y = b / m, z = c / m;
  return m * std::sqrt(x * x + y * y + z * z);
}

// Bisection for the root s of (r0 z0/(s + r0))^2 + (z1/(s + 1))^2 = 1 on [z1 - 1, |(r0 z0, z1)| - 1]:
// the function is strictly decreasing there, so halving the bracket until it cannot shrink in
// double precision gives the root to rounding whatever the start (Newton can overshoot the pole).
double ellipse_root(double r0, double z0, double z1, double g) {
  const double n0 = r0 * z0;
  double s0 = z1 - 1;
  double s1 = g < 0 ? 0 : robust_length(n0, z1) - 1;
  double s = 0;
  for (int i = 0; i < 2200; ++i) {
    s = 0.5 * (s0 + s1);
    if (s == s0 || s == s1) break;
    const double ratio0 = n0 / (s + r0), ratio1 = z1 / (s + 1);
    g = ratio0 * ratio0 + ratio1 * ratio1 - 1;
    if (g > 0) {
      s0 = s;
    } else if (g < 0) {
      s1 = s;
    } else {
      break;
    }
  }
  return s;
}

double ellipsoid_root(double r0, double r1, double z0, double z1, double z2, double g) {
  const double n0 = r0 * z0, n1 = r1 * z1;
  double s0 = z2 - 1;
  double s1 = g < 0 ? 0 : robust_length(n0, n1, z2) - 1;
  double s = 0;
  for (int i = 0; i < 2200; ++i) {
    s = 0.5 * (s0 + s1);
    if (s == s0 || s == s1) break;
    const double ratio0 = n0 / (s + r0), ratio1 = n1 / (s + r1), ratio2 = z2 / (s + 1);
    g = ratio0 * ratio0 + ratio1 * ratio1 + ratio2 * ratio2 - 1;
    if (g > 0) {
      s0 = s;
    } else if (g < 0) {
      s1 = s;
    } else {
      break;
    }
  }
  return s;
}

// Closest point on the ellipse x0^2/e0^2 + x1^2/e1^2 = 1, e0 >= e1 > 0, y0, y1 >= 0.
std::array<double, 2> closest_on_ellipse(double e0, double e1, double y0, double y1) {
  if (y1 > 0) {
    if (y0 > 0) {
      const double z0 = y0 / e0, z1 = y1 / e1;
      const double g = z0 * z0 + z1 * z1 - 1;
      if (g == 0) return {y0, y1};
      const double r0 = (e0 / e1) * (e0 / e1);
      const double s = ellipse_root(r0, z0, z1, g);
      return {r0 * y0 / (s + r0), y1 / (s + 1)};
    }
    return {0, e1};
  }
  const double numer0 = e0 * y0, denom0 = e0 * e0 - e1 * e1;
  if (numer0 < denom0) {
    // Inside, on the major axis, closer to the centre than the evolute cusp: two symmetric
    // closest points off the axis; the +x1 one is returned.
    const double xde0 = numer0 / denom0;
    return {e0 * xde0, e1 * std::sqrt(std::max(0.0, 1 - xde0 * xde0))};
  }
  return {e0, 0};
}

// Closest point on the ellipsoid with e0 >= e1 >= e2 > 0, y >= 0 componentwise.
Eigen::Vector3d closest_on_sorted_ellipsoid(const Eigen::Vector3d& e, const Eigen::Vector3d& y) {
  const double e0 = e[0], e1 = e[1], e2 = e[2];
  const double y0 = y[0], y1 = y[1], y2 = y[2];
  if (y2 > 0) {
    if (y1 > 0) {
      if (y0 > 0) {
        const double z0 = y0 / e0, z1 = y1 / e1, z2 = y2 / e2;
        const double g = z0 * z0 + z1 * z1 + z2 * z2 - 1;
        if (g == 0) return y;
        const double r0 = (e0 / e2) * (e0 / e2), r1 = (e1 / e2) * (e1 / e2);
        const double s = ellipsoid_root(r0, r1, z0, z1, z2, g);
        return {r0 * y0 / (s + r0), r1 * y1 / (s + r1), y2 / (s + 1)};
      }
      const auto x = closest_on_ellipse(e1, e2, y1, y2);
      return {0, x[0], x[1]};
    }
    if (y0 > 0) {
      const auto x = closest_on_ellipse(e0, e2, y0, y2);
      return {x[0], 0, x[1]};
    }
    return {0, 0, e2};
  }
  const double denom0 = e0 * e0 - e2 * e2, denom1 = e1 * e1 - e2 * e2;
  const double numer0 = e0 * y0, numer1 = e1 * y1;
  if (numer0 < denom0 && numer1 < denom1) {
    const double xde0 = numer0 / denom0, xde1 = numer1 / denom1;
    const double discr = 1 - xde0 * xde0 - xde1 * xde1;
    if (discr > 0) return {e0 * xde0, e1 * xde1, e2 * std::sqrt(discr)};
  }
  const auto x = closest_on_ellipse(e0, e1, y0, y1);
  return {x[0], x[1], 0};
}

}  // namespace

// ---------------------------------------------------------------- Sphere

Sphere::Sphere(double radius_mm) : r_(radius_mm) {
  require_positive(radius_mm, "Sphere: radius_mm");
}

double Sphere::area_mm2() const {
  return 4 * kPi * r_ * r_;
}
double Sphere::volume_mm3() const {
  return 4.0 / 3.0 * kPi * r_ * r_ * r_;
}

Eigen::Vector3d Sphere::closest_point(const Eigen::Vector3d& p) const {
  return r_ * normal(p);
}

double Sphere::signed_distance_mm(const Eigen::Vector3d& p) const {
  return p.norm() - r_;
}

Eigen::Vector3d Sphere::normal(const Eigen::Vector3d& p) const {
  const double n = p.norm();
  if (n == 0) return Eigen::Vector3d::UnitZ();
  return p / n;
}

SurfaceCurvature Sphere::curvature(const Eigen::Vector3d&) const {
  return from_principal(1 / r_, 1 / r_);
}

// ---------------------------------------------------------------- Ellipsoid

Ellipsoid::Ellipsoid(double a_mm, double b_mm, double c_mm) : axes_(a_mm, b_mm, c_mm) {
  require_positive(a_mm, "Ellipsoid: semi-axis a_mm");
  require_positive(b_mm, "Ellipsoid: semi-axis b_mm");
  require_positive(c_mm, "Ellipsoid: semi-axis c_mm");
}

double Ellipsoid::volume_mm3() const {
  return 4.0 / 3.0 * kPi * axes_.prod();
}

double Ellipsoid::area_mm2() const {
  std::array<double, 3> s = {axes_[0], axes_[1], axes_[2]};
  std::sort(s.begin(), s.end(), [](double x, double y) { return x > y; });
  const double A = s[0], B = s[1], C = s[2];
  if (A == C) return 4 * kPi * A * A;
  const double cos_phi = C / A;
  const double phi = std::acos(cos_phi);
  const double sin_phi = std::sqrt((1 - cos_phi) * (1 + cos_phi));
  // k^2 in [0, 1] exactly in real arithmetic (B between C and A); clamp the rounding.
  const double k_sq = std::clamp(A * A * (B * B - C * C) / (B * B * (A * A - C * C)), 0.0, 1.0);
  const double k = std::sqrt(k_sq);
  const double F = std::ellint_1(k, phi);
  const double E = std::ellint_2(k, phi);
  return 2 * kPi * C * C + 2 * kPi * A * B / sin_phi * (E * sin_phi * sin_phi + F * cos_phi * cos_phi);
}

Eigen::Vector3d Ellipsoid::closest_point(const Eigen::Vector3d& p) const {
  // Sort the axes in decreasing length (stable: equal axes keep x, y, z order) and fold the
  // query into the first octant; the closest point has the query's signs by symmetry.
  std::array<int, 3> order = {0, 1, 2};
  std::stable_sort(order.begin(), order.end(), [&](int i, int j) { return axes_[i] > axes_[j]; });
  Eigen::Vector3d e, y;
  for (int k = 0; k < 3; ++k) {
    e[k] = axes_[order[k]];
    y[k] = std::abs(p[order[k]]);
  }
  const Eigen::Vector3d x = closest_on_sorted_ellipsoid(e, y);
  Eigen::Vector3d out;
  for (int k = 0; k < 3; ++k) out[order[k]] = std::copysign(x[k], p[order[k]]);
  return out;
}

double Ellipsoid::signed_distance_mm(const Eigen::Vector3d& p) const {
  const double d = (closest_point(p) - p).norm();
  const double level = (p.array() / axes_.array()).square().sum();
  return level < 1 ? -d : d;
}

Eigen::Vector3d Ellipsoid::normal(const Eigen::Vector3d& p) const {
  const Eigen::Vector3d x = closest_point(p);
  return (x.array() / axes_.array().square()).matrix().normalized();
}

SurfaceCurvature Ellipsoid::curvature(const Eigen::Vector3d& p) const {
  const Eigen::Vector3d x = closest_point(p);
  const double a2 = axes_[0] * axes_[0], b2 = axes_[1] * axes_[1], c2 = axes_[2] * axes_[2];
  const double q = x[0] * x[0] / (a2 * a2) + x[1] * x[1] / (b2 * b2) + x[2] * x[2] / (c2 * c2);
  const double abc2 = a2 * b2 * c2;
  const double K = 1 / (abc2 * q * q);
  // a^2 + b^2 + c^2 - |x|^2 rewritten on the surface as a sum of positive terms, which does
  // not cancel: sum_i x_i^2 (sum_{j != i} a_j^2) / a_i^2.
  const double numer =
      x[0] * x[0] * (b2 + c2) / a2 + x[1] * x[1] * (a2 + c2) / b2 + x[2] * x[2] * (a2 + b2) / c2;
  const double H = numer / (2 * abc2 * q * std::sqrt(q));
  const double root = std::sqrt(std::max(0.0, H * H - K));
  SurfaceCurvature out{H + root, H - root, H, K};
  return out;
}

double area_of_spheroid(double a_mm, double c_mm) {
  require_positive(a_mm, "area_of_spheroid: a_mm");
  require_positive(c_mm, "area_of_spheroid: c_mm");
  const double a = a_mm, c = c_mm;
  if (a == c) return 4 * kPi * a * a;
  if (c < a) {
    const double e = std::sqrt(1 - (c / a) * (c / a));
    return 2 * kPi * a * a * (1 + (1 - e * e) / e * std::atanh(e));
  }
  const double e = std::sqrt(1 - (a / c) * (a / c));
  return 2 * kPi * a * a * (1 + c / (a * e) * std::asin(e));
}

// ---------------------------------------------------------------- Torus

Torus::Torus(double major_radius_mm, double minor_radius_mm) : R_(major_radius_mm), r_(minor_radius_mm) {
  require_positive(major_radius_mm, "Torus: major_radius_mm");
  require_positive(minor_radius_mm, "Torus: minor_radius_mm");
  if (!(minor_radius_mm < major_radius_mm)) {
    throw InvalidInput("Torus: minor_radius_mm (" + number_text(minor_radius_mm) +
                       ") must be smaller than major_radius_mm (" + number_text(major_radius_mm) +
                       "): horn and spindle tori self-intersect");
  }
}

double Torus::area_mm2() const {
  return 4 * kPi * kPi * R_ * r_;
}
double Torus::volume_mm3() const {
  return 2 * kPi * kPi * R_ * r_ * r_;
}

namespace {
// Closest point of the core circle (radius R in z = 0) to p, and the unit radial direction there.
std::pair<Eigen::Vector3d, Eigen::Vector3d> core_point(const Eigen::Vector3d& p, double R) {
  const double rho = std::hypot(p.x(), p.y());
  const Eigen::Vector3d radial =
      rho > 0 ? Eigen::Vector3d(p.x() / rho, p.y() / rho, 0) : Eigen::Vector3d::UnitX();
  return {R * radial, radial};
}

// Unit direction from the core point c toward p (the outward normal of the closest point).
Eigen::Vector3d tube_direction(const Eigen::Vector3d& p, const Eigen::Vector3d& c,
                               const Eigen::Vector3d& radial) {
  const Eigen::Vector3d w = p - c;
  const double n = w.norm();
  return n > 0 ? Eigen::Vector3d(w / n) : radial;
}
}  // namespace

Eigen::Vector3d Torus::closest_point(const Eigen::Vector3d& p) const {
  const auto [c, radial] = core_point(p, R_);
  return c + r_ * tube_direction(p, c, radial);
}

double Torus::signed_distance_mm(const Eigen::Vector3d& p) const {
  const double rho = std::hypot(p.x(), p.y());
  return std::hypot(rho - R_, p.z()) - r_;
}

Eigen::Vector3d Torus::normal(const Eigen::Vector3d& p) const {
  const auto [c, radial] = core_point(p, R_);
  return tube_direction(p, c, radial);
}

SurfaceCurvature Torus::curvature(const Eigen::Vector3d& p) const {
  const auto [c, radial] = core_point(p, R_);
  const double cos_v = tube_direction(p, c, radial).dot(radial);
  return from_principal(1 / r_, cos_v / (R_ + r_ * cos_v));
}

// ---------------------------------------------------------------- Capsule

Capsule::Capsule(double radius_mm, double cylinder_length_mm) : r_(radius_mm), L_(cylinder_length_mm) {
  require_positive(radius_mm, "Capsule: radius_mm");
  if (!(std::isfinite(cylinder_length_mm) && cylinder_length_mm >= 0)) {
    throw InvalidInput("Capsule: cylinder_length_mm must be a finite number >= 0, got " +
                       number_text(cylinder_length_mm));
  }
}

double Capsule::area_mm2() const {
  return 4 * kPi * r_ * r_ + 2 * kPi * r_ * L_;
}
double Capsule::volume_mm3() const {
  return 4.0 / 3.0 * kPi * r_ * r_ * r_ + kPi * r_ * r_ * L_;
}

namespace {
Eigen::Vector3d axis_point(const Eigen::Vector3d& p, double L) {
  return {0, 0, std::clamp(p.z(), -0.5 * L, 0.5 * L)};
}
Eigen::Vector3d away_from(const Eigen::Vector3d& p, const Eigen::Vector3d& c) {
  const Eigen::Vector3d w = p - c;
  const double n = w.norm();
  return n > 0 ? Eigen::Vector3d(w / n) : Eigen::Vector3d::UnitX();
}
}  // namespace

Eigen::Vector3d Capsule::closest_point(const Eigen::Vector3d& p) const {
  const Eigen::Vector3d c = axis_point(p, L_);
  return c + r_ * away_from(p, c);
}

double Capsule::signed_distance_mm(const Eigen::Vector3d& p) const {
  return (p - axis_point(p, L_)).norm() - r_;
}

Eigen::Vector3d Capsule::normal(const Eigen::Vector3d& p) const {
  return away_from(p, axis_point(p, L_));
}

SurfaceCurvature Capsule::curvature(const Eigen::Vector3d& p) const {
  const bool on_cap = std::abs(p.z()) >= 0.5 * L_;
  return on_cap ? from_principal(1 / r_, 1 / r_) : from_principal(1 / r_, 0);
}

// ---------------------------------------------------------------- meshes

TriMesh make_icosphere(double radius_mm, int subdivision_level) {
  require_positive(radius_mm, "make_icosphere: radius_mm");
  require_level(subdivision_level, "make_icosphere");
  const double t = (1 + std::sqrt(5.0)) / 2;
  // clang-format off
  std::vector<Eigen::Vector3d> V = {{-1, t, 0}, {1, t, 0},  {-1, -t, 0}, {1, -t, 0},
                                    {0, -1, t}, {0, 1, t},  {0, -1, -t}, {0, 1, -t},
                                    {t, 0, -1}, {t, 0, 1},  {-t, 0, -1}, {-t, 0, 1}};
  for (Eigen::Vector3d& v : V) v.normalize();
  std::vector<std::array<std::int32_t, 3>> F = {
      {0, 11, 5}, {0, 5, 1},  {0, 1, 7},   {0, 7, 10}, {0, 10, 11}, {1, 5, 9}, {5, 11, 4},
      {11, 10, 2}, {10, 7, 6}, {7, 1, 8},  {3, 9, 4},  {3, 4, 2},   {3, 2, 6}, {3, 6, 8},
      {3, 8, 9},  {4, 9, 5},  {2, 4, 11},  {6, 2, 10}, {8, 6, 7},   {9, 8, 1}};
  // clang-format on
  for (int level = 0; level < subdivision_level; ++level) {
    // Midpoint of each undirected edge, created once; vertex numbering follows face order, so
    // the mesh is the same on every run (the map is only looked up, never iterated).
    std::unordered_map<std::uint64_t, std::int32_t> midpoint;
    midpoint.reserve(F.size() * 2);
    auto mid = [&](std::int32_t a, std::int32_t b) {
      const std::uint64_t key =
          (static_cast<std::uint64_t>(std::min(a, b)) << 32) | static_cast<std::uint32_t>(std::max(a, b));
      const auto found = midpoint.find(key);
      if (found != midpoint.end()) return found->second;
      const auto index = static_cast<std::int32_t>(V.size());
      // Projecting at every level (not only at the end) keeps the triangles close to equilateral.
      V.push_back((V[static_cast<std::size_t>(a)] + V[static_cast<std::size_t>(b)]).normalized());
      midpoint.emplace(key, index);
      return index;
    };
    std::vector<std::array<std::int32_t, 3>> next;
    next.reserve(F.size() * 4);
    for (const auto& f : F) {
      const std::int32_t ab = mid(f[0], f[1]), bc = mid(f[1], f[2]), ca = mid(f[2], f[0]);
      next.push_back({f[0], ab, ca});
      next.push_back({f[1], bc, ab});
      next.push_back({f[2], ca, bc});
      next.push_back({ab, bc, ca});
    }
    F = std::move(next);
  }
  TriMesh mesh;
  mesh.V.resize(static_cast<Eigen::Index>(V.size()), 3);
  for (std::size_t i = 0; i < V.size(); ++i)
    mesh.V.row(static_cast<Eigen::Index>(i)) = radius_mm * V[i].transpose();
  mesh.F.resize(static_cast<Eigen::Index>(F.size()), 3);
  for (std::size_t i = 0; i < F.size(); ++i) {
    for (int k = 0; k < 3; ++k) mesh.F(static_cast<Eigen::Index>(i), k) = F[i][static_cast<std::size_t>(k)];
  }
  return mesh;
}

TriMesh make_ellipsoid(double a_mm, double b_mm, double c_mm, int subdivision_level) {
  require_positive(a_mm, "make_ellipsoid: a_mm");
  require_positive(b_mm, "make_ellipsoid: b_mm");
  require_positive(c_mm, "make_ellipsoid: c_mm");
  require_level(subdivision_level, "make_ellipsoid");
  TriMesh mesh = make_icosphere(1.0, subdivision_level);
  mesh.V.col(0) *= a_mm;
  mesh.V.col(1) *= b_mm;
  mesh.V.col(2) *= c_mm;
  return mesh;
}

TriMesh make_spheroid(double a_mm, double c_mm, int subdivision_level) {
  return make_ellipsoid(a_mm, a_mm, c_mm, subdivision_level);
}

TriMesh make_torus(double major_radius_mm, double minor_radius_mm, int n_major, int n_minor) {
  (void)Torus(major_radius_mm, minor_radius_mm);  // validates the radii with the class's messages
  if (n_major < 3 || n_minor < 3) {
    throw InvalidInput("make_torus: n_major and n_minor must be >= 3, got " + std::to_string(n_major) +
                       " and " + std::to_string(n_minor));
  }
  const double R = major_radius_mm, r = minor_radius_mm;
  TriMesh mesh;
  mesh.V.resize(static_cast<Eigen::Index>(n_major) * n_minor, 3);
  auto id = [&](int i, int j) { return static_cast<std::int32_t>((i % n_major) * n_minor + (j % n_minor)); };
  for (int i = 0; i < n_major; ++i) {
    const double u = 2 * kPi * i / n_major;
    for (int j = 0; j < n_minor; ++j) {
      const double v = 2 * kPi * j / n_minor;
      const double ring = R + r * std::cos(v);
      mesh.V.row(id(i, j)) << ring * std::cos(u), ring * std::sin(u), r * std::sin(v);
    }
  }
  // d/du x d/dv points outward (Torus docs), so (i,j) -> (i+1,j) -> (i+1,j+1) is CCW from outside.
  mesh.F.resize(2 * static_cast<Eigen::Index>(n_major) * n_minor, 3);
  Eigen::Index f = 0;
  for (int i = 0; i < n_major; ++i) {
    for (int j = 0; j < n_minor; ++j) {
      mesh.F.row(f++) << id(i, j), id(i + 1, j), id(i + 1, j + 1);
      mesh.F.row(f++) << id(i, j), id(i + 1, j + 1), id(i, j + 1);
    }
  }
  return mesh;
}

TriMesh make_capsule(double radius_mm, double cylinder_length_mm, int resolution) {
  (void)Capsule(radius_mm, cylinder_length_mm);  // validates the lengths with the class's messages
  if (resolution < 4) {
    throw InvalidInput("make_capsule: resolution must be >= 4, got " + std::to_string(resolution));
  }
  const double r = radius_mm, L = cylinder_length_mm;
  const int n = resolution;
  const int cap_bands = (n + 3) / 4;
  const int cylinder_bands = L > 0 ? std::max(1, static_cast<int>(std::lround(L / (2 * kPi * r / n)))) : 0;

  // The profile from the top pole to the bottom pole as rings (rho, z) between the poles. The
  // seam rings use exact 0/1 for cos/sin so they lie exactly on z = +-L/2 with rho = r.
  struct Ring {
    double rho, z;
  };
  std::vector<Ring> rings;
  for (int j = 1; j <= cap_bands; ++j) {
    const double theta = 0.5 * kPi * j / cap_bands;
    const double s = j == cap_bands ? 1.0 : std::sin(theta), c = j == cap_bands ? 0.0 : std::cos(theta);
    rings.push_back({r * s, 0.5 * L + r * c});
  }
  for (int k = 1; k <= cylinder_bands; ++k) {
    // The last cylinder ring is the bottom seam; with L = 0 there is one shared equator ring.
    const double z = k == cylinder_bands ? -0.5 * L : 0.5 * L - L * k / cylinder_bands;
    rings.push_back({r, z});
  }
  for (int j = cap_bands - 1; j >= 1; --j) {
    const double theta = 0.5 * kPi * j / cap_bands;
    rings.push_back({r * std::sin(theta), -0.5 * L - r * std::cos(theta)});
  }

  const auto n_rings = static_cast<Eigen::Index>(rings.size());
  TriMesh mesh;
  mesh.V.resize(2 + n_rings * n, 3);
  mesh.V.row(0) << 0, 0, 0.5 * L + r;
  for (Eigen::Index k = 0; k < n_rings; ++k) {
    for (int i = 0; i < n; ++i) {
      const double phi = 2 * kPi * i / n;
      mesh.V.row(1 + k * n + i) << rings[static_cast<std::size_t>(k)].rho * std::cos(phi),
          rings[static_cast<std::size_t>(k)].rho * std::sin(phi), rings[static_cast<std::size_t>(k)].z;
    }
  }
  const Eigen::Index bottom = 1 + n_rings * n;
  mesh.V.row(bottom) << 0, 0, -0.5 * L - r;

  auto ring_vertex = [&](Eigen::Index k, int i) { return static_cast<std::int32_t>(1 + k * n + (i % n)); };
  mesh.F.resize(2 * n + 2 * (n_rings - 1) * n, 3);
  Eigen::Index f = 0;
  // Going down the profile and around in +phi, (upper_i, lower_i, lower_i+1) is CCW from outside.
  for (int i = 0; i < n; ++i) mesh.F.row(f++) << 0, ring_vertex(0, i), ring_vertex(0, i + 1);
  for (Eigen::Index k = 0; k + 1 < n_rings; ++k) {
    for (int i = 0; i < n; ++i) {
      mesh.F.row(f++) << ring_vertex(k, i), ring_vertex(k + 1, i), ring_vertex(k + 1, i + 1);
      mesh.F.row(f++) << ring_vertex(k, i), ring_vertex(k + 1, i + 1), ring_vertex(k, i + 1);
    }
  }
  for (int i = 0; i < n; ++i) {
    mesh.F.row(f++) << ring_vertex(n_rings - 1, i), static_cast<std::int32_t>(bottom),
        ring_vertex(n_rings - 1, i + 1);
  }
  return mesh;
}

}  // namespace osteon::sim
