// twin/sim_faults.cc - faults of the simulated cameras (sim_faults.hpp).
#include "stiffscope/twin/sim_faults.hpp"

namespace stiffscope::twin {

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

SimulatedCameras::SimulatedCameras(std::vector<std::string> names, std::string owner)
    : names_(std::move(names)), owner_(std::move(owner)), configs_(names_.size()), frame_ids_(names_.size(), 0) {}

void SimulatedCameras::check_camera(int camera) const {
  if (camera < 0 || camera >= camera_count()) throw std::out_of_range(owner_ + " has no camera " + std::to_string(camera));
}

std::string SimulatedCameras::camera_name(int camera) const {
  check_camera(camera);
  return names_[static_cast<size_t>(camera)];
}

void SimulatedCameras::configure(int camera, const CameraConfig& c) {
  check_camera(camera);
  check_simulated_config(camera, camera_name(camera), c);
  configs_[static_cast<size_t>(camera)] = c;
}

bool SimulatedCameras::begin_frame(Frame& f, int camera, uint64_t trigger_id, bool trigger_known, const SimulatedFaults& faults,
                                   uint64_t fault_hash) {
  check_camera(camera);
  f.camera = camera;
  f.trigger_id = trigger_id;
  const std::string name = "camera '" + camera_name(camera) + "'";
  if (simulated_frame_missing(f, name, faults.dies_camera, faults.dies_at_trigger, trigger_known)) return false;
  f.frame_id = ++frame_ids_[static_cast<size_t>(camera)];
  f.full_scale_dn = full_scale_dn(configured(camera).pixel_format);
  if (simulated_frame_incomplete(f, name, faults.incomplete_probability, fault_hash)) {
    ++incomplete_injected_;
    return false;
  }
  return true;
}

CameraConfig SimulatedCameras::config(int camera) const {
  check_camera(camera);
  return configs_[static_cast<size_t>(camera)];
}

}  // namespace stiffscope::twin
