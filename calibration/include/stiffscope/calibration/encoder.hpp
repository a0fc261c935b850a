// calibration: encoder calibration of the HIPHAD actuated joints: the thesis's method (3.5, eqs 3.63-3.65) and the
// per-axis model that maps encoder counts to crank angles and the wrist point (eq 3.65 generalised, eq 3.1).
#pragma once
#include <array>
#include <Eigen/Core>
#include <filesystem>
#include <nlohmann/json_fwd.hpp>
#include <string>

#include "stiffscope/analysis/device.hpp"

namespace stiffscope::calibration {

// The lab's encoders (thesis 3.1.1) resolve a turn into 4096 steps; the Quanser Q8 counts them.
inline constexpr double kNominalCountsPerTurn = 4096;
inline constexpr double kNominalGainRadPerCount = 2 * 3.14159265358979323846 / kNominalCountsPerTurn;

// One axis: the camera-measured workspace limits and the encoder pulses read at the limits and the middle.
struct EncoderAxisRun {
  double wc_plus_m = 0;   // Wc_i^+ : translation from the mid position to the + limit, m
  double wc_minus_m = 0;  // Wc_i^- : translation to the - limit, m
  double pulses_min = 0, pulses_mid = 0, pulses_max = 0;
  double crank_length_m = 0.065;  // l_i1
};

struct EncoderAxisCalibration {
  double theta_plus_rad = 0, theta_minus_rad = 0;  // eq 3.63
  double pulse_range = 0;                          // Sr_i
  double gain_rad_per_pulse = 0;                   // K_i, eq 3.64
  double pulses_mid = 0;
  // eq 3.65: joint angle from a pulse count.
  double angle_rad(double pulses) const { return (pulses - pulses_mid) * gain_rad_per_pulse; }
  // The counts per turn the gain implies (4096 for the lab's encoders if the method were exact).
  double counts_per_turn() const { return 2 * 3.14159265358979323846 / gain_rad_per_pulse; }
};

// Throws std::invalid_argument naming the field at fault (limit longer than the crank, empty range, ...).
EncoderAxisCalibration calibrate_encoder_axis(const EncoderAxisRun& run, const std::string& axis_name);

// One axis of an encoder calibration, whichever method made it:
//   theta_i1 = gain * counts + offset                  (eq 3.65 with offset = -K_i Pmid_i)
//   W_ri     = (S_i - E) + l_i sin(theta_i1)           (eq 3.1)
struct EncoderAxisModel {
  double gain_rad_per_count = kNominalGainRadPerCount;
  double offset_rad = 0;          // theta_i1 at count 0
  double crank_length_m = 0.065;  // l_i
  double s_minus_e_m = 0.220;     // S_i - E: W_ri at theta_i1 = 0

  double angle_rad(double counts) const { return gain_rad_per_count * counts + offset_rad; }
  double wrist_m(double counts) const;
  // The inverse of angle_rad (not rounded).
  double counts_at(double angle_rad) const { return (angle_rad - offset_rad) / gain_rad_per_count; }
  // The inverse of eq 3.1 (eq 3.3-3.5 with sigma = 1); throws std::invalid_argument beyond the crank's reach.
  double angle_at_wrist(double wrist_m) const;
  double counts_per_turn() const { return 2 * 3.14159265358979323846 / gain_rad_per_count; }
  double zero_count() const { return -offset_rad / gain_rad_per_count; }  // the thesis's Pmid
};

struct EncoderCalibration {
  std::string method;  // "thesis", "least-squares", "nominal", "truth" (the twin's)
  std::array<EncoderAxisModel, 3> axes{};
  // The directions the wrist really moves along when each crank turns, as unit columns in the (orthonormal) device
  // frame: identity for the ideal device of eq 3.1; the least-squares fit measures them (non-orthogonal axes).
  Eigen::Matrix3d axes_in_device = Eigen::Matrix3d::Identity();

  Eigen::Vector3d angles_rad(const Eigen::Vector3d& counts) const;
  // W_r in the device frame: (S - E) + axes_in_device (l_i sin(theta_i1))_i  (eq 3.1 per axis, along the real axes).
  Eigen::Vector3d wrist_m(const Eigen::Vector3d& counts) const;
  // Empty when usable, else one phrase naming the axis and field ("axis 2: crank_length_mm must be positive").
  std::string check() const;
};

// The thesis's calibration (eqs 3.63-3.65) of three axes as an EncoderCalibration, with the device's S_i - E.
EncoderCalibration from_thesis(const std::array<EncoderAxisCalibration, 3>& axes, const analysis::DeviceModel& device);
// The device file's geometry with the nominal gain (4096 counts per turn) and the given zero counts.
EncoderCalibration nominal_calibration(const analysis::DeviceModel& device, const Eigen::Vector3d& zero_counts);

// The calibration file (JSON, format stiffscope-encoder-calibration-1, calibration/README.md): per axis
// gain_rad_per_count, offset_rad, crank_length_mm, s_minus_e_mm, and optionally axes_in_device (three unit
// vectors, u1 u2 u3; identity when absent). The reader also takes the result of
// `stiffscope encoders --json` (its "calibration" member). Errors: std::runtime_error, one sentence naming the file
// and the field.
nlohmann::json to_json(const EncoderCalibration& c);
EncoderCalibration encoder_calibration_from_json(const nlohmann::json& j, const std::string& source);
EncoderCalibration load_encoder_calibration(const std::filesystem::path& path);

}  // namespace stiffscope::calibration
