// acquisition/feedback.cc - the operator's immediate displacement (feedback.hpp).
#include "stiffscope/acquisition/feedback.hpp"

#include <stdexcept>

namespace stiffscope::acquisition {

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

PlatePoint plate_point(const vision::StereoRig& rig, const std::vector<CameraDetection>& detections) {
  PlatePoint out;
  if (detections.size() != rig.cameras.size()) {
    out.message = "the rig has " + std::to_string(rig.cameras.size()) + " cameras, " + std::to_string(detections.size()) + " images were given";
    return out;
  }
  size_t n = 0;
  for (const CameraDetection& d : detections) {
    if (!d.ok) {
      out.message = d.error;
      return out;
    }
    n = n ? std::min(n, d.circles.size()) : d.circles.size();
  }
  Eigen::Vector3d sum = Eigen::Vector3d::Zero();
  Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();
  double rms2 = 0;
  for (size_t i = 0; i < n; ++i) {
    std::vector<vision::PixelObservation> obs;
    for (size_t k = 0; k < detections.size(); ++k) {
      vision::PixelObservation o;
      o.camera = static_cast<int>(k);
      o.uv_px = detections[k].circles[i].center_px;
      o.cov_px2 = detections[k].center_cov_px2[i];
      if (!(o.cov_px2.determinant() > 0)) o.cov_px2 = Eigen::Matrix2d::Identity() * 1e-4;
      obs.push_back(o);
    }
    vision::TriangulatedPoint p;
    try {
      p = vision::triangulate(rig, obs);
    } catch (const std::exception& e) {
      out.message = std::string("circle ") + std::to_string(i) + " cannot be triangulated: " + e.what();
      return out;
    }
    sum += p.p_rig_m;
    cov += p.cov_m2;
    rms2 += p.rms_px * p.rms_px;
  }
  if (n == 0) {
    out.message = "no circle was found";
    return out;
  }
  out.p_m = sum / static_cast<double>(n);
  out.cov_m2 = cov / static_cast<double>(n * n);  // the circles' errors taken as independent
  out.rms_px = std::sqrt(rms2 / static_cast<double>(n));
  if (rig.device) {
    const Eigen::Matrix3d R = rig.device->device_from_rig.R;
    out.p_m = rig.device->device_from_rig * out.p_m;
    out.cov_m2 = R * out.cov_m2 * R.transpose();
  }
  out.ok = true;
  return out;
}

Feedback stereo_displacement(const vision::StereoRig& rig, const vision::Target& target, const std::vector<cv::Mat>& reference,
                             const std::vector<cv::Mat>& loaded) {
  Feedback f;
  f.device_axes = rig.device.has_value();
  auto point = [&](const std::vector<cv::Mat>& images, const char* which) {
    std::vector<CameraDetection> d;
    for (size_t k = 0; k < images.size() && k < rig.cameras.size(); ++k) d.push_back(detect_circles(images[k], target, rig.cameras[k].name));
    PlatePoint p = plate_point(rig, d);
    if (!p.ok) p.message = std::string("the ") + which + " capture: " + p.message;
    return p;
  };
  const PlatePoint a = point(reference, "reference"), b = point(loaded, "loaded");
  if (!a.ok || !b.ok) {
    f.flags.push_back("target-not-found");
    f.message = !a.ok ? a.message : b.message;
    return f;
  }
  f.ok = true;
  f.displacement_m = b.p_m - a.p_m;
  f.covariance_m2 = a.cov_m2 + b.cov_m2;
  if (std::max(a.rms_px, b.rms_px) > 0.5) f.flags.push_back("large-reprojection");
  return f;
}

}  // namespace stiffscope::acquisition
