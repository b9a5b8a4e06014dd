// Smoothing and normals through CGAL's Point_set_processing_3 (CGAL only in this file and
// remesh.cpp). Compiled with CGAL_EIGEN3_ENABLED (the jet fits' SVD is Eigen's) and
// CGAL_LINKED_WITH_TBB (recon/CMakeLists.txt): the per-point loops run in parallel; each point's
// result depends only on the previous positions and is written after the loop, so the thread
// count cannot change it (tested).
#include "osteon/recon/smooth.h"

#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>
#include <CGAL/bilateral_smooth_point_set.h>
#include <CGAL/jet_estimate_normals.h>
#include <CGAL/jet_smooth_point_set.h>
#include <CGAL/mst_orient_normals.h>
#include <CGAL/pca_estimate_normals.h>
#include <CGAL/property_map.h>
#include <CGAL/tags.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <string>
#include <tuple>
#include <utility>
#include <vector>

#include "osteon/core/error.h"
#include "osteon/core/validate.h"

namespace osteon::recon {
namespace {

using Clock = std::chrono::steady_clock;
using Kernel = CGAL::Exact_predicates_inexact_constructions_kernel;
using Point = Kernel::Point_3;
using Vector = Kernel::Vector_3;
using PointNormal = std::pair<Point, Vector>;
using PointMap = CGAL::First_of_pair_property_map<PointNormal>;
using NormalMap = CGAL::Second_of_pair_property_map<PointNormal>;
#ifdef CGAL_LINKED_WITH_TBB
using Concurrency = CGAL::Parallel_tag;
#else
using Concurrency = CGAL::Sequential_tag;
#endif

constexpr double kPi = 3.14159265358979323846;

std::string number(double value) {
  char text[32];
  std::snprintf(text, sizeof text, "%g", value);
  return text;
}

double seconds_since(Clock::time_point start) { return std::chrono::duration<double>(Clock::now() - start).count(); }

int jet_coefficients(int degree) { return (degree + 1) * (degree + 2) / 2; }

// The cloud as CGAL (point, normal) pairs; normals zero when absent, else normalised.
std::vector<PointNormal> to_cgal(const PointCloud& c) {
  std::vector<PointNormal> out(static_cast<std::size_t>(c.n_points()));
  for (Eigen::Index i = 0; i < c.n_points(); ++i) {
    Vector n = CGAL::NULL_VECTOR;
    if (c.has_normals()) {
      const Eigen::Vector3d v = c.N.row(i).transpose().normalized();
      n = Vector(v.x(), v.y(), v.z());
    }
    out[static_cast<std::size_t>(i)] = {Point(c.P(i, 0), c.P(i, 1), c.P(i, 2)), n};
  }
  return out;
}

void check_cloud(const PointCloud& cloud, int k, const std::string& who) {
  validate(cloud, who + ": cloud");
  if (cloud.n_points() == 0) throw InvalidInput(who + ": the cloud is empty (0 points)");
  if (cloud.n_points() < k) {
    throw InvalidInput(who + ": the cloud has " + std::to_string(cloud.n_points()) + " points, fewer than k = " +
                       std::to_string(k) + " neighbours");
  }
}

// Every normal of the cloud non-zero (throws naming the first zero one).
void check_normals_nonzero(const PointCloud& cloud, const std::string& who) {
  for (Eigen::Index i = 0; i < cloud.N.rows(); ++i) {
    if (!(cloud.N.row(i).squaredNorm() > 0)) {
      throw InvalidInput(who + ": the normal of point " + std::to_string(i) + " has zero length");
    }
  }
}

// CGAL preconditions (compiled in) throw CGAL::Precondition_exception, a std::logic_error.
template <class F>
void call_cgal(const std::string& who, F&& f) {
  try {
    f();
  } catch (const std::logic_error& e) {
    throw DependencyError(who + ": CGAL failed: " + e.what());
  }
}

}  // namespace

std::string_view to_string(SmoothMethod m) {
  switch (m) {
    case SmoothMethod::None: return "none";
    case SmoothMethod::Jet: return "jet";
    case SmoothMethod::Bilateral: return "bilateral";
  }
  return "?";
}

bool parse_smooth_method(std::string_view text, SmoothMethod& m) {
  for (SmoothMethod c : {SmoothMethod::None, SmoothMethod::Jet, SmoothMethod::Bilateral})
    if (text == to_string(c)) {
      m = c;
      return true;
    }
  return false;
}

std::string_view to_string(NormalMethod m) {
  switch (m) {
    case NormalMethod::Keep: return "keep";
    case NormalMethod::Jet: return "jet";
    case NormalMethod::Pca: return "pca";
  }
  return "?";
}

bool parse_normal_method(std::string_view text, NormalMethod& m) {
  for (NormalMethod c : {NormalMethod::Keep, NormalMethod::Jet, NormalMethod::Pca})
    if (text == to_string(c)) {
      m = c;
      return true;
    }
  return false;
}

std::string_view to_string(NormalOrientation o) {
  switch (o) {
    case NormalOrientation::Auto: return "auto";
    case NormalOrientation::Existing: return "existing";
    case NormalOrientation::Mst: return "mst";
  }
  return "?";
}

bool parse_normal_orientation(std::string_view text, NormalOrientation& o) {
  for (NormalOrientation c : {NormalOrientation::Auto, NormalOrientation::Existing, NormalOrientation::Mst})
    if (text == to_string(c)) {
      o = c;
      return true;
    }
  return false;
}

void check_options(const SmoothOptions& o) {
  if (o.method != SmoothMethod::None && o.method != SmoothMethod::Jet && o.method != SmoothMethod::Bilateral)
    throw InvalidInput("SmoothOptions::method is not none, jet or bilateral");
  if (o.k < 3) throw InvalidInput("SmoothOptions::k must be an integer >= 3, got " + std::to_string(o.k));
  if (!(std::isfinite(o.radius_mm) && o.radius_mm >= 0))
    throw InvalidInput("SmoothOptions::radius_mm must be a finite number >= 0, got " + number(o.radius_mm));
  if (o.jet_degree < 1 || o.jet_degree > 4)
    throw InvalidInput("SmoothOptions::jet_degree must be an integer in [1, 4], got " + std::to_string(o.jet_degree));
  if (o.method == SmoothMethod::Jet && o.k < jet_coefficients(o.jet_degree)) {
    throw InvalidInput("SmoothOptions::k must be >= " + std::to_string(jet_coefficients(o.jet_degree)) +
                       " (the coefficients of a degree-" + std::to_string(o.jet_degree) + " jet) for jet smoothing, got " +
                       std::to_string(o.k));
  }
  if (!(std::isfinite(o.sharpness_angle_deg) && o.sharpness_angle_deg > 0 && o.sharpness_angle_deg < 90))
    throw InvalidInput("SmoothOptions::sharpness_angle_deg must be a number in (0, 90) [deg], got " +
                       number(o.sharpness_angle_deg));
  if (o.iterations < 1 || o.iterations > 100)
    throw InvalidInput("SmoothOptions::iterations must be an integer in [1, 100], got " + std::to_string(o.iterations));
}

void check_options(const NormalOptions& o) {
  if (o.method != NormalMethod::Keep && o.method != NormalMethod::Jet && o.method != NormalMethod::Pca)
    throw InvalidInput("NormalOptions::method is not keep, jet or pca");
  if (o.orientation != NormalOrientation::Auto && o.orientation != NormalOrientation::Existing &&
      o.orientation != NormalOrientation::Mst)
    throw InvalidInput("NormalOptions::orientation is not auto, existing or mst");
  if (o.k < 3) throw InvalidInput("NormalOptions::k must be an integer >= 3, got " + std::to_string(o.k));
  if (o.method == NormalMethod::Jet && o.k < jet_coefficients(2))
    throw InvalidInput("NormalOptions::k must be >= 6 (the coefficients of a degree-2 jet) for jet normals, got " +
                       std::to_string(o.k));
}

SmoothResult smooth_point_cloud(const PointCloud& cloud, const SmoothOptions& o) {
  const auto start = Clock::now();
  const std::string who = "recon::smooth_point_cloud";
  check_options(o);
  check_cloud(cloud, o.k, who);
  const bool bilateral = o.method == SmoothMethod::Bilateral;
  if (bilateral) {
    if (!cloud.has_normals())
      throw InvalidInput(who + ": bilateral smoothing needs oriented normals and the cloud has none (estimate them first)");
    check_normals_nonzero(cloud, who);
  }

  SmoothResult r;
  r.n_input = cloud.n_points();
  r.cloud = cloud;
  r.displacement_mm = Eigen::VectorXd::Zero(cloud.n_points());
  if (o.method == SmoothMethod::None) {
    r.time_s = seconds_since(start);
    return r;
  }

  std::vector<PointNormal> points = to_cgal(cloud);
  // With a radius: every neighbour within it, at most k (CGAL's count; k is then a cap).
  const unsigned int k = static_cast<unsigned int>(o.k);
  const auto params = CGAL::parameters::point_map(PointMap()).normal_map(NormalMap()).neighbor_radius(o.radius_mm);
  for (int it = 0; it < o.iterations; ++it) {
    call_cgal(who, [&] {
      if (bilateral) {
        const double mean_sq = CGAL::bilateral_smooth_point_set<Concurrency>(
            points, k, params.sharpness_angle(o.sharpness_angle_deg));
        r.iteration_mean_sq_move_mm2.push_back(mean_sq);
      } else {
        CGAL::jet_smooth_point_set<Concurrency>(
            points, k,
            CGAL::parameters::point_map(PointMap())
                .neighbor_radius(o.radius_mm)
                .degree_fitting(static_cast<unsigned int>(o.jet_degree))
                .degree_monge(static_cast<unsigned int>(o.jet_degree)));
      }
    });
  }

  double sum = 0, sum_sq = 0, normal_angle_sum = 0;
  for (std::size_t i = 0; i < points.size(); ++i) {
    const Eigen::Index row = static_cast<Eigen::Index>(i);
    const Point& p = points[i].first;
    const Eigen::Vector3d moved(p.x(), p.y(), p.z());
    if (!moved.allFinite()) {
      throw InvalidInput(who + ": " + std::string(to_string(o.method)) + " smoothing gave a non-finite position at point " +
                         std::to_string(i) + " (a neighbourhood of coincident points?)");
    }
    const double d = (moved - cloud.P.row(row).transpose()).norm();
    r.cloud.P.row(row) = moved.transpose();
    r.displacement_mm[row] = d;
    if (d > 1e-9) ++r.n_moved;
    sum += d;
    sum_sq += d * d;
    r.max_displacement_mm = std::max(r.max_displacement_mm, d);
    if (bilateral) {
      const Vector& n = points[i].second;
      Eigen::Vector3d v(n.x(), n.y(), n.z());
      if (!(v.allFinite() && v.squaredNorm() > 0)) {
        throw InvalidInput(who + ": bilateral smoothing gave a non-finite normal at point " + std::to_string(i));
      }
      v.normalize();
      const double c = std::clamp(v.dot(cloud.N.row(row).normalized()), -1.0, 1.0);
      normal_angle_sum += std::acos(c) * 180.0 / kPi;
      r.cloud.N.row(row) = v.transpose();
    }
  }
  const double n = static_cast<double>(points.size());
  r.mean_displacement_mm = sum / n;
  r.rms_displacement_mm = std::sqrt(sum_sq / n);
  if (bilateral) r.mean_normal_change_deg = normal_angle_sum / n;
  r.time_s = seconds_since(start);
  return r;
}

NormalResult estimate_normals(const PointCloud& cloud, const NormalOptions& o) {
  const auto start = Clock::now();
  const std::string who = "recon::estimate_normals";
  check_options(o);
  check_cloud(cloud, o.method == NormalMethod::Keep ? 1 : o.k, who);
  const bool had = cloud.has_normals();
  if (had) check_normals_nonzero(cloud, who);
  if (o.method == NormalMethod::Keep && !had)
    throw InvalidInput(who + ": NormalOptions::method keep needs normals and the cloud has none (use jet or pca)");
  NormalOrientation orientation = o.orientation;
  if (orientation == NormalOrientation::Auto) orientation = had ? NormalOrientation::Existing : NormalOrientation::Mst;
  if (o.method != NormalMethod::Keep && orientation == NormalOrientation::Existing && !had)
    throw InvalidInput(who + ": NormalOptions::orientation existing needs normals to agree with and the cloud has none (use mst)");

  NormalResult r;
  r.n_input = cloud.n_points();
  r.cloud = cloud;
  const std::size_t n = static_cast<std::size_t>(cloud.n_points());
  Points3 normals(cloud.n_points(), 3);
  if (o.method == NormalMethod::Keep) {
    for (Eigen::Index i = 0; i < cloud.n_points(); ++i) normals.row(i) = cloud.N.row(i).normalized();
  } else {
    // (point, normal, input index): mst_orient_normals reorders the range.
    using Entry = std::tuple<Point, Vector, std::size_t>;
    using EPoint = CGAL::Nth_of_tuple_property_map<0, Entry>;
    using ENormal = CGAL::Nth_of_tuple_property_map<1, Entry>;
    std::vector<Entry> points(n);
    for (std::size_t i = 0; i < n; ++i) {
      const Eigen::Index row = static_cast<Eigen::Index>(i);
      points[i] = Entry(Point(cloud.P(row, 0), cloud.P(row, 1), cloud.P(row, 2)), CGAL::NULL_VECTOR, i);
    }
    const unsigned int k = static_cast<unsigned int>(o.k);
    const auto params = CGAL::parameters::point_map(EPoint()).normal_map(ENormal());
    call_cgal(who, [&] {
      if (o.method == NormalMethod::Jet) {
        CGAL::jet_estimate_normals<Concurrency>(points, k, params.degree_fitting(2));
      } else {
        CGAL::pca_estimate_normals<Concurrency>(points, k, params);
      }
    });
    std::vector<bool> unoriented(n, false);
    if (orientation == NormalOrientation::Mst) {
      std::vector<Entry>::iterator first_unoriented;
      call_cgal(who, [&] { first_unoriented = CGAL::mst_orient_normals(points, k, params); });
      for (auto it = first_unoriented; it != points.end(); ++it) unoriented[std::get<2>(*it)] = true;
      r.n_unoriented = static_cast<std::int64_t>(points.end() - first_unoriented);
    }
    for (const Entry& e : points) {
      const Vector& v = std::get<1>(e);
      Eigen::Vector3d m(v.x(), v.y(), v.z());
      const std::size_t i = std::get<2>(e);
      if (!(m.allFinite() && m.squaredNorm() > 0)) {
        throw InvalidInput(who + ": no normal could be fitted at point " + std::to_string(i) +
                           " (its k = " + std::to_string(o.k) + " neighbours are coincident or collinear)");
      }
      m.normalize();
      const Eigen::Index row = static_cast<Eigen::Index>(i);
      if (orientation == NormalOrientation::Existing && m.dot(cloud.N.row(row).transpose()) < 0) m = -m;
      normals.row(row) = m.transpose();
    }
    if (r.n_unoriented > 0) {
      r.diagnostics.push_back({"recon.normals.unoriented",
                               std::to_string(r.n_unoriented) + " of " + std::to_string(n) +
                                   " normals were not reached by the minimum spanning tree (k = " + std::to_string(o.k) +
                                   "; a separate component?) and keep an arbitrary orientation"});
    }
  }
  if (o.outward) {
    const Eigen::RowVector3d c = cloud.P.colwise().mean();
    double flux = 0;
    for (Eigen::Index i = 0; i < cloud.n_points(); ++i) flux += normals.row(i).dot(cloud.P.row(i) - c);
    if (flux < 0) {
      normals = -normals;
      r.flipped_outward = true;
    }
  }
  if (had) {
    double sum = 0;
    for (Eigen::Index i = 0; i < cloud.n_points(); ++i) {
      const double c = std::abs(normals.row(i).dot(cloud.N.row(i).normalized()));
      const double deg = std::acos(std::min(1.0, c)) * 180.0 / kPi;
      sum += deg;
      if (deg > 30) ++r.n_changed_over_30_deg;
    }
    r.mean_change_deg = sum / static_cast<double>(cloud.n_points());
  } else {
    r.mean_change_deg = std::nan("");
  }
  r.cloud.N = normals;
  r.time_s = seconds_since(start);
  return r;
}

}  // namespace osteon::recon
