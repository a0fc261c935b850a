// twin/twin_imager.hpp - the twin's plate as each camera of a rig sees it, frame after frame, fast enough for a
// live session: the plate at rest is rendered exactly (sim_camera.hpp, no noise, cached per pose), a transient offset
// (a swinging weight, the device being moved) shifts that image by the offset's projection, and every frame gets its
// own noise (read and shot noise as the renderer draws them) and quantisation. With exact_frames every frame is
// rendered exactly instead, its noise drawn afresh (slower; the twin's sessions of images). Both simulated camera
// paths use it: the twin's frame source (TwinCameras, twin_device.hpp) and fake GigE cameras serving the twin through
// Aravis (fake_gige.hpp).
#pragma once
#include <Eigen/Core>
#include <cstdint>
#include <map>
#include <memory>
#include <mutex>
#include <opencv2/core.hpp>
#include <vector>

#include "stiffscope/acquisition/frame_source.hpp"
#include "stiffscope/twin/sim_camera.hpp"
#include "stiffscope/vision/rig.hpp"
#include "stiffscope/vision/target.hpp"

namespace stiffscope::twin {

using acquisition::PixelFormat;

// Where the plate is: at rest at `settled` (device_from_plate), plus a transient translation (device axes).
struct PlateView {
  vision::Rigid3 settled;
  Eigen::Vector3d offset_m = Eigen::Vector3d::Zero();
};

struct TwinImagingOptions {
  RenderOptions render;              // imaging at the nominal exposure and 0 dB (bits, seed and noise set per frame)
  double nominal_exposure_s = 0.01;  // the exposure at which render.white_dn8 / contrast_dn8 hold
  int cache_poses = 6;               // exact renders kept per camera
  // Every frame rendered exactly at the plate's pose plus the offset, with the renderer's own noise from the frame's
  // seed (no cache, no shifted image); false: the cached render shifted, with the noise fields below.
  bool exact_frames = false;
};

class TwinImager {
 public:
  // The rig must know its device axes (the twin's truth of where the cameras stand). Throws std::invalid_argument.
  TwinImager(const vision::StereoRig& rig, const vision::Target& target, const TwinImagingOptions& options = {});
  ~TwinImager();
  TwinImager(const TwinImager&) = delete;
  TwinImager& operator=(const TwinImager&) = delete;
  const vision::StereoRig& rig() const { return rig_; }
  const vision::Target& target() const { return target_; }
  int camera_count() const { return static_cast<int>(rig_.cameras.size()); }
  // Camera `camera`'s frame of the plate at `view`: CV_8U for Mono8, else CV_16U with the format's full scale. The
  // signal scales with exposure / nominal and with the gain (20 log10), the read noise with the gain; the noise depends
  // on `seed` only. Thread-safe.
  cv::Mat frame(int camera, const PlateView& view, PixelFormat format, double exposure_s, double gain_db, uint64_t seed);
  // Into an existing buffer (a fake camera's): `out` CV_8U or CV_16U of the camera's size.
  void frame_into(cv::Mat& out, int camera, const PlateView& view, PixelFormat format, double exposure_s, double gain_db,
                  uint64_t seed);
  // The image shift (px) a transient offset makes at the plate's centroid in a camera.
  Eigen::Vector2d offset_px(int camera, const PlateView& view) const;
  int64_t exact_renders() const;  // how many poses were rendered exactly (the cache's misses)

 private:
  struct CameraCache;
  cv::Mat exact_frame(int camera, const PlateView& view, PixelFormat format, double exposure_s, double gain_db, uint64_t seed) const;
  std::shared_ptr<const cv::Mat> clean(int camera, const vision::Rigid3& device_from_plate);
  vision::StereoRig rig_;
  vision::Target target_;
  TwinImagingOptions opt_;
  std::vector<std::unique_ptr<CameraCache>> caches_;
};

}  // namespace stiffscope::twin
