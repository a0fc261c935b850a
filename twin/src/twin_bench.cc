// twin/twin_bench.cc - the twin on the bench (twin_bench.hpp).
#include "stiffscope/twin/twin_bench.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>

#include "stiffscope/analysis/kinematics.hpp"

namespace stiffscope::twin {

analysis::Plan plan_of_captures(const std::vector<recordings::CaptureState>& steps) {
  analysis::Plan p;
  p.name = "captures";
  bool timed = true;
  for (size_t k = 0; k < steps.size(); ++k) {
    const recordings::CaptureState& s = steps[k];
    if (s.role != recordings::Role::loaded) continue;
    if (s.reference_capture < 0 || s.reference_capture >= static_cast<int>(k) ||
        steps[static_cast<size_t>(s.reference_capture)].role != recordings::Role::reference)
      throw std::invalid_argument("capture " + std::to_string(k) + ": its reference capture " + std::to_string(s.reference_capture) +
                                  " is not an earlier reference capture");
    analysis::PlannedMeasurement m;
    m.node_m = analysis::Vec3(s.node_mm[0] * 1e-3, s.node_mm[1] * 1e-3, s.node_mm[2] * 1e-3);
    m.direction = s.direction();
    m.load_level_n = s.load_level_n;
    m.repetition = s.repetition;
    m.capture_index = static_cast<int>(k);
    m.branch = s.branch;
    m.reference_capture = s.reference_capture;
    m.time_s = s.time_s;
    m.reference_time_s = steps[static_cast<size_t>(s.reference_capture)].time_s;
    timed = timed && std::isfinite(m.time_s) && std::isfinite(m.reference_time_s);
    if (std::find(p.directions.begin(), p.directions.end(), m.direction) == p.directions.end()) p.directions.push_back(m.direction);
    p.items.push_back(m);
  }
  p.timed = timed;
  return p;
}

std::vector<TwinState> twin_states(analysis::ModelKind kind, const analysis::DeviceModel& device, const analysis::JointSet& joints,
                                   const analysis::Effects& effects, const std::vector<recordings::CaptureState>& steps,
                                   const vision::StereoRig& rig) {
  if (!rig.device) throw std::invalid_argument(rig.source + ": the twin needs the rig's device axes (field 'device') to place the plate");
  if (!rig.plate || !rig.plate->device_from_plate_R)
    throw std::invalid_argument(rig.source + ": the twin needs the plate's mount with its axes (plate.device_from_plate_rotation_vector_rad)");
  const analysis::DeviceModel dm = analysis::apply_modulus(device, effects.modulus_scale);
  std::vector<TwinState> out(steps.size());
  // The references first: where the device really is at each node (an unreachable node is named here, by capture).
  for (size_t k = 0; k < steps.size(); ++k) {
    const recordings::CaptureState& s = steps[k];
    if (s.role != recordings::Role::reference) continue;
    try {
      const analysis::Vec3 node(s.node_mm[0] * 1e-3, s.node_mm[1] * 1e-3, s.node_mm[2] * 1e-3);
      analysis::inverse_kinematics(dm, node);  // throws for a node the device cannot reach (its loaded captures share it)
      TwinState& t = out[k];
      t.sensed_wrist_m = analysis::true_node(dm, node, effects);
      // The cameras' drift since the session's start, where the capture has a time (the encoders do not see it).
      t.wrist_m = t.sensed_wrist_m + (std::isfinite(s.time_s) ? analysis::Vec3(effects.drift_m_per_s * s.time_s) : analysis::Vec3::Zero());
      t.device_from_plate = vision::device_from_plate(*rig.plate, t.wrist_m);
    } catch (const std::exception& e) {
      throw std::invalid_argument("capture " + std::to_string(k) + " at node (" + std::to_string(s.node_mm[0]) + ", " +
                                  std::to_string(s.node_mm[1]) + ", " + std::to_string(s.node_mm[2]) +
                                  ") mm: the twin cannot place it (" + e.what() + ")");
    }
  }
  // The loaded captures: the same motion simulate() and the twin's session give each measurement
  // (analysis::twin_plan_motions: the friction along the captures' load path, drift over the time since the reference
  // when the captures carry time stamps).
  const analysis::Plan plan = plan_of_captures(steps);
  std::vector<analysis::WristMotion> motions;
  try {
    motions = analysis::twin_plan_motions(kind, device, joints, effects, plan);
  } catch (const std::exception& e) {
    throw std::invalid_argument(std::string("the twin cannot load the captures (") + e.what() + ")");
  }
  for (size_t i = 0; i < plan.items.size(); ++i) {
    const size_t k = static_cast<size_t>(plan.items[i].capture_index);
    const TwinState& ref = out[static_cast<size_t>(steps[k].reference_capture)];  // an earlier reference: plan_of_captures
    const analysis::WristMotion& m = motions[i];
    TwinState& t = out[k];
    t.wrist_m = ref.wrist_m + m.measured.head<3>();
    t.device_from_plate = vision::device_from_plate(*rig.plate, t.wrist_m, m.measured.tail<3>());
    t.load_direction = plan.items[i].load_n().normalized();
    t.motion = m;
    t.sensed_wrist_m = ref.sensed_wrist_m;  // the encoders do not see the compliant motion
  }
  return out;
}

TwinBench::TwinBench(analysis::ModelKind kind, const analysis::DeviceModel& device, const analysis::JointSet& joints,
                     const analysis::Effects& effects, const std::vector<recordings::CaptureState>& steps, const vision::StereoRig& rig,
                     const vision::Target& target, const TwinBenchOptions& options)
    : model_(device) {
  // The bench's clock decides when each capture happens: the states carry no time, and the cameras' drift comes in
  // through the device's plate over that clock (TwinMotionOptions::drift_m_per_s).
  std::vector<recordings::CaptureState> untimed = steps;
  for (recordings::CaptureState& s : untimed) s.time_s = std::numeric_limits<double>::quiet_NaN();
  states_ = twin_states(kind, device, joints, effects, untimed, rig);
  const Eigen::Vector3d home = Eigen::Vector3d::Constant(device.geometry.home_m);
  TwinMotionOptions motion = options.motion;
  motion.drift_m_per_s = effects.drift_m_per_s;
  device_ = std::make_unique<TwinDevice>(states_, home, motion);
  imager_ = std::make_unique<TwinImager>(rig, target, options.imaging);
  calibration_ = calibration::nominal_calibration(device, options.encoder_zero_counts);
  encoders_ = std::make_unique<SimulatedEncoderSource>(device, calibration_);
}

EncoderSample TwinBench::read_encoders(double t_s) {
  encoders_->move_to(device_->sensed_wrist(t_s));
  const EncoderReading r = encoders_->read(std::chrono::milliseconds(0));
  const WristReading w = to_wrist(r, calibration_);
  EncoderSample s;
  for (int i = 0; i < 3; ++i) s.counts.push_back(std::llround(r.counts[i]));
  s.wrist_m = w.wrist_m;
  return s;
}

FakeFill TwinBench::fake_fill(int camera, const Clock& clock, uint64_t seed) {
  return [this, camera, &clock, seed](cv::Mat& img, const FakeFrameRequest& r) {
    imager_->frame_into(img, camera, device_->plate(clock.now_s()), r.format, r.exposure_s > 0 ? r.exposure_s : 0.01, 0,
                        twin_frame_seed(seed, r.frame_index, camera));
  };
}

}  // namespace stiffscope::twin
