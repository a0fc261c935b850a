#include "stiffscope/calibration/stereo_track.hpp"

#include <stdexcept>
#include <string>

#include "stiffscope/vision/image_io.hpp"

namespace stiffscope::calibration {
namespace fs = std::filesystem;

std::optional<fs::path> recorded_rig_of(const fs::path& image) {
  std::error_code ec;
  const fs::path capture = image.parent_path().empty() ? fs::path(".") : image.parent_path();
  if (!fs::exists(capture / "capture.json", ec)) return std::nullopt;
  const fs::path session = capture.parent_path().parent_path();
  if (capture.parent_path().filename() != "captures" || !fs::exists(session / "session.json", ec)) return std::nullopt;
  return session / "inputs" / "rig.yaml";
}

CaptureMeasurement measure_capture(const vision::StereoRig& rig, const vision::Target& target, const std::vector<fs::path>& images,
                                   int capture, const vision::DetectorOptions& detector) {
  const std::string rig_name = rig.source.empty() ? "the rig" : rig.source;
  const size_t n = rig.cameras.size();
  if (images.size() != n)
    throw std::runtime_error(rig_name + " has " + std::to_string(n) + " cameras, so a capture is " + std::to_string(n) +
                             " images, one per camera in its order (got " + std::to_string(images.size()) + ").");
  const uint64_t fingerprint = rig_fingerprint(rig);
  CaptureMeasurement out;
  for (size_t k = 0; k < n; ++k) {
    const fs::path& file = images[k];
    if (const auto recorded = recorded_rig_of(file)) {
      vision::StereoRig r;
      try {
        r = vision::load_rig(*recorded);
      } catch (const std::exception& e) {
        throw std::runtime_error("image " + file.string() + " belongs to a recorded session whose rig cannot be read: " + e.what());
      }
      if (rig_fingerprint(r) != fingerprint)
        throw std::runtime_error("image " + file.string() + " was recorded with the rig " + recorded->string() + " (" +
                                 (r.name.empty() ? "unnamed" : r.name) + "), not with " + rig_name +
                                 ": a set is measured with the rig it was recorded with.");
    }
    cv::Mat img;
    try {
      img = vision::load_grey_image(file);
    } catch (const std::exception& e) {
      throw std::runtime_error(e.what());
    }
    const auto& cam = rig.cameras[k];
    if (img.cols != cam.model.width_px || img.rows != cam.model.height_px)
      throw std::runtime_error("image " + file.string() + " is " + std::to_string(img.cols) + " x " + std::to_string(img.rows) +
                               " px, but camera '" + cam.name + "' of " + rig_name + " takes " + std::to_string(cam.model.width_px) +
                               " x " + std::to_string(cam.model.height_px) + " px: the image and the rig do not belong together.");
    vision::Detection d = vision::detect_target(img, target, detector);
    if (!d.ok) throw std::runtime_error("image " + file.string() + ": " + d.error);
    out.detections.push_back(std::move(d));
  }
  try {
    out.pose = estimate_plate_pose(rig, target, out.detections);
  } catch (const std::exception& e) {
    std::string names;
    for (const auto& f : images) names += (names.empty() ? "" : ", ") + f.string();
    throw std::runtime_error("images " + names + ": " + e.what());
  }
  out.pose.capture = capture;
  return out;
}

StereoTrack track_stereo(const vision::StereoRig& rig, const vision::Target& target, const std::vector<fs::path>& before,
                         const std::vector<fs::path>& after, const vision::DetectorOptions& detector) {
  const size_t n = rig.cameras.size();
  if (before.size() != n || after.size() != n)
    throw std::runtime_error((rig.source.empty() ? std::string("the rig") : rig.source) + " has " + std::to_string(n) +
                             " cameras, so a before/after set is " + std::to_string(n) + " images before and " + std::to_string(n) +
                             " after, one per camera in its order (got " + std::to_string(before.size()) + " and " +
                             std::to_string(after.size()) + ").");
  CaptureMeasurement b = measure_capture(rig, target, before, 0, detector), a = measure_capture(rig, target, after, 1, detector);
  StereoTrack out;
  out.before_detections = std::move(b.detections);
  out.after_detections = std::move(a.detections);
  out.before = b.pose;
  out.after = a.pose;
  out.displacement = plate_displacement(rig, out.before, out.after);
  return out;
}

}  // namespace stiffscope::calibration
