// twin/sim_stereo.cc - the simulated cameras behind the frame-source interface (sim_stereo.hpp).
#include "stiffscope/twin/sim_stereo.hpp"

#include "stiffscope/twin/sim_faults.hpp"

#include <cmath>
#include <stdexcept>

namespace stiffscope::twin {
namespace {

uint64_t mix(uint64_t x) {  // splitmix64's finaliser
  x += 0x9e3779b97f4a7c15ULL;
  x = (x ^ (x >> 30)) * 0xbf58476d1ce4e5b9ULL;
  x = (x ^ (x >> 27)) * 0x94d049bb133111ebULL;
  return x ^ (x >> 31);
}

// A number that depends on the seed, the trigger, the camera and a purpose only (not on the order of the calls).
uint64_t hash(uint64_t seed, uint64_t trigger, int camera, uint64_t purpose) {
  return mix(mix(mix(seed ^ mix(purpose)) ^ trigger) ^ static_cast<uint64_t>(camera + 1));
}

}  // namespace

SimStereoSource::SimStereoSource(const vision::StereoRig& rig, const vision::Target& target, SimStereoOptions options)
    : SimulatedCameras(rig.camera_names(), "the simulated rig"), rig_(rig), target_(target), opt_(std::move(options)) {
  if (rig_.cameras.empty()) throw std::invalid_argument(rig_.source + ": the rig has no cameras to simulate");
  if (!rig_.device)
    throw std::invalid_argument(rig_.source + ": the simulated cameras need the rig's device axes (field 'device')");
  const std::string why = rig_.check();
  if (!why.empty()) throw std::invalid_argument(rig_.source + ": " + why);
  if (!(opt_.nominal_exposure_s > 0) || !(opt_.frame_period_s > 0))
    throw std::invalid_argument("SimStereoOptions: nominal_exposure_s and frame_period_s must be positive");
}

uint64_t SimStereoSource::trigger() {
  const uint64_t id = next_trigger_++;
  pending_[id] = device_from_plate_;
  grabbed_[id] = 0;
  while (pending_.size() > 16) {  // a trigger that was never grabbed by every camera is forgotten eventually
    grabbed_.erase(pending_.begin()->first);
    pending_.erase(pending_.begin());
  }
  return id;
}

RenderOptions SimStereoSource::render_options(int camera, uint64_t trigger_id) const {
  check_camera(camera);
  const CameraConfig& c = configured(camera);
  RenderOptions o = opt_.render;
  o.bits = c.pixel_format == PixelFormat::Mono8 ? 8 : c.pixel_format == PixelFormat::Mono16 ? 16 : 12;
  // The signal grows with the exposure and the gain; the read noise with the gain.
  const double g = std::pow(10.0, c.gain_db / 20);
  o.white_dn8 *= c.exposure_s / opt_.nominal_exposure_s * g;
  o.contrast_dn8 *= c.exposure_s / opt_.nominal_exposure_s * g;
  o.read_noise_dn8 *= g;
  o.seed = hash(opt_.seed, trigger_id, camera, 1);
  return o;
}

Pose SimStereoSource::cam_from_plate(int camera, const vision::Rigid3& device_from_plate) const {
  return vision::cam_from_plate(rig_, camera, device_from_plate);
}

Frame SimStereoSource::grab(int camera, uint64_t trigger_id, double) {
  Frame f;
  const auto it = pending_.find(trigger_id);
  const bool known = it != pending_.end();
  const bool draw = begin_frame(f, camera, trigger_id, known, opt_.faults, hash(opt_.seed, trigger_id, camera, 2));
  if (!known || f.status == FrameStatus::lost) return f;
  f.timestamp_ns = std::llround(static_cast<double>(trigger_id) * opt_.frame_period_s * 1e9);
  if (draw) {
    f.image = render(target_, cam_from_plate(camera, it->second), rig_.cameras[static_cast<size_t>(camera)].model,
                     render_options(camera, trigger_id))
                  .image;
  }
  if (++grabbed_[trigger_id] == camera_count()) {
    pending_.erase(trigger_id);
    grabbed_.erase(trigger_id);
  }
  return f;
}

}  // namespace stiffscope::twin
