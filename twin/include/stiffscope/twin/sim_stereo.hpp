// twin/sim_stereo.hpp - the twin's simulated pair (TwinCameras, twin_device.hpp) on a plate that stays where it is
// set: each trigger renders the plate (a circle target) where it was put last, exactly, through every camera of a
// StereoRig (its Brown-Conrady model and its pose) with the renderer of sim_camera.hpp. `simulate --session` takes
// each capture's images with it (twin_session.hpp). Deterministic: the noise of a frame depends on the seed, the
// trigger and the camera only. Faults can be injected (incomplete frames, a camera that dies).
#pragma once
#include "stiffscope/twin/sim_camera.hpp"
#include "stiffscope/twin/sim_faults.hpp"
#include "stiffscope/twin/twin_device.hpp"
#include "stiffscope/twin/twin_imager.hpp"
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

namespace detail {
// What a SimStereoSource's cameras use, built before them: the exact imager, the clock and the plate.
struct SimStereoParts {
  SimStereoParts(const vision::StereoRig& rig, const vision::Target& target, const SimStereoOptions& options);
  TwinImager parts_imager;
  SimulatedClock parts_clock;
  vision::Rigid3 parts_plate;
};
}  // namespace detail

class SimStereoSource : private detail::SimStereoParts, public TwinCameras {
 public:
  // The rig must know its device axes (rig.device: the twin's truth of where the cameras stand).
  // Throws std::invalid_argument naming the rig file otherwise.
  SimStereoSource(const vision::StereoRig& rig, const vision::Target& target, const SimStereoOptions& options = {});

  // Where the plate is for the next triggers (device_from_plate; see vision::device_from_plate). A trigger takes the
  // plate where it is when it fires.
  void set_plate(const vision::Rigid3& device_from_plate) { parts_plate = device_from_plate; }
  const vision::StereoRig& rig() const { return parts_imager.rig(); }
};

}  // namespace stiffscope::twin
