// calibration/calibrate_images.hpp - calibration from image files: the images of each camera (paired across
// cameras by their sorted order), the target found in each, the Ceres calibration, and its JSON record (what
// `stiffscope calibrate` writes).
#pragma once
#include <filesystem>
#include <functional>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "stiffscope/calibration/camera_calibration.hpp"
#include "stiffscope/calibration/targets.hpp"

namespace stiffscope::calibration {

// The files a glob pattern matches, sorted by name (a pattern without wildcards names one file). Throws
// std::invalid_argument naming the pattern when nothing matches or a match is not a regular file.
std::vector<std::filesystem::path> files_matching(const std::string& pattern);

struct ImageCalibrationOptions {
  CalibrationOptions calibration;
  DetectOptions detect;
  int threads = 1;  // images are read and searched on this many threads
  // Throws std::invalid_argument (one sentence naming the field) when a field is out of its range.
  void check() const;
};

struct ImageCalibration {
  TargetSpec target;                                      // as used (dots: with the estimated dot diameter)
  bool dot_diameter_estimated = false;
  std::vector<std::vector<std::filesystem::path>> files;  // [view][camera]
  std::vector<std::vector<TargetDetection>> detections;   // [view][camera] (points cleared after use)
  std::vector<CalibrationView> views;                     // what went into the calibration
  CalibrationResult result;
  double detect_s = 0, calibrate_s = 0;
};

using Progress = std::function<void(size_t done, size_t total)>;

// `cameras` gives each camera's name (and connection, copied into the rig); their image sizes are read from the
// images. `files[c]` are camera c's images; view k is image k of every camera. Throws CalibrationError with one
// sentence naming the camera, file or view (nothing is returned): different image counts, an unreadable image,
// image sizes that differ within a camera or between cameras, a target found in no image of a camera (the spec does
// not match the images), and every error of calibrate_cameras.
ImageCalibration calibrate_images(const TargetSpec& target, const std::vector<vision::RigCamera>& cameras,
                                  const std::vector<std::vector<std::filesystem::path>>& files,
                                  const ImageCalibrationOptions& options, const Progress& progress = {});

// The same from grey images in memory, images[view][camera] (8 or 16 bit; the simulated rig's rendered views, for
// example acquisition::simulate_calibration_views); `view_names[view]` names each view in messages and the record
// (its images are "NAME CAMERA"). ImageCalibration::files stays empty.
ImageCalibration calibrate_image_set(const TargetSpec& target, const std::vector<vision::RigCamera>& cameras,
                                     const std::vector<std::vector<cv::Mat>>& images, const std::vector<std::string>& view_names,
                                     const ImageCalibrationOptions& options, const Progress& progress = {});

// The calibration record (JSON text, format stiffscope-calibration-1): target, per camera the image size,
// intrinsics, distortion and their standard deviations, the pose of each camera c > 0 in camera 0 (R, t), rms_px,
// per_view_rms_px, stddev of every parameter (the rig's parameter_names(), units in the names), the covariance
// status, cross_validation_px, the refined target points (print errors in um) and one entry per view (used, reason,
// files, points, rms, outliers). File names are written as given.
std::string calibration_json(const ImageCalibration& c);

}  // namespace stiffscope::calibration
