// osteon::sim: analytic shapes with closed-form truth (area, volume, curvature, distance).
//
// These are the ground truth of every metric test: each shape has a mesh generator whose
// vertices lie exactly on the surface (to rounding) with counter-clockwise faces seen from
// outside, and a class giving exact area, volume, outward normal, principal, mean and Gaussian
// curvature and signed distance for any point.
//
// Conventions (all shapes):
// - Millimetres; curvature in 1/mm, Gaussian curvature in 1/mm^2.
// - The outward unit normal n points out of the enclosed volume.
// - Principal curvatures k1 >= k2 are positive where the surface bends away from n (a convex
//   surface has k1, k2 >= 0), so a sphere of radius r has k1 = k2 = 1/r, H = 1/r, K = 1/r^2.
//   Mean curvature H = (k1 + k2) / 2 (not the sum), Gaussian curvature K = k1 * k2. With this
//   sign the Laplace-Beltrami operator of the position is Delta x = -2 H n (do Carmo 1976, 3-5).
// - Signed distance is negative inside, positive outside, zero on the surface.
// - Curvature and normal queries at a point p that is not on the surface are evaluated at the
//   closest surface point to p (for points on the surface: at p itself).
#pragma once

#include <Eigen/Core>
#include <memory>

#include "osteon/core/mesh.h"

namespace osteon::sim {

/// Principal, mean and Gaussian curvature at one surface point (sign convention above).
struct SurfaceCurvature {
  double k1_per_mm = 0;         ///< larger principal curvature
  double k2_per_mm = 0;         ///< smaller principal curvature
  double mean_per_mm = 0;       ///< H = (k1 + k2) / 2
  double gaussian_per_mm2 = 0;  ///< K = k1 * k2
};

/// A closed analytic surface: the common interface lets tests run one check over every shape.
/// All queries are exact up to floating-point rounding unless a method says otherwise, and are
/// thread-safe (the objects are immutable).
class AnalyticShape {
 public:
  virtual ~AnalyticShape() = default;

  virtual double area_mm2() const = 0;
  virtual double volume_mm3() const = 0;
  /// The point of the surface closest to p. Where it is not unique (the centre of a sphere,
  /// the axis of a torus...), a documented deterministic choice is returned.
  virtual Eigen::Vector3d closest_point(const Eigen::Vector3d& p_mm) const = 0;
  /// Negative inside, positive outside [mm].
  virtual double signed_distance_mm(const Eigen::Vector3d& p_mm) const = 0;
  /// Outward unit normal at closest_point(p).
  virtual Eigen::Vector3d normal(const Eigen::Vector3d& p_mm) const = 0;
  /// Curvature at closest_point(p).
  virtual SurfaceCurvature curvature(const Eigen::Vector3d& p_mm) const = 0;
};

/// Sphere of radius r centred at the origin.
/// Area 4 pi r^2, volume 4/3 pi r^3, k1 = k2 = H = 1/r, K = 1/r^2.
class Sphere final : public AnalyticShape {
 public:
  /// Throws InvalidInput unless radius_mm is finite and > 0.
  explicit Sphere(double radius_mm);
  double radius_mm() const { return r_; }

  double area_mm2() const override;
  double volume_mm3() const override;
  /// At the centre: the north pole (0, 0, r).
  Eigen::Vector3d closest_point(const Eigen::Vector3d& p_mm) const override;
  double signed_distance_mm(const Eigen::Vector3d& p_mm) const override;
  Eigen::Vector3d normal(const Eigen::Vector3d& p_mm) const override;
  SurfaceCurvature curvature(const Eigen::Vector3d& p_mm) const override;

 private:
  double r_;
};

/// Ellipsoid x^2/a^2 + y^2/b^2 + z^2/c^2 = 1 (semi-axes a, b, c along x, y, z), centred at the
/// origin. Spheroids are the cases a = b (c < a oblate, c > a prolate).
///
/// Volume 4/3 pi a b c.
/// Area: with the semi-axes sorted A >= B >= C, cos(phi) = C/A and
/// k^2 = A^2 (B^2 - C^2) / (B^2 (A^2 - C^2)) (Legendre's form, DLMF 19.33.2):
///   S = 2 pi C^2 + 2 pi A B / sin(phi) * (E(phi, k) sin^2(phi) + F(phi, k) cos^2(phi)),
/// with the incomplete elliptic integrals F and E of the first and second kind (std::ellint_1,
/// std::ellint_2, which take the modulus k). A sphere (A = C) is 4 pi A^2.
/// The spheroid closed forms are area_of_spheroid (STYLE.md B9), an independent check.
/// Gaussian curvature at a surface point (x, y, z) (e.g. Weisstein, MathWorld "Ellipsoid"):
///   K = 1 / (a^2 b^2 c^2 q^2),  q = x^2/a^4 + y^2/b^4 + z^2/c^4,
/// mean curvature (same source; positive with outward normals):
///   H = (a^2 + b^2 + c^2 - x^2 - y^2 - z^2) / (2 a^2 b^2 c^2 q^(3/2)),
/// and k1,2 = H +- sqrt(H^2 - K) (the discriminant clamped at 0 where rounding makes it negative).
/// Closest point: exact to rounding by robust bisection on the root of the Lagrange condition
/// (D. Eberly, "Distance from a point to an ellipse, an ellipsoid, or a hyperellipsoid",
/// Geometric Tools 2013), including the degenerate cases on the symmetry planes; bisection is
/// used instead of Newton because it converges for every starting bracket and stops when the
/// bracket cannot shrink in double precision.
class Ellipsoid final : public AnalyticShape {
 public:
  /// Throws InvalidInput unless each semi-axis is finite and > 0.
  Ellipsoid(double a_mm, double b_mm, double c_mm);
  Eigen::Vector3d semi_axes_mm() const { return axes_; }

  double area_mm2() const override;
  double volume_mm3() const override;
  Eigen::Vector3d closest_point(const Eigen::Vector3d& p_mm) const override;
  double signed_distance_mm(const Eigen::Vector3d& p_mm) const override;
  Eigen::Vector3d normal(const Eigen::Vector3d& p_mm) const override;
  SurfaceCurvature curvature(const Eigen::Vector3d& p_mm) const override;

 private:
  Eigen::Vector3d axes_;
};

/// Area of the spheroid with equatorial semi-axis a and polar semi-axis c (STYLE.md B9):
/// oblate (c < a, e^2 = 1 - c^2/a^2):   2 pi a^2 (1 + (1 - e^2)/e artanh e),
/// prolate (c > a, e^2 = 1 - a^2/c^2):  2 pi a^2 (1 + c/(a e) arcsin e),
/// sphere (c = a):                      4 pi a^2.
/// Throws InvalidInput unless both are finite and > 0.
double area_of_spheroid(double a_mm, double c_mm);

/// Ring torus around the z axis: core circle of radius R in the plane z = 0, tube radius r,
/// 0 < r < R. Parametrisation x = ((R + r cos v) cos u, (R + r cos v) sin u, r sin v).
/// Area 4 pi^2 R r, volume 2 pi^2 R r^2; principal curvatures 1/r (around the tube) and
/// cos v / (R + r cos v) (around the axis), so
///   K = cos v / (r (R + r cos v)),  H = (R + 2 r cos v) / (2 r (R + r cos v))
/// (do Carmo 1976, 3-3 example 4; STYLE.md B9); the integral of K over the torus is 0.
/// Closest point: the closest point c of the core circle, then c + r (p - c)/|p - c|; exact.
class Torus final : public AnalyticShape {
 public:
  /// Throws InvalidInput unless 0 < minor_radius_mm < major_radius_mm, both finite.
  Torus(double major_radius_mm, double minor_radius_mm);
  double major_radius_mm() const { return R_; }
  double minor_radius_mm() const { return r_; }

  double area_mm2() const override;
  double volume_mm3() const override;
  /// On the z axis the core circle point is taken at u = 0; on the core circle itself, the
  /// outer equator point (v = 0).
  Eigen::Vector3d closest_point(const Eigen::Vector3d& p_mm) const override;
  double signed_distance_mm(const Eigen::Vector3d& p_mm) const override;
  Eigen::Vector3d normal(const Eigen::Vector3d& p_mm) const override;
  SurfaceCurvature curvature(const Eigen::Vector3d& p_mm) const override;

 private:
  double R_, r_;
};

/// Capsule around the z axis: a cylinder of radius r over -L/2 <= z <= L/2 closed by two
/// hemispheres of radius r centred at (0, 0, +-L/2); the set of points at distance r from that
/// axis segment. L = 0 is a sphere.
/// Area 4 pi r^2 + 2 pi r L, volume 4/3 pi r^3 + pi r^2 L.
/// Curvature: on the cylinder (|z| < L/2) k1 = 1/r, k2 = 0, H = 1/(2r), K = 0; on the caps
/// (|z| >= L/2) k1 = k2 = H = 1/r, K = 1/r^2. The surface is C1 but not C2 at the two seams
/// |z| = L/2, where the curvature jumps; the seam circles report the cap values.
/// Signed distance: distance to the axis segment minus r; exact.
class Capsule final : public AnalyticShape {
 public:
  /// Throws InvalidInput unless radius_mm > 0 and cylinder_length_mm >= 0, both finite.
  Capsule(double radius_mm, double cylinder_length_mm);
  double radius_mm() const { return r_; }
  double cylinder_length_mm() const { return L_; }

  double area_mm2() const override;
  double volume_mm3() const override;
  /// For a point on the axis segment the closest point is not unique: the +x side is returned.
  Eigen::Vector3d closest_point(const Eigen::Vector3d& p_mm) const override;
  double signed_distance_mm(const Eigen::Vector3d& p_mm) const override;
  Eigen::Vector3d normal(const Eigen::Vector3d& p_mm) const override;
  SurfaceCurvature curvature(const Eigen::Vector3d& p_mm) const override;

 private:
  double r_, L_;
};

/// Icosphere: the regular icosahedron with each face split 4^level times (edge midpoints),
/// every vertex projected radially onto the sphere of radius r centred at the origin.
/// 10*4^level + 2 vertices, 20*4^level faces, closed, manifold, genus 0, faces CCW from outside.
/// Because vertices lie on the sphere, mesh area and volume underestimate the sphere's with an
/// O(h^2) error (h ~ edge length): the error ratio between consecutive levels tends to 4.
/// Throws InvalidInput unless radius_mm > 0 and 0 <= subdivision_level <= 9.
TriMesh make_icosphere(double radius_mm, int subdivision_level);

/// Ellipsoid mesh: make_icosphere(1, level) with each vertex scaled by (a, b, c), so vertices
/// lie on the ellipsoid (the scaling is orientation-preserving; faces stay CCW from outside).
/// Throws InvalidInput on non-positive semi-axes or a level outside [0, 9].
TriMesh make_ellipsoid(double a_mm, double b_mm, double c_mm, int subdivision_level);
/// Spheroid mesh: make_ellipsoid(a, a, c, level).
TriMesh make_spheroid(double a_mm, double c_mm, int subdivision_level);

/// Torus mesh on the regular (u, v) grid of the Torus parametrisation: n_major * n_minor
/// vertices with u_i = 2 pi i / n_major, v_j = 2 pi j / n_minor, each quad split along the
/// (i, j)-(i+1, j+1) diagonal. Genus 1, closed, faces CCW from outside.
/// Throws InvalidInput unless 0 < r < R and n_major, n_minor >= 3.
TriMesh make_torus(double major_radius_mm, double minor_radius_mm, int n_major, int n_minor);

/// Capsule mesh (see Capsule): `resolution` vertices around every ring (>= 4); each hemisphere
/// has ceil(resolution / 4) latitude bands ending in a single pole vertex, and the cylinder
/// max(1, round(L / (2 pi r / resolution))) bands, so cells are roughly square. The two seam
/// rings are shared by cap and cylinder. Every vertex lies on the surface; closed, genus 0.
/// Throws InvalidInput unless radius_mm > 0, cylinder_length_mm >= 0 and resolution >= 4.
TriMesh make_capsule(double radius_mm, double cylinder_length_mm, int resolution);

}  // namespace osteon::sim
