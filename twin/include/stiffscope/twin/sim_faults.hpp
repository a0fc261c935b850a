// twin/sim_faults.hpp - the faults a simulated camera pair injects (TwinCameras, and so SimStereoSource) so that what
// uses the frame-source interface can be tested against them: a camera that dies at a trigger, a trigger it never saw,
// frames that arrive incomplete.
#pragma once
#include <cstdint>
#include <string>
#include <vector>

#include "stiffscope/acquisition/frame_source.hpp"

namespace stiffscope::twin {

using acquisition::AcquisitionError;
using acquisition::CameraConfig;
using acquisition::Frame;
using acquisition::FrameSource;
using acquisition::FrameStatus;
using acquisition::PixelFormat;

// The faults a simulated camera set injects: each frame is incomplete with this probability (its packets counted
// missing), and camera `dies_camera` is lost from trigger `dies_at_trigger` on (-1: never).
struct SimulatedFaults {
  double incomplete_probability = 0;
  int dies_camera = -1;
  uint64_t dies_at_trigger = 0;
};

// Sets `f` (camera `name`, f.trigger_id set) lost when the camera died at or before its trigger, or timed out when the
// trigger is unknown; returns whether it did.
bool simulated_frame_missing(Frame& f, const std::string& name, int dies_camera, uint64_t dies_at_trigger, bool trigger_known);

// Makes `f` (f.frame_id set) incomplete with probability `p` decided by the uniform bits of `fault_hash`, with 1 to 50
// packets missing; returns whether it did.
bool simulated_frame_incomplete(Frame& f, const std::string& name, double p, uint64_t fault_hash);

// What a simulated camera takes: any usable CameraConfig but Mono12Packed (so that the refusal can be tested). Throws
// AcquisitionError (Kind::config) naming the camera and the setting.
void check_simulated_config(int camera, const std::string& name, const CameraConfig& c);

// What the simulated camera source (TwinCameras) is built on: its cameras' names, configurations (checked
// by check_simulated_config) and frame counters; each renders its own frames.
class SimulatedCameras : public FrameSource {
 public:
  int camera_count() const override { return static_cast<int>(names_.size()); }
  int64_t incomplete_injected() const { return incomplete_injected_; }  // the truth for the tests of what drops them
  std::string camera_name(int camera) const override;
  void configure(int camera, const CameraConfig& c) override;  // Mono8, Mono12 and Mono16 (not Mono12Packed)
  CameraConfig config(int camera) const override;

 protected:
  // `names`: the cameras, in order; `owner` names the set in an out-of-range message ("the twin").
  SimulatedCameras(std::vector<std::string> names, std::string owner);
  void check_camera(int camera) const;  // throws std::out_of_range
  const CameraConfig& configured(int camera) const { return configs_[static_cast<size_t>(camera)]; }  // camera checked
  // `camera`'s frame of `trigger_id` up to its image: camera and trigger; lost when the camera has died, timed out
  // when the trigger is unknown; else its frame id (1, 2, ...) and full scale, and incomplete with the faults'
  // probability (decided by the bits of `fault_hash`). Returns whether the image is to be drawn.
  bool begin_frame(Frame& f, int camera, uint64_t trigger_id, bool trigger_known, const SimulatedFaults& faults, uint64_t fault_hash);

 private:
  std::vector<std::string> names_;
  std::string owner_;
  std::vector<CameraConfig> configs_;
  std::vector<int64_t> frame_ids_;
  int64_t incomplete_injected_ = 0;
};

}  // namespace stiffscope::twin
