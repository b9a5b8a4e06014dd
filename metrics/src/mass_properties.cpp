#include "osteon/metrics/mass_properties.h"

#include "detail/format.h"
#include "detail/neumaier_sum.h"

#include "osteon/core/error.h"
#include "osteon/core/validate.h"

#include <Eigen/Eigenvalues>
#include <Eigen/Geometry>

#include <algorithm>
#include <cmath>
#include <numeric>
#include <vector>

namespace osteon::metrics {
namespace {

using detail::NeumaierSum;
using detail::format_number;

bool has_repeated_index(const Triangles& F, Eigen::Index f) {
  return F(f, 0) == F(f, 1) || F(f, 1) == F(f, 2) || F(f, 0) == F(f, 2);
}

double area_unchecked(const TriMesh& mesh) {
  NeumaierSum sum;
  for (Eigen::Index f = 0; f < mesh.F.rows(); ++f) {
    const Eigen::Vector3d a = mesh.V.row(mesh.F(f, 0)), b = mesh.V.row(mesh.F(f, 1)), c = mesh.V.row(mesh.F(f, 2));
    sum.add(0.5 * (b - a).cross(c - a).norm());
  }
  return sum.value();
}

// Eberly's subexpressions of the polynomial integrals over one triangle for one coordinate w
// (Eberly 2002, "Subexpressions"): f1 = Σw, f2 = Σ_{i<=j} w_i w_j, f3 = Σ_{i<=j<=k} w_i w_j w_k,
// g_i = f2 + w_i (f1 + w_i).
struct Subexpressions {
  double f1, f2, f3, g0, g1, g2;
  Subexpressions(double w0, double w1, double w2) {
    const double temp0 = w0 + w1;
    f1 = temp0 + w2;
    const double temp1 = w0 * w0;
    const double temp2 = temp1 + w1 * temp0;
    f2 = temp2 + w2 * f1;
    f3 = w0 * temp1 + w1 * temp2 + w2 * f2;
    g0 = f2 + w0 * (f1 + w0);
    g1 = f2 + w1 * (f1 + w1);
    g2 = f2 + w2 * (f1 + w2);
  }
};

// The ten integrals ∫1, ∫x, ∫y, ∫z, ∫x², ∫y², ∫z², ∫xy, ∫yz, ∫zx over the solid, as the sums of
// Eberly's per-face terms (before the constant factors 1/6, 1/24, 1/60, 1/120).
struct MomentSums {
  NeumaierSum s[10];

  void add_face(const Eigen::Vector3d& p0, const Eigen::Vector3d& p1, const Eigen::Vector3d& p2) {
    const Eigen::Vector3d e1 = p1 - p0, e2 = p2 - p0;
    const Eigen::Vector3d d = e1.cross(e2);  // twice the area times the outward normal
    const Subexpressions x(p0.x(), p1.x(), p2.x()), y(p0.y(), p1.y(), p2.y()), z(p0.z(), p1.z(), p2.z());
    s[0].add(d.x() * x.f1);
    s[1].add(d.x() * x.f2);
    s[2].add(d.y() * y.f2);
    s[3].add(d.z() * z.f2);
    s[4].add(d.x() * x.f3);
    s[5].add(d.y() * y.f3);
    s[6].add(d.z() * z.f3);
    s[7].add(d.x() * (p0.y() * x.g0 + p1.y() * x.g1 + p2.y() * x.g2));
    s[8].add(d.y() * (p0.z() * y.g0 + p1.z() * y.g1 + p2.z() * y.g2));
    s[9].add(d.z() * (p0.x() * z.g0 + p1.x() * z.g1 + p2.x() * z.g2));
  }

  std::array<double, 10> integrals() const {
    static constexpr double kFactor[10] = {1.0 / 6,   1.0 / 24,  1.0 / 24,  1.0 / 24,  1.0 / 60,
                                           1.0 / 60,  1.0 / 60,  1.0 / 120, 1.0 / 120, 1.0 / 120};
    std::array<double, 10> out{};
    for (int i = 0; i < 10; ++i) out[static_cast<std::size_t>(i)] = s[i].value() * kFactor[i];
    return out;
  }
};

// Union-find over vertices, joined through faces: the closed components of a closed mesh.
class VertexSets {
 public:
  explicit VertexSets(std::size_t n) : parent_(n) { std::iota(parent_.begin(), parent_.end(), std::size_t{0}); }
  std::size_t find(std::size_t x) {
    while (parent_[x] != x) x = parent_[x] = parent_[parent_[x]];
    return x;
  }
  void unite(std::size_t a, std::size_t b) {
    a = find(a);
    b = find(b);
    if (a != b) parent_[std::max(a, b)] = std::min(a, b);
  }

 private:
  std::vector<std::size_t> parent_;
};

// A volume this small next to the area's natural volume A^{3/2} is rounding: a closed surface
// that bounds nothing (back-to-back copies of faces) gives +-1e-17 A^{3/2}, a sphere 0.094.
bool is_negligible_volume(double volume_mm3, double area_mm2) {
  return std::abs(volume_mm3) <= 1e-12 * std::pow(std::max(area_mm2, 0.0), 1.5);
}

std::string plural(std::int64_t n, const char* singular, const char* plural_form) {
  return std::to_string(n) + " " + (n == 1 ? singular : plural_form);
}

// Skewness threshold under which the solid counts as symmetric along an axis: the third moment
// of a symmetric solid is pure rounding (~1e-15 relative), real bones are 1e-2..1.
constexpr double kSymmetricSkewness = 1e-6;

void canonical_axes(const TriMesh& mesh, const Eigen::Vector3d& reference, const Eigen::Vector3d& centroid_local,
                    double volume, VolumeProperties& out) {
  Eigen::Matrix3d axes = out.principal_axes;
  // Second and third moments along each axis, over the tetrahedra (c, p0, p1, p2): for a linear
  // function u with vertex values u_i (0 at the apex c), ∫_T u^k dV = |T| k! 3! / (k+3)! h_k(u),
  // h_k the complete homogeneous symmetric polynomial (so 1/10 h_2 and 1/20 h_3).
  NeumaierSum m2[3], m3[3];
  for (Eigen::Index f = 0; f < mesh.F.rows(); ++f) {
    if (has_repeated_index(mesh.F, f)) continue;
    Eigen::Vector3d q[3];
    for (int k = 0; k < 3; ++k) q[k] = mesh.V.row(mesh.F(f, k)).transpose() - reference - centroid_local;
    const double tet_volume = q[0].dot(q[1].cross(q[2])) / 6;
    for (int a = 0; a < 3; ++a) {
      const double u0 = axes.col(a).dot(q[0]), u1 = axes.col(a).dot(q[1]), u2 = axes.col(a).dot(q[2]);
      const double h2 = u0 * u0 + u1 * u1 + u2 * u2 + u0 * u1 + u0 * u2 + u1 * u2;
      const double h3 = u0 * u0 * u0 + u1 * u1 * u1 + u2 * u2 * u2 + u0 * u0 * (u1 + u2) + u1 * u1 * (u0 + u2) +
                        u2 * u2 * (u0 + u1) + u0 * u1 * u2;
      m2[a].add(tet_volume * h2 / 10);
      m3[a].add(tet_volume * h3 / 20);
    }
  }
  for (int a = 0; a < 3; ++a) {
    const double variance = std::max(m2[a].value() / volume, 0.0);
    const double sigma = std::sqrt(variance);
    const double skewness = sigma > 0 ? m3[a].value() / (volume * sigma * sigma * sigma) : 0.0;
    double sign = 1;
    if (std::abs(skewness) >= kSymmetricSkewness) {
      sign = skewness > 0 ? 1 : -1;
      out.axis_sign_from_skewness[static_cast<std::size_t>(a)] = true;
    } else {
      Eigen::Index largest = 0;
      for (Eigen::Index i = 1; i < 3; ++i) {
        if (std::abs(axes(i, a)) > std::abs(axes(largest, a))) largest = i;
      }
      sign = axes(largest, a) >= 0 ? 1 : -1;
    }
    axes.col(a) *= sign;
    out.axis_skewness[a] = sign * skewness;
  }
  if (axes.determinant() < 0) {
    axes.col(2) *= -1;
    out.axis_skewness[2] *= -1;
  }
  out.principal_axes = axes;
}

}  // namespace

std::string_view to_string(VolumeStatus status) {
  switch (status) {
    case VolumeStatus::Defined: return "defined";
    case VolumeStatus::Empty: return "empty";
    case VolumeStatus::Open: return "open";
    case VolumeStatus::NonManifold: return "non_manifold";
    case VolumeStatus::InconsistentOrientation: return "inconsistent_orientation";
    case VolumeStatus::InwardOrientation: return "inward_orientation";
    case VolumeStatus::ZeroVolume: return "zero_volume";
  }
  return "unknown";
}

double surface_area_mm2(const TriMesh& mesh) {
  validate(mesh, "metrics::surface_area_mm2: mesh");
  return area_unchecked(mesh);
}

double surface_area_mm2(const TriMesh& mesh, const IndexSelection& faces) {
  validate(mesh, "metrics::surface_area_mm2: mesh");
  if (selects_everything(faces)) return area_unchecked(mesh);
  const std::vector<bool> mask = selection_mask(faces, mesh.n_faces(), "metrics::surface_area_mm2: faces");
  NeumaierSum sum;
  for (Eigen::Index f = 0; f < mesh.F.rows(); ++f) {
    if (!mask[static_cast<std::size_t>(f)]) continue;
    const Eigen::Vector3d a = mesh.V.row(mesh.F(f, 0)), b = mesh.V.row(mesh.F(f, 1)), c = mesh.V.row(mesh.F(f, 2));
    sum.add(0.5 * (b - a).cross(c - a).norm());
  }
  return sum.value();
}

MassProperties mass_properties(const TriMesh& mesh, const MassPropertiesOptions& options) {
  const std::string name = options.name.empty() ? std::string("mesh") : "mesh '" + options.name + "'";
  if (!selects_everything(options.faces)) {
    throw InvalidInput("metrics::mass_properties: " + name +
                       ": MassPropertiesOptions::faces is a region mask, but volume, centroid and inertia are "
                       "only defined for the closed surface as a whole (a face subset bounds no solid); use "
                       "surface_area_mm2(mesh, faces) for the region's area");
  }
  validate(mesh, "metrics::mass_properties: " + name);

  MassProperties result;
  result.area_mm2 = area_unchecked(mesh);
  result.topology = mesh_topology(mesh);
  const MeshTopology& t = result.topology;

  // Recentre on the bounding box of the vertices the faces use (an isolated vertex far away
  // must not spoil the conditioning).
  Eigen::Vector3d lo = Eigen::Vector3d::Constant(INFINITY), hi = Eigen::Vector3d::Constant(-INFINITY);
  for (Eigen::Index f = 0; f < mesh.F.rows(); ++f) {
    for (int k = 0; k < 3; ++k) {
      lo = lo.cwiseMin(mesh.V.row(mesh.F(f, k)).transpose());
      hi = hi.cwiseMax(mesh.V.row(mesh.F(f, k)).transpose());
    }
  }
  const Eigen::Vector3d reference = mesh.F.rows() > 0 ? Eigen::Vector3d(0.5 * (lo + hi)) : Eigen::Vector3d::Zero();
  result.reference_point_mm = reference;

  if (t.n_duplicate_faces > 0) {
    result.diagnostics.push_back({"mesh.duplicate_faces",
                                  plural(t.n_duplicate_faces, "face repeats", "faces repeat") +
                                      " the vertices of an earlier face (e.g. back-to-back copies)"});
  }
  if (t.n_degenerate_faces > 0) {
    result.diagnostics.push_back({"mesh.degenerate_faces",
                                  plural(t.n_degenerate_faces, "face has", "faces have") +
                                      " a repeated vertex index; left out (they add no area or volume)"});
  }

  // Every reason that makes the volume undefined, in the documented order; the first sets the status.
  std::vector<std::pair<VolumeStatus, Diagnostic>> problems;
  if (mesh.F.rows() - t.n_degenerate_faces <= 0) {
    problems.push_back({VolumeStatus::Empty, {"volume.empty", "mesh has no non-degenerate face"}});
  }
  if (t.n_boundary_edges > 0) {
    problems.push_back({VolumeStatus::Open,
                        {"volume.open", "mesh is not closed (" + plural(t.n_boundary_loops, "boundary loop", "boundary loops") +
                                            ", " + plural(t.n_boundary_edges, "boundary edge", "boundary edges") + ")"}});
  }
  if (t.n_non_manifold_edges > 0) {
    std::string text = "mesh has " + plural(t.n_non_manifold_edges, "non-manifold edge", "non-manifold edges") +
                       " (shared by 3 or more faces)";
    if (t.n_duplicate_faces > 0) text += "; it also has " + plural(t.n_duplicate_faces, "duplicate face", "duplicate faces");
    problems.push_back({VolumeStatus::NonManifold, {"volume.non_manifold", text}});
  }
  if (t.n_inconsistent_edges > 0) {
    problems.push_back({VolumeStatus::InconsistentOrientation,
                        {"volume.inconsistent_orientation",
                         "faces are not consistently oriented (" +
                             plural(t.n_inconsistent_edges, "edge is", "edges are") +
                             " walked in the same direction by both adjacent faces)"}});
  }
  if (!problems.empty()) {
    result.status = problems.front().first;
    result.reason = "volume undefined: ";
    for (std::size_t i = 0; i < problems.size(); ++i) {
      result.reason += (i ? "; " : "") + problems[i].second.message;
      result.diagnostics.push_back({problems[i].second.code, "volume undefined: " + problems[i].second.message});
    }
    return result;
  }
  if (t.n_non_manifold_vertices > 0) {
    result.diagnostics.push_back(
        {"mesh.non_manifold_vertices",
         plural(t.n_non_manifold_vertices, "vertex joins", "vertices join") +
             " surface sheets that touch only there; the volume is that of the parts together"});
  }

  // Closed, edge-manifold, consistently oriented: the divergence theorem applies.
  MomentSums sums;
  for (Eigen::Index f = 0; f < mesh.F.rows(); ++f) {
    if (has_repeated_index(mesh.F, f)) continue;
    sums.add_face(mesh.V.row(mesh.F(f, 0)).transpose() - reference, mesh.V.row(mesh.F(f, 1)).transpose() - reference,
                  mesh.V.row(mesh.F(f, 2)).transpose() - reference);
  }
  const std::array<double, 10> in = sums.integrals();
  const double volume = in[0];
  result.signed_volume_mm3 = volume;
  if (is_negligible_volume(volume, result.area_mm2)) {
    result.status = VolumeStatus::ZeroVolume;
    result.reason = "volume undefined: the closed surface encloses no volume (signed volume " +
                    format_number(volume) + " mm^3 for " + format_number(result.area_mm2) + " mm^2 of surface)";
    result.diagnostics.push_back({"volume.zero", result.reason});
    return result;
  }
  if (volume < 0) {
    result.status = VolumeStatus::InwardOrientation;
    result.reason = "volume undefined: faces are oriented inward (signed volume " + format_number(volume) +
                    " mm^3); reverse every face (clockwise to counter-clockwise seen from outside) to measure it";
    result.diagnostics.push_back({"volume.inward", result.reason});
    return result;
  }

  VolumeProperties props;
  props.volume_mm3 = volume;
  const Eigen::Vector3d c(in[1] / volume, in[2] / volume, in[3] / volume);  // local, near 0
  props.centroid_mm = reference + c;
  // Parallel-axis shift from the reference point to the centroid (Eberly 2002); c is small
  // next to the solid's extent, so the subtraction loses almost nothing.
  const double xx = in[4] - volume * c.x() * c.x();
  const double yy = in[5] - volume * c.y() * c.y();
  const double zz = in[6] - volume * c.z() * c.z();
  const double xy = in[7] - volume * c.x() * c.y();
  const double yz = in[8] - volume * c.y() * c.z();
  const double zx = in[9] - volume * c.z() * c.x();
  Eigen::Matrix3d inertia;
  inertia << yy + zz, -xy, -zx,
             -xy, xx + zz, -yz,
             -zx, -yz, xx + yy;
  props.inertia_mm5 = inertia;
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eigen(inertia);
  if (eigen.info() != Eigen::Success) {
    throw DependencyError("metrics::mass_properties: " + name + ": Eigen failed to diagonalise the inertia tensor");
  }
  props.principal_moments_mm5 = eigen.eigenvalues();  // ascending
  props.principal_axes = eigen.eigenvectors();
  canonical_axes(mesh, reference, c, volume, props);
  result.volume = props;
  result.status = VolumeStatus::Defined;

  // Closed components facing inward: a cavity (correctly subtracted) or a flipped shell
  // (wrongly subtracted). Telling them apart needs containment tests; say which it may be.
  if (t.n_components > 1) {
    VertexSets sets(static_cast<std::size_t>(mesh.V.rows()));
    for (Eigen::Index f = 0; f < mesh.F.rows(); ++f) {
      if (has_repeated_index(mesh.F, f)) continue;
      sets.unite(static_cast<std::size_t>(mesh.F(f, 0)), static_cast<std::size_t>(mesh.F(f, 1)));
      sets.unite(static_cast<std::size_t>(mesh.F(f, 0)), static_cast<std::size_t>(mesh.F(f, 2)));
    }
    std::vector<NeumaierSum> component_volume(static_cast<std::size_t>(mesh.V.rows()));
    std::vector<NeumaierSum> component_area(static_cast<std::size_t>(mesh.V.rows()));
    std::vector<bool> is_root(static_cast<std::size_t>(mesh.V.rows()), false);
    for (Eigen::Index f = 0; f < mesh.F.rows(); ++f) {
      if (has_repeated_index(mesh.F, f)) continue;
      const std::size_t root = sets.find(static_cast<std::size_t>(mesh.F(f, 0)));
      is_root[root] = true;
      const Eigen::Vector3d p0 = mesh.V.row(mesh.F(f, 0)).transpose() - reference;
      const Eigen::Vector3d p1 = mesh.V.row(mesh.F(f, 1)).transpose() - reference;
      const Eigen::Vector3d p2 = mesh.V.row(mesh.F(f, 2)).transpose() - reference;
      component_volume[root].add(p0.dot(p1.cross(p2)) / 6);
      component_area[root].add(0.5 * (p1 - p0).cross(p2 - p0).norm());
    }
    std::int64_t n_negative = 0, n_empty = 0;
    double negative_total = 0;
    for (std::size_t v = 0; v < is_root.size(); ++v) {
      if (!is_root[v]) continue;
      const double cv = component_volume[v].value();
      if (is_negligible_volume(cv, component_area[v].value())) {
        ++n_empty;
      } else if (cv < 0) {
        ++n_negative;
        negative_total += cv;
      }
    }
    if (n_negative > 0) {
      result.diagnostics.push_back(
          {"volume.negative_component",
           plural(n_negative, "closed component faces", "closed components face") + " inward (signed volume " +
               format_number(negative_total) +
               " mm^3): subtracted as a cavity; correct only if it lies inside another component"});
    }
    if (n_empty > 0) {
      result.diagnostics.push_back(
          {"volume.empty_component", plural(n_empty, "closed component encloses", "closed components enclose") +
                                         " no volume (flat, e.g. a pair of back-to-back faces)"});
    }
  }
  return result;
}

}  // namespace osteon::metrics
