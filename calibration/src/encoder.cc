#include "stiffscope/calibration/encoder.hpp"

#include <cmath>
#include <fstream>
#include <nlohmann/json.hpp>
#include <set>
#include <sstream>
#include <stdexcept>

#include "stiffscope/core/text.hpp"


namespace stiffscope::calibration {

EncoderAxisCalibration calibrate_encoder_axis(const EncoderAxisRun& run, const std::string& axis) {
  auto check_limit = [&](double wc, const char* name) {
    if (!std::isfinite(wc) || wc <= 0 || wc >= run.crank_length_m)
      throw std::invalid_argument(axis + ": " + name + " must be between 0 and the crank length " +
                                  std::to_string(run.crank_length_m) + " m");
  };
  check_limit(run.wc_plus_m, "wc_plus");
  check_limit(run.wc_minus_m, "wc_minus");
  EncoderAxisCalibration c;
  c.theta_plus_rad = std::asin(run.wc_plus_m / run.crank_length_m);    // eq 3.63
  c.theta_minus_rad = std::asin(run.wc_minus_m / run.crank_length_m);
  c.pulse_range = run.pulses_max - run.pulses_min;
  if (!(c.pulse_range > 0))
    throw std::invalid_argument(axis + ": pulses_max must exceed pulses_min (the pulse range is empty)");
  c.gain_rad_per_pulse = (c.theta_plus_rad + c.theta_minus_rad) / c.pulse_range;  // eq 3.64
  c.pulses_mid = run.pulses_mid;
  return c;
}

double EncoderAxisModel::wrist_m(double counts) const {
  return s_minus_e_m + crank_length_m * std::sin(angle_rad(counts));  // eq 3.1
}

double EncoderAxisModel::angle_at_wrist(double wrist) const {
  const double s = (wrist - s_minus_e_m) / crank_length_m;  // eq 3.3
  if (!(std::abs(s) <= 1))
    throw std::invalid_argument("the wrist coordinate " + std::to_string(wrist * 1e3) +
                                " mm is beyond the crank's reach (|W - (S - E)| > l)");
  return std::atan2(s, std::sqrt(1 - s * s));  // eqs 3.4-3.5, sigma = 1
}

Eigen::Vector3d EncoderCalibration::angles_rad(const Eigen::Vector3d& counts) const {
  return {axes[0].angle_rad(counts[0]), axes[1].angle_rad(counts[1]), axes[2].angle_rad(counts[2])};
}

Eigen::Vector3d EncoderCalibration::wrist_m(const Eigen::Vector3d& counts) const {
  Eigen::Vector3d d, s;
  for (int i = 0; i < 3; ++i) {
    d[i] = axes[i].s_minus_e_m;
    s[i] = axes[i].crank_length_m * std::sin(axes[i].angle_rad(counts[i]));  // eq 3.1
  }
  return d + axes_in_device * s;
}

std::string EncoderCalibration::check() const {
  for (int i = 0; i < 3; ++i) {
    const auto& a = axes[i];
    const std::string n = "axis " + std::to_string(i + 1) + ": ";
    if (!std::isfinite(a.gain_rad_per_count) || !std::isfinite(a.offset_rad) || !std::isfinite(a.crank_length_m) ||
        !std::isfinite(a.s_minus_e_m))
      return n + "a value is not finite";
    if (!(a.gain_rad_per_count > 0)) return n + "gain_rad_per_count must be positive (counts increase along +u_i)";
    if (!(a.crank_length_m > 0)) return n + "crank_length_mm must be positive";
    if (!axes_in_device.col(i).allFinite() || std::abs(axes_in_device.col(i).norm() - 1) > 1e-6)
      return n + "axes_in_device is not a unit vector";
  }
  if (!(axes_in_device.determinant() > 0.5)) return "axes_in_device is far from a right-handed frame";
  return "";
}

EncoderCalibration from_thesis(const std::array<EncoderAxisCalibration, 3>& t, const analysis::DeviceModel& d) {
  EncoderCalibration c;
  c.method = "thesis";
  for (int i = 0; i < 3; ++i) {
    auto& a = c.axes[i];
    a.gain_rad_per_count = t[i].gain_rad_per_pulse;
    a.offset_rad = -t[i].gain_rad_per_pulse * t[i].pulses_mid;  // eq 3.65
    a.crank_length_m = d.geometry.crank_length_m;
    a.s_minus_e_m = d.geometry.s_m[i] - d.geometry.platform_offset_e_m;
  }
  return c;
}

EncoderCalibration nominal_calibration(const analysis::DeviceModel& d, const Eigen::Vector3d& zero_counts) {
  EncoderCalibration c;
  c.method = "nominal";
  for (int i = 0; i < 3; ++i) {
    auto& a = c.axes[i];
    a.gain_rad_per_count = kNominalGainRadPerCount;
    a.offset_rad = -kNominalGainRadPerCount * zero_counts[i];
    a.crank_length_m = d.geometry.crank_length_m;
    a.s_minus_e_m = d.geometry.s_m[i] - d.geometry.platform_offset_e_m;
  }
  return c;
}

nlohmann::json to_json(const EncoderCalibration& c) {
  nlohmann::json axes = nlohmann::json::array();
  for (int i = 0; i < 3; ++i) {
    const auto& a = c.axes[i];
    axes.push_back({{"axis", i + 1},
                    {"gain_rad_per_count", a.gain_rad_per_count},
                    {"offset_rad", a.offset_rad},
                    {"crank_length_mm", a.crank_length_m * 1e3},
                    {"s_minus_e_mm", a.s_minus_e_m * 1e3},
                    {"counts_per_turn", a.counts_per_turn()},
                    {"zero_count", a.zero_count()}});
  }
  nlohmann::json j = {{"format", "stiffscope-encoder-calibration-1"}, {"method", c.method}, {"axes", axes}};
  if (!c.axes_in_device.isIdentity(0)) {
    j["axes_in_device"] = nlohmann::json::array();
    for (int i = 0; i < 3; ++i)
      j["axes_in_device"].push_back({c.axes_in_device(0, i), c.axes_in_device(1, i), c.axes_in_device(2, i)});
  }
  return j;
}

EncoderCalibration encoder_calibration_from_json(const nlohmann::json& root, const std::string& source) {
  auto fail = [&](const std::string& field, const std::string& what) -> void {
    throw std::runtime_error("encoder calibration " + source + ": " + field + " " + what + ".");
  };
  const nlohmann::json& j = root.is_object() && root.contains("calibration") ? root["calibration"] : root;
  if (!j.is_object()) fail("(top level)", "is not a JSON object");
  if (!j.contains("format")) fail("format", "is missing (expected stiffscope-encoder-calibration-1)");
  if (j["format"] != "stiffscope-encoder-calibration-1") {
    fail("format", "is " + core::quoted(j["format"].dump(-1, ' ', true), 40, false) + ", not stiffscope-encoder-calibration-1");
  }
  if (!j.contains("axes") || !j["axes"].is_array() || j["axes"].size() != 3) fail("axes", "must be a list of three axes");
  EncoderCalibration c;
  if (j.contains("method") && !j["method"].is_string()) fail("method", "is not a string");
  c.method = j.contains("method") ? j["method"].get<std::string>() : "unknown";
  if (c.method.size() > 40) fail("method", "is longer than 40 characters");
  const std::set<std::string> known = {"axis", "gain_rad_per_count", "offset_rad", "crank_length_mm", "s_minus_e_mm",
                                       "counts_per_turn", "zero_count"};
  for (int i = 0; i < 3; ++i) {
    const auto& a = j["axes"][i];
    const std::string where = "axes[" + std::to_string(i) + "]";
    if (!a.is_object()) fail(where, "is not an object");
    for (auto it = a.begin(); it != a.end(); ++it)
      if (!known.count(it.key()))
        fail(where + "." + core::quoted(it.key(), 40, false), "is not a field of the format (units are part of the names: crank_length_mm, s_minus_e_mm)");
    auto num = [&](const char* key) {
      if (!a.contains(key)) fail(where + "." + key, "is missing");
      if (!a[key].is_number()) fail(where + "." + key, "is not a number");
      const double v = a[key].get<double>();
      if (!std::isfinite(v)) fail(where + "." + key, "is not finite");
      return v;
    };
    auto& m = c.axes[i];
    m.gain_rad_per_count = num("gain_rad_per_count");
    if (!(m.gain_rad_per_count > 0) || m.gain_rad_per_count > 0.05)
      fail(where + ".gain_rad_per_count", "must be in (0, 0.05] rad per count (a gain in degrees is refused)");
    m.offset_rad = num("offset_rad");
    m.crank_length_m = num("crank_length_mm") * 1e-3;
    if (!(m.crank_length_m >= 1e-3 && m.crank_length_m <= 1.0))
      fail(where + ".crank_length_mm", "must be 1-1000 mm (the unit is mm)");
    m.s_minus_e_m = num("s_minus_e_mm") * 1e-3;
    if (std::abs(m.s_minus_e_m) > 1.0) fail(where + ".s_minus_e_mm", "is more than 1000 mm (the unit is mm)");
  }
  if (j.contains("axes_in_device")) {
    const auto& ax = j["axes_in_device"];
    if (!ax.is_array() || ax.size() != 3) fail("axes_in_device", "must be three unit vectors (u1, u2, u3)");
    for (int i = 0; i < 3; ++i) {
      const std::string where = "axes_in_device[" + std::to_string(i) + "]";
      if (!ax[i].is_array() || ax[i].size() != 3) fail(where, "must be a vector of three numbers");
      for (int k = 0; k < 3; ++k) {
        if (!ax[i][k].is_number() || !std::isfinite(ax[i][k].get<double>())) fail(where, "must be a vector of three finite numbers");
        c.axes_in_device(k, i) = ax[i][k].get<double>();
      }
    }
  }
  if (const std::string problem = c.check(); !problem.empty())
    throw std::runtime_error("encoder calibration " + source + ": " + problem + ".");
  return c;
}

EncoderCalibration load_encoder_calibration(const std::filesystem::path& path) {
  std::error_code ec;
  if (std::filesystem::is_directory(path, ec)) throw std::runtime_error("encoder calibration " + path.string() + " is a folder, not a file.");
  std::ifstream in(path, std::ios::binary);
  if (!in) throw std::runtime_error("encoder calibration " + path.string() + " cannot be read (missing or not readable).");
  std::stringstream ss;
  ss << in.rdbuf();
  const std::string text = ss.str();
  nlohmann::json j;
  try {
    j = nlohmann::json::parse(text);
  } catch (const nlohmann::json::parse_error& e) {
    throw std::runtime_error("encoder calibration " + path.string() + " is not valid JSON (byte " +
                             std::to_string(e.byte) + ").");
  } catch (const nlohmann::json::exception&) {
    throw std::runtime_error("encoder calibration " + path.string() + " is not valid JSON (a number out of range).");
  }
  try {
    return encoder_calibration_from_json(j, path.string());
  } catch (const nlohmann::json::exception&) {
    throw std::runtime_error("encoder calibration " + path.string() + " holds a value of the wrong type.");
  }
}

}  // namespace stiffscope::calibration
