// osteon: non-fatal findings carried inside results (never printed by libraries).
#pragma once

#include <string>
#include <vector>

namespace osteon {

/// A warning or note about an input or a result, e.g. {"unit.maybe_metres", "extent 0.156 ..."}.
/// `code` is a stable dotted identifier that reports and tests can match; `message` is for people.
struct Diagnostic {
  std::string code;
  std::string message;
};

using Diagnostics = std::vector<Diagnostic>;

}  // namespace osteon
