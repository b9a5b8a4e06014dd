#include "osteon/metrics/mesh_deviation.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <string>

#include "osteon/core/error.h"

namespace osteon::metrics {

SurfaceDeviation surface_deviation(const TriMesh& source, const SurfaceIndex& target,
                                   const MeshDeviationOptions& options) {
  if (source.n_faces() == 0) throw InvalidInput("metrics::surface_deviation: the source mesh has no faces");
  SurfaceDeviation out;
  out.samples = sample_surface(source, options.sampling);
  const SurfaceSamples& S = out.samples;
  out.area_mm2 = S.area_mm2;

  ClosestQueryOptions query;
  query.barycentrics = false;
  query.closest_points = false;
  query.signed_distance = options.signed_distance;
  ClosestPoints closest = target.closest(S.P, query);
  out.distance_mm = std::move(closest.distance_mm);
  out.closest_face = std::move(closest.face);
  if (options.signed_distance) {
    out.signed_distance_mm = std::move(closest.signed_distance_mm);
    out.n_sign_undefined = closest.n_sign_undefined;
    if (target.is_inward()) {
      // As in point_to_surface: a closed mesh encloses one volume, so positive stays outside it
      // even when its faces point in (0 and NaN are left as they are).
      out.target_inward = true;
      for (Eigen::Index s = 0; s < out.signed_distance_mm.size(); ++s) {
        double& v = out.signed_distance_mm[s];
        if (v != 0 && !std::isnan(v)) v = -v;
      }
    }
  }
  const Eigen::VectorXd& d = out.distance_mm;
  const bool masked = !selects_everything(options.a_faces) || !selects_everything(options.b_faces);
  if (!masked) {
    out.included.assign(static_cast<std::size_t>(S.size()), true);
    out.n_included = S.size();
    for (Eigen::Index s = 0; s < d.size(); ++s) {
      if (out.farthest_sample < 0 || d[s] > out.max_mm) {
        out.max_mm = d[s];
        out.farthest_sample = static_cast<std::int32_t>(s);
      }
    }
    out.max_upper_bound_mm = out.max_mm + S.covering_radius_mm;
    out.statistics = distance_statistics(d, options.signed_distance ? &out.signed_distance_mm : nullptr,
                                         &S.weight_mm2, options.statistics);
  } else {
    // The source region's samples with the weights its own faces give them (sample_subset),
    // then only those whose closest target face is in the target region.
    SampleSubset subset = sample_subset(S, options.a_faces, "metrics::surface_deviation: MeshDeviationOptions::a_faces");
    const std::vector<bool> target_mask =
        selection_mask(options.b_faces, target.n_faces(), "metrics::surface_deviation: MeshDeviationOptions::b_faces");
    out.area_mm2 = subset.area_mm2;
    out.included = subset.selected;
    for (Eigen::Index s = 0; s < S.size(); ++s) {
      if (out.included[static_cast<std::size_t>(s)] && !target_mask[static_cast<std::size_t>(out.closest_face[s])]) {
        out.included[static_cast<std::size_t>(s)] = false;
      }
      if (out.included[static_cast<std::size_t>(s)]) ++out.n_included;
    }
    Eigen::VectorXd dv(out.n_included), sv(options.signed_distance ? out.n_included : 0), wv(out.n_included);
    Eigen::Index j = 0;
    for (Eigen::Index s = 0; s < S.size(); ++s) {
      if (!out.included[static_cast<std::size_t>(s)]) continue;
      dv[j] = d[s];
      wv[j] = subset.weight_mm2[s];
      if (options.signed_distance) sv[j] = out.signed_distance_mm[s];
      ++j;
      if (out.farthest_sample < 0 || d[s] > out.max_mm) {
        out.max_mm = d[s];
        out.farthest_sample = static_cast<std::int32_t>(s);
      }
    }
    out.max_upper_bound_mm = out.max_mm + S.covering_radius_mm;
    out.statistics = distance_statistics(dv, options.signed_distance ? &sv : nullptr, &wv, options.statistics);
    if (out.n_included == 0) {
      out.max_mm = out.max_upper_bound_mm = std::numeric_limits<double>::quiet_NaN();
      out.diagnostics.push_back({"deviation.empty_selection",
                                 "the region masks leave no sample (" + std::to_string(subset.n_faces) +
                                     " source faces selected): no deviation statistics"});
    }
  }
  out.vertex_distance_mm = vertex_values(S, d);
  out.face_max_distance_mm = face_max(S, d);
  out.face_mean_distance_mm = face_mean(S, d);
  return out;
}

MeshDeviationResult mesh_deviation(const TriMesh& a, const TriMesh& b, const MeshDeviationOptions& options) {
  if (a.n_faces() == 0) throw InvalidInput("metrics::mesh_deviation: mesh a has no faces");
  if (b.n_faces() == 0) throw InvalidInput("metrics::mesh_deviation: mesh b has no faces");
  MeshDeviationResult out;
  {
    const SurfaceIndex b_index(b);
    out.a_to_b = surface_deviation(a, b_index, options);
  }
  {
    const SurfaceIndex a_index(a);
    MeshDeviationOptions reverse = options;  // b is the source now
    std::swap(reverse.a_faces, reverse.b_faces);
    out.b_to_a = surface_deviation(b, a_index, reverse);
  }
  // fmax: a side left empty by the region masks (NaN) does not hide the other one.
  out.hausdorff_mm = std::fmax(out.a_to_b.max_mm, out.b_to_a.max_mm);
  out.hausdorff_upper_bound_mm = std::fmax(out.a_to_b.max_upper_bound_mm, out.b_to_a.max_upper_bound_mm);
  for (const auto* side : {&out.a_to_b, &out.b_to_a}) {
    for (const Diagnostic& diagnostic : side->diagnostics) {
      out.diagnostics.push_back({diagnostic.code, (side == &out.a_to_b ? "a to b: " : "b to a: ") + diagnostic.message});
    }
  }
  const ValueSummary& ab = out.a_to_b.statistics.summary;
  const ValueSummary& ba = out.b_to_a.statistics.summary;
  const double W = ab.total_weight + ba.total_weight;
  if (W > 0) {
    out.mean_mm = (ab.total_weight * ab.mean + ba.total_weight * ba.mean) / W;
    out.rms_mm = std::sqrt((ab.total_weight * ab.rms * ab.rms + ba.total_weight * ba.rms * ba.rms) / W);
  }
  const auto note_sign = [&](const SurfaceDeviation& side, const char* name, const char* target) {
    if (side.n_sign_undefined == 0) return;
    out.diagnostics.push_back({"deviation.sign_undefined",
                               std::string(name) + ": the sign is undefined for " + std::to_string(side.n_sign_undefined) +
                                   " of " + std::to_string(side.samples.size()) + " samples (mesh " + target +
                                   " is open or defective near their closest points)"});
  };
  const auto note_inward = [&](const SurfaceDeviation& side, const char* target) {
    if (!side.target_inward) return;
    out.diagnostics.push_back({"deviation.inward_orientation",
                               std::string("mesh ") + target + "'s faces point into the volume it encloses: signs "
                                   "taken relative to that volume, positive outside"});
  };
  if (options.signed_distance) {
    note_sign(out.a_to_b, "a to b", "b");
    note_sign(out.b_to_a, "b to a", "a");
    note_inward(out.a_to_b, "b");
    note_inward(out.b_to_a, "a");
  }
  return out;
}

}  // namespace osteon::metrics
