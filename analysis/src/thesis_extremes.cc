// analysis/thesis_extremes.cc - the thesis's measured extremes as a campaign (thesis_extremes.hpp).
#include "stiffscope/analysis/thesis_extremes.hpp"

#include <cmath>
#include <cstdlib>
#include <fstream>
#include <iterator>
#include <sstream>
#include <stdexcept>

#include "stiffscope/core/text.hpp"
#include "stiffscope/core/yaml.hpp"

namespace stiffscope::analysis {
namespace {

// A number cell (plain decimal notation; std::stod would take "nan" or "12abc").
double csv_number(const std::string& cell, const std::string& path, int row, const std::string& column) {
  char* end = nullptr;
  const bool plain = !cell.empty() && cell.find_first_not_of("0123456789+-.eE") == std::string::npos;
  const double v = plain ? std::strtod(cell.c_str(), &end) : NAN;
  if (!plain || end != cell.c_str() + cell.size() || !std::isfinite(v))
    throw std::runtime_error(path + ": row " + std::to_string(row) + " column '" + column + "' holds " + core::quoted(cell) +
                             ", not a finite number");
  return v;
}

}  // namespace

Campaign load_thesis_extremes(const std::string& path, double sigma_m, const DeviceModel& m) {
  if (!(sigma_m > 0 && sigma_m <= 1e-2)) throw std::invalid_argument("the assumed sigma of the thesis values must lie in (0, 10] mm");
  std::ifstream file(path, std::ios::binary);
  if (!file) throw std::runtime_error(path + ": cannot be read");
  const std::string text((std::istreambuf_iterator<char>(file)), std::istreambuf_iterator<char>());
  if (text.find('\0') != std::string::npos) throw std::runtime_error(path + ": is not a text (CSV) file");
  std::istringstream in(text);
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
    // every row has every column (a trailing empty cell leaves no field): a shorter row is a cut or broken file
    const size_t cells = f.size() + (line.back() == ',' ? 1 : 0);
    if (cells != header.size())
      throw std::runtime_error(path + ": row " + std::to_string(row) + " has " + std::to_string(cells) + " of the " +
                               std::to_string(header.size()) + " columns (is the file cut short?)");
    auto col = [&](const std::string& name) -> std::string {
      for (size_t i = 0; i < header.size(); ++i)
        if (header[i] == name) return i < f.size() ? f[i] : "";
      throw std::runtime_error(path + ": column '" + name + "' is missing (is this the thesis's measured_extremes.csv?)");
    };
    if (col("on_grid") != "yes") continue;
    Measurement x;
    x.node_m = Vec3(csv_number(col("u1_mm"), path, row, "u1_mm"), csv_number(col("u2_mm"), path, row, "u2_mm"),
                    csv_number(col("u3_mm"), path, row, "u3_mm")) * 1e-3;
    x.direction = col("load_dir");
    std::pair<int, double> axis_sign;
    try {
      axis_sign = parse_direction(x.direction);
    } catch (const std::invalid_argument& e) {
      throw std::runtime_error(path + ": row " + std::to_string(row) + " column 'load_dir': " + e.what());
    }
    const auto [axis, sign] = axis_sign;
    x.load_level_n = m.default_force_n;
    x.load_n = Vec3::Zero();
    x.load_n[axis] = sign * x.load_level_n;
    x.displacement_m = Vec3::Zero();
    x.displacement_m[axis] = csv_number(col("displacement_mm"), path, row, "displacement_mm") * 1e-3;
    x.set_translation_covariance(Mat3::Identity() * sigma_m * sigma_m);  // the other axes: placeholders, not measured
    for (int a = 0; a < 3; ++a) x.unknown_axis[a] = a != axis;
    x.capture_index = static_cast<int>(c.measurements.size());
    c.measurements.push_back(x);
  }
  if (header.empty()) throw std::runtime_error(path + ": holds no header line (is this the thesis's measured_extremes.csv?)");
  if (c.measurements.empty()) throw std::runtime_error(path + ": no row has on_grid = yes (no measured node)");
  validate_campaign(c, m);
  return c;
}

}  // namespace stiffscope::analysis
