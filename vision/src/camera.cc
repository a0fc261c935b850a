#include "stiffscope/vision/camera.hpp"

#include <Eigen/Dense>
#include <cmath>

namespace stiffscope::vision {

Eigen::Matrix3d rotation_from_vector(const Eigen::Vector3d& rv) {
  const double a = rv.norm();
  if (a < 1e-12) {  // first order: R = I + [rv]x (exact to 1e-24)
    Eigen::Matrix3d R = Eigen::Matrix3d::Identity();
    R(0, 1) = -rv.z(), R(0, 2) = rv.y(), R(1, 0) = rv.z(), R(1, 2) = -rv.x(), R(2, 0) = -rv.y(), R(2, 1) = rv.x();
    return R;
  }
  return Eigen::AngleAxisd(a, rv / a).toRotationMatrix();
}

Rigid3 Rigid3::from_rotation_vector(const Eigen::Vector3d& rv, const Eigen::Vector3d& t) {
  return {rotation_from_vector(rv), t};
}

Eigen::Vector3d Rigid3::rotation_vector() const {
  const Eigen::AngleAxisd aa(R);
  return aa.axis() * aa.angle();
}

Eigen::Matrix<double, 6, 1> Rigid3::to_vector() const {
  Eigen::Matrix<double, 6, 1> v;
  v << rotation_vector(), t_m;
  return v;
}

Rigid3 Rigid3::from_vector(const Eigen::Matrix<double, 6, 1>& v) {
  return from_rotation_vector(v.head<3>(), v.tail<3>());
}

CameraModel CameraModel::pinhole(int w, int h, double f, double cx, double cy) {
  CameraModel c;
  c.width_px = w, c.height_px = h;
  c.params = {f, f, cx, cy, 0, 0, 0, 0, 0};
  return c;
}

bool CameraModel::has_distortion() const {
  for (int i = BrownConrady::kK1; i < BrownConrady::kNumParams; ++i)
    if (params[i] != 0) return true;
  return false;
}

Eigen::Vector2d CameraModel::distort(const Eigen::Vector2d& xn) const {
  Eigen::Vector2d d;
  BrownConrady::distort(params.data(), xn.x(), xn.y(), &d.x(), &d.y());
  return d;
}

Eigen::Vector2d CameraModel::undistort(const Eigen::Vector2d& xd) const {
  if (!has_distortion()) return xd;
  const double k1 = params[BrownConrady::kK1], k2 = params[BrownConrady::kK2], k3 = params[BrownConrady::kK3];
  const double p1 = params[BrownConrady::kP1], p2 = params[BrownConrady::kP2];
  Eigen::Vector2d x = xd;
  for (int it = 0; it < 30; ++it) {
    const Eigen::Vector2d e = distort(x) - xd;
    if (e.squaredNorm() < 1e-30) break;
    // d(distort)/d(x, y)
    const double r2 = x.squaredNorm(), radial = 1 + r2 * (k1 + r2 * (k2 + r2 * k3));
    const double dradial = k1 + r2 * (2 * k2 + 3 * r2 * k3);  // d radial / d r2
    Eigen::Matrix2d J;
    J(0, 0) = radial + 2 * x.x() * x.x() * dradial + 2 * p1 * x.y() + 6 * p2 * x.x();
    J(0, 1) = 2 * x.x() * x.y() * dradial + 2 * p1 * x.x() + 2 * p2 * x.y();
    J(1, 0) = 2 * x.x() * x.y() * dradial + 2 * p1 * x.x() + 2 * p2 * x.y();
    J(1, 1) = radial + 2 * x.y() * x.y() * dradial + 6 * p1 * x.y() + 2 * p2 * x.x();
    x -= J.partialPivLu().solve(e);
  }
  return x;
}

Eigen::Vector2d CameraModel::project(const Eigen::Vector3d& p) const {
  Eigen::Vector2d uv;
  BrownConrady::image_from_camera(params.data(), p.data(), uv.data());
  return uv;
}

Eigen::Matrix<double, 2, 3> CameraModel::project_jacobian(const Eigen::Vector3d& p) const {
  const double k1 = params[BrownConrady::kK1], k2 = params[BrownConrady::kK2], k3 = params[BrownConrady::kK3];
  const double p1 = params[BrownConrady::kP1], p2 = params[BrownConrady::kP2];
  const double x = p.x() / p.z(), y = p.y() / p.z();
  const double r2 = x * x + y * y, radial = 1 + r2 * (k1 + r2 * (k2 + r2 * k3));
  const double dradial = k1 + r2 * (2 * k2 + 3 * r2 * k3);
  Eigen::Matrix2d Jd;  // d(xd, yd)/d(x, y)
  Jd(0, 0) = radial + 2 * x * x * dradial + 2 * p1 * y + 6 * p2 * x;
  Jd(0, 1) = 2 * x * y * dradial + 2 * p1 * x + 2 * p2 * y;
  Jd(1, 0) = Jd(0, 1);
  Jd(1, 1) = radial + 2 * y * y * dradial + 6 * p1 * y + 2 * p2 * x;
  Eigen::Matrix<double, 2, 3> Jn;  // d(x, y)/d p
  Jn << 1 / p.z(), 0, -x / p.z(), 0, 1 / p.z(), -y / p.z();
  const Eigen::Matrix2d F = Eigen::Vector2d(fx(), fy()).asDiagonal();
  return F * Jd * Jn;
}

bool CameraModel::in_image(const Eigen::Vector2d& uv, double m) const {
  return uv.allFinite() && uv.x() >= -0.5 + m && uv.y() >= -0.5 + m && uv.x() <= width_px - 0.5 - m &&
         uv.y() <= height_px - 0.5 - m;
}

std::string CameraModel::check() const {
  if (width_px < 1 || height_px < 1 || width_px > 100000 || height_px > 100000)
    return "image_size_px must be two whole numbers from 1 to 100000";
  for (int i = 0; i < BrownConrady::kNumParams; ++i)
    if (!std::isfinite(params[i])) return std::string(BrownConrady::kNames[i]) + " is not a finite number";
  if (!(fx() > 0) || !(fy() > 0)) return "fx_px and fy_px must be positive";
  // A focal length below 100 px or above 1e6 px is a unit slip (mm or m for px), not a lens.
  if (fx() < 100 || fy() < 100 || fx() > 1e6 || fy() > 1e6)
    return "fx_px and fy_px must be focal lengths in pixels (100 to 1e6); a focal length in mm or m is not accepted";
  if (std::abs(fx() / fy() - 1) > 0.2) return "fx_px and fy_px differ by more than 20 %";
  if (cx() < -0.5 || cx() > width_px - 0.5 || cy() < -0.5 || cy() > height_px - 0.5)
    return "the principal point (cx_px, cy_px) must lie inside the image";
  return "";
}

CameraModel genie_c1600_16mm_no_distortion() {
  CameraModel c = CameraModel::pinhole(1600, 1200, 16e-3 / 4.4e-6, 799.5, 599.5);
  c.pixel_pitch_m = 4.4e-6;
  return c;
}

CameraModel genie_c1600_16mm() {
  CameraModel c = genie_c1600_16mm_no_distortion();
  c.params[BrownConrady::kK1] = -0.05;
  return c;
}

}  // namespace stiffscope::vision
