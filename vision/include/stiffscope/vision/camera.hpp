// vision/camera.hpp - camera geometry shared by calibration, acquisition and vision: the pinhole camera with
// Brown-Conrady lens distortion (projection templated on the scalar type, so Ceres can auto-differentiate it),
// undistortion, and rigid transforms. SI units inside (metres, radians); image coordinates in pixels.
//
// Conventions (OpenCV's): the camera frame has x right, y down, z along the optical axis. Pixel (i, j) has its centre
// at (u, v) = (i, j). A point p_cam projects to normalised coordinates (x, y) = (X/Z, Y/Z), is distorted
//   r2 = x^2 + y^2,  x_d = x (1 + k1 r2 + k2 r2^2 + k3 r2^3) + 2 p1 x y + p2 (r2 + 2 x^2)
//                    y_d = y (1 + k1 r2 + k2 r2^2 + k3 r2^3) + p1 (r2 + 2 y^2) + 2 p2 x y
// and lands at u = fx x_d + cx, v = fy y_d + cy (no skew).
#pragma once
#include <Eigen/Core>
#include <Eigen/Geometry>
#include <array>
#include <string>

namespace stiffscope::vision {

// The lens model as a parameter block. The layout is OpenCV's (fx fy cx cy k1 k2 p1 p2 k3), so that OpenCV's
// calibration output initialises it directly, and a Ceres residual takes the block as it is.
struct BrownConrady {
  static constexpr int kNumParams = 9;
  enum Index : int { kFx = 0, kFy, kCx, kCy, kK1, kK2, kP1, kP2, kK3 };
  // The names of the parameters with their units, as the rig file and the calibration JSON spell them.
  static constexpr std::array<const char*, kNumParams> kNames = {"fx_px", "fy_px", "cx_px", "cy_px", "k1",
                                                                 "k2",    "p1",    "p2",    "k3"};

  // Normalised undistorted (x, y) -> normalised distorted (xd, yd).
  template <typename T>
  static void distort(const T* params, const T& x, const T& y, T* xd, T* yd) {
    const T r2 = x * x + y * y;
    const T radial = T(1) + r2 * (params[kK1] + r2 * (params[kK2] + r2 * params[kK3]));
    const T xy = x * y;
    *xd = x * radial + T(2) * params[kP1] * xy + params[kP2] * (r2 + T(2) * x * x);
    *yd = y * radial + params[kP1] * (r2 + T(2) * y * y) + T(2) * params[kP2] * xy;
  }

  // A point in the camera frame -> pixel. The caller makes sure the point is in front of the camera (Z > 0).
  template <typename T>
  static void image_from_camera(const T* params, const T* p_cam, T* uv) {
    const T x = p_cam[0] / p_cam[2], y = p_cam[1] / p_cam[2];
    T xd, yd;
    distort(params, x, y, &xd, &yd);
    uv[0] = params[kFx] * xd + params[kCx];
    uv[1] = params[kFy] * yd + params[kCy];
  }
};

// A rigid transform b_from_a: p_b = R p_a + t. Name variables after what they map, e.g. cam_from_rig.
struct Rigid3 {
  Eigen::Matrix3d R = Eigen::Matrix3d::Identity();
  Eigen::Vector3d t_m = Eigen::Vector3d::Zero();

  static Rigid3 from_rotation_vector(const Eigen::Vector3d& rotation_vector_rad, const Eigen::Vector3d& t_m);
  Eigen::Vector3d rotation_vector() const;  // axis x angle, |angle| <= pi
  Eigen::Vector3d operator*(const Eigen::Vector3d& p) const { return R * p + t_m; }
  Rigid3 operator*(const Rigid3& a_from_x) const { return {R * a_from_x.R, R * a_from_x.t_m + t_m}; }
  Rigid3 inverse() const { return {R.transpose(), -(R.transpose() * t_m)}; }
  // As the 6-vector [rotation vector (rad); translation (m)] that Ceres parameter blocks use.
  Eigen::Matrix<double, 6, 1> to_vector() const;
  static Rigid3 from_vector(const Eigen::Matrix<double, 6, 1>& v);
};

// A rotation vector as a matrix (Rodrigues, exact at small angles).
Eigen::Matrix3d rotation_from_vector(const Eigen::Vector3d& rotation_vector_rad);

// One camera: image size and the Brown-Conrady parameter block.
struct CameraModel {
  int width_px = 1600, height_px = 1200;
  std::array<double, BrownConrady::kNumParams> params{0, 0, 0, 0, 0, 0, 0, 0, 0};
  double pixel_pitch_m = 0;  // informative (the sensor's pixel pitch); 0 when unknown. The geometry never uses it.

  // A camera without distortion: square pixels of focal length f_px, principal point (cx, cy).
  static CameraModel pinhole(int width_px, int height_px, double f_px, double cx_px, double cy_px);

  double fx() const { return params[BrownConrady::kFx]; }
  double fy() const { return params[BrownConrady::kFy]; }
  double cx() const { return params[BrownConrady::kCx]; }
  double cy() const { return params[BrownConrady::kCy]; }
  bool has_distortion() const;

  // Normalised undistorted -> normalised distorted, and its inverse (Gauss-Newton with the analytic 2x2
  // Jacobian; converges to 1e-14 inside the image for any lens a calibration would accept).
  Eigen::Vector2d distort(const Eigen::Vector2d& xn) const;
  Eigen::Vector2d undistort(const Eigen::Vector2d& xd) const;
  // Pixel <-> normalised distorted coordinates (the affine part only).
  Eigen::Vector2d pixel_from_distorted(const Eigen::Vector2d& xd) const { return {fx() * xd.x() + cx(), fy() * xd.y() + cy()}; }
  Eigen::Vector2d distorted_from_pixel(const Eigen::Vector2d& uv) const { return {(uv.x() - cx()) / fx(), (uv.y() - cy()) / fy()}; }
  // Pixel -> normalised undistorted coordinates (the ray (x, y, 1) of the pixel).
  Eigen::Vector2d normalized_from_pixel(const Eigen::Vector2d& uv) const { return undistort(distorted_from_pixel(uv)); }
  // A point in the camera frame -> pixel (same arithmetic as BrownConrady::image_from_camera).
  Eigen::Vector2d project(const Eigen::Vector3d& p_cam_m) const;
  // d(u, v) / d(p_cam), for covariance propagation.
  Eigen::Matrix<double, 2, 3> project_jacobian(const Eigen::Vector3d& p_cam_m) const;
  // Whether the pixel lies inside the image with `margin_px` to spare on every side.
  bool in_image(const Eigen::Vector2d& uv, double margin_px = 0) const;
  // Empty when the model can be used; otherwise one phrase saying what is wrong ("fx_px is not positive", ...).
  std::string check() const;
};

// The simulated and default camera: Teledyne Dalsa Genie C1600 (1600 x 1200, 4.4 um pixels) with the Fujinon
// HF16HA-1B 16 mm lens (thesis Table 4.2): fx = fy = 16 mm / 4.4 um, centred, and a mild barrel distortion
// k1 = -0.05 (an assumption until the real lens is calibrated).
CameraModel genie_c1600_16mm();
// The same camera without distortion (a pure pinhole: projected circles are exact conics).
CameraModel genie_c1600_16mm_no_distortion();

}  // namespace stiffscope::vision
