// osteon: length units at the I/O boundary (everything inside is millimetres).
#pragma once

#include "osteon/core/diagnostic.h"
#include "osteon/core/mesh.h"

#include <optional>
#include <string>
#include <string_view>

namespace osteon {

enum class LengthUnit { Micrometre, Millimetre, Centimetre, Metre };

/// "um", "mm", "cm", "m" (also "micron", "millimetre", "metre", ...); nullopt otherwise.
std::optional<LengthUnit> parse_length_unit(std::string_view text);
std::string_view to_string(LengthUnit unit);  ///< "um", "mm", "cm", "m"
/// Millimetres per unit: 0.001, 1, 10, 1000.
double mm_per_unit(LengthUnit unit);

/// The unit a bone-sized object's extent suggests, from the largest bounding-box side:
/// below 1 it is metres (a 0.4 "mm" femur is not a femur), 1-5000 millimetres, above 5000
/// micrometres. Human bones span about 5 mm (ossicles, phalanges) to 550 mm (femur).
struct UnitGuess {
  LengthUnit unit = LengthUnit::Millimetre;
  double largest_extent = 0;  ///< in file units
  bool plausible_as_mm = true;
  std::string reason;  ///< one sentence, for `osteon info`
};
UnitGuess guess_unit(const BoundingBox& box);

/// A warning diagnostic when the extent does not look like millimetres, nullopt otherwise.
std::optional<Diagnostic> unit_diagnostic(const BoundingBox& box, const std::string& path);

}  // namespace osteon
