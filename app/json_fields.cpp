#include "json_fields.h"

namespace osteon::cli {

nlohmann::ordered_json vector_json(const Eigen::Vector3d& v) { return {v.x(), v.y(), v.z()}; }

nlohmann::ordered_json matrix_json(const Eigen::Matrix3d& m) {
  nlohmann::ordered_json rows = nlohmann::ordered_json::array();
  for (int i = 0; i < 3; ++i) rows.push_back({m(i, 0), m(i, 1), m(i, 2)});
  return rows;
}

nlohmann::ordered_json topology_json(const MeshTopology& t) {
  nlohmann::ordered_json j;
  j["vertices"] = t.n_vertices;
  j["referenced_vertices"] = t.n_referenced_vertices;
  j["isolated_vertices"] = t.n_isolated_vertices;
  j["faces"] = t.n_faces;
  j["edges"] = t.n_edges;
  j["boundary_edges"] = t.n_boundary_edges;
  j["boundary_loops"] = t.n_boundary_loops;
  j["non_manifold_edges"] = t.n_non_manifold_edges;
  j["non_manifold_vertices"] = t.n_non_manifold_vertices;
  j["components"] = t.n_components;
  j["degenerate_faces"] = t.n_degenerate_faces;
  j["zero_area_faces"] = t.n_zero_area_faces;
  j["duplicate_faces"] = t.n_duplicate_faces;
  j["inconsistently_oriented_edges"] = t.n_inconsistent_edges;
  j["euler_characteristic"] = t.euler_characteristic;
  j["closed"] = t.is_closed;
  j["manifold"] = t.is_manifold;
  j["oriented"] = t.is_oriented;
  j["genus"] = t.has_genus ? nlohmann::ordered_json(t.genus) : nlohmann::ordered_json(nullptr);
  return j;
}

nlohmann::ordered_json summary_json(const metrics::ValueSummary& s) {
  if (s.count == 0) return nullptr;
  nlohmann::ordered_json j;
  j["count"] = s.count;
  j["total_weight"] = s.total_weight;
  j["min"] = s.min;
  j["p05"] = s.p05;
  j["p25"] = s.p25;
  j["median"] = s.median;
  j["p75"] = s.p75;
  j["p90"] = s.p90;
  j["p95"] = s.p95;
  j["p99"] = s.p99;
  j["max"] = s.max;
  j["mean"] = s.mean;
  j["sd"] = s.sd;
  j["rms"] = s.rms;
  return j;
}

void add_distance_summary_mm(nlohmann::ordered_json& j, const metrics::ValueSummary& s) {
  j["mean_mm"] = s.mean;
  j["rms_mm"] = s.rms;
  j["sd_mm"] = s.sd;
  j["min_mm"] = s.min;
  j["median_mm"] = s.median;
  j["p90_mm"] = s.p90;
  j["p95_mm"] = s.p95;
  j["p99_mm"] = s.p99;
}

}  // namespace osteon::cli
