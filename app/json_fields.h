// JSON pieces shared by the subcommands' --json outputs (fixed key order, units in key names).
#pragma once

#include "osteon/core/topology.h"
#include "osteon/metrics/statistics.h"

#include <Eigen/Core>
#include <nlohmann/json.hpp>

namespace osteon::cli {

/// [x, y, z]
nlohmann::ordered_json vector_json(const Eigen::Vector3d& v);
/// [[row 0], [row 1], [row 2]]
nlohmann::ordered_json matrix_json(const Eigen::Matrix3d& m);
/// The core topology summary, keys as in docs/core.md (genus null when undefined).
nlohmann::ordered_json topology_json(const MeshTopology& t);
/// count, total_weight, min, p05, p25, median, p75, p90, p95, p99, max, mean, sd, rms; null
/// when the summary is of an empty sample (count 0).
nlohmann::ordered_json summary_json(const metrics::ValueSummary& s);
/// Appends the distance keys every distance-like output shares, in this order: mean_mm, rms_mm,
/// sd_mm, min_mm, median_mm, p90_mm, p95_mm, p99_mm (values of `s`, in mm).
void add_distance_summary_mm(nlohmann::ordered_json& j, const metrics::ValueSummary& s);

}  // namespace osteon::cli
