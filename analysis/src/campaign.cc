// analysis/campaign.cc - campaign JSON and plan YAML, with validation (see campaign.hpp).
#include "stiffscope/analysis/campaign.hpp"

#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <functional>
#include <map>
#include <nlohmann/json.hpp>
#include <set>
#include <sstream>
#include <stdexcept>
#include <tuple>

#include "stiffscope/core/text.hpp"
#include "stiffscope/core/yaml.hpp"
#include "stiffscope/analysis/kinematics.hpp"

namespace stiffscope::analysis {
namespace {

using nlohmann::json;

std::runtime_error err(const std::string& source, const std::string& what) {
  return std::runtime_error(source + ": " + what);
}

std::string entry(int i, const std::string& field) {
  return "measurement " + std::to_string(i) + " field '" + field + "'";
}

template <int N>
Eigen::Matrix<double, N, 1> vec(const json& e, const std::string& field, int i, const std::string& src) {
  if (!e.contains(field)) throw err(src, entry(i, field) + " is missing");
  const json& a = e.at(field);
  if (!a.is_array() || a.size() != N)
    throw err(src, entry(i, field) + " must be an array of " + std::to_string(N) + " numbers");
  Eigen::Matrix<double, N, 1> v;
  for (int k = 0; k < N; ++k) {
    if (a[k].is_null()) throw err(src, entry(i, field) + " holds NaN or null");
    if (!a[k].is_number()) throw err(src, entry(i, field) + " must hold numbers");
    v[k] = a[k].get<double>();
    if (!std::isfinite(v[k])) throw err(src, entry(i, field) + " holds a non-finite number");
  }
  return v;
}

double num(const json& e, const std::string& field, int i, const std::string& src) {
  if (!e.contains(field)) throw err(src, entry(i, field) + " is missing");
  const json& a = e.at(field);
  if (a.is_null()) throw err(src, entry(i, field) + " is NaN or null");
  if (!a.is_number()) throw err(src, entry(i, field) + " must be a number");
  const double v = a.get<double>();
  if (!std::isfinite(v)) throw err(src, entry(i, field) + " is not finite");
  return v;
}

// 36 numbers (mm, mrad) row-major -> SI 6x6 and back.
Mat6 mat6_from_mm_mrad(const Eigen::Matrix<double, 36, 1>& v) {
  Mat6 c;
  for (int a = 0; a < 6; ++a)
    for (int b = 0; b < 6; ++b) c(a, b) = v[6 * a + b] * 1e-6;  // mm^2, mm mrad, mrad^2 -> m^2, m rad, rad^2
  return c;
}
// The translation block only (9 numbers, mm^2).
std::vector<double> mm2_from_mat6(const Mat6& c) {
  std::vector<double> v(9);
  for (int a = 0; a < 3; ++a)
    for (int b = 0; b < 3; ++b) v[3 * a + b] = c(a, b) * 1e6;
  return v;
}
std::vector<double> mm_mrad_from_mat6(const Mat6& c) {
  std::vector<double> v(36);
  for (int a = 0; a < 6; ++a)
    for (int b = 0; b < 6; ++b) v[6 * a + b] = c(a, b) * 1e6;
  return v;
}

std::string node_str(const Vec3& v) {
  return "(" + core::general(v.x() * 1e3) + ", " + core::general(v.y() * 1e3) + ", " + core::general(v.z() * 1e3) + ") mm";
}

void check_node(const Vec3& n, const DeviceModel& m, const std::string& what) {
  const double lo = m.geometry.workspace_min_m - 1e-6, hi = m.geometry.workspace_max_m + 1e-6;
  for (int k = 0; k < 3; ++k)
    if (n[k] < lo || n[k] > hi)
      throw std::runtime_error(what + ": node " + node_str(n) + " is outside the workspace (" +
                               core::fixed(m.geometry.workspace_min_m * 1e3, 6) + " to " +
                               core::fixed(m.geometry.workspace_max_m * 1e3, 6) + " mm on every axis)");
  try {
    inverse_kinematics(m, n);
  } catch (const KinematicsError& e) {
    throw std::runtime_error(what + ": node " + node_str(n) + " is not reachable (" + e.what() + ")");
  }
}

}  // namespace

std::pair<int, double> parse_direction(const std::string& s) {
  if (s.size() != 3 || (s[0] != '+' && s[0] != '-') || s[1] != 'u' || s[2] < '1' || s[2] > '3')
    throw std::invalid_argument("direction " + core::quoted(s) + " is not one of +u1, -u1, +u2, -u2, +u3, -u3");
  return {s[2] - '1', s[0] == '+' ? 1.0 : -1.0};
}

Vec3 PlannedMeasurement::load_n() const {
  const auto [axis, sign] = parse_direction(direction);
  Vec3 f = Vec3::Zero();
  f[axis] = sign * load_level_n;
  return f;
}

Measurement planned_measurement(const PlannedMeasurement& p) {
  Measurement x;
  x.node_m = p.node_m;
  x.load_level_n = p.load_level_n;
  x.load_n = p.load_n();
  x.direction = p.direction;
  x.repetition = p.repetition;
  x.capture_index = p.capture_index;
  x.branch = p.branch;
  x.reference_capture = p.reference_capture;
  x.time_s = p.time_s;
  x.reference_time_s = p.reference_time_s;
  return x;
}

std::vector<size_t> capture_order(const Campaign& c) {
  std::vector<size_t> o(c.measurements.size());
  for (size_t i = 0; i < o.size(); ++i) o[i] = i;
  std::stable_sort(o.begin(), o.end(), [&](size_t a, size_t b) {
    return c.measurements[a].capture_index < c.measurements[b].capture_index;
  });
  return o;
}

namespace {

// One measurement's own fields: finite, a load along its direction in N, a displacement in mm, a covariance in mm^2
// (mrad^2) that is symmetric and positive definite, time stamps and a reference capture before it.
void validate_measurement(const Measurement& x, int ii, const DeviceModel& m, const std::string& src) {
  if (!x.node_m.allFinite()) throw err(src, entry(ii, "node_mm") + " holds a non-finite number");
  if (!x.load_n.allFinite()) throw err(src, entry(ii, "load_n") + " holds a non-finite number");
  if (!x.displacement_m.allFinite()) throw err(src, entry(ii, "displacement_mm") + " holds a non-finite number");
  if (!x.rotation_rad.allFinite()) throw err(src, entry(ii, "rotation_mrad") + " holds a non-finite number");
  if (!std::isfinite(x.load_level_n)) throw err(src, entry(ii, "load_level_n") + " is not finite");
  check_node(x.node_m, m, src + ": measurement " + std::to_string(ii));
  std::pair<int, double> d;
  try {
    d = parse_direction(x.direction);
  } catch (const std::invalid_argument& e) {
    throw err(src, entry(ii, "direction") + ": " + e.what());
  }
  const double f = x.load_n.norm();
  if (f == 0 || x.load_level_n == 0) throw err(src, entry(ii, "load_n") + " is a zero load");
  if (x.load_level_n < 0) throw err(src, entry(ii, "load_level_n") + " must be a positive magnitude in N");
  if (f > 1e4) throw err(src, entry(ii, "load_n") + " exceeds 10 kN: the units cannot be right (N expected)");
  if (std::abs(f - x.load_level_n) > 0.01 * x.load_level_n)
    throw err(src, entry(ii, "load_level_n") + " differs from |load_n| by more than 1 %");
  if (d.second * x.load_n[d.first] < 0.99 * f)
    throw err(src, entry(ii, "load_n") + " does not point along its direction " + x.direction);
  if (x.displacement_m.norm() > 0.05)
    throw err(src, entry(ii, "displacement_mm") +
                       " exceeds 50 mm: the units cannot be right for a compliant displacement (mm expected)");
  if (x.has_rotation && x.rotation_rad.norm() > 0.5)
    throw err(src, entry(ii, "rotation_mrad") + " exceeds 500 mrad: the units cannot be right (mrad expected)");
  if (x.unknown_axis[0] && x.unknown_axis[1] && x.unknown_axis[2])
    throw err(src, "measurement " + std::to_string(ii) + " has no measured displacement component");
  const bool six = x.has_rotation;
  const std::string cov_field = six ? "covariance_mm_mrad" : "covariance_mm2";
  const Eigen::MatrixXd cv = six ? Eigen::MatrixXd(x.covariance) : Eigen::MatrixXd(x.translation_covariance());
  if (!cv.allFinite()) throw err(src, entry(ii, cov_field) + " holds a non-finite number");
  if ((cv - cv.transpose()).norm() > 1e-9 * cv.norm() + 1e-30) throw err(src, entry(ii, cov_field) + " is not symmetric");
  Eigen::LLT<Eigen::MatrixXd> llt(cv);
  if (llt.info() != Eigen::Success || cv.diagonal().minCoeff() <= 0)
    throw err(src, entry(ii, cov_field) + " is not positive definite");
  if (cv.diagonal().head<3>().maxCoeff() > 1e-4)
    throw err(src, entry(ii, cov_field) + " implies a sigma above 10 mm: the units cannot be right (mm^2 expected)");
  if (six && cv.diagonal().tail<3>().maxCoeff() > 0.25)
    throw err(src, entry(ii, cov_field) + " implies a rotation sigma above 500 mrad: the units cannot be right (mrad^2 expected)");
  if (x.time_s == x.time_s || x.reference_time_s == x.reference_time_s) {
    if (!std::isfinite(x.time_s) || !std::isfinite(x.reference_time_s))
      throw err(src, entry(ii, "time_s") + " and 'reference_time_s' must both be given as finite seconds");
    if (x.reference_time_s > x.time_s)
      throw err(src, entry(ii, "reference_time_s") + " is later than the capture's own time_s");
  }
  if (x.reference_capture >= 0 && x.reference_capture >= x.capture_index)
    throw err(src, entry(ii, "reference_capture") + " must be a capture before this one (capture_index " +
                       std::to_string(x.capture_index) + ")");
}

// Time stamps: all measurements or none; references: an unloaded capture of its own, at one node.
void validate_times_and_references(const Campaign& c, const std::string& src) {
  size_t timed = 0;
  for (const Measurement& x : c.measurements) timed += std::isfinite(x.time_s);
  if (timed != 0 && timed != c.measurements.size())
    throw err(src, "field 'time_s' is given for " + std::to_string(timed) + " of " + std::to_string(c.measurements.size()) +
                       " measurements (all or none)");
  std::map<int, size_t> loaded, ref_node;
  for (size_t i = 0; i < c.measurements.size(); ++i) loaded[c.measurements[i].capture_index] = i;
  for (size_t i = 0; i < c.measurements.size(); ++i) {
    const Measurement& x = c.measurements[i];
    if (x.reference_capture < 0) continue;
    if (loaded.count(x.reference_capture))
      throw err(src, entry(static_cast<int>(i), "reference_capture") + " is the capture of measurement " +
                         std::to_string(loaded[x.reference_capture]) + ", not an unloaded reference");
    auto [it, fresh] = ref_node.emplace(x.reference_capture, i);
    if (!fresh && (c.measurements[it->second].node_m - x.node_m).norm() > 1e-9)
      throw err(src, entry(static_cast<int>(i), "reference_capture") + " is shared with measurement " +
                         std::to_string(it->second) + " at another node");
  }
}

// The cross-covariances: pairs of measurements sharing a reference capture, each once, jointly positive definite.
void validate_cross_covariances(const Campaign& c, const std::string& src) {
  std::set<std::pair<int, int>> pairs;
  const int n = static_cast<int>(c.measurements.size());
  for (size_t k = 0; k < c.cross_covariances.size(); ++k) {
    const CrossCovariance& x = c.cross_covariances[k];
    const std::string where = "cross_covariances entry " + std::to_string(k);
    if (x.a < 0 || x.b >= n || x.a >= x.b)
      throw err(src, where + " field 'a'/'b' must be measurement indices a < b below " + std::to_string(n));
    if (!x.covariance.allFinite()) throw err(src, where + " holds a non-finite number");
    const Measurement &ma = c.measurements[x.a], &mb = c.measurements[x.b];
    if (ma.reference_capture < 0 || ma.reference_capture != mb.reference_capture)
      throw err(src, where + " joins measurements " + std::to_string(x.a) + " and " + std::to_string(x.b) +
                         " that do not share a reference capture");
    if (!pairs.insert({x.a, x.b}).second) throw err(src, where + " repeats the pair " + std::to_string(x.a) + ", " + std::to_string(x.b));
  }
  for (const std::vector<int>& g : correlated_groups(c)) {
    if (g.size() < 2) continue;
    bool rot = true;
    for (int i : g) rot = rot && c.measurements[i].has_rotation;
    Eigen::LLT<Eigen::MatrixXd> llt(joint_covariance(c, g, rot));
    if (llt.info() != Eigen::Success)
      throw err(src, "field 'cross_covariances': the joint covariance of measurements " + std::to_string(g.front()) + " to " +
                         std::to_string(g.back()) + " (sharing reference capture " +
                         std::to_string(c.measurements[g.front()].reference_capture) + ") is not positive definite");
  }
}

// An unloading capture is reached by removing load: the capture before it (capture order) is at the same node and
// direction with a larger load (the load path of campaign.hpp).
void validate_load_path(const Campaign& c, const std::string& src) {
  const std::vector<size_t> order = capture_order(c);
  for (size_t k = 0; k < order.size(); ++k) {
    const Measurement& x = c.measurements[order[k]];
    if (x.branch != "unloading") continue;
    const Measurement* prev = k ? &c.measurements[order[k - 1]] : nullptr;
    if (!prev || (prev->node_m - x.node_m).norm() > 1e-9 || prev->direction != x.direction ||
        prev->load_level_n <= x.load_level_n)
      throw err(src, entry(static_cast<int>(order[k]), "branch") +
                         " is \"unloading\" but the previous capture is not at the same node and direction with a larger load");
  }
}

}  // namespace

void validate_campaign(const Campaign& c, const DeviceModel& m) {
  const std::string& src = c.source;
  if (c.measurements.empty()) throw err(src, "the campaign holds no measurements");
  std::set<std::tuple<long, long, long, std::string, long, int, std::string>> seen;
  std::set<std::string> measured_dirs;
  for (size_t i = 0; i < c.measurements.size(); ++i) {
    const Measurement& x = c.measurements[i];
    validate_measurement(x, static_cast<int>(i), m, src);
    const auto key = std::make_tuple(std::lround(x.node_m.x() * 1e6), std::lround(x.node_m.y() * 1e6),
                                     std::lround(x.node_m.z() * 1e6), x.direction, std::lround(x.load_level_n * 1e4),
                                     x.repetition, x.branch);
    if (x.branch != "loading" && x.branch != "unloading")
      throw err(src, entry(static_cast<int>(i), "branch") + " must be \"loading\" or \"unloading\", not \"" + x.branch + "\"");
    if (!seen.insert(key).second)
      throw err(src, "measurement " + std::to_string(i) + " duplicates an earlier entry (node " + node_str(x.node_m) +
                         ", direction " + x.direction + ", load " + core::fixed(x.load_level_n, 6) + " N, repetition " +
                         std::to_string(x.repetition) + ", branch " + x.branch + ")");
    measured_dirs.insert(x.direction);
  }
  validate_times_and_references(c, src);
  validate_cross_covariances(c, src);
  validate_load_path(c, src);
  for (const std::string& d : c.directions) {
    try {
      parse_direction(d);
    } catch (const std::invalid_argument& e) {
      throw err(src, std::string("field 'directions': ") + e.what());
    }
    if (!measured_dirs.count(d)) throw err(src, "direction " + d + " is declared in 'directions' but has no measurements");
  }
}

namespace {

// A string field of `o`, "" when absent or null.
std::string string_field(const json& o, const std::string& field, const std::string& where, const std::string& src) {
  if (!o.contains(field) || o[field].is_null()) return "";
  if (!o[field].is_string()) throw err(src, where + "field '" + field + "' must be a string");
  return o[field].get<std::string>();
}

// The provenance: a v2 campaign's object, or a v1 campaign's 'device'.
Provenance parse_provenance(const json& j, bool v2, const std::string& src) {
  Provenance pv;
  if (v2 && j.contains("provenance")) {
    const json& p = j["provenance"];
    if (!p.is_object()) throw err(src, "field 'provenance' must be an object");
    auto str = [&](const std::string& field) { return string_field(p, field, "provenance ", src); };
    pv.device = str("device");
    pv.device_sha256 = str("device_sha256");
    pv.rig = str("rig");
    pv.rig_sha256 = str("rig_sha256");
    pv.session = str("session");
    pv.software_version = str("software_version");
    pv.produced_by = str("produced_by");
    pv.session_rig_sha256 = str("session_rig_sha256");
    pv.session_sha256 = str("session_sha256");
    if (p.contains("processing")) {
      if (!p["processing"].is_object()) throw err(src, "field 'provenance.processing' must be an object of strings");
      for (const auto& [k, v] : p["processing"].items()) {
        if (!v.is_string()) throw err(src, "field 'provenance.processing' must hold strings (its values are not all strings)");
        pv.processing[k] = v.get<std::string>();
      }
    }
  } else if (!v2) {
    pv.device = string_field(j, "device", "", src);
  }
  return pv;
}

// Measurement i of the campaign's 'measurements' (mm, mrad, mm^2 to SI).
Measurement parse_measurement(const json& e, int i, bool v2, const std::string& src) {
  if (!e.is_object()) throw err(src, "measurement " + std::to_string(i) + " must be an object");
  Measurement x;
  x.node_m = vec<3>(e, "node_mm", i, src) * 1e-3;
  x.load_n = vec<3>(e, "load_n", i, src);
  x.load_level_n = num(e, "load_level_n", i, src);
  if (!e.contains("direction") || !e["direction"].is_string()) throw err(src, entry(i, "direction") + " must be a string");
  x.direction = e["direction"].get<std::string>();
  x.repetition = static_cast<int>(num(e, "repetition", i, src));
  x.capture_index = static_cast<int>(num(e, "capture_index", i, src));
  if (e.contains("branch")) {
    if (!e["branch"].is_string()) throw err(src, entry(i, "branch") + " must be the string \"loading\" or \"unloading\"");
    x.branch = e["branch"].get<std::string>();
  }
  x.displacement_m = vec<3>(e, "displacement_mm", i, src) * 1e-3;
  if (e.contains("rotation_mrad")) {
    x.has_rotation = true;
    x.rotation_rad = vec<3>(e, "rotation_mrad", i, src) * 1e-3;
  }
  if (v2 && e.contains("covariance_mm_mrad")) {
    if (!x.has_rotation) throw err(src, entry(i, "covariance_mm_mrad") + " needs 'rotation_mrad' (use 'covariance_mm2' without rotations)");
    x.covariance = mat6_from_mm_mrad(vec<36>(e, "covariance_mm_mrad", i, src));
  } else {
    const Eigen::Matrix<double, 9, 1> cv = vec<9>(e, "covariance_mm2", i, src) * 1e-6;
    Mat3 t;
    for (int a = 0; a < 3; ++a)
      for (int b = 0; b < 3; ++b) t(a, b) = cv[3 * a + b];
    x.set_translation_covariance(t);
    if (x.has_rotation)
      throw err(src, entry(i, "covariance_mm_mrad") + " is missing: a measurement with 'rotation_mrad' needs the 6x6 covariance");
  }
  if (v2) {
    if (e.contains("reference_capture")) x.reference_capture = static_cast<int>(num(e, "reference_capture", i, src));
    if (e.contains("time_s")) x.time_s = num(e, "time_s", i, src);
    if (e.contains("reference_time_s")) x.reference_time_s = num(e, "reference_time_s", i, src);
    if (e.contains("flags")) {
      if (!e["flags"].is_array()) throw err(src, entry(i, "flags") + " must be an array of strings");
      for (const auto& f : e["flags"]) {
        if (!f.is_string()) throw err(src, entry(i, "flags") + " must hold strings");
        x.flags.push_back(f.get<std::string>());
      }
    }
  }
  return x;
}

// Field `f` of a cross-covariance entry: an array of `len` numbers.
std::vector<double> cross_numbers(const json& e, const char* f, int len, const std::string& where, const std::string& src) {
  const json& a = e[f];
  if (!a.is_array() || static_cast<int>(a.size()) != len)
    throw err(src, where + " field '" + f + "' must be an array of " + std::to_string(len) + " numbers");
  std::vector<double> v;
  for (const auto& q : a) {
    if (!q.is_number()) throw err(src, where + " field '" + f + "' holds NaN, null or a non-number");
    v.push_back(q.get<double>());
  }
  return v;
}

// Entry k of 'cross_covariances', among n measurements.
CrossCovariance parse_cross_covariance(const json& e, int k, int n, const std::string& src) {
  const std::string where = "cross_covariances entry " + std::to_string(k);
  if (!e.is_object()) throw err(src, where + " must be an object");
  CrossCovariance x;
  for (const char* f : {"a", "b"}) {
    if (!e.contains(f) || !e[f].is_number_integer()) throw err(src, where + " field '" + f + "' must be a measurement index");
  }
  x.a = e["a"].get<int>();
  x.b = e["b"].get<int>();
  if (x.a < 0 || x.b >= n || x.a >= x.b)
    throw err(src, where + " field 'a'/'b' must be measurement indices a < b below " + std::to_string(n));
  if (e.contains("covariance_mm_mrad")) {
    const auto v = cross_numbers(e, "covariance_mm_mrad", 36, where, src);
    x.covariance = mat6_from_mm_mrad(Eigen::Map<const Eigen::Matrix<double, 36, 1>>(v.data()));
  } else if (e.contains("covariance_mm2")) {
    const auto v = cross_numbers(e, "covariance_mm2", 9, where, src);
    for (int a = 0; a < 3; ++a)
      for (int b = 0; b < 3; ++b) x.covariance(a, b) = v[3 * a + b] * 1e-6;
  } else {
    throw err(src, where + " needs 'covariance_mm_mrad' (36 numbers) or 'covariance_mm2' (9)");
  }
  return x;
}

}  // namespace

// parse_campaign without the guard against nlohmann's exceptions (which parse_campaign words as one sentence).
Campaign parse_campaign_fields(const std::string& text, const std::string& src, const DeviceModel& m) {
  json j;
  try {
    j = json::parse(text);
  } catch (const json::exception& e) {
    throw std::runtime_error(core::json_error(src, text, e));
  }
  if (!j.is_object()) throw err(src, "must hold a JSON object");
  const std::string format = j.value("format", std::string());
  if (format != "stiffscope-campaign-1" && format != "stiffscope-campaign-2")
    throw err(src, "field 'format' must be \"stiffscope-campaign-2\" (or the older \"stiffscope-campaign-1\")");
  const bool v2 = format == "stiffscope-campaign-2";
  Campaign c;
  c.source = src;
  c.provenance = parse_provenance(j, v2, src);
  if (j.contains("directions")) {
    if (!j["directions"].is_array()) throw err(src, "field 'directions' must be an array of labels");
    for (const auto& d : j["directions"]) {
      if (!d.is_string()) throw err(src, "field 'directions' must hold strings such as \"+u1\"");
      c.directions.push_back(d.get<std::string>());
    }
  }
  if (!j.contains("measurements") || !j["measurements"].is_array()) throw err(src, "field 'measurements' must be an array");
  int i = 0;
  for (const json& e : j["measurements"]) c.measurements.push_back(parse_measurement(e, i++, v2, src));
  if (v2 && j.contains("cross_covariances")) {
    if (!j["cross_covariances"].is_array()) throw err(src, "field 'cross_covariances' must be an array");
    int k = 0;
    for (const json& e : j["cross_covariances"])
      c.cross_covariances.push_back(parse_cross_covariance(e, k++, static_cast<int>(c.measurements.size()), src));
  }
  validate_campaign(c, m);
  return c;
}

Campaign parse_campaign(const std::string& text, const std::string& src, const DeviceModel& m) {
  try {
    return parse_campaign_fields(text, src, m);
  } catch (const json::exception& e) {
    throw std::runtime_error(core::json_error(src, text, e));
  }
}

Campaign load_campaign(const std::string& path, const DeviceModel& m) {
  std::error_code ec;
  if (!std::filesystem::is_regular_file(path, ec)) throw std::runtime_error(path + ": cannot be read (no such file)");
  std::ifstream in(path, std::ios::binary);
  if (!in) throw std::runtime_error(path + ": cannot be read");
  std::stringstream ss;
  ss << in.rdbuf();
  return parse_campaign(ss.str(), path, m);
}

std::string campaign_to_json(const Campaign& c) {
  json j;
  j["format"] = "stiffscope-campaign-2";
  json pv = json::object();
  auto put = [&](const char* k, const std::string& v) {
    if (!v.empty()) pv[k] = v;
  };
  put("device", portable_path(c.provenance.device));
  put("device_sha256", c.provenance.device_sha256);
  put("rig", portable_path(c.provenance.rig));
  put("rig_sha256", c.provenance.rig_sha256);
  put("session", portable_path(c.provenance.session));
  put("software_version", c.provenance.software_version);
  put("produced_by", c.provenance.produced_by);
  put("session_rig_sha256", c.provenance.session_rig_sha256);
  put("session_sha256", c.provenance.session_sha256);
  if (!c.provenance.processing.empty()) pv["processing"] = c.provenance.processing;
  j["provenance"] = pv;
  j["directions"] = c.directions;
  j["units"] = {{"node_mm", "mm"}, {"load_n", "N"}, {"displacement_mm", "mm"}, {"rotation_mrad", "mrad"},
                {"covariance_mm_mrad", "row-major 6x6 over (dx dy dz mm, rx ry rz mrad): mm^2, mm mrad, mrad^2"},
                {"covariance_mm2", "mm^2, row-major 3x3 (measurements without rotation)"},
                {"time_s", "s since the session start"}};
  j["measurements"] = json::array();
  auto mm3 = [](const Vec3& v) { return json{v.x() * 1e3, v.y() * 1e3, v.z() * 1e3}; };
  for (const Measurement& x : c.measurements) {
    if (x.unknown_axis[0] || x.unknown_axis[1] || x.unknown_axis[2])
      throw std::invalid_argument(c.source + ": a campaign with unmeasured displacement components cannot be written as a file");
    json e;
    e["node_mm"] = mm3(x.node_m);
    e["load_n"] = {x.load_n.x(), x.load_n.y(), x.load_n.z()};
    e["load_level_n"] = x.load_level_n;
    e["direction"] = x.direction;
    e["repetition"] = x.repetition;
    e["capture_index"] = x.capture_index;
    e["branch"] = x.branch;
    e["displacement_mm"] = mm3(x.displacement_m);
    if (x.has_rotation) {
      e["rotation_mrad"] = mm3(x.rotation_rad);
      e["covariance_mm_mrad"] = mm_mrad_from_mat6(x.covariance);
    } else {
      e["covariance_mm2"] = mm2_from_mat6(x.covariance);
    }
    if (x.reference_capture >= 0) e["reference_capture"] = x.reference_capture;
    if (std::isfinite(x.time_s)) {
      e["time_s"] = x.time_s;
      e["reference_time_s"] = x.reference_time_s;
    }
    e["flags"] = x.flags;
    j["measurements"].push_back(e);
  }
  j["cross_covariances"] = json::array();
  for (const CrossCovariance& x : c.cross_covariances) {
    json e{{"a", x.a}, {"b", x.b}};
    if (c.measurements[x.a].has_rotation && c.measurements[x.b].has_rotation) {
      e["covariance_mm_mrad"] = mm_mrad_from_mat6(x.covariance);
    } else {
      e["covariance_mm2"] = mm2_from_mat6(x.covariance);
    }
    j["cross_covariances"].push_back(e);
  }
  return j.dump(1) + "\n";
}

bool Campaign::has_time() const {
  if (measurements.empty()) return false;
  for (const Measurement& x : measurements)
    if (!std::isfinite(x.time_s) || !std::isfinite(x.reference_time_s)) return false;
  return true;
}

std::string portable_path(const std::string& path) {
  if (path.empty() || path[0] != '/') return path;
  const auto k = path.rfind("/config/");
  if (k != std::string::npos) return path.substr(k + 1);
  const auto s = path.rfind('/');
  return path.substr(s + 1);
}

std::vector<std::vector<int>> correlated_groups(const Campaign& c) {
  const int n = static_cast<int>(c.measurements.size());
  std::vector<int> parent(n);
  for (int i = 0; i < n; ++i) parent[i] = i;
  std::function<int(int)> root = [&](int i) { return parent[i] == i ? i : parent[i] = root(parent[i]); };
  for (const CrossCovariance& x : c.cross_covariances)
    if (x.a >= 0 && x.b < n && x.a < x.b) parent[root(x.a)] = root(x.b);
  std::map<int, std::vector<int>> g;
  for (int i = 0; i < n; ++i) g[root(i)].push_back(i);
  std::vector<std::vector<int>> out;
  for (auto& [k, v] : g) out.push_back(std::move(v));
  std::sort(out.begin(), out.end());
  return out;
}

Eigen::MatrixXd joint_covariance(const Campaign& c, const std::vector<int>& group, bool with_rotation) {
  const int d = with_rotation ? 6 : 3, m = static_cast<int>(group.size());
  Eigen::MatrixXd s = Eigen::MatrixXd::Zero(d * m, d * m);
  std::map<int, int> pos;
  for (int k = 0; k < m; ++k) {
    pos[group[k]] = k;
    s.block(d * k, d * k, d, d) = c.measurements[group[k]].covariance.topLeftCorner(d, d);
  }
  for (const CrossCovariance& x : c.cross_covariances) {
    const auto a = pos.find(x.a), b = pos.find(x.b);
    if (a == pos.end() || b == pos.end()) continue;
    s.block(d * a->second, d * b->second, d, d) = x.covariance.topLeftCorner(d, d);
    s.block(d * b->second, d * a->second, d, d) = x.covariance.topLeftCorner(d, d).transpose();
  }
  return s;
}

Plan plan_from_yaml(const std::string& path, YAML::Node root, const DeviceModel& m);

Plan load_plan(const std::string& path, const DeviceModel& m) {
  const YAML::Node root = core::load_yaml_file(path, "plan file");
  try {
    return plan_from_yaml(path, root, m);
  } catch (const YAML::Exception& e) {
    throw std::runtime_error(core::yaml_value_error(path, e));
  }
}

// load_plan's fields (yaml-cpp's exceptions are worded by load_plan).
Plan plan_from_yaml(const std::string& path, YAML::Node root, const DeviceModel& m) {
  Plan p;
  p.source = path;
  p.name = root["name"] ? root["name"].as<std::string>() : path;
  int reps = 1;
  try {
    if (root["repetitions"]) reps = root["repetitions"].as<int>();
  } catch (const YAML::Exception&) {
    throw std::runtime_error(path + ": field 'repetitions' must be an integer");
  }
  if (reps < 1 || reps > 100) throw std::runtime_error(path + ": field 'repetitions' must be between 1 and 100");
  if (!root["series"] || !root["series"].IsSequence() || root["series"].size() == 0)
    throw std::runtime_error(path + ": field 'series' must be a non-empty list");
  std::set<std::tuple<long, long, long, std::string, long, int, std::string>> seen;
  std::set<std::string> dirs;
  for (int r = 0; r < reps; ++r) {
    int si = 0;
    for (const auto& s : root["series"]) {
      const std::string where = path + ": series " + std::to_string(si++);
      std::vector<Vec3> nodes;
      try {
        if (s["nodes"].IsScalar() && s["nodes"].as<std::string>() == "grid") {
          for (const Vec3& v : thesis_grid(m)) nodes.push_back(v);
        } else {
          for (const auto& n : s["nodes"]) {
            const auto v = n.as<std::vector<double>>();
            if (v.size() != 3) throw std::runtime_error(where + " field 'nodes': each node needs 3 coordinates in mm");
            nodes.push_back(Vec3(v[0], v[1], v[2]) * 1e-3);
          }
        }
      } catch (const YAML::Exception&) {
        throw std::runtime_error(where + " field 'nodes' must be 'grid' or a list of [u1, u2, u3] in mm");
      }
      std::vector<std::string> ds;
      std::vector<double> loads;
      try {
        ds = s["directions"].as<std::vector<std::string>>();
        loads = s["loads_n"].as<std::vector<double>>();
      } catch (const YAML::Exception&) {
        throw std::runtime_error(where + " needs 'directions' (list of labels) and 'loads_n' (list of N)");
      }
      for (const Vec3& n : nodes) check_node(n, m, where);
      for (const auto& d : ds) {
        try {
          parse_direction(d);
        } catch (const std::invalid_argument& e) {
          throw std::runtime_error(where + " field 'directions': " + e.what());
        }
      }
      for (double f : loads)
        if (!(f > 0 && f < 1e4)) throw std::runtime_error(where + " field 'loads_n' must hold positive loads in N below 10 kN");
      bool unloading = false;
      try {
        if (s["unloading"]) unloading = s["unloading"].as<bool>();
      } catch (const YAML::Exception&) {
        throw std::runtime_error(where + " field 'unloading' must be true or false");
      }
      // (level, branch) in capture order: up, then (with unloading) back down without the turning point.
      std::vector<std::pair<double, std::string>> path;
      if (unloading) {
        std::sort(loads.begin(), loads.end());
        loads.erase(std::unique(loads.begin(), loads.end()), loads.end());
        if (loads.size() < 2) throw std::runtime_error(where + " field 'loads_n' needs two or more levels for 'unloading: true'");
        for (double f : loads) path.emplace_back(f, "loading");
        for (size_t k = loads.size() - 1; k-- > 0;) path.emplace_back(loads[k], "unloading");
      } else {
        for (double f : loads) path.emplace_back(f, "loading");
      }
      for (const Vec3& n : nodes)
        for (const auto& d : ds)
          for (const auto& [f, branch] : path) {
            const auto key = std::make_tuple(std::lround(n.x() * 1e6), std::lround(n.y() * 1e6), std::lround(n.z() * 1e6),
                                             d, std::lround(f * 1e4), r, branch);
            if (!seen.insert(key).second) {
              if (!unloading) continue;
              throw std::runtime_error(where + " (unloading) repeats an earlier series' entry (node " + node_str(n) +
                                       ", direction " + d + ", " + core::fixed(f, 6) +
                                       " N): a loading/unloading series needs its own nodes, directions or levels");
            }
            PlannedMeasurement pm{n, d, f, r, static_cast<int>(p.items.size()), branch};
            p.items.push_back(pm);
            dirs.insert(d);
          }
    }
  }
  p.directions.assign(dirs.begin(), dirs.end());
  try {
    if (root["capture_interval_s"]) p.capture_interval_s = root["capture_interval_s"].as<double>();
  } catch (const YAML::Exception&) {
    throw std::runtime_error(path + ": field 'capture_interval_s' must be a number of seconds");
  }
  if (!(p.capture_interval_s > 0 && p.capture_interval_s < 86400))
    throw std::runtime_error(path + ": field 'capture_interval_s' must be positive seconds below a day");
  number_captures(p);
  return p;
}

void number_captures(Plan& p, ReferencePolicy policy) {
  int k = 0;
  const PlannedMeasurement* prev = nullptr;
  int reference = -1;
  for (PlannedMeasurement& x : p.items) {
    if (!prev || (prev->node_m - x.node_m).norm() > 1e-9 || prev->repetition != x.repetition ||
        (policy == ReferencePolicy::per_node_and_direction && prev->direction != x.direction))
      reference = k++;
    x.reference_capture = reference;
    x.capture_index = k++;
    x.time_s = p.timed ? x.capture_index * p.capture_interval_s : kNoTime;
    x.reference_time_s = p.timed ? reference * p.capture_interval_s : kNoTime;
    prev = &x;
  }
}

}  // namespace stiffscope::analysis
