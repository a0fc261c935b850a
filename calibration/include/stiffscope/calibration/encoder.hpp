// calibration: encoder calibration of the HIPHAD actuated joints (thesis 3.5, eqs 3.63-3.65).
#pragma once
#include <string>

namespace stiffscope::calibration {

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
};

// Throws std::invalid_argument naming the field at fault (limit longer than the crank, empty range, ...).
EncoderAxisCalibration calibrate_encoder_axis(const EncoderAxisRun& run, const std::string& axis_name);

}  // namespace stiffscope::calibration
