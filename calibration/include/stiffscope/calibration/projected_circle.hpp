// calibration/projected_circle.hpp - where a camera sees the centre of a printed circle, as the detector measures
// it: the centre of the circle's image (an ellipse), not the image of the circle's centre. The two differ under
// perspective (0.02-0.05 px at 10-30 degrees of tilt for the thesis's dots), which would bias a calibration that
// took the ellipse centre for the projected centre.
//
// Method (templated on the scalar type, so a Ceres residual auto-differentiates it):
// 1. Through the pinhole, the circle (centre c, radius r, in the plate plane z = z0) maps to the conic whose dual is
//    D = H C* H^T, with H = [r1 r2 (t + z0 r3)] the plate-to-normalised homography and C* = T diag(r^2, r^2, -1) T^T
//    the circle's dual conic (T translates to c). The ellipse's centre is m = D[0:2,2] / D22 and its shape matrix
//    S = m m^T - D[0:2,0:2] / D22 (points m + L u, L L^T = S, |u| = 1): no matrix inverse, exact.
// 2. Lens distortion bends that ellipse. Eight points of it, m + L u_k (u_k at 45 degree steps), go through
//    vision::BrownConrady::image_from_camera; the centre of the ellipse that best fits the bent outline follows from
//    the outline's Fourier coefficients to second order in the dot's size (a bent circle's fitted centre moves by
//    the mean of the bend plus the first harmonic of its normal component; see the code).
// With r = 0 (corners) it is the plain projection of the point.
#pragma once
#include <ceres/rotation.h>

#include <cmath>

#include "stiffscope/vision/camera.hpp"

namespace stiffscope::calibration {

// intrinsics: the BrownConrady block; R: cam_from_plate rotation, row-major 3x3; t: translation (m); center: the
// circle's centre on the plate (x, y, z), m; radius_m: its radius. uv: the pixel.
template <typename T>
void project_circle_center(const T* intrinsics, const T* R, const T* t, const T* center, double radius_m, T* uv) {
  using vision::BrownConrady;
  // h3 = R c + t: the circle's centre in the camera.
  T h3[3];
  for (int i = 0; i < 3; ++i) h3[i] = R[i * 3 + 0] * center[0] + R[i * 3 + 1] * center[1] + R[i * 3 + 2] * center[2] + t[i];
  if (radius_m <= 0) {
    BrownConrady::image_from_camera(intrinsics, h3, uv);
    return;
  }
  // D = H' diag(r^2, r^2, -1) H'^T with H' = [r1 r2 h3] (the translation to the centre folded into h3).
  const T r2 = T(radius_m * radius_m);
  T D[3][3];
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) D[i][j] = r2 * (R[i * 3 + 0] * R[j * 3 + 0] + R[i * 3 + 1] * R[j * 3 + 1]) - h3[i] * h3[j];
  const T m[2] = {D[0][2] / D[2][2], D[1][2] / D[2][2]};
  const T S00 = m[0] * m[0] - D[0][0] / D[2][2];
  const T S01 = m[0] * m[1] - D[0][1] / D[2][2];
  const T S11 = m[1] * m[1] - D[1][1] / D[2][2];
  using std::sqrt;
  const T L00 = sqrt(S00);  // L = chol(S)
  const T L10 = S01 / L00;
  const T L11 = sqrt(S11 - L10 * L10);
  // Eight outline points through the lens, and their Fourier coefficients over theta: c0 (mean), M = [c1 s1]
  // (the first harmonic: the outline's linear image), C2, S2 (the second harmonic, from the lens's curvature).
  constexpr double kC = 0.70710678118654752440;
  constexpr double cs[8][2] = {{1, 0}, {kC, kC}, {0, 1}, {-kC, kC}, {-1, 0}, {-kC, -kC}, {0, -1}, {kC, -kC}};
  T c0[2] = {T(0), T(0)}, c1[2] = {T(0), T(0)}, s1[2] = {T(0), T(0)}, C2[2] = {T(0), T(0)}, S2[2] = {T(0), T(0)};
  for (const auto& u : cs) {
    const T p[3] = {m[0] + L00 * u[0], m[1] + L10 * u[0] + L11 * u[1], T(1)};
    T q[2];
    BrownConrady::image_from_camera(intrinsics, p, q);
    const double cos2 = u[0] * u[0] - u[1] * u[1], sin2 = 2 * u[0] * u[1];
    for (int d = 0; d < 2; ++d) {
      c0[d] += q[d] / 8.0;
      c1[d] += q[d] * (u[0] / 4.0);
      s1[d] += q[d] * (u[1] / 4.0);
      C2[d] += q[d] * (cos2 / 4.0);
      S2[d] += q[d] * (sin2 / 4.0);
    }
  }
  // In the frame y = M^-1 (x - c0) the linear outline is the unit circle and the second harmonic is
  // A cos 2t + B sin 2t (A = M^-1 C2, B = M^-1 S2). Its component along the circle's normal has the first harmonic
  // (A_x + B_y, B_x - A_y) / 2, which is how far the best-fitting circle (so the fitted ellipse) moves.
  const T det = c1[0] * s1[1] - s1[0] * c1[1];
  const T A[2] = {(s1[1] * C2[0] - s1[0] * C2[1]) / det, (-c1[1] * C2[0] + c1[0] * C2[1]) / det};
  const T B[2] = {(s1[1] * S2[0] - s1[0] * S2[1]) / det, (-c1[1] * S2[0] + c1[0] * S2[1]) / det};
  const T shift[2] = {0.5 * (A[0] + B[1]), 0.5 * (B[0] - A[1])};
  uv[0] = c0[0] + c1[0] * shift[0] + s1[0] * shift[1];
  uv[1] = c0[1] + c1[1] * shift[0] + s1[1] * shift[1];
}

// The same with the pose as a rotation vector (ceres angle-axis) and translation.
template <typename T>
void project_circle_center_aa(const T* intrinsics, const T* cam_from_plate_aa, const T* t, const T* center,
                              double radius_m, T* uv) {
  T R[9];
  ceres::AngleAxisToRotationMatrix(cam_from_plate_aa, ceres::RowMajorAdapter3x3(R));
  project_circle_center(intrinsics, R, t, center, radius_m, uv);
}

}  // namespace stiffscope::calibration
