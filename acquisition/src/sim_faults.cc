// acquisition/sim_faults.cc - faults of the simulated cameras (sim_faults.hpp).
#include "stiffscope/acquisition/sim_faults.hpp"

namespace stiffscope::acquisition {

bool simulated_frame_missing(Frame& f, const std::string& name, int dies_camera, uint64_t dies_at_trigger, bool trigger_known) {
  if (f.camera == dies_camera && f.trigger_id >= dies_at_trigger) {
    f.status = FrameStatus::lost;
    f.message = name + " is lost (the simulated camera died at trigger " + std::to_string(dies_at_trigger) + ")";
    return true;
  }
  if (!trigger_known) {
    f.status = FrameStatus::timeout;
    f.message = name + " has no frame for trigger " + std::to_string(f.trigger_id);
    return true;
  }
  return false;
}

bool simulated_frame_incomplete(Frame& f, const std::string& name, double p, uint64_t fault_hash) {
  if (!(static_cast<double>(fault_hash >> 11) * 0x1p-53 < p)) return false;
  f.status = FrameStatus::incomplete;
  f.stream.missing_packets = 1 + static_cast<int64_t>(fault_hash % 50);
  f.message = name + ": frame " + std::to_string(f.frame_id) + " arrived incomplete (" + std::to_string(f.stream.missing_packets) + " packets missing)";
  return true;
}

void check_simulated_config(int camera, const std::string& name, const CameraConfig& c) {
  const std::string why = c.check();
  if (!why.empty()) throw AcquisitionError(AcquisitionError::Kind::config, camera, "camera '" + name + "': " + why);
  if (c.pixel_format == PixelFormat::Mono12Packed)
    throw AcquisitionError(AcquisitionError::Kind::config, camera,
                           "camera '" + name + "' does not offer pixel format Mono12Packed (the simulated camera offers Mono8, Mono12 and Mono16)");
}

}  // namespace stiffscope::acquisition
