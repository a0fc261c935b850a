// acquisition/feedback.hpp - what the operator sees at once after a loaded capture: the plate's displacement from its
// reference capture, measured on the rig given (the circles detected in every camera, triangulated with their
// covariance, their mean translation in the device axes when the rig knows them), with quality flags. A quick look, not
// the campaign: `stiffscope process` measures the displacement at W_r with the plate's full pose from the session.
#pragma once
#include <Eigen/Core>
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
  Eigen::Matrix3d covariance_m2 = Eigen::Matrix3d::Zero();
  bool device_axes = false;            // false: in the rig frame (the rig has no device axes)
  std::vector<std::string> flags;      // e.g. "target-not-found", "frames-dropped", "large-reprojection"
  std::string message;                 // one sentence when !ok
  Eigen::Vector3d sigma_m() const { return covariance_m2.diagonal().cwiseMax(0).cwiseSqrt(); }
};

// The plate's mean circle position, triangulated from every camera's detection, in the device axes (or the rig's).
struct PlatePoint {
  bool ok = false;
  std::string message;
  Eigen::Vector3d p_m = Eigen::Vector3d::Zero();
  Eigen::Matrix3d cov_m2 = Eigen::Matrix3d::Zero();
  double rms_px = 0;
};
PlatePoint plate_point(const vision::StereoRig& rig, const std::vector<CameraDetection>& detections);

// Displacement of the plate between two sets of images (one per rig camera, in rig order).
Feedback stereo_displacement(const vision::StereoRig& rig, const vision::Target& target, const std::vector<cv::Mat>& reference,
                             const std::vector<cv::Mat>& loaded);

}  // namespace stiffscope::acquisition
