// analysis/campaign.cc - campaign JSON and plan YAML, with validation (see campaign.hpp).
#include "stiffscope/analysis/campaign.hpp"

#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <nlohmann/json.hpp>
#include <set>
#include <sstream>
#include <stdexcept>
#include <tuple>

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

std::string node_str(const Vec3& v) {
  std::ostringstream s;
  s << "(" << v.x() * 1e3 << ", " << v.y() * 1e3 << ", " << v.z() * 1e3 << ") mm";
  return s.str();
}

void check_node(const Vec3& n, const DeviceModel& m, const std::string& what) {
  const double lo = m.geometry.workspace_min_m - 1e-6, hi = m.geometry.workspace_max_m + 1e-6;
  for (int k = 0; k < 3; ++k)
    if (n[k] < lo || n[k] > hi)
      throw std::runtime_error(what + ": node " + node_str(n) + " is outside the workspace (" +
                               std::to_string(m.geometry.workspace_min_m * 1e3) + " to " +
                               std::to_string(m.geometry.workspace_max_m * 1e3) + " mm on every axis)");
  try {
    inverse_kinematics(m, n);
  } catch (const KinematicsError& e) {
    throw std::runtime_error(what + ": node " + node_str(n) + " is not reachable (" + e.what() + ")");
  }
}

}  // namespace

std::pair<int, double> parse_direction(const std::string& s) {
  if (s.size() != 3 || (s[0] != '+' && s[0] != '-') || s[1] != 'u' || s[2] < '1' || s[2] > '3')
    throw std::invalid_argument("direction '" + s + "' is not one of +u1, -u1, +u2, -u2, +u3, -u3");
  return {s[2] - '1', s[0] == '+' ? 1.0 : -1.0};
}

Vec3 PlannedMeasurement::load_n() const {
  const auto [axis, sign] = parse_direction(direction);
  Vec3 f = Vec3::Zero();
  f[axis] = sign * load_level_n;
  return f;
}

std::vector<size_t> capture_order(const Campaign& c) {
  std::vector<size_t> o(c.measurements.size());
  for (size_t i = 0; i < o.size(); ++i) o[i] = i;
  std::stable_sort(o.begin(), o.end(), [&](size_t a, size_t b) {
    return c.measurements[a].capture_index < c.measurements[b].capture_index;
  });
  return o;
}

void validate_campaign(const Campaign& c, const DeviceModel& m) {
  const std::string& src = c.source;
  if (c.measurements.empty()) throw err(src, "the campaign holds no measurements");
  std::set<std::tuple<long, long, long, std::string, long, int, std::string>> seen;
  std::set<std::string> measured_dirs;
  for (size_t i = 0; i < c.measurements.size(); ++i) {
    const Measurement& x = c.measurements[i];
    const int ii = static_cast<int>(i);
    if (!x.node_m.allFinite()) throw err(src, entry(ii, "node_mm") + " holds a non-finite number");
    if (!x.load_n.allFinite()) throw err(src, entry(ii, "load_n") + " holds a non-finite number");
    if (!x.displacement_m.allFinite()) throw err(src, entry(ii, "displacement_mm") + " holds a non-finite number");
    if (!x.rotation_rad.allFinite()) throw err(src, entry(ii, "rotation_mrad") + " holds a non-finite number");
    if (!x.covariance_m2.allFinite()) throw err(src, entry(ii, "covariance_mm2") + " holds a non-finite number");
    if (!std::isfinite(x.load_level_n)) throw err(src, entry(ii, "load_level_n") + " is not finite");
    check_node(x.node_m, m, src + ": measurement " + std::to_string(i));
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
      throw err(src, "measurement " + std::to_string(i) + " has no measured displacement component");
    const Mat3& cv = x.covariance_m2;
    if ((cv - cv.transpose()).norm() > 1e-9 * cv.norm() + 1e-30)
      throw err(src, entry(ii, "covariance_mm2") + " is not symmetric");
    Eigen::LLT<Mat3> llt(cv);
    if (llt.info() != Eigen::Success || cv.diagonal().minCoeff() <= 0)
      throw err(src, entry(ii, "covariance_mm2") + " is not positive definite");
    if (cv.diagonal().maxCoeff() > 1e-4)
      throw err(src, entry(ii, "covariance_mm2") + " implies a sigma above 10 mm: the units cannot be right (mm^2 expected)");
    const auto key = std::make_tuple(std::lround(x.node_m.x() * 1e6), std::lround(x.node_m.y() * 1e6),
                                     std::lround(x.node_m.z() * 1e6), x.direction, std::lround(x.load_level_n * 1e4),
                                     x.repetition, x.branch);
    if (x.branch != "loading" && x.branch != "unloading")
      throw err(src, entry(ii, "branch") + " must be \"loading\" or \"unloading\", not \"" + x.branch + "\"");
    if (!seen.insert(key).second)
      throw err(src, "measurement " + std::to_string(i) + " duplicates an earlier entry (node " + node_str(x.node_m) +
                         ", direction " + x.direction + ", load " + std::to_string(x.load_level_n) + " N, repetition " +
                         std::to_string(x.repetition) + ", branch " + x.branch + ")");
    measured_dirs.insert(x.direction);
  }
  // An unloading capture is reached by removing load: the capture before it (capture order) is at the same node and
  // direction with a larger load (the load path of campaign.hpp).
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
  for (const std::string& d : c.directions) {
    try {
      parse_direction(d);
    } catch (const std::invalid_argument& e) {
      throw err(src, std::string("field 'directions': ") + e.what());
    }
    if (!measured_dirs.count(d)) throw err(src, "direction " + d + " is declared in 'directions' but has no measurements");
  }
}

Campaign parse_campaign(const std::string& text, const std::string& src, const DeviceModel& m) {
  json j;
  try {
    j = json::parse(text);
  } catch (const json::parse_error& e) {
    throw err(src, "not valid JSON (at byte " + std::to_string(e.byte) + ")");
  }
  if (!j.is_object()) throw err(src, "must hold a JSON object");
  if (j.value("format", std::string()) != "stiffscope-campaign-1")
    throw err(src, "field 'format' must be \"stiffscope-campaign-1\"");
  Campaign c;
  c.source = src;
  c.device = j.value("device", std::string());
  if (j.contains("directions")) {
    if (!j["directions"].is_array()) throw err(src, "field 'directions' must be an array of labels");
    for (const auto& d : j["directions"]) {
      if (!d.is_string()) throw err(src, "field 'directions' must hold strings such as \"+u1\"");
      c.directions.push_back(d.get<std::string>());
    }
  }
  if (!j.contains("measurements") || !j["measurements"].is_array()) throw err(src, "field 'measurements' must be an array");
  int i = 0;
  for (const json& e : j["measurements"]) {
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
    const Eigen::Matrix<double, 9, 1> cv = vec<9>(e, "covariance_mm2", i, src) * 1e-6;
    for (int a = 0; a < 3; ++a)
      for (int b = 0; b < 3; ++b) x.covariance_m2(a, b) = cv[3 * a + b];
    c.measurements.push_back(x);
    ++i;
  }
  validate_campaign(c, m);
  return c;
}

Campaign load_campaign(const std::string& path, const DeviceModel& m) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw std::runtime_error(path + ": cannot be read");
  std::stringstream ss;
  ss << in.rdbuf();
  return parse_campaign(ss.str(), path, m);
}

std::string campaign_to_json(const Campaign& c) {
  json j;
  j["format"] = "stiffscope-campaign-1";
  j["device"] = c.device;
  j["directions"] = c.directions;
  j["units"] = {{"node_mm", "mm"}, {"load_n", "N"}, {"displacement_mm", "mm"}, {"rotation_mrad", "mrad"},
                {"covariance_mm2", "mm^2, row-major 3x3"}};
  j["measurements"] = json::array();
  for (const Measurement& x : c.measurements) {
    if (x.unknown_axis[0] || x.unknown_axis[1] || x.unknown_axis[2])
      throw std::invalid_argument(c.source + ": a campaign with unmeasured displacement components cannot be written as a file");
    json e;
    e["node_mm"] = {x.node_m.x() * 1e3, x.node_m.y() * 1e3, x.node_m.z() * 1e3};
    e["load_n"] = {x.load_n.x(), x.load_n.y(), x.load_n.z()};
    e["load_level_n"] = x.load_level_n;
    e["direction"] = x.direction;
    e["repetition"] = x.repetition;
    e["capture_index"] = x.capture_index;
    e["branch"] = x.branch;
    e["displacement_mm"] = {x.displacement_m.x() * 1e3, x.displacement_m.y() * 1e3, x.displacement_m.z() * 1e3};
    if (x.has_rotation) e["rotation_mrad"] = {x.rotation_rad.x() * 1e3, x.rotation_rad.y() * 1e3, x.rotation_rad.z() * 1e3};
    std::vector<double> cv(9);
    for (int a = 0; a < 3; ++a)
      for (int b = 0; b < 3; ++b) cv[3 * a + b] = x.covariance_m2(a, b) * 1e6;
    e["covariance_mm2"] = cv;
    j["measurements"].push_back(e);
  }
  return j.dump(1) + "\n";
}

Plan load_plan(const std::string& path, const DeviceModel& m) {
  YAML::Node root;
  try {
    root = YAML::LoadFile(path);
  } catch (const YAML::BadFile&) {
    throw std::runtime_error(path + ": cannot open the plan file");
  } catch (const YAML::Exception& e) {
    throw std::runtime_error(path + ": not valid YAML (line " + std::to_string(e.mark.line + 1) + ", column " +
                             std::to_string(e.mark.column + 1) + ")");
  }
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
                                       ", direction " + d + ", " + std::to_string(f) +
                                       " N): a loading/unloading series needs its own nodes, directions or levels");
            }
            PlannedMeasurement pm{n, d, f, r, static_cast<int>(p.items.size()), branch};
            p.items.push_back(pm);
            dirs.insert(d);
          }
    }
  }
  p.directions.assign(dirs.begin(), dirs.end());
  return p;
}

}  // namespace stiffscope::analysis
