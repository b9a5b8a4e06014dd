#include "osteon/core/units.h"

#include <algorithm>
#include <cctype>
#include <cstdio>
#include <string>

namespace osteon {

std::optional<LengthUnit> parse_length_unit(std::string_view text) {
  std::string key(text);
  std::transform(key.begin(), key.end(), key.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  if (key == "um" || key == "micron" || key == "microns" || key == "micrometre" || key == "micrometer") {
    return LengthUnit::Micrometre;
  }
  if (key == "mm" || key == "millimetre" || key == "millimeter") return LengthUnit::Millimetre;
  if (key == "cm" || key == "centimetre" || key == "centimeter") return LengthUnit::Centimetre;
  if (key == "m" || key == "metre" || key == "meter") return LengthUnit::Metre;
  return std::nullopt;
}

std::string_view to_string(LengthUnit unit) {
  switch (unit) {
    case LengthUnit::Micrometre: return "um";
    case LengthUnit::Millimetre: return "mm";
    case LengthUnit::Centimetre: return "cm";
    case LengthUnit::Metre: return "m";
  }
  return "mm";
}

double mm_per_unit(LengthUnit unit) {
  switch (unit) {
    case LengthUnit::Micrometre: return 0.001;
    case LengthUnit::Millimetre: return 1.0;
    case LengthUnit::Centimetre: return 10.0;
    case LengthUnit::Metre: return 1000.0;
  }
  return 1.0;
}

UnitGuess guess_unit(const BoundingBox& box) {
  UnitGuess guess;
  guess.largest_extent = box.extent_mm().maxCoeff();
  char text[160];
  if (box.is_empty()) {
    guess.reason = "no vertices: unit cannot be judged";
    return guess;
  }
  if (guess.largest_extent < 1.0) {
    guess.unit = LengthUnit::Metre;
    guess.plausible_as_mm = false;
    std::snprintf(text, sizeof text,
                  "largest extent %.4g is below 1: as millimetres this is too small for a bone; "
                  "probably metres",
                  guess.largest_extent);
  } else if (guess.largest_extent > 5000.0) {
    guess.unit = LengthUnit::Micrometre;
    guess.plausible_as_mm = false;
    std::snprintf(text, sizeof text,
                  "largest extent %.6g is above 5000: as millimetres this is larger than any "
                  "bone; probably micrometres",
                  guess.largest_extent);
  } else {
    std::snprintf(text, sizeof text, "largest extent %.6g is in the range of bones in millimetres",
                  guess.largest_extent);
  }
  guess.reason = text;
  return guess;
}

std::optional<Diagnostic> unit_diagnostic(const BoundingBox& box, const std::string& path) {
  const UnitGuess guess = guess_unit(box);
  if (guess.plausible_as_mm) return std::nullopt;
  return Diagnostic{"unit.suspicious",
                    path + ": " + guess.reason + " (use --unit " + std::string(to_string(guess.unit)) +
                        " to scale it to millimetres)"};
}

}  // namespace osteon
