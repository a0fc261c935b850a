#include "stiffscope/calibration/encoder.hpp"

#include <cmath>
#include <stdexcept>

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
  c.theta_plus_rad = std::asin(run.wc_plus_m / run.crank_length_m);
  c.theta_minus_rad = std::asin(run.wc_minus_m / run.crank_length_m);
  c.pulse_range = run.pulses_max - run.pulses_min;
  if (!(c.pulse_range > 0))
    throw std::invalid_argument(axis + ": pulses_max must exceed pulses_min (the pulse range is empty)");
  c.gain_rad_per_pulse = (c.theta_plus_rad + c.theta_minus_rad) / c.pulse_range;
  c.pulses_mid = run.pulses_mid;
  return c;
}

}  // namespace stiffscope::calibration
