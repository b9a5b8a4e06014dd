// The canonical labels file "osteon.labels/1": parse, validate, format (docs/morpho.md, "Labels";
// docs/labels.schema.json). Every error names the file and the JSON pointer of the element.
#include "osteon/morpho/labels.h"

#include <cmath>
#include <map>
#include <set>

#include <nlohmann/json.hpp>

#include "landmark_formats.h"
#include "osteon/core/atomic_file.h"
#include "osteon/core/error.h"

namespace osteon::morpho {
namespace {

using json = nlohmann::json;

// One file being read: every failure names it and the JSON pointer.
class Reader {
 public:
  explicit Reader(std::string name) : name_(std::move(name)) {}

  [[noreturn]] void fail(const std::string& pointer, const std::string& problem) const {
    throw FileError(name_, pointer.empty() ? "/" : pointer, problem);
  }

  void keys(const json& object, const std::string& pointer, const std::vector<std::string>& allowed) const {
    if (!object.is_object()) fail(pointer, "must be an object, got " + brief(object));
    for (const auto& [key, value] : object.items()) {
      bool known = false;
      for (const std::string& a : allowed) known = known || a == key;
      if (!known) {
        std::string list;
        for (const std::string& a : allowed) list += (list.empty() ? "" : ", ") + a;
        fail(pointer + "/" + key, "unknown key (allowed here: " + list + ")");
      }
    }
  }

  std::string text(const json& v, const std::string& pointer, bool allow_empty = true) const {
    if (!v.is_string()) fail(pointer, "must be a string, got " + brief(v));
    if (!allow_empty && v.get_ref<const std::string&>().empty()) fail(pointer, "must not be empty");
    return v.get<std::string>();
  }

  bool boolean(const json& v, const std::string& pointer) const {
    if (!v.is_boolean()) fail(pointer, "must be true or false, got " + brief(v));
    return v.get<bool>();
  }

  double number(const json& v, const std::string& pointer) const {
    if (!v.is_number()) fail(pointer, "must be a number, got " + brief(v));
    const double x = v.get<double>();
    if (!std::isfinite(x)) fail(pointer, "must be a finite number, got " + v.dump());
    return x;
  }

  Eigen::Vector3d point(const json& v, const std::string& pointer) const {
    if (!v.is_array() || v.size() != 3) fail(pointer, "must be a point [x, y, z] (mm), got " + brief(v));
    Eigen::Vector3d p;
    for (int k = 0; k < 3; ++k) p[k] = number(v[static_cast<std::size_t>(k)], pointer + "/" + std::to_string(k));
    return p;
  }

  Points3 points(const json& v, const std::string& pointer, std::size_t min_points, const std::string& what) const {
    if (!v.is_array()) fail(pointer, "must be an array of points [[x, y, z], ...] (mm), got " + brief(v));
    if (v.size() < min_points) {
      fail(pointer, what + " needs at least " + std::to_string(min_points) + " points, has " + std::to_string(v.size()));
    }
    Points3 P(static_cast<Eigen::Index>(v.size()), 3);
    for (std::size_t i = 0; i < v.size(); ++i) {
      P.row(static_cast<Eigen::Index>(i)) = point(v[i], pointer + "/" + std::to_string(i)).transpose();
    }
    return P;
  }

  static std::string brief(const json& v) {
    std::string s = v.dump();
    if (s.size() > 40) s = s.substr(0, 37) + "...";
    return s;
  }

 private:
  std::string name_;
};

// Closed loops must not repeat the first point at the end (the closing segment is implied).
bool repeats_first(const Points3& loop) {
  return loop.rows() >= 2 && loop.row(0) == loop.row(loop.rows() - 1);
}

// The first problem with `labels`, or "" (shared by the reader and validate()); `where` gets the
// index of the offending label (or -1 for the header) and the key it concerns.
std::string first_problem(const SampleLabels& labels, std::int64_t& where, std::string& key) {
  where = -1;
  key.clear();
  const Eigen::Matrix4d m = labels.world_from_bone.matrix();
  if (!m.allFinite()) {
    key = "world_from_bone";
    return "must be finite";
  }
  const Eigen::Matrix3d R = m.topLeftCorner<3, 3>();
  if ((R * R.transpose() - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff() > 1e-9 || R.determinant() < 0 ||
      m.row(3) != Eigen::RowVector4d(0, 0, 0, 1)) {
    key = "world_from_bone";
    return "must be a rigid transform (orthonormal rotation with determinant +1, last row 0 0 0 1)";
  }
  std::map<std::string, std::size_t> index;
  for (std::size_t i = 0; i < labels.labels.size(); ++i) {
    const Label& l = labels.labels[i];
    where = static_cast<std::int64_t>(i);
    if (l.name.empty()) {
      key = "name";
      return "must not be empty";
    }
    if (auto [it, inserted] = index.emplace(l.name, i); !inserted) {
      key = "name";
      return "name '" + l.name + "' is repeated (also label " + std::to_string(it->second) + ")";
    }
    if (l.damaged && l.kind != LabelKind::Region) {
      key = "damaged";
      return "only a region can be damaged";
    }
    if (l.kind == LabelKind::Region && l.name == kDamagedRegion && !l.damaged) {
      key = "damaged";
      return "the region called 'damaged' is always damaged";
    }
    switch (l.kind) {
      case LabelKind::Landmark:
        if (!l.point_bone_mm.allFinite()) {
          key = "point_mm";
          return "must be finite";
        }
        break;
      case LabelKind::Region:
        if (l.loops_bone_mm.empty()) {
          key = "loops_mm";
          return "a region needs at least one boundary loop";
        }
        for (std::size_t k = 0; k < l.loops_bone_mm.size(); ++k) {
          const Points3& loop = l.loops_bone_mm[k];
          key = "loops_mm/" + std::to_string(k);
          if (loop.rows() < 3) return "a boundary loop needs at least 3 points, has " + std::to_string(loop.rows());
          if (!loop.allFinite()) return "must be finite";
          if (repeats_first(loop)) return "a closed loop must not repeat its first point at the end";
        }
        if (l.seed_bone_mm && !l.seed_bone_mm->allFinite()) {
          key = "seed_mm";
          return "must be finite";
        }
        break;
      case LabelKind::Line:
        key = "polyline_mm";
        if (l.polyline_bone_mm.rows() < 2) {
          return "a line needs at least 2 points, has " + std::to_string(l.polyline_bone_mm.rows());
        }
        if (!l.polyline_bone_mm.allFinite()) return "must be finite";
        break;
    }
  }
  for (std::size_t i = 0; i < labels.labels.size(); ++i) {
    where = static_cast<std::int64_t>(i);
    key = "parent";
    const Label& l = labels.labels[i];
    if (l.parent.empty()) continue;
    if (l.parent == l.name) return "a label cannot be its own parent";
    if (!index.count(l.parent)) return "parent '" + l.parent + "' is not a label of this file";
    // Walk up; a chain longer than the number of labels is a cycle.
    std::string at = l.parent;
    std::string chain = l.name + " -> " + at;
    for (std::size_t steps = 0; !at.empty(); ++steps) {
      if (at == l.name || steps > labels.labels.size()) return "parents form a cycle: " + chain;
      at = labels.labels[index.at(at)].parent;
      if (!at.empty()) chain += " -> " + at;
    }
  }
  where = -1;
  key.clear();
  return "";
}

const char* const kTopKeys[] = {"schema", "sample_id", "reference_surface", "world_from_bone", "labels"};

}  // namespace

const char* to_string(LabelKind kind) {
  switch (kind) {
    case LabelKind::Landmark: return "landmark";
    case LabelKind::Region: return "region";
    case LabelKind::Line: return "line";
  }
  return "landmark";
}

const Label* SampleLabels::find(const std::string& name) const {
  for (const Label& l : labels) if (l.name == name) return &l;
  return nullptr;
}
const MeshRegion* MeshLabels::find_region(const std::string& name) const {
  for (const MeshRegion& r : regions) if (r.name == name) return &r;
  return nullptr;
}
const MeshLandmark* MeshLabels::find_landmark(const std::string& name) const {
  for (const MeshLandmark& r : landmarks) if (r.name == name) return &r;
  return nullptr;
}
const MeshLine* MeshLabels::find_line(const std::string& name) const {
  for (const MeshLine& r : lines) if (r.name == name) return &r;
  return nullptr;
}

SampleLabels parse_labels(std::string_view text, const std::string& name) {
  const Reader r(name);
  json root;
  try {
    root = json::parse(text.begin(), text.end());
  } catch (const json::parse_error& e) {
    std::string message = e.what();
    const std::size_t colon = message.find(": ", message.find("column"));
    if (colon != std::string::npos) message = message.substr(colon + 2);
    throw FileError(name, "byte " + std::to_string(e.byte), "not valid JSON (" + message + ")");
  } catch (const json::out_of_range& e) {
    // nlohmann refuses a number beyond the range of a double (1e999) without a position.
    throw FileError(name, "", std::string("a number is not a finite double (") + e.what() + ")");
  }
  r.keys(root, "", {std::begin(kTopKeys), std::end(kTopKeys)});
  if (!root.contains("schema")) r.fail("/schema", "missing: expected \"" + std::string(kLabelsSchema) + "\"");
  const std::string schema = r.text(root["schema"], "/schema");
  if (schema != kLabelsSchema) {
    r.fail("/schema", "'" + schema + "' is not a labels file of this version (expected \"" + kLabelsSchema + "\")");
  }
  SampleLabels out;
  if (root.contains("sample_id")) out.sample_id = r.text(root["sample_id"], "/sample_id");
  if (root.contains("reference_surface")) {
    const json& s = root["reference_surface"];
    r.keys(s, "/reference_surface", {"description", "file", "sha256", "triangles"});
    if (s.contains("description")) out.reference_surface = r.text(s["description"], "/reference_surface/description");
    if (s.contains("file")) out.reference_file = r.text(s["file"], "/reference_surface/file");
    if (s.contains("sha256")) out.reference_sha256 = r.text(s["sha256"], "/reference_surface/sha256");
    if (s.contains("triangles")) {
      const json& t = s["triangles"];
      if (!t.is_number_integer() || t.get<std::int64_t>() < 0) {
        r.fail("/reference_surface/triangles", "must be a whole number >= 0, got " + Reader::brief(t));
      }
      out.reference_triangles = t.get<std::int64_t>();
    }
  }
  if (!root.contains("world_from_bone")) r.fail("/world_from_bone", "missing: the reference surface's canonical pose");
  {
    const json& v = root["world_from_bone"];
    const std::string shape = "must be a 4x4 row-major rigid transform [[r00, r01, r02, t0], ..., [0, 0, 0, 1]] (mm)";
    if (!v.is_array() || v.size() != 4) r.fail("/world_from_bone", shape);
    Eigen::Matrix4d m;
    for (int i = 0; i < 4; ++i) {
      const json& row = v[static_cast<std::size_t>(i)];
      const std::string at = "/world_from_bone/" + std::to_string(i);
      if (!row.is_array() || row.size() != 4) r.fail(at, shape);
      for (int j = 0; j < 4; ++j) m(i, j) = r.number(row[static_cast<std::size_t>(j)], at + "/" + std::to_string(j));
    }
    out.world_from_bone.matrix() = m;
  }
  if (!root.contains("labels")) r.fail("/labels", "missing: the array of labels");
  const json& list = root["labels"];
  if (!list.is_array()) r.fail("/labels", "must be an array of labels, got " + Reader::brief(list));
  for (std::size_t i = 0; i < list.size(); ++i) {
    const json& v = list[i];
    const std::string at = "/labels/" + std::to_string(i);
    if (!v.is_object()) r.fail(at, "must be a label object, got " + Reader::brief(v));
    if (!v.contains("kind")) r.fail(at + "/kind", "missing: landmark, region or line");
    const std::string kind = r.text(v["kind"], at + "/kind");
    Label l;
    if (kind == "landmark") {
      l.kind = LabelKind::Landmark;
      r.keys(v, at, {"name", "kind", "parent", "notes", "point_mm"});
    } else if (kind == "region") {
      l.kind = LabelKind::Region;
      r.keys(v, at, {"name", "kind", "parent", "notes", "damaged", "loops_mm", "seed_mm"});
    } else if (kind == "line") {
      l.kind = LabelKind::Line;
      r.keys(v, at, {"name", "kind", "parent", "notes", "polyline_mm"});
    } else {
      r.fail(at + "/kind", "unknown kind '" + kind + "' (expected landmark, region or line)");
    }
    if (!v.contains("name")) r.fail(at + "/name", "missing");
    l.name = r.text(v["name"], at + "/name", false);
    if (v.contains("parent")) l.parent = r.text(v["parent"], at + "/parent");
    if (v.contains("notes")) l.notes = r.text(v["notes"], at + "/notes");
    switch (l.kind) {
      case LabelKind::Landmark:
        if (!v.contains("point_mm")) r.fail(at + "/point_mm", "missing: the landmark's position [x, y, z] (mm)");
        l.point_bone_mm = r.point(v["point_mm"], at + "/point_mm");
        break;
      case LabelKind::Region: {
        if (v.contains("damaged")) l.damaged = r.boolean(v["damaged"], at + "/damaged");
        if (l.name == kDamagedRegion) {
          if (v.contains("damaged") && !l.damaged) r.fail(at + "/damaged", "the region called 'damaged' is always damaged");
          l.damaged = true;
        }
        if (!v.contains("loops_mm")) r.fail(at + "/loops_mm", "missing: the region's closed boundary loops");
        const json& loops = v["loops_mm"];
        if (!loops.is_array() || loops.empty()) {
          r.fail(at + "/loops_mm", "must be a non-empty array of closed loops [[[x, y, z], ...], ...]");
        }
        for (std::size_t k = 0; k < loops.size(); ++k) {
          const std::string lat = at + "/loops_mm/" + std::to_string(k);
          l.loops_bone_mm.push_back(r.points(loops[k], lat, 3, "a closed boundary loop"));
          if (repeats_first(l.loops_bone_mm.back())) {
            r.fail(lat, "a closed loop must not repeat its first point at the end (the closing segment is implied)");
          }
        }
        if (v.contains("seed_mm")) l.seed_bone_mm = r.point(v["seed_mm"], at + "/seed_mm");
        break;
      }
      case LabelKind::Line:
        if (!v.contains("polyline_mm")) r.fail(at + "/polyline_mm", "missing: the line's points");
        l.polyline_bone_mm = r.points(v["polyline_mm"], at + "/polyline_mm", 2, "a line");
        break;
    }
    out.labels.push_back(std::move(l));
  }
  std::int64_t where = -1;
  std::string key;
  const std::string problem = first_problem(out, where, key);
  if (!problem.empty()) r.fail((where >= 0 ? "/labels/" + std::to_string(where) : std::string()) + "/" + key, problem);
  return out;
}

SampleLabels read_labels(const std::string& path) { return parse_labels(read_file(path), path); }

void validate(const SampleLabels& labels, const std::string& what) {
  std::int64_t where = -1;
  std::string key;
  const std::string problem = first_problem(labels, where, key);
  if (problem.empty()) return;
  std::string label = where >= 0 ? "label " + std::to_string(where) : std::string("header");
  if (where >= 0 && !labels.labels[static_cast<std::size_t>(where)].name.empty()) {
    label += " '" + labels.labels[static_cast<std::size_t>(where)].name + "'";
  }
  throw InvalidInput(what + ": " + label + ": " + key + ": " + problem);
}

std::string format_labels(const SampleLabels& labels) {
  validate(labels, "labels");
  // Written by hand (one point per line: diffable, small); every scalar through nlohmann's dump,
  // whose doubles are the shortest text that reads back as the same double.
  const auto str = [](const std::string& s) { return json(s).dump(); };
  const auto num = [](double x) { return json(x).dump(); };
  const auto point = [&](double x, double y, double z) { return "[" + num(x) + ", " + num(y) + ", " + num(z) + "]"; };
  const auto points = [&](const Points3& P, const std::string& indent) {
    std::string s = "[\n";
    for (Eigen::Index i = 0; i < P.rows(); ++i) {
      s += indent + "  " + point(P(i, 0), P(i, 1), P(i, 2)) + (i + 1 < P.rows() ? ",\n" : "\n");
    }
    return s + indent + "]";
  };
  std::string o = "{\n  \"schema\": " + str(kLabelsSchema) + ",\n";
  if (!labels.sample_id.empty()) o += "  \"sample_id\": " + str(labels.sample_id) + ",\n";
  std::vector<std::string> surface;
  if (!labels.reference_surface.empty()) surface.push_back("\"description\": " + str(labels.reference_surface));
  if (!labels.reference_file.empty()) surface.push_back("\"file\": " + str(labels.reference_file));
  if (!labels.reference_sha256.empty()) surface.push_back("\"sha256\": " + str(labels.reference_sha256));
  if (labels.reference_triangles > 0) surface.push_back("\"triangles\": " + std::to_string(labels.reference_triangles));
  if (!surface.empty()) {
    o += "  \"reference_surface\": {";
    for (std::size_t i = 0; i < surface.size(); ++i) o += (i ? ", " : "") + surface[i];
    o += "},\n";
  }
  o += "  \"world_from_bone\": [\n";
  const Eigen::Matrix4d m = labels.world_from_bone.matrix();
  for (int i = 0; i < 4; ++i) {
    o += "    [" + num(m(i, 0)) + ", " + num(m(i, 1)) + ", " + num(m(i, 2)) + ", " + num(m(i, 3)) + "]" +
         (i < 3 ? ",\n" : "\n");
  }
  o += "  ],\n  \"labels\": [";
  for (std::size_t n = 0; n < labels.labels.size(); ++n) {
    const Label& l = labels.labels[n];
    o += std::string(n ? "," : "") + "\n    {\"name\": " + str(l.name) + ", \"kind\": " + str(to_string(l.kind));
    if (!l.parent.empty()) o += ", \"parent\": " + str(l.parent);
    if (l.damaged) o += ", \"damaged\": true";
    if (!l.notes.empty()) o += ",\n     \"notes\": " + str(l.notes);
    switch (l.kind) {
      case LabelKind::Landmark:
        o += ",\n     \"point_mm\": " + point(l.point_bone_mm.x(), l.point_bone_mm.y(), l.point_bone_mm.z());
        break;
      case LabelKind::Region:
        if (l.seed_bone_mm) o += ",\n     \"seed_mm\": " + point(l.seed_bone_mm->x(), l.seed_bone_mm->y(), l.seed_bone_mm->z());
        o += ",\n     \"loops_mm\": [";
        for (std::size_t k = 0; k < l.loops_bone_mm.size(); ++k) {
          o += std::string(k ? ", " : "") + points(l.loops_bone_mm[k], "      ");
        }
        o += "]";
        break;
      case LabelKind::Line: o += ",\n     \"polyline_mm\": " + points(l.polyline_bone_mm, "     "); break;
    }
    o += "}";
  }
  o += labels.labels.empty() ? "]\n}\n" : "\n  ]\n}\n";
  return o;
}

std::vector<SlicerCurve> parse_slicer_curves(std::string_view text, const std::string& name) {
  std::vector<SlicerCurve> out;
  for (const detail::SlicerCurveData& c : detail::parse_mrk_curves(text, name)) {
    SlicerCurve curve;
    curve.name = c.name;
    curve.closed = c.closed;
    curve.points_mm.resize(static_cast<Eigen::Index>(c.points.size()), 3);
    for (std::size_t i = 0; i < c.points.size(); ++i) curve.points_mm.row(static_cast<Eigen::Index>(i)) = c.points[i].transpose();
    out.push_back(std::move(curve));
  }
  return out;
}

std::vector<SlicerCurve> read_slicer_curves(const std::string& path) { return parse_slicer_curves(read_file(path), path); }

void write_labels(const std::string& path, const SampleLabels& labels) {
  validate(labels, path);
  write_file_atomically(path, format_labels(labels));
}

}  // namespace osteon::morpho
