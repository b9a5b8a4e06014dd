// 3D Slicer markups: the JSON point list (.mrk.json, markups schema v1.0.3, as written by
// vtkMRMLMarkupsJsonStorageNode) and the legacy fiducial CSV (.fcsv, as written by
// vtkMRMLMarkupsFiducialStorageNode). Both readers follow Slicer's own rules where Slicer has
// one (LPS when a markup names no system, "position": "" for an unplaced point, CSV quoting only
// when a field starts with a quote) and refuse what Slicer would misread.
#include <algorithm>
#include <cctype>
#include <map>
#include <regex>
#include <set>

#include <nlohmann/json.hpp>

#include "landmark_formats.h"
#include "osteon/core/error.h"

namespace osteon::morpho::detail {
namespace {

using nlohmann::json;
using nlohmann::ordered_json;

const char* const kSchema =
    "https://raw.githubusercontent.com/slicer/slicer/master/Modules/Loadable/Markups/Resources/Schema/"
    "markups-schema-v1.0.3.json#";

std::string type_name(const json& value) {
  if (value.is_number()) return "a number";
  if (value.is_string()) return "a string";
  if (value.is_boolean()) return "a boolean";
  if (value.is_array()) return "an array";
  if (value.is_object()) return "an object";
  return "null";
}

// The line of `byte`; at or past the end (truncated JSON), the line of the last non-blank byte.
std::int64_t line_of_byte(std::string_view text, std::size_t byte) {
  if (byte >= text.size()) {
    byte = text.size();
    while (byte > 0 && std::isspace(static_cast<unsigned char>(text[byte - 1]))) --byte;
    if (byte > 0) --byte;
  }
  return 1 + std::count(text.begin(), text.begin() + static_cast<std::ptrdiff_t>(byte), '\n');
}

[[noreturn]] void fail_at(const std::string& name, const std::string& pointer, const std::string& problem) {
  throw FileError(name, pointer, problem);
}

const std::string& require_string(const json& value, const std::string& name, const std::string& pointer) {
  if (!value.is_string()) fail_at(name, pointer, "expected a string, found " + type_name(value));
  return value.get_ref<const std::string&>();
}

CoordinateSystem parse_system(const std::string& text, const std::string& name, const std::string& where) {
  if (text == "LPS") return CoordinateSystem::LPS;
  if (text == "RAS") return CoordinateSystem::RAS;
  throw FileError(name, where, "unknown coordinate system '" + text + "' (expected LPS or RAS)");
}

// Millimetres per unit of the file's coordinates (Slicer's schema allows mm and um).
double unit_scale(const json& units, const std::string& name, const std::string& pointer) {
  std::string code;
  if (units.is_string()) {
    code = units.get<std::string>();
  } else if (units.is_array() && !units.empty() && units[0].is_string()) {
    code = units[0].get<std::string>();  // [code, "UCUM", meaning]
  } else {
    fail_at(name, pointer, "expected a unit string (\"mm\") or a [code, scheme, meaning] array, found " +
                               type_name(units));
  }
  if (code == "mm") return 1.0;
  if (code == "um") return 1e-3;
  fail_at(name, pointer, "unknown coordinate unit '" + code + "' (expected mm or um)");
}

void parse_control_points(const json& points, const std::string& pointer, CoordinateSystem system, double scale,
                          const std::string& name, LandmarkList& list, Diagnostics& diagnostics) {
  if (!points.is_array()) fail_at(name, pointer, "expected an array of control points, found " + type_name(points));
  std::map<std::string, std::size_t> seen;
  for (std::size_t i = 0; i < points.size(); ++i) {
    const json& cp = points[i];
    const std::string at = pointer + "/" + std::to_string(i);
    if (!cp.is_object()) fail_at(name, at, "expected a control point object, found " + type_name(cp));
    Landmark landmark;
    if (cp.contains("label")) landmark.name = require_string(cp["label"], name, at + "/label");
    if (landmark.name.empty()) fail_at(name, at, "control point " + std::to_string(i + 1) + " has no label");
    if (auto [it, inserted] = seen.emplace(landmark.name, i); !inserted) {
      fail_at(name, at + "/label",
              "landmark '" + landmark.name + "' appears twice (also control point " + std::to_string(it->second + 1) +
                  ")");
    }
    if (cp.contains("description")) landmark.description = require_string(cp["description"], name, at + "/description");

    // Slicer's rules: no positionStatus means defined when a position is given.
    const bool has_position = cp.contains("position") && !(cp["position"].is_string() && cp["position"].get_ref<const std::string&>().empty());
    std::string status = has_position ? "defined" : "undefined";
    if (cp.contains("positionStatus")) status = require_string(cp["positionStatus"], name, at + "/positionStatus");
    if (status == "undefined" || status == "missing" || status == "preview") {
      if (status == "preview") {
        diagnostics.push_back({"slicer.preview_point", "landmark '" + landmark.name +
                                                           "' was still being placed (positionStatus preview): read as missing"});
      }
      list.landmarks.push_back(std::move(landmark));
      continue;
    }
    if (status != "defined") {
      fail_at(name, at + "/positionStatus",
              "unknown positionStatus '" + status + "' (expected defined, undefined, preview or missing)");
    }
    if (!has_position) fail_at(name, at, "landmark '" + landmark.name + "' is defined but has no position");
    const json& position = cp["position"];
    if (!position.is_array() || position.size() != 3) {
      fail_at(name, at + "/position",
              "expected an array of 3 numbers, found " +
                  (position.is_array() ? "an array of " + std::to_string(position.size()) : type_name(position)));
    }
    Eigen::Vector3d p;
    for (int k = 0; k < 3; ++k) {
      const json& v = position[static_cast<std::size_t>(k)];
      if (!v.is_number()) {
        fail_at(name, at + "/position/" + std::to_string(k),
                std::string("coordinate ") + "xyz"[k] + " of '" + landmark.name + "' is " + type_name(v) +
                    ", not a number");
      }
      p[k] = v.get<double>();
    }
    if (scale != 1.0) p *= scale;
    landmark.position_mm = convert_position(p, system, CoordinateSystem::LPS);
    list.landmarks.push_back(std::move(landmark));
  }
  if (list.landmarks.empty()) fail_at(name, pointer, "the point list has no control point");
}

// What nlohmann says after "parse error at line L, column C: ", which we replace by our own line.
std::string json_problem(const json::parse_error& e, std::string_view text) {
  std::string message = e.what();
  const std::size_t colon = message.find(": ", message.find("column"));
  if (colon != std::string::npos) message = message.substr(colon + 2);
  const std::size_t from = e.byte > 12 ? e.byte - 12 : 0;
  const std::string_view near = text.substr(std::min(from, text.size()), 16);
  if (near.find("NaN") != std::string_view::npos || near.find("Infinity") != std::string_view::npos) {
    return "not valid JSON: NaN and Infinity are not JSON numbers (a coordinate is not a finite number)";
  }
  return "not valid JSON (" + message + ")";
}

std::string fcsv_field(const std::string& text) {
  // vtkMRMLMarkupsStorageNode::ConvertStringToStorageFormat: quotes only around a field holding a
  // comma or a quote, quotes doubled inside.
  if (text.find_first_of(",\"") == std::string::npos) return text;
  std::string out = "\"";
  for (char c : text) out += (c == '"') ? std::string("\"\"") : std::string(1, c);
  return out + "\"";
}

// The CSV rules of Slicer's fcsv reader (CsvCodec): a field is quoted only when its first
// character is a quote; "" inside quotes is one quote. Returns false for an unterminated quote.
bool split_fcsv(std::string_view line, std::vector<std::string>& fields) {
  enum { Unquoted, Quoted, QuotedQuote } state = Unquoted;
  fields.clear();
  std::string field;
  for (char c : line) {
    switch (state) {
      case Unquoted:
        if (c == ',') {
          fields.push_back(field);
          field.clear();
        } else if (c == '"' && field.empty()) {
          state = Quoted;
        } else {
          field += c;
        }
        break;
      case Quoted:
        if (c == '"') state = QuotedQuote;
        else field += c;
        break;
      case QuotedQuote:
        if (c == ',') {
          fields.push_back(field);
          field.clear();
          state = Unquoted;
        } else if (c == '"') {
          field += '"';
          state = Quoted;
        } else {
          field += c;  // Slicer keeps such characters too
          state = Unquoted;
        }
        break;
    }
  }
  if (state == Quoted) return false;
  fields.push_back(field);
  return true;
}

}  // namespace

LandmarkFile parse_mrk_json(std::string_view text, const std::string& name) {
  json root;
  try {
    root = json::parse(text.begin(), text.end());
  } catch (const json::parse_error& e) {
    // e.byte counts from 1 and points past the offending character.
    throw FileError::at_line(name, line_of_byte(text, e.byte == 0 ? 0 : e.byte - 1), json_problem(e, text));
  }
  if (!root.is_object() || !root.contains("markups")) {
    throw FileError(name, "", "not a Slicer markups file: expected a JSON object with a \"markups\" array");
  }
  LandmarkFile file;
  file.format = LandmarkFormat::SlicerJson;
  if (!root.contains("@schema") || !root["@schema"].is_string() || root["@schema"].get_ref<const std::string&>().empty()) {
    file.diagnostics.push_back({"slicer.no_schema", "no \"@schema\": read as Slicer markups schema v1"});
  } else {
    std::string schema = root["@schema"].get<std::string>();
    std::transform(schema.begin(), schema.end(), schema.begin(), [](unsigned char c) { return std::tolower(c); });
    // Slicer's own test (vtkMRMLMarkupsJsonStorageNode): any v1.x.y markups schema.
    static const std::regex accepted(".*markups-schema-v1\\.[0-9]+\\.[0-9]+\\.json#*$");
    if (!std::regex_match(schema, accepted)) {
      throw FileError(name, "/@schema",
                      "'" + root["@schema"].get<std::string>() +
                          "' is not a Slicer markups schema v1 (expected .../markups-schema-v1.x.y.json#)");
    }
  }
  const json& markups = root["markups"];
  if (!markups.is_array()) fail_at(name, "/markups", "expected an array of markups, found " + type_name(markups));
  for (std::size_t m = 0; m < markups.size(); ++m) {
    const json& markup = markups[m];
    const std::string at = "/markups/" + std::to_string(m);
    if (!markup.is_object()) fail_at(name, at, "expected a markup object, found " + type_name(markup));
    if (!markup.contains("type")) fail_at(name, at, "markup has no \"type\"");
    const std::string& type = require_string(markup["type"], name, at + "/type");
    if (type != "Fiducial") {
      file.diagnostics.push_back({"slicer.markup_skipped", "markup " + std::to_string(m) + " is a " + type +
                                                               ", not a point list (Fiducial): skipped"});
      continue;
    }
    LandmarkList list;
    list.source_system = CoordinateSystem::LPS;  // Slicer's default when the markup names none
    if (markup.contains("coordinateSystem")) {
      list.source_system =
          parse_system(require_string(markup["coordinateSystem"], name, at + "/coordinateSystem"), name,
                       at + "/coordinateSystem");
    }
    const double scale = markup.contains("coordinateUnits")
                             ? unit_scale(markup["coordinateUnits"], name, at + "/coordinateUnits")
                             : 1.0;
    if (markup.contains("name")) list.specimen_id = require_string(markup["name"], name, at + "/name");
    if (!markup.contains("controlPoints")) fail_at(name, at, "the point list has no \"controlPoints\"");
    parse_control_points(markup["controlPoints"], at + "/controlPoints", list.source_system, scale, name, list,
                         file.diagnostics);
    file.specimens.push_back(std::move(list));
  }
  if (file.specimens.empty()) throw FileError(name, "", "holds no point list (Fiducial markup)");
  return file;
}

std::string format_mrk_json(const std::vector<LandmarkList>& specimens, const std::string& name,
                            const LandmarkWriteOptions& options) {
  // Key order and defaults as vtkMRMLMarkupsJsonStorageNode writes them (Slicer 5).
  ordered_json markups = ordered_json::array();
  for (const LandmarkList& list : specimens) {
    const CoordinateSystem system = output_system(list, options);
    const bool lps = system == CoordinateSystem::LPS;
    ordered_json markup;
    markup["type"] = "Fiducial";
    if (!list.specimen_id.empty()) markup["name"] = list.specimen_id;
    markup["coordinateSystem"] = to_string(system);
    markup["coordinateUnits"] = "mm";
    markup["locked"] = false;
    markup["fixedNumberOfControlPoints"] = false;
    markup["labelFormat"] = "%N-%d";
    markup["lastUsedControlPointNumber"] = list.size();
    ordered_json points = ordered_json::array();
    for (std::size_t i = 0; i < list.landmarks.size(); ++i) {
      const Landmark& l = list.landmarks[i];
      ordered_json cp;
      cp["id"] = std::to_string(i + 1);
      cp["label"] = l.name;
      cp["description"] = l.description;
      cp["associatedNodeID"] = "";
      if (l.position_mm) {
        const Eigen::Vector3d p = convert_position(*l.position_mm, CoordinateSystem::LPS, system);
        cp["position"] = {p.x(), p.y(), p.z()};
      } else {
        cp["position"] = "";  // what Slicer writes for a point that has no position
      }
      // Identity orientation in RAS, written in the file's system as Slicer does.
      cp["orientation"] = lps ? ordered_json{-1.0, -0.0, -0.0, -0.0, -1.0, -0.0, 0.0, 0.0, 1.0}
                              : ordered_json{1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0};
      cp["selected"] = true;
      cp["locked"] = false;
      cp["visibility"] = true;
      cp["positionStatus"] = l.position_mm ? "defined" : "missing";
      points.push_back(std::move(cp));
    }
    markup["controlPoints"] = std::move(points);
    markup["measurements"] = ordered_json::array();
    markups.push_back(std::move(markup));
  }
  ordered_json root;
  root["@schema"] = kSchema;
  root["markups"] = std::move(markups);
  // nlohmann writes doubles in their shortest round-trip form (Grisu2 + round-trip check).
  try {
    return root.dump(4) + "\n";
  } catch (const ordered_json::type_error&) {
    throw FileError(name, "", "a landmark name, description or specimen ID is not valid UTF-8");
  }
}

LandmarkFile parse_fcsv(std::string_view text, const std::string& name) {
  LandmarkFile file;
  file.format = LandmarkFormat::SlicerFcsv;
  LandmarkList list;
  std::optional<CoordinateSystem> system;
  bool has_version = false;
  std::map<std::string, std::int64_t> seen;
  std::vector<std::string> fields;
  std::int64_t line_number = 0;
  std::size_t pos = 0;
  while (pos < text.size()) {
    std::size_t end = text.find('\n', pos);
    if (end == std::string_view::npos) end = text.size();
    std::string_view line = text.substr(pos, end - pos);
    if (!line.empty() && line.back() == '\r') line.remove_suffix(1);
    ++line_number;
    pos = end + 1;
    if (trim(line).empty()) continue;
    if (line.front() == '#') {
      // "# key = value" header lines, as Slicer parses them.
      const std::string_view body = line.substr(1);
      const std::size_t eq = body.find('=');
      if (eq == std::string_view::npos) continue;
      const std::string key(trim(body.substr(0, eq)));
      const std::string value(trim(body.substr(eq + 1)));
      if (key == "Markups fiducial file version") {
        has_version = !value.empty();
      } else if (key == "CoordinateSystem") {
        if (value == "LPS" || value == "1") system = CoordinateSystem::LPS;
        else if (value == "RAS" || value == "0") system = CoordinateSystem::RAS;
        else {
          throw FileError::at_line(name, line_number,
                                   "unknown coordinate system '" + value + "' (expected LPS, RAS, 0 = RAS or 1 = LPS)");
        }
      }
      continue;
    }
    if (!has_version) {
      throw FileError::at_line(name, line_number,
                               "point line before a '# Markups fiducial file version = ...' header: not a Slicer 4 "
                               "or later .fcsv (Slicer 3 files are not read)");
    }
    if (!system) {
      throw FileError::at_line(name, line_number,
                               "no '# CoordinateSystem = LPS|RAS' header line before the first point: LPS and RAS "
                               "cannot be told apart, and guessing would mirror the landmarks");
    }
    if (!split_fcsv(line, fields)) throw FileError::at_line(name, line_number, "unterminated quoted field");
    if (fields.size() < 12) {
      throw FileError::at_line(name, line_number,
                               "expected 14 fields (id,x,y,z,ow,ox,oy,oz,vis,sel,lock,label,desc,associatedNodeID), "
                               "found " + std::to_string(fields.size()));
    }
    Landmark landmark;
    landmark.name = fields[11];
    if (landmark.name.empty()) throw FileError::at_line(name, line_number, "the point has no label (column 12)");
    if (auto [it, inserted] = seen.emplace(landmark.name, line_number); !inserted) {
      throw FileError::at_line(name, line_number,
                               "landmark '" + landmark.name + "' appears twice (also line " +
                                   std::to_string(it->second) + ")");
    }
    if (fields.size() > 12) landmark.description = fields[12];
    Eigen::Vector3d p;
    for (int k = 0; k < 3; ++k) {
      const std::string& field = fields[static_cast<std::size_t>(k + 1)];
      if (!parse_number(field, p[k]) || !std::isfinite(p[k])) {
        throw FileError::at_line(name, line_number,
                                 std::string("coordinate ") + "xyz"[k] + " of '" + landmark.name +
                                     "' is not a finite number: '" + field + "'");
      }
    }
    landmark.position_mm = convert_position(p, *system, CoordinateSystem::LPS);
    list.landmarks.push_back(std::move(landmark));
  }
  if (list.landmarks.empty()) throw FileError(name, "", "holds no point");
  list.source_system = *system;
  file.specimens.push_back(std::move(list));
  return file;
}

std::string format_fcsv(const LandmarkList& list, const std::string& name, const LandmarkWriteOptions& options) {
  const CoordinateSystem system = output_system(list, options);
  std::string out = "# Markups fiducial file version = 4.13\n";
  out += std::string("# CoordinateSystem = ") + to_string(system) + "\n";
  out += "# columns = id,x,y,z,ow,ox,oy,oz,vis,sel,lock,label,desc,associatedNodeID\n";
  for (std::size_t i = 0; i < list.landmarks.size(); ++i) {
    const Landmark& l = list.landmarks[i];
    if (!l.position_mm) {
      throw FileError(name, "",
                      "landmark '" + l.name +
                          "' is missing, and a .fcsv file cannot record a missing landmark (Slicer would read "
                          "it as a placed point); write .mrk.json (positionStatus \"missing\"), .tps or .csv instead");
    }
    check_single_line(l.name, "landmark name '" + l.name + "'", name);
    check_single_line(l.description, "the description of '" + l.name + "'", name);
    const Eigen::Vector3d p = convert_position(*l.position_mm, CoordinateSystem::LPS, system);
    out += std::to_string(i + 1);
    for (int k = 0; k < 3; ++k) out += "," + format_number(p[k]);
    out += ",0,0,0,1,1,1,0," + fcsv_field(l.name) + "," + fcsv_field(l.description) + ",\n";
  }
  return out;
}


// Curve markups (type "ClosedCurve" / "Curve"): control points only, every one placed (a curve
// with a hole has no defined shape). The same coordinate-system and unit rules as point lists.
std::vector<SlicerCurveData> parse_mrk_curves(std::string_view text, const std::string& name) {
  json root;
  try {
    root = json::parse(text.begin(), text.end());
  } catch (const json::parse_error& e) {
    throw FileError::at_line(name, line_of_byte(text, e.byte == 0 ? 0 : e.byte - 1), json_problem(e, text));
  }
  if (!root.is_object() || !root.contains("markups") || !root["markups"].is_array()) {
    throw FileError(name, "", "not a Slicer markups file: expected a JSON object with a \"markups\" array");
  }
  std::vector<SlicerCurveData> curves;
  const json& markups = root["markups"];
  for (std::size_t m = 0; m < markups.size(); ++m) {
    const json& markup = markups[m];
    const std::string at = "/markups/" + std::to_string(m);
    if (!markup.is_object()) fail_at(name, at, "expected a markup object, found " + type_name(markup));
    if (!markup.contains("type")) fail_at(name, at, "markup has no \"type\"");
    const std::string& type = require_string(markup["type"], name, at + "/type");
    if (type != "ClosedCurve" && type != "Curve") continue;
    SlicerCurveData curve;
    curve.closed = type == "ClosedCurve";
    CoordinateSystem system = CoordinateSystem::LPS;  // Slicer's default when the markup names none
    if (markup.contains("coordinateSystem")) {
      system = parse_system(require_string(markup["coordinateSystem"], name, at + "/coordinateSystem"), name,
                            at + "/coordinateSystem");
    }
    const double scale =
        markup.contains("coordinateUnits") ? unit_scale(markup["coordinateUnits"], name, at + "/coordinateUnits") : 1.0;
    if (markup.contains("name")) curve.name = require_string(markup["name"], name, at + "/name");
    if (!markup.contains("controlPoints") || !markup["controlPoints"].is_array()) {
      fail_at(name, at + "/controlPoints", "the curve has no \"controlPoints\" array");
    }
    const json& points = markup["controlPoints"];
    for (std::size_t i = 0; i < points.size(); ++i) {
      const json& cp = points[i];
      const std::string pat = at + "/controlPoints/" + std::to_string(i);
      if (!cp.is_object()) fail_at(name, pat, "expected a control point object, found " + type_name(cp));
      if (cp.contains("positionStatus")) {
        const std::string& status = require_string(cp["positionStatus"], name, pat + "/positionStatus");
        if (status != "defined") {
          fail_at(name, pat + "/positionStatus",
                  "curve control point is '" + status + "': every point of a curve must be placed (defined)");
        }
      }
      if (!cp.contains("position") || !cp["position"].is_array() || cp["position"].size() != 3) {
        fail_at(name, pat + "/position", "expected an array of 3 numbers");
      }
      Eigen::Vector3d p;
      for (int k = 0; k < 3; ++k) {
        const json& v = cp["position"][static_cast<std::size_t>(k)];
        if (!v.is_number()) {
          fail_at(name, pat + "/position/" + std::to_string(k),
                  std::string("coordinate ") + "xyz"[k] + " is " + type_name(v) + ", not a number");
        }
        p[k] = v.get<double>();
        if (!std::isfinite(p[k])) fail_at(name, pat + "/position/" + std::to_string(k), "not a finite number");
      }
      curve.points.push_back(convert_position(p * scale, system, CoordinateSystem::LPS));
    }
    const std::size_t need = curve.closed ? 3 : 2;
    if (curve.points.size() < need) {
      fail_at(name, at + "/controlPoints",
              std::string("a ") + (curve.closed ? "closed curve" : "curve") + " needs at least " + std::to_string(need) +
                  " control points, has " + std::to_string(curve.points.size()));
    }
    curves.push_back(std::move(curve));
  }
  if (curves.empty()) throw FileError(name, "", "holds no curve markup (type ClosedCurve or Curve)");
  return curves;
}

}  // namespace osteon::morpho::detail
