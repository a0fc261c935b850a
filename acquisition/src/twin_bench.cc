// acquisition/twin_bench.cc - the twin on the bench (twin_bench.hpp).
#include "stiffscope/acquisition/twin_bench.hpp"

#include <stdexcept>

#include "stiffscope/analysis/kinematics.hpp"

namespace stiffscope::acquisition {

std::vector<TwinState> twin_states(analysis::ModelKind kind, const analysis::DeviceModel& device, const analysis::JointSet& joints,
                                   const analysis::Effects& effects, const std::vector<recordings::CaptureState>& steps,
                                   const vision::StereoRig& rig) {
  if (!rig.device) throw std::invalid_argument(rig.source + ": the twin needs the rig's device axes (field 'device') to place the plate");
  if (!rig.plate || !rig.plate->device_from_plate_R)
    throw std::invalid_argument(rig.source + ": the twin needs the plate's mount with its axes (plate.device_from_plate_rotation_vector_rad)");
  const analysis::DeviceModel dm = analysis::apply_modulus(device, effects.modulus_scale);
  std::vector<TwinState> out(steps.size());
  for (size_t k = 0; k < steps.size(); ++k) {
    const recordings::CaptureState& s = steps[k];
    const analysis::Vec3 node(s.node_mm[0] * 1e-3, s.node_mm[1] * 1e-3, s.node_mm[2] * 1e-3);
    TwinState& t = out[k];
    try {
      if (s.role == recordings::Role::reference) {
        t.wrist_m = analysis::true_node(dm, node, effects);
        t.device_from_plate = vision::device_from_plate(*rig.plate, t.wrist_m);
        t.sensed_wrist_m = t.wrist_m;
      } else {
        const TwinState& ref = out.at(static_cast<size_t>(s.reference_capture));
        analysis::Vec3 load = analysis::Vec3::Zero();
        load[s.load_axis - 1] = s.load_sign * s.load_level_n;
        const analysis::WristMotion m = analysis::twin_wrist_motion(kind, dm, joints, effects, node, load, 0);
        t.wrist_m = ref.wrist_m + m.measured.head<3>();
        t.device_from_plate = vision::device_from_plate(*rig.plate, t.wrist_m, m.measured.tail<3>());
        t.load_direction = load.normalized();
        t.sensed_wrist_m = ref.sensed_wrist_m;  // the encoders do not see the compliant motion
      }
    } catch (const std::exception& e) {
      throw std::invalid_argument("capture " + std::to_string(k) + " at node (" + std::to_string(s.node_mm[0]) + ", " + std::to_string(s.node_mm[1]) +
                                  ", " + std::to_string(s.node_mm[2]) + ") mm: the twin cannot place it (" + e.what() + ")");
    }
  }
  return out;
}

TwinBench::TwinBench(analysis::ModelKind kind, const analysis::DeviceModel& device, const analysis::JointSet& joints,
                     const analysis::Effects& effects, const std::vector<recordings::CaptureState>& steps, const vision::StereoRig& rig,
                     const vision::Target& target, const TwinBenchOptions& options)
    : model_(device) {
  states_ = twin_states(kind, device, joints, effects, steps, rig);
  const Eigen::Vector3d home = Eigen::Vector3d::Constant(device.geometry.home_m);
  device_ = std::make_unique<TwinDevice>(states_, home, options.motion);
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

}  // namespace stiffscope::acquisition
