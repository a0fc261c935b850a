// twin/twin_bench.hpp - the twin on the bench for a capture session: where the plate and the wrist are at rest
// for each capture (the node, the twin's compliance under the load with every effect of the effects file, the rig's
// truth of where the cameras stand), the device that moves and swings between them (twin_device.hpp), its cameras'
// images (twin_imager.hpp) and its encoders (encoder_source.hpp's simulated source). The capture driver sees it
// through the same environment as a real bench: cameras, encoders, and the operator's hands.
#pragma once
#include <memory>
#include <vector>

#include "stiffscope/acquisition/capture_driver.hpp"
#include "stiffscope/acquisition/encoder_source.hpp"
#include "stiffscope/acquisition/fake_gige.hpp"
#include "stiffscope/analysis/twin.hpp"
#include "stiffscope/twin/twin_device.hpp"
#include "stiffscope/twin/twin_imager.hpp"

namespace stiffscope::twin {

using acquisition::EncoderSample;
using acquisition::FakeFill;
using acquisition::FakeFrameRequest;
using acquisition::SimulatedEncoderSource;
using acquisition::EncoderReading;
using acquisition::WristReading;

// The loaded captures of `steps` as a numbered plan (capture_index = the capture's place in `steps`, its reference and
// both time stamps as recorded; timed when every one is finite). Throws std::invalid_argument naming a loaded capture
// whose reference is not an earlier reference capture.
analysis::Plan plan_of_captures(const std::vector<recordings::CaptureState>& steps);

// The plate and wrist at rest for each capture: a reference at the node where the device really is (encoder effects:
// analysis::true_node) plus the cameras' drift since the start where the capture has a time; a loaded capture at its
// reference plus the twin's measured motion under the load, the same motion simulate() and TwinScene give
// (analysis::twin_plan_motions over plan_of_captures(steps): translation and rotation at W_r, the friction along the
// captures' load path, drift over the time since the reference). Throws std::invalid_argument naming the capture for
// a node the device cannot reach, or a rig without device axes or plate mount.
std::vector<TwinState> twin_states(analysis::ModelKind kind, const analysis::DeviceModel& device, const analysis::JointSet& joints,
                                   const analysis::Effects& effects, const std::vector<recordings::CaptureState>& steps,
                                   const vision::StereoRig& rig);

struct TwinBenchOptions {
  TwinMotionOptions motion;
  TwinImagingOptions imaging;
  // chosen: the twin's encoders count 4096 per turn from these zero counts (Table 3.6's Pmid, rounded); the capture
  // reads them through the same nominal calibration, so the wrist it is shown is the twin's within a count.
  Eigen::Vector3d encoder_zero_counts{795, 768, 798};
};

class TwinBench {
 public:
  TwinBench(analysis::ModelKind kind, const analysis::DeviceModel& device, const analysis::JointSet& joints,
            const analysis::Effects& effects, const std::vector<recordings::CaptureState>& steps, const vision::StereoRig& rig,
            const vision::Target& target, const TwinBenchOptions& options = {});
  TwinDevice& device() { return *device_; }
  TwinImager& imager() { return *imager_; }
  const std::vector<TwinState>& states() const { return states_; }
  // The environment's encoders and hands for the driver, on `clock`.
  EncoderSample read_encoders(double t_s);
  void act(int capture, double t_s) { device_->go_to(capture, t_s); }
  // After n more readings the encoders stop (a DAQ that dies).
  void stop_encoders_after(uint64_t n) { encoders_->stop_after(n); }
  // A fake GigE camera's fill function serving camera `camera`'s view of the twin at the clock's time (frame noise
  // from `seed` and the frame index).
  FakeFill fake_fill(int camera, const Clock& clock, uint64_t seed);

 private:
  analysis::DeviceModel model_;
  std::vector<TwinState> states_;
  std::unique_ptr<TwinDevice> device_;
  std::unique_ptr<TwinImager> imager_;
  calibration::EncoderCalibration calibration_;
  std::unique_ptr<SimulatedEncoderSource> encoders_;
};

}  // namespace stiffscope::twin
