// The figures of the acceptance test from a set of known moves (calibration/verify.hpp).
#include "stiffscope/calibration/verify.hpp"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <stdexcept>

namespace stiffscope::calibration {

std::string VerifyLimits::check() const {
  if (!(max_length_error_m > 0 && max_length_error_m < 1e-2)) return "max_length_error_m must be above 0 and below 0.01 m.";
  if (!(max_scale_error_ppm > 0 && max_scale_error_ppm < 1e5)) return "max_scale_error_ppm must be above 0 and below 100000.";
  if (!(max_rotation_rad > 0 && max_rotation_rad < 0.1)) return "max_rotation_rad must be above 0 and below 0.1 rad.";
  return "";
}

VerifyResult verify_moves(const std::vector<VerifyMove>& moves, const VerifyLimits& limits) {
  const std::string why = limits.check();
  if (!why.empty()) throw std::invalid_argument("verify limits: " + why);
  if (moves.size() < 2) throw std::invalid_argument("verify: at least 2 moves are needed, " + std::to_string(moves.size()) + " given.");
  VerifyResult r;
  r.moves = static_cast<int>(moves.size());
  double sum_e2 = 0, spp = 0, smp = 0;
  for (size_t k = 0; k < moves.size(); ++k) {
    const VerifyMove& m = moves[k];
    const double p = m.predicted_m.norm(), q = m.measured_m.norm();
    if (!(p > 0)) throw std::invalid_argument("verify: move " + std::to_string(k + 1) + " has no predicted length.");
    const double e = q - p;
    r.max_length_error_m = std::max(r.max_length_error_m, std::abs(e));
    sum_e2 += e * e;
    spp += p * p, smp += q * p;
    r.max_rotation_rad = std::max(r.max_rotation_rad, m.rotation_rad.norm());
    if (q > 0) r.direction_error_rad = std::max(r.direction_error_rad, std::acos(std::clamp(m.measured_m.dot(m.predicted_m) / (p * q), -1.0, 1.0)));
  }
  r.rms_length_error_m = std::sqrt(sum_e2 / moves.size());
  // |measured| = (1 + s) |predicted|: least squares through the origin, its standard error from the residuals.
  const double slope = smp / spp;
  r.scale_error_ppm = (slope - 1) * 1e6;
  if (moves.size() >= 3) {
    double ss = 0;
    for (const VerifyMove& m : moves) ss += std::pow(m.measured_m.norm() - slope * m.predicted_m.norm(), 2);
    r.scale_sigma_ppm = std::sqrt(ss / (moves.size() - 1) / spp) * 1e6;
  }
  char b[256];
  if (r.max_length_error_m > limits.max_length_error_m) {
    std::snprintf(b, sizeof b, "the length measurement error reaches %.2f um, above the limit of %.2f um", r.max_length_error_m * 1e6, limits.max_length_error_m * 1e6);
    r.causes.push_back(b);
  }
  if (std::abs(r.scale_error_ppm) > limits.max_scale_error_ppm) {
    std::snprintf(b, sizeof b, "the lengths read %.0f ppm %s than the encoders' (limit %.0f ppm): a scale error (the rig's baseline, or the target's spacing)",
                  std::abs(r.scale_error_ppm), r.scale_error_ppm > 0 ? "longer" : "shorter", limits.max_scale_error_ppm);
    r.causes.push_back(b);
  }
  if (r.max_rotation_rad > limits.max_rotation_rad) {
    std::snprintf(b, sizeof b, "a pure translation reads back a rotation of %.3f mrad (limit %.3f mrad): the cameras' relative pose is off",
                  r.max_rotation_rad * 1e3, limits.max_rotation_rad * 1e3);
    r.causes.push_back(b);
  }
  r.pass = r.causes.empty();
  return r;
}

}  // namespace stiffscope::calibration
