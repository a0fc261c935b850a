// stiffscope compensate: the compliant error compensation of a trajectory (crank angles or encoder counts and the
// handle's load per row) through the compensation library, from a file or a live stream; or the building of a
// workspace map (--build-map).
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <iostream>
#include <nlohmann/json.hpp>
#include <optional>
#include <sstream>

#include "command.hpp"
#include "options.hpp"
#include "stiffscope/calibration/encoder.hpp"
#include "stiffscope/compensation/compliance_map.hpp"
#include "stiffscope/recordings/atomic_file.hpp"

namespace {

namespace cp = stiffscope::compensation;
using stiffscope::app::RunError;

struct Options {
  std::string device, joints, map, trajectory, calibration, csv, json, map_out;
  stiffscope::analysis::ModelKind model = stiffscope::analysis::ModelKind::Vjm;
  bool build_map = false, gravity = false;
  std::optional<std::array<double, 3>> clearance_mm;
  int map_nodes = 25;
  void check() const;
};

void Options::check() const {
  if (build_map == map_out.empty())
    throw std::invalid_argument("--build-map and --map-out go together: give both to build a map, neither to compensate");
  if (build_map && (!trajectory.empty() || !map.empty() || !csv.empty() || !calibration.empty()))
    throw std::invalid_argument("--build-map takes --device, --model, --joints, --gravity, --map-nodes and --json only");
  if (!build_map && trajectory.empty()) throw std::invalid_argument("--trajectory FILE|- is required (or --build-map --map-out FILE)");
  if (trajectory == "-" && (!json.empty() || (!csv.empty() && csv != "-")))
    throw std::invalid_argument("with --trajectory - the rows go to standard output: leave out --json and --csv");
}

// The trajectory's columns, named by its header: the kind of each part is data, never guessed.
struct Columns {
  bool counts = false;   // counts1..3 (through --calibration) instead of theta1_rad..theta3_rad
  bool torques = false;  // tau1_nm..tau3_nm instead of fx_n..mz_nm
  std::size_t size() const { return 4 + (torques ? 3 : 6); }
};

std::vector<std::string> split(const std::string& line) {
  std::vector<std::string> f;
  std::stringstream s(line);
  for (std::string x; std::getline(s, x, ',');) {
    const auto a = x.find_first_not_of(" \t\r"), b = x.find_last_not_of(" \t\r");
    f.push_back(a == std::string::npos ? "" : x.substr(a, b - a + 1));
  }
  if (!line.empty() && line.back() == ',') f.push_back("");
  return f;
}

Columns parse_header(const std::string& line, const std::string& file, bool have_calibration) {
  const std::string want = "time_s, then theta1_rad,theta2_rad,theta3_rad (or counts1,counts2,counts3 with --calibration), "
                           "then fx_n,fy_n,fz_n,mx_nm,my_nm,mz_nm (or tau1_nm,tau2_nm,tau3_nm)";
  const std::vector<std::string> h = split(line);
  Columns c;
  auto is = [&](std::size_t from, std::initializer_list<const char*> names) {
    std::size_t i = from;
    for (const char* n : names)
      if (i >= h.size() || h[i++] != n) return false;
    return true;
  };
  c.counts = is(1, {"counts1", "counts2", "counts3"});
  c.torques = is(4, {"tau1_nm", "tau2_nm", "tau3_nm"});
  const bool ok = !h.empty() && h[0] == "time_s" && (c.counts || is(1, {"theta1_rad", "theta2_rad", "theta3_rad"})) &&
                  (c.torques || is(4, {"fx_n", "fy_n", "fz_n", "mx_nm", "my_nm", "mz_nm"})) && h.size() == c.size();
  if (!ok)
    throw RunError("the trajectory " + file + " (--trajectory) must start with a header row naming its columns: " + want);
  if (c.counts && !have_calibration)
    throw RunError("the trajectory " + file + " gives encoder counts, which need an encoder calibration (--calibration)");
  if (!c.counts && have_calibration)
    throw RunError("the trajectory " + file + " gives crank angles, so --calibration would not be used: leave it out");
  return c;
}

struct Row {
  double time_s = 0;
  std::array<double, 3> crank{};
  cp::Vec6 load = cp::Vec6::Zero();  // wrench, or the three torques in the first entries
};

Row parse_row(const std::string& line, const Columns& c, const std::string& file, long number,
              const stiffscope::calibration::EncoderCalibration* cal) {
  const std::vector<std::string> f = split(line);
  if (f.size() != c.size())
    throw RunError("the trajectory " + file + " line " + std::to_string(number) + " has " + std::to_string(f.size()) +
                   " fields, the header names " + std::to_string(c.size()));
  double v[10];
  for (std::size_t i = 0; i < f.size(); ++i) {
    char* end = nullptr;
    v[i] = std::strtod(f[i].c_str(), &end);
    if (f[i].empty() || *end != '\0' || !std::isfinite(v[i]))
      throw RunError("the trajectory " + file + " line " + std::to_string(number) + " field " + std::to_string(i + 1) +
                     " ('" + f[i].substr(0, 20) + "') is not a finite number");
  }
  Row r;
  r.time_s = v[0];
  Eigen::Vector3d a(v[1], v[2], v[3]);
  if (c.counts) a = cal->angles_rad(a);
  r.crank = {a[0], a[1], a[2]};
  for (std::size_t i = 4; i < c.size(); ++i) r.load[i - 4] = v[i];
  return r;
}

cp::Compensation apply(const cp::Compensator& comp, const Columns& c, const Row& r) {
  return c.torques ? comp.compensate_torques(r.crank, r.load.head<3>()) : comp.compensate(r.crank, r.load);
}

const char* kCsvHeader =
    "time_s,wrist_x_m,wrist_y_m,wrist_z_m,dx_m,dy_m,dz_m,rx_rad,ry_rad,rz_rad,corrected_x_m,corrected_y_m,corrected_z_m,flags\n";

std::string csv_line(double t, const cp::Compensation& r) {
  char buf[512];
  const auto& w = r.wrist_m;
  const auto& d = r.displacement;
  const auto& x = r.corrected_wrist_m;
  std::snprintf(buf, sizeof buf, "%.9g,%.12g,%.12g,%.12g,%.9g,%.9g,%.9g,%.9g,%.9g,%.9g,%.12g,%.12g,%.12g,%u\n", t, w[0],
                w[1], w[2], d[0], d[1], d[2], d[3], d[4], d[5], x[0], x[1], x[2], r.flags);
  return buf;
}

cp::Compensator make_compensator(const Options& o) {
  cp::CompensatorOptions co;
  co.model = o.model;
  co.joints = o.joints;
  co.include_gravity = o.gravity;
  if (o.clearance_mm) co.clearance_m = cp::Vec3((*o.clearance_mm)[0], (*o.clearance_mm)[1], (*o.clearance_mm)[2]) * 1e-3;
  cp::Compensator c(stiffscope::app::load_device_option(o.device), co);
  if (!o.map.empty()) {
    try {
      c.use_map(std::make_shared<const cp::ComplianceMap>(cp::ComplianceMap::load(o.map)));
    } catch (const std::runtime_error& e) {
      throw RunError(std::string(e.what()) + " (--map " + o.map + ")");
    }
  }
  return c;
}

nlohmann::json map_error_json(const cp::MapError& e) {
  return {{"samples", e.samples}, {"load_n", e.load_n}, {"max_um", e.max_um}, {"rms_um", e.rms_um},
          {"max_percent", 100 * e.max_relative}, {"rms_percent", 100 * e.rms_relative},
          {"worst_direction_max_um", e.worst_direction_max_um}, {"mean_deflection_um", e.mean_deflection_um}};
}

int build_map(const Options& o, bool quiet) {
  const cp::Compensator c = make_compensator(o);
  cp::MapOptions mo;
  mo.nodes_per_axis = o.map_nodes;
  const cp::ComplianceMap map = cp::ComplianceMap::build(c, mo);
  stiffscope::recordings::write_file_atomically(o.map_out, map.serialize());
  const cp::MapError& e = map.error();
  if (!o.json.empty())
    stiffscope::recordings::write_file_atomically(
        o.json, nlohmann::json{{"format", "stiffscope-compliance-map-report-1"}, {"map", o.map_out},
                               {"device_sha256", c.device_sha256()}, {"interpolation", cp::interpolation_name(map.interpolation())},
                               {"crank_step_deg", map.step_rad(0) * 180 / M_PI}, {"nodes_per_axis", map.nodes_per_axis()},
                               {"error", map_error_json(e)}}
                        .dump(1) + "\n");
  if (!quiet)
    std::printf("map %s: %s, %d nodes per crank axis (%.2f deg), %.1f MB; error against the exact model over %d random "
                "poses at %.3f N: max %.3f um, RMS %.3f um, max %.4f %% of the deflection\n",
                o.map_out.c_str(), cp::interpolation_name(map.interpolation()), map.nodes_per_axis(), map.step_rad(0) * 180 / M_PI,
                map.payload_bytes() / 1e6, e.samples, e.load_n, e.max_um, e.rms_um, 100 * e.max_relative);
  return 0;
}

// `-`: one output line per input line on stdout, flushed, for a live loop.
int stream(const cp::Compensator& c, const stiffscope::calibration::EncoderCalibration* cal) {
  std::string line;
  if (!std::getline(std::cin, line)) throw RunError("the trajectory stream (--trajectory -) ended before its header row");
  const Columns cols = parse_header(line, "on standard input", cal != nullptr);
  std::fputs(kCsvHeader, stdout);
  std::fflush(stdout);
  for (long n = 2; std::getline(std::cin, line); ++n) {
    if (line.empty()) continue;
    const Row r = parse_row(line, cols, "on standard input", n, cal);
    std::fputs(csv_line(r.time_s, apply(c, cols, r)).c_str(), stdout);
    std::fflush(stdout);
  }
  return 0;
}

int run(const Options& o, bool quiet) {
  if (o.build_map) return build_map(o, quiet);
  std::optional<stiffscope::calibration::EncoderCalibration> cal;
  if (!o.calibration.empty()) cal = stiffscope::calibration::load_encoder_calibration(o.calibration);
  const cp::Compensator c = make_compensator(o);
  if (o.trajectory == "-") return stream(c, cal ? &*cal : nullptr);
  std::ifstream in(o.trajectory);
  std::string line;
  std::getline(in, line);
  const Columns cols = parse_header(line, o.trajectory, cal.has_value());
  std::string csv = kCsvHeader;
  long rows = 0, flagged = 0;
  double max_um = 0;
  for (long n = 2; std::getline(in, line); ++n) {
    if (line.empty()) continue;
    const Row r = parse_row(line, cols, o.trajectory, n, cal ? &*cal : nullptr);
    const cp::Compensation x = apply(c, cols, r);
    csv += csv_line(r.time_s, x);
    ++rows;
    flagged += x.flags != 0;
    max_um = std::max(max_um, x.displacement.head<3>().norm() * 1e6);
  }
  if (rows == 0) throw RunError("the trajectory " + o.trajectory + " has a header but no rows");
  if (!o.csv.empty()) {
    if (o.csv == "-") std::fputs(csv.c_str(), stdout);
    else stiffscope::recordings::write_file_atomically(o.csv, csv);
  }
  if (!o.json.empty()) {
    nlohmann::json j{{"format", "stiffscope-compensation-1"}, {"device", c.device().source},
                     {"device_sha256", c.device_sha256()}, {"model", stiffscope::analysis::model_name(o.model)},
                     {"joints", c.joints_name()}, {"gravity_included", o.gravity}, {"path", c.has_map() ? "map" : "exact"},
                     {"rows", rows}, {"flagged_rows", flagged}, {"max_displacement_um", max_um}};
    if (c.has_map()) j["map"] = o.map;
    const std::string text = j.dump(1) + "\n";
    if (o.json == "-") std::fputs(text.c_str(), stdout);
    else stiffscope::recordings::write_file_atomically(o.json, text);
  }
  if (!quiet)
    std::printf("%ld rows compensated (%s, joints %s, %s path): displacement of W_r up to %.1f um, %ld rows flagged%s\n",
                rows, stiffscope::analysis::model_name(o.model), c.joints_name().c_str(), c.has_map() ? "map" : "exact",
                max_um, flagged, o.csv.empty() ? " (give --csv FILE for the corrected positions)" : "");
  return 0;
}

void add_options(CLI::App& app, stiffscope::app::Files& io, const std::shared_ptr<Options>& o) {
  namespace a = stiffscope::app;
  a::add_device(app, io, o->device);
  a::add_model(app, o->model, true);
  a::add_joints(app, o->joints)->description("joint set of the device file (default: identified if it has one, else thesis)");
  a::add_input(app, io, "--map", o->map, "compliance map", "a workspace map from --build-map (default: the exact model every row)");
  app.add_option("--trajectory", o->trajectory,
                 "the trajectory CSV (header time_s, theta1_rad..theta3_rad or counts1..counts3, fx_n..mz_nm or "
                 "tau1_nm..tau3_nm); '-' = a stream on standard input, one line out per line in")
      ->type_name("FILE|-");
  io.input("--trajectory", "trajectory", [o] { return o->trajectory.empty() || o->trajectory == "-" ? std::vector<std::string>{} : std::vector<std::string>{o->trajectory}; });
  a::add_input(app, io, "--calibration", o->calibration, "encoder calibration",
               "encoder calibration JSON (from `stiffscope encoders --json`), for a trajectory of encoder counts");
  a::add_output(app, io, "--csv", o->csv, "the corrected positions per row as CSV ('-' = standard output)", true);
  a::add_json(app, io, o->json, "the summary (with --build-map: the map's error report)");
  app.add_flag("--gravity", o->gravity, "add the device's own weight (the SMA's gravity wrench) to the load");
  app.add_option_function<std::string>(
         "--clearance-mm", [o](const std::string& s) { o->clearance_mm = a::parse_triple(s, "--clearance-mm", {0, 10, false, false, "mm"}); },
         "dead-band treatment of a wrist clearance (half-gap per axis, from the diagnosis's clearance), mm")
      ->type_name("X,Y,Z");
  app.add_flag("--build-map", o->build_map, "build a workspace map of the exact model instead (writes --map-out)");
  a::add_output(app, io, "--map-out", o->map_out, "the workspace map to write (with --build-map)");
  a::add_integer(app, "--map-nodes", o->map_nodes, 4, 200, "the map's grid nodes per crank angle across the box (default 25)");
}

stiffscope::app::Register reg(
    "compensate", "Compensate the compliant error of W_r along a trajectory (or build a workspace map)",
    [](CLI::App& app, stiffscope::app::Files& io) {
      namespace a = stiffscope::app;
      auto o = std::make_shared<Options>();
      add_options(app, io, o);
      app.footer(a::examples(
          {"stiffscope compensate --device config/hiphad.yaml --trajectory path.csv --csv corrected.csv",
           "stiffscope compensate --build-map --device config/hiphad.yaml --map-out hiphad.map"},
          "A live loop: my_controller | stiffscope compensate --device identified.yaml --map hiphad.map --trajectory - "
          "(one corrected line per line in). compensation/README.md has the formats and the C interface."));
      return [o, &io] {
        stiffscope::app::check_usage(*o);
        return run(*o, io.stdout_taken());
      };
    });

}  // namespace
