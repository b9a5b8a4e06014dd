// osteon::recon: the pipeline's parameter vocabulary and its JSON records, shared by
// `osteon recon` (--config, --from, provenance.json, its flags) and the sample manifests of
// `osteon run` (their "parameters" object), so that one parameter has one name, one range and
// one message everywhere (docs/recon.md lists them).
//
// Every parameter has a JSON name "section.key" (e.g. clean.plane_threshold_mm; top-level ones
// have no section). JSON crosses this header as text: the JSON library stays inside the .cpp.
#pragma once

#include <Eigen/Geometry>

#include <cstddef>
#include <string>
#include <string_view>
#include <vector>

#include "osteon/recon/pipeline.h"

namespace osteon::recon {

/// Everything a parameter can set: the pipeline's options and the input length unit.
struct ParameterSettings {
  PipelineOptions pipeline;
  std::string unit = "mm";  ///< um, mm, cm or m: unit of the scans' and landmark files' coordinates
};

/// The defaults of osteon recon and of a sample manifest: the library's, with one level of
/// detail 1:0.1.
ParameterSettings default_parameter_settings();

enum class ParameterKind { Number, Integer, Unsigned, Bool, Text, Special };

/// One parameter.
struct ParameterInfo {
  std::string section, key;  ///< JSON name section.key ("" section: top level)
  std::string flag;          ///< osteon recon's flag, "" when only --config / --from / a manifest sets it
  ParameterKind kind = ParameterKind::Number;
  bool flag_sets = false;    ///< Bool with a flag: the value the flag sets
  std::string help;
  std::string member;        ///< the library option it sets (to translate library messages)
  std::string name() const { return section.empty() ? key : section + "." + key; }
};

/// Every parameter, in the order provenance.json lists them.
const std::vector<ParameterInfo>& parameter_list();

/// A value of the wrong type or range: what was expected ("a number > 0").
struct BadParameterValue {
  std::string expected;
};

/// The current value of parameter_list()[index] as compact JSON text (degrees for angles).
std::string parameter_value_json(const ParameterSettings& settings, std::size_t index);
/// Sets parameter_list()[index] from JSON text; throws BadParameterValue.
void set_parameter_json(ParameterSettings& settings, std::size_t index, std::string_view json_value);

/// Every parameter as a JSON object {"unit": .., "seed": .., "clean": {...}, ...} (text).
std::string parameters_json(const ParameterSettings& settings, int indent = -1);

/// Sets the parameters that `json_object` (JSON text shaped like parameters_json, partial
/// allowed) holds. Unknown names and bad values throw FileError naming `origin` (the file);
/// with `pointer_base` (e.g. "/parameters") the location is the JSON pointer of the bad value
/// ("sample.json: /parameters/icp/trim_fraction: must be ..."), else the parameter's name is
/// in the message as osteon recon --config reports it.
void apply_parameters_json(ParameterSettings& settings, std::string_view json_object, const std::string& origin,
                           const std::string& pointer_base = "");

/// A pass file as the records name it.
struct PassFile {
  std::string path;
  std::string sha256;
};

/// Rotation angle of a rigid motion [deg].
double rotation_deg(const Eigen::Isometry3d& T);

/// One pass's entry in poses.json (JSON text; deterministic: no timings).
std::string pose_json(const PassAlignment& alignment, std::size_t k, const PassFile& scan);

/// The per-stage results of recon.json's and provenance.json's "stages" (JSON text; no timings).
std::string stages_json(const PipelineOptions& options, const PipelineResult& result, const std::vector<PassFile>& scans);

}  // namespace osteon::recon
