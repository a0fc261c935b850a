// twin/sim_stereo.cc - the twin's simulated pair on a plate set by hand (sim_stereo.hpp).
#include "stiffscope/twin/sim_stereo.hpp"

#include <stdexcept>

namespace stiffscope::twin {
namespace {

const vision::StereoRig& checked_rig(const vision::StereoRig& rig, const SimStereoOptions& o) {
  if (rig.cameras.empty()) throw std::invalid_argument(rig.source + ": the rig has no cameras to simulate");
  if (!rig.device) throw std::invalid_argument(rig.source + ": the simulated cameras need the rig's device axes (field 'device')");
  const std::string why = rig.check();
  if (!why.empty()) throw std::invalid_argument(rig.source + ": " + why);
  if (!(o.nominal_exposure_s > 0) || !(o.frame_period_s > 0))
    throw std::invalid_argument("SimStereoOptions: nominal_exposure_s and frame_period_s must be positive");
  return rig;
}

TwinImagingOptions exact_imaging(const SimStereoOptions& o) {
  TwinImagingOptions im;
  im.render = o.render;
  im.nominal_exposure_s = o.nominal_exposure_s;
  im.exact_frames = true;
  return im;
}

// The pair's noise seeds: a frame's image noise is twin_frame_seed(seed ^ mix_seed(1), trigger, camera).
TwinCamerasOptions camera_options(const SimStereoOptions& o) {
  TwinCamerasOptions c;
  c.frame_period_s = o.frame_period_s;
  c.seed = o.seed ^ mix_seed(1);
  c.faults = o.faults;
  return c;
}

}  // namespace

namespace detail {
SimStereoParts::SimStereoParts(const vision::StereoRig& rig, const vision::Target& target, const SimStereoOptions& options)
    : parts_imager(checked_rig(rig, options), target, exact_imaging(options)) {
  parts_clock.sleep_s(options.frame_period_s);  // trigger k at k frame periods
}
}  // namespace detail

SimStereoSource::SimStereoSource(const vision::StereoRig& rig, const vision::Target& target, const SimStereoOptions& options)
    : detail::SimStereoParts(rig, target, options),
      TwinCameras(parts_imager, [this](double) { return PlateView{parts_plate, Eigen::Vector3d::Zero()}; }, parts_clock,
                  camera_options(options)) {}

}  // namespace stiffscope::twin
