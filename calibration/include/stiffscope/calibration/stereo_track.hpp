// calibration/stereo_track.hpp - the compliant displacement between a before and an after stereo set of image files
// (what `stiffscope track --rig` does): images checked against the rig, the target detected in each, the plate's two
// poses and their displacement (plate_pose.hpp).
#pragma once
#include <filesystem>
#include <optional>
#include <vector>

#include "stiffscope/calibration/plate_pose.hpp"
#include "stiffscope/vision/detector.hpp"
#include "stiffscope/vision/rig.hpp"
#include "stiffscope/vision/target.hpp"

namespace stiffscope::calibration {

// One capture (one image per camera, the rig's order): its detections and the plate's pose.
struct CaptureMeasurement {
  std::vector<vision::Detection> detections;
  PlatePose pose;  // pose.capture = the index given
};

// Throws std::runtime_error with one sentence naming the image or file at fault: another number of images than the rig
// has cameras, an image that cannot be read, an image whose size is not its camera's (the images and the rig do not
// belong together), an image recorded in a session with another rig (recorded_rig_of), a target not found, a pose
// that cannot be fitted.
CaptureMeasurement measure_capture(const vision::StereoRig& rig, const vision::Target& target,
                                   const std::vector<std::filesystem::path>& images, int capture,
                                   const vision::DetectorOptions& detector = {});

struct StereoTrack {
  std::vector<vision::Detection> before_detections, after_detections;  // per camera
  PlatePose before, after;
  PlateDisplacement displacement;
};

// before[k] and after[k] are camera k's images (the rig's camera order): measure_capture of each (captures 0 and 1),
// then plate_displacement. Throws std::runtime_error with one sentence as measure_capture does.
StereoTrack track_stereo(const vision::StereoRig& rig, const vision::Target& target,
                         const std::vector<std::filesystem::path>& before, const std::vector<std::filesystem::path>& after,
                         const vision::DetectorOptions& detector = {});

// The rig file an image was recorded with, when it lies in a capture folder of a recorded session (recordings/FORMAT.md:
// SESSION/captures/NNNNN/ with SESSION/session.json; the rig is SESSION/inputs/rig.yaml); nullopt otherwise.
std::optional<std::filesystem::path> recorded_rig_of(const std::filesystem::path& image);

}  // namespace stiffscope::calibration
