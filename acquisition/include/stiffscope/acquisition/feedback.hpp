// acquisition/feedback.hpp - what the operator sees at once after a loaded capture: the plate's compliant displacement
// from its reference capture, measured as `stiffscope track --rig` and `process` measure it (calibration/plate_pose.hpp:
// the target detected in every camera, the plate's 6-DoF pose fitted over all cameras, the displacement at W_r along
// u1 u2 u3 when the rig knows the device axes and the plate mount, else at the plate origin in the rig frame), with
// quality flags.
#pragma once
#include <Eigen/Core>
#include <filesystem>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "stiffscope/vision/detector.hpp"
#include "stiffscope/vision/rig.hpp"
#include "stiffscope/vision/target.hpp"

namespace stiffscope::acquisition {

// The circles found in one camera's image (for the live view's overlays too).
struct CameraDetection {
  bool ok = false;
  std::string error;                  // one sentence naming the camera when !ok
  std::vector<vision::Ellipse> circles;  // by target circle id
  std::vector<Eigen::Matrix2d> center_cov_px2;
};
CameraDetection detect_circles(const cv::Mat& image, const vision::Target& target, const std::string& camera_name);

struct Feedback {
  bool ok = false;
  Eigen::Vector3d displacement_m = Eigen::Vector3d::Zero();  // loaded - reference, device axes (rig axes without them)
  Eigen::Matrix3d covariance_m2 = Eigen::Matrix3d::Zero();     // of the translation (every error source)
  Eigen::Vector3d rotation_rad = Eigen::Vector3d::Zero();      // the plate's rotation vector, same axes
  Eigen::Vector3d rotation_sigma_rad = Eigen::Vector3d::Zero();
  double rms_px = 0;                   // the worse of the two pose fits' residual RMS
  bool device_axes = false;            // false: in the rig frame (the rig has no device axes)
  std::vector<std::string> flags;      // e.g. "target-not-found", "frames-dropped", "large-reprojection"
  std::string message;                 // one sentence when !ok
  Eigen::Vector3d sigma_m() const { return covariance_m2.diagonal().cwiseMax(0).cwiseSqrt(); }
};

// The displacement between two sets of images (one per rig camera, in rig order) held in memory.
Feedback stereo_displacement(const vision::StereoRig& rig, const vision::Target& target, const std::vector<cv::Mat>& reference,
                             const std::vector<cv::Mat>& loaded);

// The displacement between two captures of a session folder as they were written (captures/NNNNN/camK.png, FORMAT.md),
// through calibration::measure_capture (which also refuses images recorded with another rig).
Feedback session_displacement(const vision::StereoRig& rig, const vision::Target& target, const std::filesystem::path& session_dir,
                              int reference_capture, int loaded_capture);

}  // namespace stiffscope::acquisition
