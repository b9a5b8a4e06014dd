// osteon::metrics: region masks. One selection type for every metric of the metrics layer
// (point-to-surface, surface-to-scan and coverage, mesh deviation, region area, curvature
// summaries, mesh quality), so that a labelled region (morpho/labels.h: MeshRegion::faces) or a
// damaged one can be reported alone or left out. docs/metrics.md, "Region masks".
#pragma once

#include <cstdint>
#include <optional>
#include <string_view>
#include <vector>

namespace osteon::metrics {

/// A subset of elements (points or faces) given by indices. An element is selected when
/// `restrict_to` is unset or lists it, and `exclude` does not list it. Indices may repeat and
/// come in any order; an index outside [0, n) is InvalidInput.
struct IndexSelection {
  std::optional<std::vector<std::int64_t>> restrict_to;  ///< unset: every element
  std::vector<std::int64_t> exclude;                     ///< e.g. a damaged region
};

/// True when the selection selects every element of any set (nothing restricted or excluded).
inline bool selects_everything(const IndexSelection& selection) {
  return !selection.restrict_to && selection.exclude.empty();
}

/// Selected-element mask of length n. `option` names the selection in the error, e.g.
/// "metrics::point_to_surface: PointToSurfaceOptions::faces"; an index outside [0, n) throws
/// InvalidInput "<option>.restrict_to holds index 12, outside [0, 10)".
std::vector<bool> selection_mask(const IndexSelection& selection, std::int64_t n, std::string_view option);

/// The selected indices of [0, n), ascending, each once (checked as selection_mask).
std::vector<std::int64_t> selected_indices(const IndexSelection& selection, std::int64_t n, std::string_view option);

}  // namespace osteon::metrics
