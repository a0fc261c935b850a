// acquisition/sim_faults.hpp - the faults a simulated camera pair injects (SimStereoSource, TwinCameras) so that what
// uses the frame-source interface can be tested against them: a camera that dies at a trigger, a trigger it never saw,
// frames that arrive incomplete.
#pragma once
#include <cstdint>
#include <string>

#include "stiffscope/acquisition/frame_source.hpp"

namespace stiffscope::acquisition {

// Sets `f` (camera `name`, f.trigger_id set) lost when the camera died at or before its trigger, or timed out when the
// trigger is unknown; returns whether it did.
bool simulated_frame_missing(Frame& f, const std::string& name, int dies_camera, uint64_t dies_at_trigger, bool trigger_known);

// Makes `f` (f.frame_id set) incomplete with probability `p` decided by the uniform bits of `fault_hash`, with 1 to 50
// packets missing; returns whether it did.
bool simulated_frame_incomplete(Frame& f, const std::string& name, double p, uint64_t fault_hash);

// What a simulated camera takes: any usable CameraConfig but Mono12Packed (so that the refusal can be tested). Throws
// AcquisitionError (Kind::config) naming the camera and the setting.
void check_simulated_config(int camera, const std::string& name, const CameraConfig& c);

}  // namespace stiffscope::acquisition
