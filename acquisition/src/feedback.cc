// acquisition/feedback.cc - the operator's immediate displacement (feedback.hpp), through the plate pose of
// calibration/plate_pose.hpp.
#include "stiffscope/acquisition/feedback.hpp"

#include <cstdio>
#include <stdexcept>

#include "stiffscope/calibration/plate_pose.hpp"
#include "stiffscope/calibration/stereo_track.hpp"

namespace stiffscope::acquisition {

namespace cal = stiffscope::calibration;

CameraDetection detect_circles(const cv::Mat& image, const vision::Target& target, const std::string& camera_name) {
  CameraDetection d;
  const vision::Detection det = vision::detect_target(image, target);
  if (!det.ok) {
    d.error = "camera '" + camera_name + "': " + det.error;
    return d;
  }
  d.ok = true;
  for (const vision::DetectedCircle& c : det.circles) {
    d.circles.push_back(c.fit.ellipse);
    d.center_cov_px2.push_back(c.fit.center_cov_px2);
  }
  return d;
}

namespace {

constexpr double kLargeReprojectionPx = 0.5;  // a pose fit worse than this: the images or the rig are suspect

Feedback from_poses(const vision::StereoRig& rig, const cal::PlatePose& before, const cal::PlatePose& after) {
  Feedback f;
  const cal::PlateDisplacement pd = cal::plate_displacement(rig, before, after);
  const cal::Displacement& d = pd.wrist ? *pd.wrist : pd.plate;
  f.ok = true;
  f.device_axes = pd.wrist.has_value();
  f.displacement_m = d.translation_m;
  f.covariance_m2 = d.covariance.topLeftCorner<3, 3>();
  f.rotation_rad = d.rotation_rad;
  f.rotation_sigma_rad = d.standard_deviation().tail<3>();
  f.rms_px = std::max(before.rms_px, after.rms_px);
  if (f.rms_px > kLargeReprojectionPx) f.flags.push_back("large-reprojection");
  return f;
}

Feedback failed(const std::string& message) {
  Feedback f;
  f.flags.push_back("target-not-found");
  f.message = message;
  return f;
}

}  // namespace

Feedback stereo_displacement(const vision::StereoRig& rig, const vision::Target& target, const std::vector<cv::Mat>& reference,
                             const std::vector<cv::Mat>& loaded) {
  auto pose = [&](const std::vector<cv::Mat>& images, const char* which, int index) {
    if (images.size() != rig.cameras.size())
      throw std::invalid_argument(std::string("the ") + which + " capture has " + std::to_string(images.size()) +
                                  " images for a rig of " + std::to_string(rig.cameras.size()) + " cameras");
    std::vector<vision::Detection> d;
    for (size_t k = 0; k < images.size(); ++k) {
      d.push_back(vision::detect_target(images[k], target));
      if (!d.back().ok) throw std::invalid_argument(std::string("the ") + which + " capture, camera '" + rig.cameras[k].name + "': " + d.back().error);
    }
    cal::PlatePose p = cal::estimate_plate_pose(rig, target, d);
    p.capture = index;
    return p;
  };
  try {
    return from_poses(rig, pose(reference, "reference", 0), pose(loaded, "loaded", 1));
  } catch (const std::exception& e) {
    return failed(e.what());
  }
}

Feedback session_displacement(const vision::StereoRig& rig, const vision::Target& target, const std::filesystem::path& session_dir,
                              int reference_capture, int loaded_capture) {
  auto files = [&](int index) {
    char folder[32];
    std::snprintf(folder, sizeof folder, "captures/%05d", index);
    std::vector<std::filesystem::path> out;
    for (size_t k = 0; k < rig.cameras.size(); ++k) out.push_back(session_dir / folder / ("cam" + std::to_string(k) + ".png"));
    return out;
  };
  try {
    const cal::CaptureMeasurement a = cal::measure_capture(rig, target, files(reference_capture), reference_capture);
    const cal::CaptureMeasurement b = cal::measure_capture(rig, target, files(loaded_capture), loaded_capture);
    return from_poses(rig, a.pose, b.pose);
  } catch (const std::exception& e) {
    return failed(e.what());
  }
}

}  // namespace stiffscope::acquisition
