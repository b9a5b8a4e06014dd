#include "osteon/metrics/selection.h"

#include "osteon/core/error.h"

#include <string>

namespace osteon::metrics {

std::vector<bool> selection_mask(const IndexSelection& selection, std::int64_t n, std::string_view option) {
  auto check = [&](std::int64_t i, const char* list) {
    if (i < 0 || i >= n) {
      throw InvalidInput(std::string(option) + "." + list + " holds index " + std::to_string(i) + ", outside [0, " +
                         std::to_string(n) + ")");
    }
  };
  std::vector<bool> mask(static_cast<std::size_t>(n), !selection.restrict_to.has_value());
  if (selection.restrict_to) {
    for (const std::int64_t i : *selection.restrict_to) {
      check(i, "restrict_to");
      mask[static_cast<std::size_t>(i)] = true;
    }
  }
  for (const std::int64_t i : selection.exclude) {
    check(i, "exclude");
    mask[static_cast<std::size_t>(i)] = false;
  }
  return mask;
}

std::vector<std::int64_t> selected_indices(const IndexSelection& selection, std::int64_t n, std::string_view option) {
  const std::vector<bool> mask = selection_mask(selection, n, option);
  std::vector<std::int64_t> out;
  for (std::int64_t i = 0; i < n; ++i) {
    if (mask[static_cast<std::size_t>(i)]) out.push_back(i);
  }
  return out;
}

}  // namespace osteon::metrics
