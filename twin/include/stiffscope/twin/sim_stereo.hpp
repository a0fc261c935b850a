// twin/sim_stereo.hpp - the simulated cameras behind the frame-source interface: each trigger renders the plate
// (a circle target) where the twin has put it, through every camera of a StereoRig (its Brown-Conrady model and its
// pose), with the renderer of sim_camera.hpp. Deterministic: the noise of a frame depends on the seed, the trigger and
// the camera only. Faults can be injected (incomplete frames, a camera that dies) to exercise what uses the interface.
#pragma once
#include <map>

#include "stiffscope/acquisition/frame_source.hpp"
#include "stiffscope/twin/sim_camera.hpp"
#include "stiffscope/twin/sim_faults.hpp"
#include "stiffscope/vision/rig.hpp"
#include "stiffscope/vision/target.hpp"

namespace stiffscope::twin {

struct SimStereoOptions {
  RenderOptions render;              // imaging at the nominal exposure and 0 dB (bits and seed are set per frame)
  double nominal_exposure_s = 0.01;  // the exposure at which render.white_dn8 / contrast_dn8 hold
  double frame_period_s = 1.0 / 15;  // the simulated clock: trigger k is taken at k * frame_period_s
  uint64_t seed = 1;
  SimulatedFaults faults;
};

class SimStereoSource : public SimulatedCameras {
 public:
  // The rig must know its device axes (rig.device: the twin's truth of where the cameras stand).
  // Throws std::invalid_argument naming the rig file otherwise.
  SimStereoSource(const vision::StereoRig& rig, const vision::Target& target, SimStereoOptions options = {});

  // Where the plate is for the next triggers (device_from_plate; see vision::device_from_plate). A trigger takes the
  // plate where it is when it fires.
  void set_plate(const vision::Rigid3& device_from_plate) { device_from_plate_ = device_from_plate; }
  const vision::StereoRig& rig() const { return rig_; }

  uint64_t trigger() override;
  Frame grab(int camera, uint64_t trigger_id, double timeout_s) override;

  // What a complete frame of `camera` for trigger `trigger_id` is rendered with: the options (its configuration's bits,
  // exposure and gain, the frame's noise seed) and the plate's pose in that camera.
  RenderOptions render_options(int camera, uint64_t trigger_id) const;
  Pose cam_from_plate(int camera, const vision::Rigid3& device_from_plate) const;

 private:
  vision::StereoRig rig_;
  vision::Target target_;
  SimStereoOptions opt_;
  vision::Rigid3 device_from_plate_;
  std::map<uint64_t, vision::Rigid3> pending_;  // the plate at each trigger not yet grabbed by every camera
  std::map<uint64_t, int> grabbed_;             // how many cameras grabbed it
  uint64_t next_trigger_ = 1;
};

}  // namespace stiffscope::twin
