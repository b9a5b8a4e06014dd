#include "osteon/sim/virtual_scanner.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <string>

#include "detail/ray_caster.h"
#include "detail/surface_geometry.h"
#include "osteon/core/error.h"
#include "osteon/core/rng.h"
#include "osteon/core/topology.h"
#include "osteon/core/units.h"
#include "osteon/core/validate.h"
#include "osteon/sim/analytic_shapes.h"

namespace osteon::sim {
namespace {

constexpr double kPi = 3.14159265358979323846264338327950288;
// Rays are cast in fixed blocks of ray ids; blocks (not threads) own their output, so the
// concatenation in block order is the same whatever the scheduling.
constexpr std::int64_t kRaysPerBlock = 4096;
// Blob meshes: icosphere level 3 (1280 triangles) is smooth at blob size and cheap to trace.
constexpr int kBlobSubdivisionLevel = 3;
// Domain separation of the pass-frame RNG from the per-ray streams rng_for(seed, ray_id).
constexpr std::uint64_t kPassFrameDomain = 0x7061737366726D65ull;  // "passfrme"

std::string num(double value) {
  char text[64];
  std::snprintf(text, sizeof text, "%.17g", value);
  return text;
}

[[noreturn]] void bad_option(const std::string& name, const std::string& rule, const std::string& got) {
  throw InvalidInput("ScanSimOptions::" + name + " must be " + rule + ", got " + got);
}

void require(bool ok, const char* name, const char* rule, double value) {
  if (!ok) bad_option(name, rule, num(value));
}

[[noreturn]] void too_many_rays(const ScanSimOptions& o, int pass, double n_rays) {
  throw InvalidInput("ScanSimOptions::max_rays_per_pass (" + std::to_string(o.max_rays_per_pass) +
                     ") exceeded: spacing_mm = " + num(o.spacing_mm) + " would cast at least " +
                     num(std::floor(n_rays)) + " rays in pass " + std::to_string(pass + 1) +
                     "; raise spacing_mm or max_rays_per_pass");
}

Eigen::Vector3d row3(const Points3& P, Eigen::Index i) {
  return P.row(i).transpose();
}

// The rotation about the table's x axis (the bone's long axis) by angle_rad.
Eigen::Matrix3d rotation_about_x(double angle_rad) {
  return Eigen::AngleAxisd(angle_rad, Eigen::Vector3d::UnitX()).toRotationMatrix();
}

// A uniformly distributed rotation (Shoemake, "Uniform random rotations", Graphics Gems III,
// 1992) and a translation uniform in [-T, T]^3, from the pass's own stream.
Eigen::Isometry3d random_rigid_motion(std::uint64_t seed, int pass, double max_translation_mm) {
  Rng rng = rng_for(splitmix64(seed ^ kPassFrameDomain), static_cast<std::uint64_t>(pass));
  const double u1 = rng.uniform01(), u2 = rng.uniform01(), u3 = rng.uniform01();
  const double a = std::sqrt(1 - u1), b = std::sqrt(u1);
  const Eigen::Quaterniond q(b * std::cos(2 * kPi * u3), a * std::sin(2 * kPi * u2),
                             a * std::cos(2 * kPi * u2), b * std::sin(2 * kPi * u3));
  Eigen::Isometry3d motion = Eigen::Isometry3d::Identity();
  motion.linear() = q.normalized().toRotationMatrix();
  for (int k = 0; k < 3; ++k) motion.translation()[k] = rng.uniform(-max_translation_mm, max_translation_mm);
  return motion;
}

TriMesh transformed(const TriMesh& mesh, const Eigen::Isometry3d& dst_from_src) {
  TriMesh out;
  out.F = mesh.F;
  out.V.resize(mesh.V.rows(), 3);
  for (Eigen::Index i = 0; i < mesh.V.rows(); ++i) {
    out.V.row(i) = (dst_from_src * row3(mesh.V, i)).transpose();
  }
  if (mesh.has_normals()) {
    out.N.resize(mesh.N.rows(), 3);
    for (Eigen::Index i = 0; i < mesh.N.rows(); ++i) {
      out.N.row(i) = (dst_from_src.linear() * row3(mesh.N, i)).transpose();
    }
  }
  return out;
}

// One scene object as the rays see it, in the table frame.
struct SceneObject {
  TriMesh mesh;              // V in the table frame; N = unit vertex normals (empty: use the face normal)
  std::uint8_t surface = 0;  // ScanLabel of its hits (bone, slab, plasticine)
};

// Where a pass's blobs go: under the bone at fixed fractions of its length along x, each at
// the lowest bone vertex of its slice |x - x_i| <= blob radius (ties: lowest vertex index).
std::vector<Blob> place_blobs(const Points3& W, const ScanSimOptions& o) {
  std::vector<Blob> blobs;
  if (o.n_blobs == 0) return blobs;
  const double x_min = W.col(0).minCoeff(), x_max = W.col(0).maxCoeff();
  for (int i = 0; i < o.n_blobs; ++i) {
    // One blob: the middle; several: spread over the central 60% of the length, where a bone
    // resting on its blobs is stable and the ends stay free to be scanned.
    const double fraction = o.n_blobs == 1 ? 0.5 : 0.2 + 0.6 * i / (o.n_blobs - 1);
    const double x_target = x_min + fraction * (x_max - x_min);
    Eigen::Index best = -1, nearest = 0;
    for (Eigen::Index v = 0; v < W.rows(); ++v) {
      const double dx = std::abs(W(v, 0) - x_target);
      if (dx < std::abs(W(nearest, 0) - x_target)) nearest = v;
      if (dx <= o.blob_radius_mm && (best < 0 || W(v, 2) < W(best, 2))) best = v;
    }
    if (best < 0) best = nearest;
    const double h = W(best, 2);  // >= gap_mm: height of the bone above the slab there
    Blob blob;
    blob.centre_table_mm = Eigen::Vector3d(W(best, 0), W(best, 1), 0.5 * h);
    // From z = -embed (pressed into the slab) to z = h + embed (pressed into the bone), and
    // never taller than wide: a lump of plasticine under a high part of the bone spreads out.
    const double c = 0.5 * h + o.blob_embed_mm;
    const double a = std::max(o.blob_radius_mm, c);
    blob.semi_axes_mm = Eigen::Vector3d(a, a, c);
    blobs.push_back(std::move(blob));
  }
  return blobs;
}

TriMesh blob_mesh_table(const Blob& blob) {
  TriMesh mesh = make_spheroid(blob.semi_axes_mm.x(), blob.semi_axes_mm.z(), kBlobSubdivisionLevel);
  mesh.V.rowwise() += blob.centre_table_mm.transpose();
  return mesh;
}

// Which part of a view's target plane is scanned: the image of bone and blobs grown by the
// band width, on a grid of square cells.
struct ImageMask {
  double u0 = 0, v0 = 0, cell = 1;
  std::int64_t n_u = 0, n_v = 0;
  std::vector<std::uint8_t> on;  // n_v rows of n_u cells

  bool contains(double u, double v) const {
    const double fu = std::floor((u - u0) / cell), fv = std::floor((v - v0) / cell);
    if (fu < 0 || fv < 0 || fu >= static_cast<double>(n_u) || fv >= static_cast<double>(n_v)) return false;
    return on[static_cast<std::size_t>(static_cast<std::int64_t>(fv) * n_u +
                                       static_cast<std::int64_t>(fu))] != 0;
  }
};

struct View {
  Eigen::Vector3d eye;  // table frame [mm]
  Eigen::Vector3d centre, u_axis, v_axis;
  double u_min = 0, v_min = 0;    // position of grid ray (0, 0) on the target plane
  std::int64_t n_u = 0, n_v = 0;  // grid columns and rows
  std::int64_t first_ray = 0;     // global id of ray (0, 0)
  ImageMask mask;                 // only rays through the mask are cast
  std::int64_t n_grid() const { return n_u * n_v; }
};

// Squared Euclidean distance transform of one line (Felzenszwalb and Huttenlocher, "Distance
// transforms of sampled functions", Theory of Computing 8, 2012): d[q] = min_p (q - p)^2 + f[p].
void distance_transform_1d(const std::vector<double>& f, std::vector<double>& d, std::vector<std::int64_t>& v,
                           std::vector<double>& z) {
  const auto n = static_cast<std::int64_t>(f.size());
  constexpr double kInf = std::numeric_limits<double>::infinity();
  std::int64_t k = 0;
  v[0] = 0;
  z[0] = -kInf;
  z[1] = kInf;
  auto sq = [](std::int64_t x) { return static_cast<double>(x) * static_cast<double>(x); };
  for (std::int64_t q = 1; q < n; ++q) {
    double s = 0;
    while (true) {
      const std::int64_t p = v[static_cast<std::size_t>(k)];
      s = ((f[static_cast<std::size_t>(q)] + sq(q)) - (f[static_cast<std::size_t>(p)] + sq(p))) /
          (2.0 * static_cast<double>(q - p));
      if (s > z[static_cast<std::size_t>(k)] || k == 0) break;
      --k;
    }
    ++k;
    v[static_cast<std::size_t>(k)] = q;
    z[static_cast<std::size_t>(k)] = s;
    z[static_cast<std::size_t>(k + 1)] = kInf;
  }
  k = 0;
  for (std::int64_t q = 0; q < n; ++q) {
    while (z[static_cast<std::size_t>(k + 1)] < static_cast<double>(q)) ++k;
    const std::int64_t p = v[static_cast<std::size_t>(k)];
    d[static_cast<std::size_t>(q)] = sq(q - p) + f[static_cast<std::size_t>(p)];
  }
}

// The mask of one view: rasterise the projected triangles of `objects` (bone and blobs) on
// square cells of at least min_cell, then keep every cell within band_mm of them (exact
// Euclidean distance transform, plus one cell so that the rasterisation can only err on the
// generous side). Cells grow so that the mask never exceeds about 4000 x 4000 cells (bounded
// memory even for a mesh in the wrong unit).
ImageMask build_mask(const View& view, const std::vector<const TriMesh*>& objects, double band_mm,
                     double min_cell) {
  const Eigen::Vector3d w = view.u_axis.cross(view.v_axis);  // from the eye into the scene
  const double plane = (view.centre - view.eye).dot(w);
  std::vector<std::vector<Eigen::Vector2d>> projected;
  double u_lo = std::numeric_limits<double>::infinity(), u_hi = -u_lo, v_lo = u_lo, v_hi = -u_lo;
  for (const TriMesh* mesh : objects) {
    std::vector<Eigen::Vector2d> uv(static_cast<std::size_t>(mesh->V.rows()));
    for (Eigen::Index i = 0; i < mesh->V.rows(); ++i) {
      const Eigen::Vector3d X = row3(mesh->V, i) - view.eye;
      const Eigen::Vector3d Y = view.eye + (plane / X.dot(w)) * X - view.centre;
      uv[static_cast<std::size_t>(i)] = Eigen::Vector2d(Y.dot(view.u_axis), Y.dot(view.v_axis));
      u_lo = std::min(u_lo, uv[static_cast<std::size_t>(i)].x());
      u_hi = std::max(u_hi, uv[static_cast<std::size_t>(i)].x());
      v_lo = std::min(v_lo, uv[static_cast<std::size_t>(i)].y());
      v_hi = std::max(v_hi, uv[static_cast<std::size_t>(i)].y());
    }
    projected.push_back(std::move(uv));
  }
  const double cell = std::max(min_cell, (std::max(u_hi - u_lo, v_hi - v_lo) + 2 * band_mm) / 4000);
  const double pad = band_mm + 2 * cell;
  ImageMask mask;
  mask.cell = cell;
  mask.u0 = u_lo - pad;
  mask.v0 = v_lo - pad;
  mask.n_u = static_cast<std::int64_t>(std::ceil((u_hi - u_lo + 2 * pad) / cell)) + 1;
  mask.n_v = static_cast<std::int64_t>(std::ceil((v_hi - v_lo + 2 * pad) / cell)) + 1;
  std::vector<std::uint8_t> covered(static_cast<std::size_t>(mask.n_u * mask.n_v), 0);
  auto cell_of = [&](double value, double origin) {
    return static_cast<std::int64_t>(std::floor((value - origin) / cell));
  };
  for (std::size_t m = 0; m < objects.size(); ++m) {
    const TriMesh& mesh = *objects[m];
    const auto& uv = projected[m];
    for (Eigen::Index f = 0; f < mesh.F.rows(); ++f) {
      const Eigen::Vector2d a = uv[static_cast<std::size_t>(mesh.F(f, 0))],
                            b = uv[static_cast<std::size_t>(mesh.F(f, 1))],
                            c = uv[static_cast<std::size_t>(mesh.F(f, 2))];
      const std::int64_t i0 = cell_of(std::min({a.x(), b.x(), c.x()}), mask.u0);
      const std::int64_t i1 = cell_of(std::max({a.x(), b.x(), c.x()}), mask.u0);
      const std::int64_t j0 = cell_of(std::min({a.y(), b.y(), c.y()}), mask.v0);
      const std::int64_t j1 = cell_of(std::max({a.y(), b.y(), c.y()}), mask.v0);
      const bool small = (i1 - i0) <= 1 && (j1 - j0) <= 1;
      auto edge = [](const Eigen::Vector2d& p, const Eigen::Vector2d& q, const Eigen::Vector2d& r) {
        return (q.x() - p.x()) * (r.y() - p.y()) - (q.y() - p.y()) * (r.x() - p.x());
      };
      for (std::int64_t j = j0; j <= j1; ++j) {
        for (std::int64_t i = i0; i <= i1; ++i) {
          bool inside = small;
          if (!inside) {
            const Eigen::Vector2d p(mask.u0 + (static_cast<double>(i) + 0.5) * cell,
                                    mask.v0 + (static_cast<double>(j) + 0.5) * cell);
            const double e0 = edge(a, b, p), e1 = edge(b, c, p), e2 = edge(c, a, p);
            inside = (e0 >= 0 && e1 >= 0 && e2 >= 0) || (e0 <= 0 && e1 <= 0 && e2 <= 0);
          }
          if (inside) covered[static_cast<std::size_t>(j * mask.n_u + i)] = 1;
        }
      }
      for (const Eigen::Vector2d& corner : {a, b, c}) {
        covered[static_cast<std::size_t>(cell_of(corner.y(), mask.v0) * mask.n_u +
                                         cell_of(corner.x(), mask.u0))] = 1;
      }
    }
  }
  // Squared distance in cells to the nearest covered cell: rows, then columns. A finite "far"
  // value keeps the arithmetic exact (grids are far smaller than 1e6 cells a side).
  constexpr double kFar = 1e12;
  const auto nu = static_cast<std::size_t>(mask.n_u), nv = static_cast<std::size_t>(mask.n_v);
  std::vector<double> dist(nu * nv);
  const std::size_t longest = std::max(nu, nv);
  std::vector<double> f(longest), d(longest), z(longest + 1);
  std::vector<std::int64_t> hull(longest);
  f.resize(nu);
  d.resize(nu);
  for (std::size_t j = 0; j < nv; ++j) {
    for (std::size_t i = 0; i < nu; ++i) f[i] = covered[j * nu + i] ? 0 : kFar;
    distance_transform_1d(f, d, hull, z);
    for (std::size_t i = 0; i < nu; ++i) dist[j * nu + i] = d[i];
  }
  f.resize(nv);
  d.resize(nv);
  for (std::size_t i = 0; i < nu; ++i) {
    for (std::size_t j = 0; j < nv; ++j) f[j] = dist[j * nu + i];
    distance_transform_1d(f, d, hull, z);
    for (std::size_t j = 0; j < nv; ++j) dist[j * nu + i] = d[j];
  }
  const double limit_cells = band_mm / cell + 1;
  mask.on.resize(nu * nv);
  for (std::size_t c = 0; c < nu * nv; ++c) mask.on[c] = dist[c] <= limit_cells * limit_cells;
  return mask;
}

// A scan point before it is moved to the pass frame.
struct Hit {
  std::uint64_t ray_id = 0;
  Eigen::Vector3d p_true, p, n;  // table frame
  double offset_mm = 0;
  std::int32_t source_face = -1;
  std::uint8_t surface = 0, label = 0;
};

struct BlockResult {
  std::vector<Hit> hits;
  std::int64_t cast = 0, missed = 0, grazing = 0;
};

// The along-beam noise of one ray and, with probability outlier_fraction, its outlier push.
// The draws come from the ray's own stream only.
struct BeamOffset {
  double offset_mm;
  bool outlier;
};
BeamOffset draw_beam_offset(std::uint64_t seed, std::uint64_t ray_id, const ScanSimOptions& o) {
  Rng rng = rng_for(seed, ray_id);
  double z = rng.normal();
  // Rejection keeps the shape of the normal inside the bounds (clamping would pile mass at them).
  while (!(std::abs(z) <= o.noise_truncation_sigmas)) z = rng.normal();
  double offset = o.noise_sigma_mm * z;
  const bool outlier = rng.uniform01() < o.outlier_fraction;
  if (outlier) {
    const double magnitude = rng.uniform(o.outlier_min_offset_mm, o.outlier_max_offset_mm);
    offset += rng.uniform01() < 0.5 ? -magnitude : magnitude;
  }
  return {offset, outlier};
}

void cast_block(const View& view, std::int64_t begin, std::int64_t end, const std::vector<SceneObject>& scene,
                const detail::RayCaster& caster, const ScanSimOptions& o, double cos_max_incidence,
                BlockResult& out) {
  const float origin_f[3] = {static_cast<float>(view.eye.x()), static_cast<float>(view.eye.y()),
                             static_cast<float>(view.eye.z())};
  // The beam is the float ray Embree traces, widened back to double.
  const Eigen::Vector3d o_ray(origin_f[0], origin_f[1], origin_f[2]);
  const double spacing = o.spacing_mm;
  for (std::int64_t local = begin; local < end; ++local) {
    const std::int64_t row = local / view.n_u, col = local % view.n_u;
    const double u = view.u_min + static_cast<double>(col) * spacing,
                 v = view.v_min + static_cast<double>(row) * spacing;
    if (!view.mask.contains(u, v)) continue;
    ++out.cast;
    const Eigen::Vector3d target = view.centre + u * view.u_axis + v * view.v_axis;
    const Eigen::Vector3d d0 = (target - view.eye).normalized();
    const float dir_f[3] = {static_cast<float>(d0.x()), static_cast<float>(d0.y()),
                            static_cast<float>(d0.z())};
    const detail::RayHit hit = caster.first_hit(origin_f, dir_f);
    if (hit.geometry < 0) {
      ++out.missed;
      continue;
    }
    const Eigen::Vector3d d = Eigen::Vector3d(dir_f[0], dir_f[1], dir_f[2]).normalized();
    const SceneObject& object = scene[static_cast<std::size_t>(hit.geometry)];
    const auto tri = object.mesh.F.row(hit.triangle);
    const Eigen::Vector3d a = row3(object.mesh.V, tri[0]), b = row3(object.mesh.V, tri[1]),
                          c = row3(object.mesh.V, tri[2]);
    const Eigen::Vector3d e1 = b - a, e2 = c - a;
    const Eigen::Vector3d face_n = e1.cross(e2).normalized();
    const double cos_incidence = face_n.dot(d);
    if (!(std::abs(cos_incidence) >= cos_max_incidence)) {
      ++out.grazing;
      continue;
    }
    // Moeller-Trumbore in double on the triangle Embree found: the noise-free hit lies on the
    // double-precision beam and on the double-precision triangle's plane.
    const Eigen::Vector3d pvec = d.cross(e2);
    const double inv_det = 1.0 / e1.dot(pvec);
    const Eigen::Vector3d tvec = o_ray - a;
    const Eigen::Vector3d qvec = tvec.cross(e1);
    const double t = e2.dot(qvec) * inv_det;
    double bu = tvec.dot(pvec) * inv_det, bv = d.dot(qvec) * inv_det;
    // The float ray can fall a rounding error outside the double triangle: clamp the
    // barycentrics used for the normal (the point itself stays on the beam).
    bu = std::max(bu, 0.0);
    bv = std::max(bv, 0.0);
    double bw = std::max(1.0 - bu - bv, 0.0);
    const double sum = bu + bv + bw;
    bu /= sum;
    bv /= sum;
    bw /= sum;

    Hit h;
    h.ray_id = static_cast<std::uint64_t>(view.first_ray + local);
    h.p_true = o_ray + t * d;
    // A ray meets a closed surface's front side first; back faces are seen only through the
    // holes of an open mesh. The normal is put on the scanner's side of the hit triangle.
    const double side = cos_incidence < 0 ? 1.0 : -1.0;
    Eigen::Vector3d n = face_n;
    if (object.mesh.has_normals()) {
      const Eigen::Vector3d interpolated = bw * row3(object.mesh.N, tri[0]) +
                                           bu * row3(object.mesh.N, tri[1]) +
                                           bv * row3(object.mesh.N, tri[2]);
      // Only where the vertex normals agree with the triangle's side: a badly oriented input
      // mesh then falls back to the face normal instead of reporting a reversed one.
      if (interpolated.dot(face_n) > 1e-12) n = interpolated.normalized();
    }
    h.n = side * n;
    const BeamOffset beam = draw_beam_offset(o.seed, h.ray_id, o);
    h.offset_mm = beam.offset_mm;
    h.p = h.p_true + beam.offset_mm * d;
    h.surface = object.surface;
    h.label = beam.outlier ? static_cast<std::uint8_t>(ScanLabel::Outlier) : object.surface;
    h.source_face = object.surface == static_cast<std::uint8_t>(ScanLabel::Bone) ? hit.triangle : -1;
    out.hits.push_back(h);
  }
}

struct PassScene {
  std::vector<SceneObject> objects;  // bone, slab, blobs (in this order: geometry ids)
  std::vector<Blob> blobs;
  Eigen::Vector3d box_min, box_max;  // scanned box in the table frame
};

}  // namespace

std::string_view to_string(ScanLabel label) {
  switch (label) {
    case ScanLabel::Bone:
      return "bone";
    case ScanLabel::Slab:
      return "slab";
    case ScanLabel::Plasticine:
      return "plasticine";
    case ScanLabel::Outlier:
      return "outlier";
  }
  return "unknown";
}

void check_options(const ScanSimOptions& o) {
  if (o.n_passes < 1 || o.n_passes > 64) bad_option("n_passes", "in [1, 64]", std::to_string(o.n_passes));
  require(std::isfinite(o.spacing_mm) && o.spacing_mm > 0, "spacing_mm", "a finite number > 0", o.spacing_mm);
  require(std::isfinite(o.noise_sigma_mm) && o.noise_sigma_mm >= 0, "noise_sigma_mm", "a finite number >= 0",
          o.noise_sigma_mm);
  // At least 1: the rejection sampler then accepts 68% of draws or more (a bound near 0
  // would make it loop almost forever).
  require(o.noise_truncation_sigmas >= 1, "noise_truncation_sigmas", ">= 1 (+infinity for no truncation)",
          o.noise_truncation_sigmas);
  require(o.outlier_fraction >= 0 && o.outlier_fraction <= 1, "outlier_fraction", "in [0, 1]",
          o.outlier_fraction);
  require(std::isfinite(o.outlier_min_offset_mm) && o.outlier_min_offset_mm > 0, "outlier_min_offset_mm",
          "a finite number > 0", o.outlier_min_offset_mm);
  require(std::isfinite(o.outlier_max_offset_mm) && o.outlier_max_offset_mm >= o.outlier_min_offset_mm,
          "outlier_max_offset_mm", "finite and >= outlier_min_offset_mm", o.outlier_max_offset_mm);
  require(o.max_incidence_rad > 0 && o.max_incidence_rad < kPi / 2, "max_incidence_rad", "in (0, pi/2)",
          o.max_incidence_rad);
  require(std::isfinite(o.standoff_mm) && o.standoff_mm > 0, "standoff_mm", "a finite number > 0",
          o.standoff_mm);
  if (o.view_elevations_rad.empty()) bad_option("view_elevations_rad", "non-empty", "an empty list");
  for (std::size_t i = 0; i < o.view_elevations_rad.size(); ++i) {
    const double e = o.view_elevations_rad[i];
    if (!(e > 0 && e <= kPi / 2)) {
      bad_option("view_elevations_rad[" + std::to_string(i) + "]", "in (0, pi/2]", num(e));
    }
  }
  if (o.azimuths_per_elevation < 1 || o.azimuths_per_elevation > 360) {
    bad_option("azimuths_per_elevation", "in [1, 360]", std::to_string(o.azimuths_per_elevation));
  }
  require(std::isfinite(o.gap_mm) && o.gap_mm > 0, "gap_mm", "a finite number > 0", o.gap_mm);
  if (o.n_blobs < 0 || o.n_blobs > 16) bad_option("n_blobs", "in [0, 16]", std::to_string(o.n_blobs));
  require(std::isfinite(o.blob_radius_mm) && o.blob_radius_mm > 0, "blob_radius_mm", "a finite number > 0",
          o.blob_radius_mm);
  require(o.blob_embed_mm >= 0 && o.blob_embed_mm < o.gap_mm, "blob_embed_mm", "in [0, gap_mm)",
          o.blob_embed_mm);
  require(std::isfinite(o.slab_margin_mm) && o.slab_margin_mm >= 0, "slab_margin_mm", "a finite number >= 0",
          o.slab_margin_mm);
  require(std::isfinite(o.max_pass_translation_mm) && o.max_pass_translation_mm >= 0,
          "max_pass_translation_mm", "a finite number >= 0", o.max_pass_translation_mm);
  if (o.max_rays_per_pass <= 0) bad_option("max_rays_per_pass", "> 0", std::to_string(o.max_rays_per_pass));
}

ScanSimResult simulate_scan(const TriMesh& bone_in, const ScanSimOptions& o, const LandmarkSet& landmarks) {
  check_options(o);
  validate(bone_in, "sim::simulate_scan: bone mesh");
  if (bone_in.n_faces() == 0) throw InvalidInput("sim::simulate_scan: bone mesh has no faces");
  if (static_cast<Eigen::Index>(landmarks.names.size()) != landmarks.P.rows() ||
      (landmarks.P.rows() > 0 && landmarks.P.cols() != 3)) {
    throw InvalidInput("sim::simulate_scan: landmarks have " + std::to_string(landmarks.names.size()) +
                       " names but " + std::to_string(landmarks.P.rows()) + " rows of " +
                       std::to_string(landmarks.P.cols()) + " coordinates (expected one row of 3 per name)");
  }
  if (landmarks.P.rows() > 0 && !landmarks.P.allFinite()) {
    throw InvalidInput("sim::simulate_scan: a landmark coordinate is not finite");
  }

  ScanSimResult result;
  const MeshTopology topology = mesh_topology(bone_in);
  result.n_boundary_edges = topology.n_boundary_edges;
  result.n_non_manifold_edges = topology.n_non_manifold_edges;
  if (!topology.is_closed) {
    result.diagnostics.push_back(
        {"sim.open_mesh", "the bone mesh is not closed (" + std::to_string(topology.n_boundary_edges) +
                              " boundary edges in " + std::to_string(topology.n_boundary_loops) + " loops, " +
                              std::to_string(topology.n_non_manifold_edges) +
                              " non-manifold edges): scanned anyway, but its inside is undefined and back "
                              "faces may be seen through the holes"});
  }
  if (auto unit = unit_diagnostic(bounding_box(bone_in.V), "sim::simulate_scan: bone mesh")) {
    result.diagnostics.push_back(*unit);
  }

  const detail::SurfaceFrame frame = detail::surface_frame(bone_in);
  if (!(frame.area_mm2 > 0)) throw InvalidInput("sim::simulate_scan: bone mesh has zero surface area");
  result.centroid_mesh_mm = frame.centroid_mm;
  result.principal_axes_mesh = frame.axes;

  TriMesh bone;  // mesh-frame geometry with the vertex normals the scanner reports
  bone.V = bone_in.V;
  bone.F = bone_in.F;
  bone.N = detail::angle_weighted_vertex_normals(bone.V, bone.F);

  const double cos_max_incidence = std::cos(o.max_incidence_rad);
  std::int64_t next_ray_id = 0;

  for (int k = 0; k < o.n_passes; ++k) {
    ScanPass pass;
    pass.index = k;
    pass.rotation_about_long_axis_rad = 2 * kPi * k / o.n_passes;

    // Rest the bone: long axis along x, PCA centroid over the table origin, lowest point at gap.
    const Eigen::Matrix3d R = rotation_about_x(pass.rotation_about_long_axis_rad) * frame.axes.transpose();
    Eigen::Isometry3d table_from_mesh = Eigen::Isometry3d::Identity();
    table_from_mesh.linear() = R;
    table_from_mesh.translation() = -R * frame.centroid_mm;
    double z_low = std::numeric_limits<double>::infinity();
    for (Eigen::Index v = 0; v < bone.V.rows(); ++v)
      z_low = std::min(z_low, (table_from_mesh * row3(bone.V, v)).z());
    table_from_mesh.translation().z() += o.gap_mm - z_low;
    pass.table_from_mesh = table_from_mesh;

    PassScene scene;
    SceneObject bone_object;
    bone_object.mesh = transformed(bone, table_from_mesh);
    bone_object.surface = static_cast<std::uint8_t>(ScanLabel::Bone);
    scene.blobs = place_blobs(bone_object.mesh.V, o);

    // The footprint of bone and blobs on the table, and the box the viewpoints look at: the
    // footprint grown by the scanned band, up to the top of the bone.
    Eigen::Vector2d lo = bone_object.mesh.V.leftCols<2>().colwise().minCoeff().transpose();
    Eigen::Vector2d hi = bone_object.mesh.V.leftCols<2>().colwise().maxCoeff().transpose();
    for (const Blob& blob : scene.blobs) {
      lo = lo.cwiseMin(blob.centre_table_mm.head<2>() - blob.semi_axes_mm.head<2>());
      hi = hi.cwiseMax(blob.centre_table_mm.head<2>() + blob.semi_axes_mm.head<2>());
    }
    const double z_top = bone_object.mesh.V.col(2).maxCoeff();
    scene.box_min = Eigen::Vector3d(lo.x() - o.slab_margin_mm, lo.y() - o.slab_margin_mm, 0);
    scene.box_max = Eigen::Vector3d(hi.x() + o.slab_margin_mm, hi.y() + o.slab_margin_mm, z_top);
    const Eigen::Vector3d centre = 0.5 * (scene.box_min + scene.box_max);
    const double radius = 0.5 * (scene.box_max - scene.box_min).norm();
    const double distance = radius + o.standoff_mm;

    // The slab must catch every scanned ray that passes the bone, including rays that graze its
    // top and land on the table behind it: the lowest ray elevation is at least the lowest
    // viewpoint elevation minus the half field of view, asin(radius / distance). Below 10
    // degrees the table is taken to be out of the scanner's range (those rays return nothing).
    const double lowest_elevation =
        *std::min_element(o.view_elevations_rad.begin(), o.view_elevations_rad.end());
    const double ray_elevation = std::max(10.0 * kPi / 180, lowest_elevation - std::asin(radius / distance));
    const double slab_reach = o.slab_margin_mm + (z_top + o.slab_margin_mm) / std::tan(ray_elevation);
    SceneObject slab;
    slab.surface = static_cast<std::uint8_t>(ScanLabel::Slab);
    slab.mesh.V.resize(4, 3);
    slab.mesh.V << lo.x() - slab_reach, lo.y() - slab_reach, 0, hi.x() + slab_reach, lo.y() - slab_reach, 0,
        hi.x() + slab_reach, hi.y() + slab_reach, 0, lo.x() - slab_reach, hi.y() + slab_reach, 0;
    slab.mesh.F.resize(2, 3);
    slab.mesh.F << 0, 1, 2, 0, 2, 3;  // CCW from above: the normal is +z
    slab.mesh.N = Points3::Zero(4, 3);
    slab.mesh.N.col(2).setOnes();

    scene.objects.push_back(std::move(bone_object));
    scene.objects.push_back(std::move(slab));
    for (const Blob& blob : scene.blobs) {
      SceneObject object;
      object.mesh = blob_mesh_table(blob);
      object.mesh.N = detail::angle_weighted_vertex_normals(object.mesh.V, object.mesh.F);
      object.surface = static_cast<std::uint8_t>(ScanLabel::Plasticine);
      scene.objects.push_back(std::move(object));
    }
    std::vector<const TriMesh*> scanned_objects = {&scene.objects[0].mesh};
    for (std::size_t b = 0; b < scene.blobs.size(); ++b)
      scanned_objects.push_back(&scene.objects[2 + b].mesh);

    // Viewpoints on a hemisphere around the box, outside its bounding sphere. Each one scans the
    // image of bone and blobs on its target plane, grown by slab_margin_mm.
    // Mask cells no finer than the ray spacing (finer would not change which rays are cast)
    // and no finer than 0.5 mm (the band edge needs no more precision).
    const double mask_cell = std::max(o.spacing_mm, 0.5);
    std::vector<View> views;
    for (std::size_t ring = 0; ring < o.view_elevations_rad.size(); ++ring) {
      const double elevation = o.view_elevations_rad[ring];
      const bool zenith = elevation >= kPi / 2;
      const int n_azimuths = zenith ? 1 : o.azimuths_per_elevation;
      for (int a = 0; a < n_azimuths; ++a) {
        const double azimuth = 2 * kPi * a / n_azimuths + static_cast<double>(ring) * kPi / n_azimuths;
        View view;
        const Eigen::Vector3d toward_eye =
            zenith ? Eigen::Vector3d::UnitZ()
                   : Eigen::Vector3d(std::cos(elevation) * std::cos(azimuth),
                                     std::cos(elevation) * std::sin(azimuth), std::sin(elevation));
        // The beam origin is the float point Embree traces from; reporting that exact point
        // keeps every beam (viewpoint -> noise-free hit -> scan point) a straight line to rounding.
        view.eye = (centre + distance * toward_eye).cast<float>().cast<double>();
        view.centre = centre;
        const Eigen::Vector3d w = -toward_eye;
        view.u_axis = zenith ? Eigen::Vector3d::UnitX() : Eigen::Vector3d::UnitZ().cross(w).normalized();
        view.v_axis = w.cross(view.u_axis);
        view.mask = build_mask(view, scanned_objects, o.slab_margin_mm, mask_cell);
        view.u_min = view.mask.u0;
        view.v_min = view.mask.v0;
        const double n_u = std::floor(static_cast<double>(view.mask.n_u) * view.mask.cell / o.spacing_mm) + 1;
        const double n_v = std::floor(static_cast<double>(view.mask.n_v) * view.mask.cell / o.spacing_mm) + 1;
        if (!(n_u * n_v <= static_cast<double>(o.max_rays_per_pass))) too_many_rays(o, k, n_u * n_v);
        view.n_u = static_cast<std::int64_t>(n_u);
        view.n_v = static_cast<std::int64_t>(n_v);
        views.push_back(std::move(view));
      }
    }
    // Ray ids number every grid cell (cast or masked), so they depend on the geometry only.
    std::int64_t pass_grid = 0;
    for (View& view : views) {
      view.first_ray = next_ray_id + pass_grid;
      pass_grid += view.n_grid();
      if (pass_grid > o.max_rays_per_pass) too_many_rays(o, k, static_cast<double>(pass_grid));
    }
    next_ray_id += pass_grid;

    std::vector<const TriMesh*> meshes;
    for (const SceneObject& object : scene.objects) meshes.push_back(&object.mesh);
    const detail::RayCaster caster(meshes);

    // Cast every view; blocks keep their hits until the total is known, then the pass arrays
    // are filled once, in ray-id order (views, then blocks, then rays within a block).
    std::vector<std::vector<BlockResult>> view_blocks(views.size());
    std::size_t n_hits = 0;
    for (std::size_t vi = 0; vi < views.size(); ++vi) {
      const View& view = views[vi];
      const std::int64_t n_blocks = (view.n_grid() + kRaysPerBlock - 1) / kRaysPerBlock;
      std::vector<BlockResult>& blocks = view_blocks[vi];
      blocks.resize(static_cast<std::size_t>(n_blocks));
      tbb::parallel_for(tbb::blocked_range<std::int64_t>(0, n_blocks),
                        [&](const tbb::blocked_range<std::int64_t>& r) {
                          for (std::int64_t b = r.begin(); b != r.end(); ++b) {
                            const std::int64_t begin = b * kRaysPerBlock;
                            const std::int64_t end = std::min(begin + kRaysPerBlock, view.n_grid());
                            cast_block(view, begin, end, scene.objects, caster, o, cos_max_incidence,
                                       blocks[static_cast<std::size_t>(b)]);
                          }
                        });
      caster.check_errors();
      for (const BlockResult& block : blocks) {
        pass.n_rays += block.cast;
        pass.n_rays_missed += block.missed;
        pass.n_rays_grazing += block.grazing;
        n_hits += block.hits.size();
      }
    }

    // The pass frame, and everything in it.
    pass.pass_from_table = o.randomize_pass_frames ? random_rigid_motion(o.seed, k, o.max_pass_translation_mm)
                                                   : Eigen::Isometry3d::Identity();
    pass.pass_from_mesh = pass.pass_from_table * pass.table_from_mesh;
    pass.mesh_from_pass = pass.pass_from_mesh.inverse();
    const Eigen::Matrix3d R_pt = pass.pass_from_table.linear();

    const auto n_points = static_cast<Eigen::Index>(n_hits);
    pass.cloud.P.resize(n_points, 3);
    pass.cloud.N.resize(n_points, 3);
    pass.truth.P_true.resize(n_points, 3);
    pass.truth.beam_offset_mm.resize(n_points);
    pass.truth.label.resize(n_hits);
    pass.truth.surface.resize(n_hits);
    pass.truth.view.resize(n_hits);
    pass.truth.source_face.resize(n_hits);
    pass.truth.ray_id.resize(n_hits);
    Eigen::Index out = 0;
    for (std::size_t vi = 0; vi < views.size(); ++vi) {
      for (BlockResult& block : view_blocks[vi]) {
        for (const Hit& h : block.hits) {
          pass.cloud.P.row(out) = (pass.pass_from_table * h.p).transpose();
          pass.cloud.N.row(out) = (R_pt * h.n).transpose();
          pass.truth.P_true.row(out) = (pass.pass_from_table * h.p_true).transpose();
          pass.truth.beam_offset_mm[out] = h.offset_mm;
          const auto s = static_cast<std::size_t>(out);
          pass.truth.label[s] = h.label;
          pass.truth.surface[s] = h.surface;
          pass.truth.view[s] = static_cast<std::int32_t>(vi);
          pass.truth.source_face[s] = h.source_face;
          pass.truth.ray_id[s] = h.ray_id;
          ++pass.n_points_by_label[h.label];
          ++out;
        }
        std::vector<Hit>().swap(block.hits);  // keep the peak memory near two copies of the hits
      }
    }

    pass.slab_normal_pass = R_pt * Eigen::Vector3d::UnitZ();
    pass.slab_offset_mm = pass.slab_normal_pass.dot(pass.pass_from_table.translation());
    pass.slab_pass = transformed(scene.objects[1].mesh, pass.pass_from_table);
    pass.slab_pass.N.resize(0, 3);
    for (std::size_t b = 0; b < scene.blobs.size(); ++b) {
      Blob blob = scene.blobs[b];
      blob.mesh_pass = transformed(scene.objects[2 + b].mesh, pass.pass_from_table);
      blob.mesh_pass.N.resize(0, 3);
      pass.blobs.push_back(std::move(blob));
    }
    pass.viewpoints_pass_mm.resize(static_cast<Eigen::Index>(views.size()), 3);
    for (std::size_t vi = 0; vi < views.size(); ++vi) {
      pass.viewpoints_pass_mm.row(static_cast<Eigen::Index>(vi)) =
          (pass.pass_from_table * views[vi].eye).transpose();
    }
    pass.landmarks_pass_mm.resize(landmarks.P.rows(), 3);
    for (Eigen::Index i = 0; i < landmarks.P.rows(); ++i) {
      pass.landmarks_pass_mm.row(i) = (pass.pass_from_mesh * row3(landmarks.P, i)).transpose();
    }
    if (pass.n_points_by_label[0] == 0) {
      result.diagnostics.push_back(
          {"sim.no_bone_points", "pass " + std::to_string(k + 1) + " has no bone point: spacing_mm (" +
                                     num(o.spacing_mm) + ") may be too large for the bone"});
    }
    result.passes.push_back(std::move(pass));
  }
  return result;
}

}  // namespace osteon::sim
