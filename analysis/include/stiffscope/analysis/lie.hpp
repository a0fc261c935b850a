// analysis/lie.hpp - small rigid-body helpers: skew matrices, rotations and twist/wrench transport.
// Convention everywhere: a small displacement ("twist") is x = [dP; delta] (translation, rotation) and a
// wrench is w = [F; M], both referred to a point and expressed in the base frame (thesis eqs 2.1-2.3, 2.13).
#pragma once
#include <Eigen/Core>
#include <Eigen/Geometry>

namespace stiffscope::analysis {

using Vec3 = Eigen::Vector3d;
using Mat3 = Eigen::Matrix3d;
using Vec6 = Eigen::Matrix<double, 6, 1>;
using Mat6 = Eigen::Matrix<double, 6, 6>;

inline Mat3 skew(const Vec3& v) {
  Mat3 s;
  s << 0, -v.z(), v.y(), v.z(), 0, -v.x(), -v.y(), v.x(), 0;
  return s;
}

inline Mat3 rot_x(double a) { return Eigen::AngleAxisd(a, Vec3::UnitX()).toRotationMatrix(); }
inline Mat3 rot_y(double a) { return Eigen::AngleAxisd(a, Vec3::UnitY()).toRotationMatrix(); }
inline Mat3 rot_z(double a) { return Eigen::AngleAxisd(a, Vec3::UnitZ()).toRotationMatrix(); }

// Twist transport for one rigid body: x_a = transport(a - b) * x_b  (dP_a = dP_b + delta x (a - b)).
// The wrench transport is its transpose: w_b = transport(a - b)^T w_a, and a stiffness seen at a becomes
// K_b = transport(a - b)^T K_a transport(a - b) at b (thesis eqs 2.26-2.30).
inline Mat6 twist_transport(const Vec3& a_minus_b) {
  Mat6 t = Mat6::Identity();
  t.block<3, 3>(0, 3) = -skew(a_minus_b);
  return t;
}

// Rotates 6-vectors [v; w] from a local frame with axes R (columns, in base coordinates) to the base frame.
inline Mat6 block_rotation(const Mat3& r) {
  Mat6 t = Mat6::Zero();
  t.block<3, 3>(0, 0) = r;
  t.block<3, 3>(3, 3) = r;
  return t;
}

}  // namespace stiffscope::analysis
