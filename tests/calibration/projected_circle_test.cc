// The projected-circle model against the renderer's ground truth: the centre of a printed circle's image (an
// ellipse, fitted by twin::project_truth through 720 exactly projected boundary points), with and without
// lens distortion; and its derivatives through Ceres Jets against numeric differences.
#include <ceres/jet.h>
#include <gtest/gtest.h>

#include <random>

#include "stiffscope/calibration/projected_circle.hpp"
#include "stiffscope/twin/sim_camera.hpp"

using namespace stiffscope;

namespace {
constexpr double kRadPerDeg = M_PI / 180;

Eigen::Vector2d model_centre(const vision::CameraModel& cam, const vision::Rigid3& pose, const Eigen::Vector2d& c, double r) {
  double R[9];
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) R[i * 3 + j] = pose.R(i, j);
  const double centre[3] = {c.x(), c.y(), 0};
  double uv[2];
  calibration::project_circle_center(cam.params.data(), R, pose.t_m.data(), centre, r, uv);
  return {uv[0], uv[1]};
}

vision::Target dots_target() {
  vision::Target t;
  int id = 0;
  for (int j = -3; j <= 3; ++j)
    for (int i = -4; i <= 4; ++i) t.circles.push_back({id++, Eigen::Vector2d(i * 0.02, j * 0.02), 0.010});
  return t;
}
}  // namespace

TEST(ProjectedCircle, EqualsTheClosedFormConicCentreWithoutDistortion) {
  const vision::CameraModel cam = vision::genie_c1600_16mm_no_distortion();
  const vision::Target t = dots_target();
  double max_bias = 0;
  for (double tilt : {0.0, 25.0, 50.0}) {
    const twin::Pose pose = twin::make_pose(t, 0.45, tilt * kRadPerDeg, 0.4 * tilt * kRadPerDeg, 0.7);
    for (const auto& c : t.circles) {
      const Eigen::Vector2d ours = model_centre(cam, pose, c.center_m, c.diameter_m / 2);
      EXPECT_LT((ours - twin::conic_center_px(c, pose, cam)).norm(), 1e-8);
      const Eigen::Vector2d point = cam.project(pose.R * Eigen::Vector3d(c.center_m.x(), c.center_m.y(), 0) + pose.t_m);
      max_bias = std::max(max_bias, (ours - point).norm());
      // radius 0: the plain projection of the centre
      EXPECT_LT((model_centre(cam, pose, c.center_m, 0) - point).norm(), 1e-9);
    }
  }
  EXPECT_GT(max_bias, 0.05);  // the perspective bias the model removes is real at these tilts
}

TEST(ProjectedCircle, FollowsTheDistortedEllipseCentreOfTheRendererTo1e5Px) {
  vision::CameraModel cam = vision::CameraModel::pinhole(640, 480, 600, 322, 236);
  cam.params = {600, 601, 322, 236, -0.25, 0.12, 8e-4, -6e-4, 0.02};  // a strong wide-angle lens
  const vision::Target t = dots_target();
  double worst = 0, worst_point = 0, worst_undistorted = 0;
  for (double tilt : {0.0, 30.0, 50.0}) {
    const twin::Pose pose = twin::make_pose(t, 0.35, tilt * kRadPerDeg, -0.3 * tilt * kRadPerDeg, 0.4, 0.03, -0.02);
    const auto truth = twin::project_truth(t, pose, cam);
    for (size_t k = 0; k < t.circles.size(); ++k) {
      const auto& c = t.circles[k];
      if (!cam.in_image(truth[k].ellipse_center_px, 20)) continue;
      const Eigen::Vector2d ours = model_centre(cam, pose, c.center_m, c.diameter_m / 2);
      worst = std::max(worst, (ours - truth[k].ellipse_center_px).norm());
      worst_point = std::max(worst_point, (truth[k].center_px - truth[k].ellipse_center_px).norm());
      // the pinhole conic centre pushed through the distortion (without the second-order term) is not enough
      vision::CameraModel pin = cam;
      for (int i = 4; i < 9; ++i) pin.params[i] = 0;
      const Eigen::Vector2d m = pin.distorted_from_pixel(twin::conic_center_px(c, pose, pin));
      worst_undistorted = std::max(worst_undistorted, (cam.pixel_from_distorted(cam.distort(m)) - truth[k].ellipse_center_px).norm());
    }
  }
  std::printf("ellipse centre vs model: worst %.2e px; vs projected centre %.3f px; vs distorted pinhole conic centre %.4f px\n",
              worst, worst_point, worst_undistorted);
  EXPECT_LT(worst, 1e-5);
  EXPECT_GT(worst_point, 0.05);
  EXPECT_GT(worst_undistorted, 10 * worst);
}

TEST(ProjectedCircle, JetDerivativesMatchNumericDifferences) {
  using J = ceres::Jet<double, 9 + 9 + 3>;
  std::mt19937 g(4);
  std::uniform_real_distribution<double> U(-1, 1);
  const double intr[9] = {600, 601, 322, 236, -0.25, 0.12, 8e-4, -6e-4, 0.02};
  const vision::Rigid3 pose = vision::Rigid3::from_rotation_vector({0.5, -0.3, 0.2}, {0.02, -0.01, 0.4});
  double R[9];
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) R[i * 3 + j] = pose.R(i, j);
  const double centre[3] = {0.03, -0.02, 0.001};
  J ji[9], jR[9], jt[3], jc[3], uv[2];
  for (int k = 0; k < 9; ++k) ji[k] = J(intr[k], k), jR[k] = J(R[k], 9 + k);
  for (int k = 0; k < 3; ++k) jt[k] = J(pose.t_m[k]), jc[k] = J(centre[k], 18 + k);
  calibration::project_circle_center(ji, jR, jt, jc, 0.005, uv);
  auto eval = [&](const double* in, const double* Rm, const double* c) {
    double out[2];
    calibration::project_circle_center(in, Rm, pose.t_m.data(), c, 0.005, out);
    return Eigen::Vector2d(out[0], out[1]);
  };
  for (int k = 0; k < 21; ++k) {
    double in[9], Rm[9], c[3];
    std::copy(intr, intr + 9, in), std::copy(R, R + 9, Rm), std::copy(centre, centre + 3, c);
    double* p = k < 9 ? &in[k] : k < 18 ? &Rm[k - 9] : &c[k - 18];
    const double h = 1e-6 * std::max(1.0, std::abs(*p));
    const double p0 = *p;
    *p = p0 + h;
    const Eigen::Vector2d a = eval(in, Rm, c);
    *p = p0 - h;
    const Eigen::Vector2d b = eval(in, Rm, c);
    const Eigen::Vector2d num = (a - b) / (2 * h);
    for (int d = 0; d < 2; ++d) EXPECT_NEAR(uv[d].v[k], num[d], 1e-5 * std::max(1.0, std::abs(num[d]))) << "parameter " << k;
  }
}
