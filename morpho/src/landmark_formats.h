// Private to osteon_morpho: one parser and one formatter per landmark file format, and the
// number and CSV-field helpers they share.
#pragma once

#include <string>
#include <string_view>
#include <vector>

#include "osteon/morpho/landmark_files.h"

namespace osteon::morpho::detail {

/// Shortest text that reads back as the same double (std::to_chars), locale-independent.
std::string format_number(double value);
/// Strict: the whole of `text` (blanks around it allowed) is one decimal number; a leading '+'
/// is accepted. "nan" and "inf" parse (callers check finiteness and say so).
bool parse_number(std::string_view text, double& value);
std::string_view trim(std::string_view text);
/// Throws FileError(name, "", ...) if `text` holds a line break (line-based formats).
void check_single_line(const std::string& text, const std::string& what, const std::string& name);

LandmarkFile parse_mrk_json(std::string_view text, const std::string& name);
std::string format_mrk_json(const std::vector<LandmarkList>& specimens, const std::string& name,
                            const LandmarkWriteOptions& options);

LandmarkFile parse_fcsv(std::string_view text, const std::string& name);
std::string format_fcsv(const LandmarkList& list, const std::string& name, const LandmarkWriteOptions& options);

LandmarkFile parse_tps(std::string_view text, const std::string& name, const LandmarkReadOptions& options);
std::string format_tps(const std::vector<LandmarkList>& specimens, const std::string& name,
                       const LandmarkWriteOptions& options);

/// One 3D Slicer curve markup (ClosedCurve or Curve), control points in osteon's frame (LPS).
struct SlicerCurveData {
  std::string name;
  bool closed = false;
  std::vector<Eigen::Vector3d> points;
};
/// Every ClosedCurve / Curve markup of a .mrk.json text (labels.h: read_slicer_curves).
std::vector<SlicerCurveData> parse_mrk_curves(std::string_view text, const std::string& name);

/// The convention a writer uses for `list`: the option, else the list's source, else LPS.
CoordinateSystem output_system(const LandmarkList& list, const LandmarkWriteOptions& options);

}  // namespace osteon::morpho::detail
