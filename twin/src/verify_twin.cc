// The twin's captures for the acceptance test (verify_twin.hpp).
#include "stiffscope/twin/verify_twin.hpp"

#include <cmath>
#include <stdexcept>

#include "stiffscope/acquisition/encoder_source.hpp"
#include "stiffscope/analysis/kinematics.hpp"
#include "stiffscope/core/parallel.hpp"
#include "stiffscope/vision/detector.hpp"

namespace stiffscope::twin {

using acquisition::SimulatedEncoderSource;

std::string TwinVerifyOptions::check() const {
  if (!centre_m.allFinite()) return "centre_m must be finite.";
  if (!(half_span_m > 0 && half_span_m <= 0.1)) return "half_span_m must be above 0 and at most 0.1 m.";
  if (!(count_step > 0 && count_step <= 1000)) return "count_step must be above 0 and at most 1000 counts.";
  if (!encoder_zero_counts.allFinite()) return "encoder_zero_counts must be finite.";
  if (threads < 1) return "threads must be at least 1.";
  return "";
}

std::vector<Eigen::Vector3d> verify_wrist_positions(const TwinVerifyOptions& o) {
  const double a = o.half_span_m;
  // Three face centres and four corners; their opposites follow in the same order.
  const Eigen::Vector3d half[7] = {{a, 0, 0}, {0, a, 0}, {0, 0, a}, {a, a, a}, {-a, a, a}, {a, -a, a}, {a, a, -a}};
  // Each position off the cube's grid by up to 8 % of the half side (a fixed pattern): on the grid, the positions that
  // share a coordinate would share its encoder's quantisation error, which then reads as a per-axis scale; off it,
  // every reading's error is its own (the positions' errors independent, as the fit assumes).
  auto jitter = [a](int k) -> Eigen::Vector3d {
    return Eigen::Vector3d(std::sin(2.1 * k + 0.3), std::sin(3.7 * k + 1.1), std::sin(5.3 * k + 2.3)) * 0.08 * a;
  };
  std::vector<Eigen::Vector3d> out{o.centre_m};
  for (int k = 0; k < 7; ++k) out.push_back(o.centre_m + half[k] + jitter(k + 1));
  for (int k = 0; k < 7; ++k) out.push_back(o.centre_m - half[k] + jitter(k + 8));
  return out;
}

namespace {

// The encoders' reading at `wrist` through the nominal calibration, and its covariance from the counts' resolution.
void read_encoders(const analysis::DeviceModel& device, const calibration::EncoderCalibration& cal, const Eigen::Vector3d& wrist,
                   double count_step, calibration::VerifyCapture& c) {
  SimulatedEncoderSource enc(device, cal);
  enc.move_to(wrist);
  const Eigen::Vector3d counts = enc.read(std::chrono::milliseconds(0)).counts;
  c.encoder_wrist_m = cal.wrist_m(counts);
  Eigen::Matrix3d J;  // d wrist / d counts (eq 3.1), central differences over a tenth of a count
  for (int i = 0; i < 3; ++i) {
    Eigen::Vector3d h = Eigen::Vector3d::Zero();
    h[i] = 0.05;
    J.col(i) = (cal.wrist_m(counts + h) - cal.wrist_m(counts - h)) / 0.1;
  }
  c.encoder_cov_m2 = J * (count_step * count_step / 12.0) * J.transpose();
}

}  // namespace

TwinVerifyCaptures twin_verify_captures(const analysis::DeviceModel& device, const vision::StereoRig& truth_rig,
                                        const vision::Target& truth_target, const TwinVerifyOptions& o) {
  const std::string why = o.check();
  if (!why.empty()) throw std::invalid_argument("verify on the twin: " + why);
  if (!truth_rig.device || !truth_rig.plate || !truth_rig.plate->device_from_plate_R)
    throw std::invalid_argument("verify on the twin: the rig " + truth_rig.source + " has no device axes or plate mount to render with.");
  const calibration::EncoderCalibration cal = calibration::nominal_calibration(device, o.encoder_zero_counts);
  TwinVerifyCaptures out;
  out.true_wrist_m = verify_wrist_positions(o);
  const size_t n = out.true_wrist_m.size(), cams = truth_rig.cameras.size();
  out.captures.resize(n);
  for (size_t k = 0; k < n; ++k) {
    try {
      read_encoders(device, cal, out.true_wrist_m[k], o.count_step, out.captures[k]);
    } catch (const std::exception& e) {
      throw std::invalid_argument("verify on the twin: position " + std::to_string(k) + " is out of the device's reach: " + e.what());
    }
    out.captures[k].detections.resize(cams);
  }
  // Render and detect every (position, camera) on o.threads threads; each job's noise seed is its own.
  auto job = [&](size_t j) {
    const size_t k = j / cams, c = j % cams;
    RenderOptions ro = o.render;
    ro.seed = o.seed * 1000003ULL + 17 * k + c;
    vision::Detection& d = out.captures[k].detections[c];
    try {
      const vision::Rigid3 dp = vision::device_from_plate(*truth_rig.plate, out.true_wrist_m[k]);
      const Rendered img = render(truth_target, vision::cam_from_plate(truth_rig, static_cast<int>(c), dp), truth_rig.cameras[c].model, ro);
      d = vision::detect_target(img.image, truth_target);
    } catch (const std::exception& e) {
      d.ok = false, d.error = e.what();
    }
  };
  core::parallel_for(n * cams, o.threads, job);
  for (size_t k = 0; k < n; ++k)
    for (size_t c = 0; c < cams; ++c)
      if (!out.captures[k].detections[c].ok)
        throw std::invalid_argument("verify on the twin: camera '" + truth_rig.cameras[c].name + "' does not see the plate at position " +
                                    std::to_string(k) + ": " + out.captures[k].detections[c].error);
  return out;
}

}  // namespace stiffscope::twin
