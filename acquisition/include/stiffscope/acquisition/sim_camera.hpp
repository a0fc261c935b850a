// acquisition/sim_camera.hpp - the simulated camera: renders a circle target at a 6-DoF pose, photoreal
// enough to test the detector (exact area coverage, optics blur, vignetting, noise, quantisation, dust).
#pragma once
#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cstdint>
#include <opencv2/core.hpp>
#include <vector>

#include "stiffscope/vision/target.hpp"

namespace stiffscope::acquisition {

// Pinhole + Brown-Conrady distortion on normalised coordinates (x, y) = (X/Z, Y/Z):
//   r2 = x^2 + y^2, x_d = x (1 + k1 r2 + k2 r2^2 + k3 r2^3) + 2 p1 x y + p2 (r2 + 2 x^2), y_d likewise;
//   u = cx + f x_d / pitch, v = cy + f y_d / pitch. Pixel (i, j) has its centre at (u, v) = (i, j).
struct CameraModel {
  int width = 1600, height = 1200;     // Teledyne Dalsa Genie C1600
  double pixel_pitch_m = 4.4e-6;
  double focal_length_m = 16e-3;        // Fujinon HF16HA-1B
  double cx_px = 799.5, cy_px = 599.5;
  double k1 = 0, k2 = 0, k3 = 0, p1 = 0, p2 = 0;

  double f_px() const { return focal_length_m / pixel_pitch_m; }
  Eigen::Vector2d distort(const Eigen::Vector2d& xn) const;
  Eigen::Vector2d undistort(const Eigen::Vector2d& xd) const;  // inverse of distort (fixed point iteration)
  Eigen::Vector2d to_pixel(const Eigen::Vector2d& xd) const { return {cx_px + f_px() * xd.x(), cy_px + f_px() * xd.y()}; }
  Eigen::Vector2d from_pixel(const Eigen::Vector2d& u) const { return {(u.x() - cx_px) / f_px(), (u.y() - cy_px) / f_px()}; }
  Eigen::Vector2d project(const Eigen::Vector3d& p_cam_m) const { return to_pixel(distort(p_cam_m.hnormalized())); }
};

// The C1600 with the 16 mm lens and a mild barrel distortion (an assumed value; calibrate the real one).
CameraModel genie_c1600();

// Plate -> camera: p_cam = R p_plate + t (plate frame: see config/four_circle.yaml; z away from the camera).
struct Pose {
  Eigen::Matrix3d R = Eigen::Matrix3d::Identity();
  Eigen::Vector3d t_m{0, 0, 0.35};
};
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

// Ground truth only (no image): the projected centres and ellipses.
std::vector<CircleTruth> project_truth(const vision::Target& target, const Pose& pose, const CameraModel& cam);

// The centre of the conic that a plate circle projects to through the pinhole (no distortion), in px:
// closed form C' = H^-T C H^-1 (an independent check of project_truth).
Eigen::Vector2d conic_center_px(const vision::TargetCircle& c, const Pose& pose, const CameraModel& cam);

}  // namespace stiffscope::acquisition
