// analysis/thesis_extremes.cc - the thesis's measured extremes as a campaign (thesis_extremes.hpp).
#include "stiffscope/analysis/thesis_extremes.hpp"

#include <cmath>
#include <fstream>
#include <sstream>
#include <stdexcept>

namespace stiffscope::analysis {

Campaign load_thesis_extremes(const std::string& path, double sigma_m, const DeviceModel& m) {
  if (!(sigma_m > 0 && sigma_m < 1e-2)) throw std::invalid_argument("the assumed sigma of the thesis values must lie in (0, 10) mm");
  std::ifstream in(path);
  if (!in) throw std::runtime_error(path + ": cannot be read");
  std::string line;
  std::vector<std::string> header;
  Campaign c;
  c.source = path;
  c.provenance.produced_by = "thesis extremes (section 5.1)";
  int row = 0;
  while (std::getline(in, line)) {
    if (!line.empty() && line.back() == '\r') line.pop_back();
    if (line.empty() || line[0] == '#') continue;
    std::vector<std::string> f;
    std::string cell;
    std::istringstream ls(line);
    while (std::getline(ls, cell, ',')) f.push_back(cell);
    if (header.empty()) {
      header = f;
      continue;
    }
    ++row;
    auto col = [&](const std::string& name) -> std::string {
      for (size_t i = 0; i < header.size(); ++i)
        if (header[i] == name) return i < f.size() ? f[i] : "";
      throw std::runtime_error(path + ": column '" + name + "' is missing");
    };
    if (col("on_grid") != "yes") continue;
    Measurement x;
    try {
      size_t used = 0;
      auto number = [&](const std::string& name) {
        const std::string v = col(name);
        const double d = std::stod(v, &used);
        if (used != v.size() || !std::isfinite(d)) throw std::invalid_argument(name);
        return d;
      };
      x.node_m = Vec3(number("u1_mm"), number("u2_mm"), number("u3_mm")) * 1e-3;
      x.direction = col("load_dir");
      const auto [axis, sign] = parse_direction(x.direction);
      x.load_level_n = m.default_force_n;
      x.load_n = Vec3::Zero();
      x.load_n[axis] = sign * x.load_level_n;
      x.displacement_m = Vec3::Zero();
      x.displacement_m[axis] = number("displacement_mm") * 1e-3;
      Mat3 cv = Mat3::Identity() * sigma_m * sigma_m;  // placeholders on the unmeasured axes
      x.set_translation_covariance(cv);
      for (int a = 0; a < 3; ++a) x.unknown_axis[a] = a != axis;
    } catch (const std::invalid_argument&) {
      throw std::runtime_error(path + ": row " + std::to_string(row) + " holds a value that is not a number or a direction");
    }
    x.capture_index = static_cast<int>(c.measurements.size());
    c.measurements.push_back(x);
  }
  if (c.measurements.empty()) throw std::runtime_error(path + ": no row has on_grid = yes (no measured node)");
  validate_campaign(c, m);
  return c;
}

}  // namespace stiffscope::analysis
