// twin/sim_camera.hpp - the simulated camera: renders a circle target at a 6-DoF pose, photoreal
// enough to test the detector (exact area coverage, optics blur, vignetting, noise, quantisation, dust).
#pragma once
#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cstdint>
#include <opencv2/core.hpp>
#include <vector>

#include "stiffscope/calibration/targets.hpp"
#include "stiffscope/vision/camera.hpp"
#include "stiffscope/vision/target.hpp"

namespace stiffscope::twin {

// The camera model is vision's (vision/camera.hpp): the renderer projects through exactly the geometry that
// calibration fits and measurement uses.
using vision::CameraModel;

// Plate -> camera (cam_from_plate): p_cam = R p_plate + t (plate frame: see config/four_circle.yaml; z away from
// the camera).
using Pose = vision::Rigid3;
// A pose with the target's centroid at (offset_x, offset_y, distance) in the camera frame, rotated by
// R = Rz(rz) Ry(ry) Rx(rx) about its centroid (rx, ry are the tilts).
Pose make_pose(const vision::Target& t, double distance_m, double rx_rad, double ry_rad, double rz_rad,
               double offset_x_m = 0, double offset_y_m = 0);

// A dark speck in image space (dust on the sensor window, or a stray mark).
struct Speck {
  Eigen::Vector2d center_px{0, 0};
  double diameter_px = 3;
  double darkness = 1;  // 1 = as dark as the circles
};

struct RenderOptions {
  double white_dn8 = 220;          // background at the image centre, 8-bit DN (scaled for 12/16 bit)
  double contrast_dn8 = 200;       // white - black at the image centre, 8-bit DN
  double blur_sigma_px = 1.0;      // Gaussian optical blur (the pixel's own area is added exactly)
  double vignetting = 1.0;         // exponent on the natural cos^4 falloff (0 = none)
  Eigen::Vector2d illumination_gradient{0, 0};  // relative illumination change across the width / height
  double read_noise_dn8 = 2.0;     // Gaussian read noise, 8-bit DN
  double full_well_e = 0;          // electrons at full scale for shot noise; 0 = no shot noise
  int bits = 8;                    // 8, 12 or 16 (12-bit data are stored in 16-bit pixels)
  uint64_t seed = 1;               // noise and nothing else is random
  int supersampling = 8;           // sub-samples per pixel side for the area coverage (edge pixels only)
  std::vector<Speck> specks;
  Eigen::Vector2d motion_px{0, 0}; // uniform linear smear during the exposure, image px
  bool noise = true;
  // Calibration targets only (render_calibration_target): the card's edge and what lies beyond it. The card is the
  // printed dots' bounding box (their centres) grown by card_margin_m on every side; surround_darkness 0 = the card
  // fills the view (the default), 1 = the surround as dark as the dots (a white card on a black table).
  double surround_darkness = 0;
  double card_margin_m = 0.006;
};

struct CircleTruth {
  int id = 0;
  Eigen::Vector2d center_px{0, 0};          // the true projection of the circle's centre (with distortion)
  Eigen::Vector2d ellipse_center_px{0, 0};  // the centre of the projected (distorted) circle's ellipse
  double a_px = 0, b_px = 0, angle_rad = 0; // its semi-axes and angle
  double diameter_px = 0;                   // 2 sqrt(a b)
};

struct Rendered {
  cv::Mat image;                   // CV_8U (bits 8) or CV_16U
  std::vector<CircleTruth> truth;  // by target circle id
  double full_scale = 255;
};

// Renders `target` (black circles on a white plate that fills the view) seen at `pose`.
Rendered render(const vision::Target& target, const Pose& pose, const CameraModel& cam, const RenderOptions& opt);

// A calibration target (calibration::printed_layout: dot grids, donut markers as rings) seen at `pose`, with the
// same optics, illumination, noise and specks as render(). Only the dots that can reach the image are drawn.
struct CalibrationRendered {
  cv::Mat image;
  std::vector<CircleTruth> truth;  // per drawn dot (CircleTruth::id is the index here)
  std::vector<int> ids;            // the target point id of each drawn dot (calibration::point_id; -1 for markers)
  double full_scale = 255;
};
CalibrationRendered render_calibration_target(const calibration::TargetSpec& spec, const Pose& pose, const CameraModel& cam,
                                              const RenderOptions& opt);

// Ground truth only (no image): the projected centres and ellipses.
std::vector<CircleTruth> project_truth(const vision::Target& target, const Pose& pose, const CameraModel& cam);

// The centre of the conic that a plate circle projects to through the pinhole (no distortion), in px:
// closed form C' = H^-T C H^-1 (an independent check of project_truth).
Eigen::Vector2d conic_center_px(const vision::TargetCircle& c, const Pose& pose, const CameraModel& cam);

}  // namespace stiffscope::twin
