#include "stiffscope/vision/target.hpp"

#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace stiffscope::vision {
namespace {
double number_field(const YAML::Node& n, const char* key, const std::string& where) {
  if (!n[key]) throw std::runtime_error(where + "." + key + " is missing.");
  try {
    double v = n[key].as<double>();
    if (!std::isfinite(v)) throw std::runtime_error("");
    return v;
  } catch (...) {
    throw std::runtime_error(where + "." + key + " is not a finite number.");
  }
}
}  // namespace

void validate_target(const Target& t, const std::string& where) {
  if (t.circles.size() < 3) throw std::runtime_error(where + ": a target needs at least 3 circles, it has " +
                                                     std::to_string(t.circles.size()) + ".");
  for (size_t i = 0; i < t.circles.size(); ++i) {
    const auto& c = t.circles[i];
    const std::string f = where + ": circles[" + std::to_string(i) + "]";
    if (c.id != static_cast<int>(i))
      throw std::runtime_error(f + ".id must be " + std::to_string(i) + " (ids are 0..n-1, each once).");
    if (!(c.diameter_m > 0) || !std::isfinite(c.diameter_m))
      throw std::runtime_error(f + ".diameter_mm must be a positive number.");
    if (!c.center_m.allFinite()) throw std::runtime_error(f + " has a non-finite centre.");
    for (size_t j = 0; j < i; ++j) {
      const auto& o = t.circles[j];
      if ((c.center_m - o.center_m).norm() < 0.5 * (c.diameter_m + o.diameter_m))
        throw std::runtime_error(f + " overlaps circles[" + std::to_string(j) + "].");
    }
  }
}

Target load_target(const std::filesystem::path& path) {
  const std::string where = path.string();
  std::error_code ec;
  if (!std::filesystem::is_regular_file(path, ec)) throw std::runtime_error("cannot read target file " + where + " (no such file).");
  YAML::Node root;
  try {
    root = YAML::LoadFile(path.string());
  } catch (const YAML::BadFile&) {
    throw std::runtime_error("cannot read target file " + where + ".");
  } catch (const YAML::Exception& e) {
    throw std::runtime_error("target file " + where + " is not valid YAML (line " + std::to_string(e.mark.line + 1) +
                             ").");
  }
  if (!root.IsMap()) throw std::runtime_error("target file " + where + " must be a YAML map with a circles list.");
  Target t;
  if (root["name"] && !root["name"].IsScalar()) throw std::runtime_error(where + ": name must be a text.");
  t.name = root["name"] ? root["name"].Scalar() : path.stem().string();
  const YAML::Node cs = root["circles"];
  if (!cs || !cs.IsSequence()) throw std::runtime_error(where + ": circles is missing or not a list.");
  for (size_t i = 0; i < cs.size(); ++i) {
    const std::string f = where + ": circles[" + std::to_string(i) + "]";
    if (!cs[i].IsMap()) throw std::runtime_error(f + " is not a map {id, x_mm, y_mm, diameter_mm}.");
    TargetCircle c;
    double id = number_field(cs[i], "id", f);
    if (id != std::floor(id) || id < 0 || id > 1e6) throw std::runtime_error(f + ".id must be a non-negative integer.");
    c.id = static_cast<int>(id);
    c.center_m = Eigen::Vector2d(number_field(cs[i], "x_mm", f), number_field(cs[i], "y_mm", f)) * 1e-3;
    c.diameter_m = number_field(cs[i], "diameter_mm", f) * 1e-3;
    t.circles.push_back(c);
  }
  std::sort(t.circles.begin(), t.circles.end(), [](const auto& a, const auto& b) { return a.id < b.id; });
  validate_target(t, where);
  return t;
}

Target hiphad_four_circle_target() {
  Target t;
  t.name = "hiphad-four-circle";
  t.circles = {{0, {0.0, 0.0}, 3.03e-3}, {1, {30e-3, 0.0}, 3.08e-3}, {2, {0.0, 20e-3}, 3.5e-3}, {3, {30e-3, 20e-3}, 4.0e-3}};
  return t;
}

}  // namespace stiffscope::vision
