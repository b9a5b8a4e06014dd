// osteon morpho measure MESH [--landmarks FILE] [--json]: osteometric measurements of a long
// bone from its surface (docs/morpho.md, "Measurements"): maximum length on a virtual
// osteometric board, the midshaft section's circumference and diameters, distances between the
// given landmarks, and optionally a head diameter by a robust sphere fit around a landmark.
// With --bone: the osteometric catalog of that bone (docs/morpho.md, "Catalog"), and with
// --reference the z-score and percentile of each value in the Goldman population.
#include "cli.h"
#include "json_fields.h"

#include "osteon/core/error.h"
#include "osteon/core/io.h"
#include "osteon/core/units.h"
#include "osteon/core/validate.h"
#include "osteon/morpho/landmark_files.h"
#include "osteon/morpho/catalog.h"
#include "osteon/morpho/measurements.h"
#include "osteon/morpho/reference_population.h"

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include <cmath>
#include <iostream>
#include <memory>
#include <optional>
#include <string>
#include <vector>

namespace osteon::cli {
namespace {

struct MeasureCliOptions {
  std::string path;
  InputOptions input;
  bool json = false;
  std::string landmarks;
  std::string specimen;
  std::vector<std::string> axis_landmarks;
  double max_tilt_deg = 10;
  double level = 0.5;
  std::string head_landmark;
  double head_radius_mm = 20;
  std::string bone;       ///< --bone femur|tibia|humerus: the catalog
  std::string side;       ///< --side L|R
  std::string sex;        ///< --sex F|M
  std::string reference;  ///< --reference Goldman.csv
};

// One catalog value placed in the reference population: the group of the entry's Goldman column,
// the given sex (both when not given) and side (left and right pooled when not given).
struct Placed {
  std::optional<morpho::ReferenceComparison> comparison;
  std::string column, reason;
};

Placed place(const morpho::ReferencePopulation& population, const morpho::CatalogEntry& entry,
             const morpho::CatalogMeasurement& m, morpho::Sex sex, morpho::Side side) {
  Placed p;
  if (entry.goldman_column.empty()) {
    p.reason = "no Goldman column for this measurement";
  } else if (!population.has_column(entry.goldman_column)) {
    p.reason = "the reference file has no column " + entry.goldman_column;
  } else if (!m.value_mm) {
    p.reason = "no value";
  } else {
    p.column = side == morpho::Side::Unknown ? "L" + entry.goldman_column + "+R" + entry.goldman_column
                                             : morpho::goldman_column(entry, side);
    p.comparison = population.compare(entry.goldman_column, sex, side, *m.value_mm);
    if (!p.comparison) p.reason = "fewer than 2 reference values in the group";
  }
  return p;
}

std::string group_name(morpho::Sex sex, morpho::Side side) {
  return std::string(sex == morpho::Sex::Unknown ? "both sexes" : morpho::to_string(sex)) + ", " +
         (side == morpho::Side::Unknown ? "left+right" : morpho::to_string(side));
}

const morpho::Landmark& defined_landmark(const morpho::LandmarkList& list, const std::string& name,
                                         const std::string& file, const std::string& flag) {
  const auto i = list.find(name);
  if (!i) throw FileError(file, "", "has no landmark named '" + name + "' (asked for by " + flag + ")");
  const morpho::Landmark& l = list.landmarks[*i];
  if (l.is_missing()) throw FileError(file, "", "landmark '" + name + "' (asked for by " + flag + ") is missing");
  return l;
}

nlohmann::ordered_json null_or(const std::optional<double>& x) {
  return x ? nlohmann::ordered_json(*x) : nlohmann::ordered_json(nullptr);
}

void run_measure(const MeasureCliOptions& options) {
  const ReadOptions read = to_read_options(options.input);
  const GeometryData data = read_geometry(options.path, read);
  if (data.mesh.n_faces() == 0) {
    throw FileError(options.path, "", "holds points only (no faces), but osteon morpho measure needs a mesh");
  }
  validate(data.mesh, "osteon morpho measure: '" + options.path + "'");

  std::optional<morpho::LandmarkList> landmarks;
  if (!options.landmarks.empty()) {
    const morpho::LandmarkFile file = morpho::read_landmark_file(options.landmarks);
    landmarks = morpho::select_specimen(
        file, options.landmarks,
        options.specimen.empty() ? std::optional<std::string>() : std::optional<std::string>(options.specimen));
  } else if (!options.axis_landmarks.empty() || !options.head_landmark.empty()) {
    throw InvalidInput("--axis-landmarks and --head-landmark need --landmarks FILE");
  }

  morpho::LongBoneOptions bone;
  bone.pose.name = "'" + options.path + "'";
  bone.length.max_tilt_deg = options.max_tilt_deg;
  bone.section_level = options.level;
  if (!options.axis_landmarks.empty()) {
    if (options.axis_landmarks.size() != 2) throw InvalidInput("--axis-landmarks takes two names: FROM,TO");
    const auto& a = defined_landmark(*landmarks, options.axis_landmarks[0], options.landmarks, "--axis-landmarks");
    const auto& b = defined_landmark(*landmarks, options.axis_landmarks[1], options.landmarks, "--axis-landmarks");
    const Eigen::Vector3d axis = *b.position_mm - *a.position_mm;
    if (!(axis.norm() > 0)) throw InvalidInput("--axis-landmarks: the two landmarks coincide");
    bone.length.axis = axis;
  }
  const morpho::LongBoneResult m = morpho::measure_long_bone(data.mesh, bone);

  // The catalog (--bone), placed in the reference population (--reference).
  std::optional<morpho::CatalogResult> catalog;
  std::optional<morpho::ReferencePopulation> population;
  morpho::Side side = morpho::Side::Unknown;
  morpho::Sex sex = morpho::Sex::Unknown;
  std::vector<morpho::CatalogEntry> entries;
  std::vector<Placed> placed;
  if (options.bone.empty()) {
    if (!options.side.empty() || !options.sex.empty() || !options.reference.empty()) {
      throw InvalidInput("--side, --sex and --reference need --bone femur|tibia|humerus");
    }
  } else {
    const auto b = morpho::parse_bone(options.bone);
    if (!b) throw InvalidInput("--bone '" + options.bone + "': expected femur, tibia or humerus");
    if (!options.side.empty()) {
      const auto s = morpho::parse_side(options.side);
      if (!s) throw InvalidInput("--side '" + options.side + "': expected L or R");
      side = *s;
    }
    if (!options.sex.empty()) {
      const auto s = morpho::parse_sex(options.sex);
      if (!s) throw InvalidInput("--sex '" + options.sex + "': expected F or M");
      sex = *s;
    }
    morpho::CatalogOptions c;
    c.bone = *b;
    c.side = side;
    c.landmarks = landmarks;
    c.max_tilt_deg = options.max_tilt_deg;
    c.name = "'" + options.path + "'";
    catalog = morpho::measure_catalog_detailed(data.mesh, c);
    entries = morpho::catalog_entries(*b);
    if (!options.reference.empty()) {
      population = morpho::ReferencePopulation::read_csv(options.reference);
      for (std::size_t i = 0; i < entries.size(); ++i) {
        placed.push_back(place(*population, entries[i], catalog->measurements[i], sex, side));
      }
    }
  }

  std::optional<morpho::SphereFitResult> head;
  if (!options.head_landmark.empty()) {
    const auto& l = defined_landmark(*landmarks, options.head_landmark, options.landmarks, "--head-landmark");
    const std::vector<std::int64_t> rows = morpho::points_within(data.mesh.V, *l.position_mm, options.head_radius_mm);
    if (rows.size() < 4) {
      throw InvalidInput("--head-landmark '" + options.head_landmark + "': only " + std::to_string(rows.size()) +
                         " mesh vertices within --head-radius " + fixed(options.head_radius_mm, 1) + " mm");
    }
    Points3 P(static_cast<Eigen::Index>(rows.size()), 3);
    for (std::size_t i = 0; i < rows.size(); ++i) P.row(static_cast<Eigen::Index>(i)) = data.mesh.V.row(rows[i]);
    head = morpho::fit_sphere(P);
  }
  std::vector<morpho::LandmarkDistance> distances;
  if (landmarks) distances = morpho::all_landmark_distances(*landmarks);

  Diagnostics diagnostics = data.diagnostics;
  if (auto unit = unit_diagnostic(bounding_box(data.mesh.V), options.path)) diagnostics.push_back(*unit);
  diagnostics.insert(diagnostics.end(), m.diagnostics.begin(), m.diagnostics.end());
  if (head) diagnostics.insert(diagnostics.end(), head->diagnostics.begin(), head->diagnostics.end());
  if (catalog) {
    for (const Diagnostic& d : catalog->diagnostics) {
      if (d.code.rfind("catalog.", 0) == 0) diagnostics.push_back(d);  // pose/section ones are already listed
    }
    for (std::size_t i = 0; i < placed.size(); ++i) {
      if (placed[i].comparison && placed[i].comparison->implausible) {
        diagnostics.push_back({"reference.implausible",
                               catalog->measurements[i].id + " = " + fixed(*catalog->measurements[i].value_mm, 2) +
                                   " mm is " + fixed(placed[i].comparison->z, 2) + " SD from the mean of " +
                                   placed[i].column + " (" + group_name(sex, side) +
                                   "): implausible (a wrong unit, a wrong bone or side, a broken mesh?)"});
      }
    }
  }

  const morpho::SectionResult& s = m.midshaft;
  const bool section = s.outer >= 0;
  auto sec = [&](double x) { return section ? std::optional<double>(x) : std::nullopt; };
  if (options.json) {
    nlohmann::ordered_json j;
    j["schema"] = "osteon.morpho.measure/1";
    j["input"] = {{"path", data.info.path},
                  {"unit", options.input.unit},
                  {"vertices", data.mesh.n_vertices()},
                  {"faces", data.mesh.n_faces()},
                  {"landmarks", options.landmarks.empty() ? nlohmann::ordered_json(nullptr)
                                                          : nlohmann::ordered_json(options.landmarks)}};
    j["pose_method"] = morpho::to_string(m.pose.method);
    j["board_axis"] = vector_json(m.length.axis);
    j["board_axis_source"] = options.axis_landmarks.empty() ? "pose_axis_1" : "landmarks";
    j["maximum_length_mm"] = m.length.maximum_length_mm;
    j["axial_length_mm"] = m.length.axial_length_mm;
    j["maximum_length_direction"] = vector_json(m.length.direction);
    j["maximum_length_tilt_deg"] = m.length.tilt_deg;
    j["max_tilt_deg"] = options.max_tilt_deg;
    j["maximum_length_at_tilt_limit"] = m.length.at_tilt_limit;
    j["maximum_length_ends_mm"] = {vector_json(m.length.end_low_mm), vector_json(m.length.end_high_mm)};
    nlohmann::ordered_json mid;
    mid["level"] = m.section_level;
    mid["plane_point_mm"] = vector_json(s.point_mm);
    mid["plane_normal"] = vector_json(s.normal);
    mid["e1"] = vector_json(s.e1);
    mid["e2"] = vector_json(s.e2);
    mid["circumference_mm"] = null_or(sec(s.hull_perimeter_mm));
    mid["contour_perimeter_mm"] = null_or(sec(s.perimeter_mm));
    mid["area_mm2"] = null_or(sec(s.area_mm2));
    mid["diameter_e1_mm"] = null_or(sec(s.diameter_e1_mm));
    mid["diameter_e2_mm"] = null_or(sec(s.diameter_e2_mm));
    mid["max_diameter_mm"] = null_or(sec(s.max_diameter_mm));
    mid["min_diameter_mm"] = null_or(sec(s.min_diameter_mm));
    int n_closed = 0;
    for (const auto& loop : s.loops) n_closed += loop.closed;
    mid["closed_loops"] = n_closed;
    mid["open_chains"] = static_cast<int>(s.loops.size()) - n_closed;
    mid["reason"] = section ? nlohmann::ordered_json(nullptr)
                            : nlohmann::ordered_json("no closed section loop at this level");
    j["midshaft"] = mid;
    if (head) {
      j["head"] = {{"landmark", options.head_landmark},
                   {"radius_searched_mm", options.head_radius_mm},
                   {"diameter_mm", head->diameter_mm},
                   {"center_mm", vector_json(head->center_mm)},
                   {"n_points", head->n_points},
                   {"n_inliers", head->n_inliers},
                   {"rms_residual_mm", head->rms_residual_mm},
                   {"loss", "cauchy"},
                   {"converged", head->converged}};
    } else {
      j["head"] = nullptr;
    }
    nlohmann::ordered_json d = nlohmann::ordered_json::array();
    for (const auto& x : distances) {
      d.push_back({{"from", x.from},
                   {"to", x.to},
                   {"distance_mm", null_or(x.distance_mm)},
                   {"reason", x.reason.empty() ? nlohmann::ordered_json(nullptr) : nlohmann::ordered_json(x.reason)}});
    }
    j["landmark_distances"] = d;
    if (catalog) {
      nlohmann::ordered_json c;
      c["bone"] = options.bone;
      c["side"] = morpho::to_string(side);
      c["sex"] = morpho::to_string(sex);
      const morpho::CatalogFrame& f = catalog->frame;
      c["frame"] = {{"proximal_decided", f.proximal_decided},
                    {"proximal_rule", f.proximal_rule},
                    {"long_axis", vector_json(f.long_axis)},
                    {"ml_axis", f.ml_axis ? vector_json(*f.ml_axis) : nlohmann::ordered_json(nullptr)},
                    {"ml_rule", f.ml_rule},
                    {"axial_length_mm", f.axial_length_mm}};
      c["reference"] = population ? nlohmann::ordered_json({{"path", population->path()},
                                                            {"rows", population->n_rows()},
                                                            {"group", group_name(sex, side)}})
                                  : nlohmann::ordered_json(nullptr);
      nlohmann::ordered_json list = nlohmann::ordered_json::array();
      for (std::size_t i = 0; i < entries.size(); ++i) {
        const morpho::CatalogMeasurement& x = catalog->measurements[i];
        nlohmann::ordered_json e;
        e["id"] = x.id;
        e["name"] = x.name;
        e["value_mm"] = null_or(x.value_mm);
        e["unit"] = x.unit;
        e["method"] = x.method;
        e["definition"] = x.definition;
        e["goldman_column"] = x.goldman_column.empty() ? nlohmann::ordered_json(nullptr) : nlohmann::ordered_json(x.goldman_column);
        e["goldman_note"] = entries[i].goldman_note.empty() ? nlohmann::ordered_json(nullptr)
                                                             : nlohmann::ordered_json(entries[i].goldman_note);
        e["reason"] = x.reason.empty() ? nlohmann::ordered_json(nullptr) : nlohmann::ordered_json(x.reason);
        if (population) {
          const Placed& p = placed[i];
          if (p.comparison) {
            const morpho::ReferenceComparison& r = *p.comparison;
            e["reference"] = {{"column", p.column},      {"n", r.stats.n},
                              {"mean_mm", r.stats.mean_mm}, {"sd_mm", r.stats.sd_mm},
                              {"z", r.z},                 {"percentile", r.percentile},
                              {"implausible", r.implausible}};
          } else {
            e["reference"] = nullptr;
            e["reference_reason"] = p.reason;
          }
        }
        list.push_back(e);
      }
      c["measurements"] = list;
      j["catalog"] = c;
    }
    nlohmann::ordered_json list = nlohmann::ordered_json::array();
    for (const Diagnostic& x : diagnostics) list.push_back({{"code", x.code}, {"message", x.message}});
    j["diagnostics"] = list;
    std::cout << j.dump(2) << '\n';
    return;
  }
  std::cout << data.info.path << ": " << data.mesh.n_vertices() << " vertices, " << data.mesh.n_faces()
            << " triangles (mm)\n";
  std::cout << "  maximum length        " << fixed(m.length.maximum_length_mm, 2) << " mm (board axis "
            << (options.axis_landmarks.empty() ? "= pose axis 1" : "from landmarks") << ", turned "
            << fixed(m.length.tilt_deg, 2) << " deg of at most " << fixed(options.max_tilt_deg, 1) << ")\n";
  std::cout << "  axial length          " << fixed(m.length.axial_length_mm, 2) << " mm (bone parallel to the axis)\n";
  const std::string at = "at " + fixed(100 * m.section_level, 0) + "%";
  if (section) {
    std::cout << "  circumference " << at << "   " << fixed(s.hull_perimeter_mm, 2) << " mm (tape; contour "
              << fixed(s.perimeter_mm, 2) << " mm)\n";
    std::cout << "  diameters " << at << "       " << fixed(s.diameter_e1_mm, 2) << " x " << fixed(s.diameter_e2_mm, 2)
              << " mm along pose axes 2, 3 (min " << fixed(s.min_diameter_mm, 2) << ", max "
              << fixed(s.max_diameter_mm, 2) << ")\n";
  } else {
    std::cout << "  section " << at << "         n/a: no closed loop\n";
  }
  if (head) {
    std::cout << "  head diameter         " << fixed(head->diameter_mm, 2) << " mm (sphere fit to " << head->n_inliers
              << " of " << head->n_points << " vertices within " << fixed(options.head_radius_mm, 1) << " mm of '"
              << options.head_landmark << "', rms " << fixed(head->rms_residual_mm, 3) << " mm)\n";
  }
  for (const auto& x : distances) {
    std::cout << "  " << x.from << " - " << x.to << "  "
              << (x.distance_mm ? fixed(*x.distance_mm, 2) + " mm" : "n/a: " + x.reason) << '\n';
  }
  if (catalog) {
    const morpho::CatalogFrame& f = catalog->frame;
    std::cout << "  catalog: " << options.bone << ", side " << morpho::to_string(side) << "; proximal end: "
              << f.proximal_rule << "; ML axis: " << f.ml_rule << '\n';
    if (population) {
      std::cout << "  reference: " << population->path() << " (" << population->n_rows() << " individuals; "
                << group_name(sex, side) << ")\n";
    }
    for (std::size_t i = 0; i < entries.size(); ++i) {
      const morpho::CatalogMeasurement& x = catalog->measurements[i];
      std::string line = "    " + x.id;
      line.resize(std::max<std::size_t>(line.size() + 1, 38), ' ');
      if (x.value_mm) {
        line += fixed(*x.value_mm, 2) + " " + x.unit;
        if (population && placed[i].comparison) {
          const morpho::ReferenceComparison& r = *placed[i].comparison;
          line += "  z " + fixed(r.z, 2) + ", percentile " + fixed(r.percentile, 1) + " (" + placed[i].column +
                  ", n " + std::to_string(r.stats.n) + ", mean " + fixed(r.stats.mean_mm, 1) + ", sd " +
                  fixed(r.stats.sd_mm, 1) + ")" + (r.implausible ? "  IMPLAUSIBLE" : "");
        }
      } else {
        line += "n/a: " + x.reason;
      }
      std::cout << line << '\n';
    }
  }
  for (const Diagnostic& x : diagnostics) std::cout << "  note: " << x.message << " [" << x.code << "]\n";
}

}  // namespace

void add_morpho_measure(CLI::App& app) {
  auto options = std::make_shared<MeasureCliOptions>();
  CLI::App* command = morpho_group(app).add_subcommand(
      "measure", "Osteometric measurements of a long bone: maximum length (osteometric board), midshaft "
                 "circumference and diameters, landmark distances, head diameter (robust sphere fit)");
  command->add_option("mesh", options->path, "Bone mesh (PLY, OBJ, STL, OFF)")->required();
  add_input_options(*command, options->input);
  command->add_flag("--json", options->json, "Print one JSON object (schema osteon.morpho.measure/1) on stdout");
  command->add_option("--landmarks", options->landmarks,
                      "Landmark file (.mrk.json, .fcsv, .tps, .csv): every pairwise distance is reported");
  command->add_option("--specimen", options->specimen, "Specimen id in a landmark file holding several");
  command->add_option("--axis-landmarks", options->axis_landmarks,
                      "FROM,TO: the board axis through two landmarks instead of the pose's first axis")
      ->delimiter(',')
      ->expected(2);
  command->add_option("--tilt", options->max_tilt_deg,
                      "How far the bone may be turned on the board to maximise its length [deg]")
      ->capture_default_str()
      ->check(CLI::Range(0.0, 45.0));
  command->add_option("--level", options->level,
                      "Section level as a fraction of the axial length (0.5 = midshaft)")
      ->capture_default_str()
      ->check(CLI::Range(0.01, 0.99));
  command->add_option("--head-landmark", options->head_landmark,
                      "Fit a sphere to the vertices near this landmark (e.g. the femoral head apex)");
  command->add_option("--head-radius", options->head_radius_mm,
                      "Radius around --head-landmark whose vertices the sphere is fitted to [mm]")
      ->capture_default_str()
      ->check(CLI::PositiveNumber);
  command->add_option("--bone", options->bone,
                      "femur, tibia or humerus: report that bone's osteometric catalog (docs/morpho.md, Catalog)");
  command->add_option("--side", options->side, "L or R: the side of the bone (picks the Goldman column; needs --bone)");
  command->add_option("--sex", options->sex, "F or M: the reference group's sex (both when not given; needs --bone)");
  command->add_option("--reference", options->reference,
                      "Goldman.csv: z-score and percentile of each catalog value in the Goldman Osteometric Data Set "
                      "(e.g. ../shared/data/osteometry/Goldman.csv; needs --bone)");
  command->callback([options] { run_measure(*options); });
}

}  // namespace osteon::cli
