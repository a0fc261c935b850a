// The camera model against independent computations: OpenCV's projectPoints / undistortPoints, numeric
// derivatives, Ceres's Jets through the templated projection.
#include <ceres/jet.h>
#include <gtest/gtest.h>

#include <opencv2/calib3d.hpp>
#include <random>

#include "stiffscope/vision/camera.hpp"

using namespace stiffscope::vision;

namespace {

CameraModel strong_lens() {
  CameraModel c = CameraModel::pinhole(1600, 1200, 3640.2, 803.1, 596.4);
  c.params = {3640.2, 3637.9, 803.1, 596.4, -0.21, 0.35, 4e-4, -6e-4, -0.4};
  return c;
}

}  // namespace

TEST(CameraModel, ProjectionEqualsOpenCvProjectPoints) {
  const CameraModel cam = strong_lens();
  std::mt19937 g(3);
  std::uniform_real_distribution<double> U(-1, 1);
  std::vector<cv::Point3d> pts;
  for (int i = 0; i < 200; ++i) pts.emplace_back(0.11 * U(g), 0.08 * U(g), 0.45 + 0.1 * U(g));
  const cv::Matx33d K(cam.fx(), 0, cam.cx(), 0, cam.fy(), cam.cy(), 0, 0, 1);
  const std::vector<double> dist = {cam.params[4], cam.params[5], cam.params[6], cam.params[7], cam.params[8]};
  std::vector<cv::Point2d> uv;
  cv::projectPoints(pts, cv::Vec3d(0, 0, 0), cv::Vec3d(0, 0, 0), K, dist, uv);
  for (size_t i = 0; i < pts.size(); ++i) {
    const Eigen::Vector2d ours = cam.project({pts[i].x, pts[i].y, pts[i].z});
    EXPECT_NEAR(ours.x(), uv[i].x, 1e-9);
    EXPECT_NEAR(ours.y(), uv[i].y, 1e-9);
  }
}

TEST(CameraModel, UndistortInvertsDistortOverTheWholeImage) {
  const CameraModel cam = strong_lens();
  double worst = 0;
  for (int v = 0; v <= 1200; v += 40)
    for (int u = 0; u <= 1600; u += 40) {
      const Eigen::Vector2d uv(u - 0.5, v - 0.5);
      const Eigen::Vector2d xn = cam.normalized_from_pixel(uv);
      const Eigen::Vector2d back = cam.pixel_from_distorted(cam.distort(xn));
      worst = std::max(worst, (back - uv).norm());
    }
  EXPECT_LT(worst, 1e-9);
}

TEST(CameraModel, UndistortAgreesWithOpenCvUndistortPoints) {
  const CameraModel cam = strong_lens();
  const cv::Matx33d K(cam.fx(), 0, cam.cx(), 0, cam.fy(), cam.cy(), 0, 0, 1);
  const std::vector<double> dist = {cam.params[4], cam.params[5], cam.params[6], cam.params[7], cam.params[8]};
  std::vector<cv::Point2d> px, und;
  for (int v = 50; v < 1200; v += 250)
    for (int u = 50; u < 1600; u += 250) px.emplace_back(u, v);
  // OpenCV's fixed-point iteration, run to convergence.
  cv::undistortPoints(px, und, K, dist, cv::noArray(), cv::noArray(),
                      cv::TermCriteria(cv::TermCriteria::COUNT | cv::TermCriteria::EPS, 500, 1e-15));
  for (size_t i = 0; i < px.size(); ++i) {
    const Eigen::Vector2d xn = cam.normalized_from_pixel({px[i].x, px[i].y});
    EXPECT_NEAR(xn.x(), und[i].x, 1e-8);
    EXPECT_NEAR(xn.y(), und[i].y, 1e-8);
  }
}

TEST(CameraModel, ProjectJacobianMatchesNumericDerivative) {
  const CameraModel cam = strong_lens();
  const Eigen::Vector3d p(0.05, -0.03, 0.5);
  const Eigen::Matrix<double, 2, 3> J = cam.project_jacobian(p);
  for (int k = 0; k < 3; ++k) {
    Eigen::Vector3d dp = Eigen::Vector3d::Zero();
    dp[k] = 1e-7;
    const Eigen::Vector2d num = (cam.project(p + dp) - cam.project(p - dp)) / 2e-7;
    EXPECT_NEAR((J.col(k) - num).norm(), 0, 1e-4 * num.norm() + 1e-6) << k;
  }
}

TEST(CameraModel, TemplatedProjectionDifferentiatesThroughCeresJets) {
  // d(u)/d(k1) through Jets equals the closed form fx x r2 (with x, y normalised).
  const CameraModel cam = strong_lens();
  using J = ceres::Jet<double, 9>;
  J params[9];
  for (int i = 0; i < 9; ++i) params[i] = J(cam.params[i], i);
  const double P[3] = {0.04, 0.02, 0.5};
  const J pj[3] = {J(P[0]), J(P[1]), J(P[2])};
  J uv[2];
  BrownConrady::image_from_camera(params, pj, uv);
  const Eigen::Vector2d plain = cam.project({P[0], P[1], P[2]});
  EXPECT_NEAR(uv[0].a, plain.x(), 1e-12);
  const double x = P[0] / P[2], y = P[1] / P[2], r2 = x * x + y * y;
  EXPECT_NEAR(uv[0].v[BrownConrady::kK1], cam.fx() * x * r2, 1e-9);
  EXPECT_NEAR(uv[1].v[BrownConrady::kK2], cam.fy() * y * r2 * r2, 1e-9);
  EXPECT_NEAR(uv[0].v[BrownConrady::kCx], 1.0, 1e-15);
  EXPECT_NEAR(uv[1].v[BrownConrady::kCx], 0.0, 1e-15);
}

TEST(CameraModel, CheckRefusesUnitSlipsAndNonsense) {
  CameraModel c = genie_c1600_16mm();
  EXPECT_EQ(c.check(), "");
  c.params[BrownConrady::kFx] = c.params[BrownConrady::kFy] = 16;  // a focal length in mm
  EXPECT_NE(c.check().find("mm"), std::string::npos);
  c = genie_c1600_16mm();
  c.params[BrownConrady::kCx] = 2000;
  EXPECT_NE(c.check().find("principal point"), std::string::npos);
  c = genie_c1600_16mm();
  c.params[BrownConrady::kK2] = std::nan("");
  EXPECT_NE(c.check().find("k2"), std::string::npos);
}

TEST(Rigid3, ComposesInvertsAndRoundTripsRotationVectors) {
  const Rigid3 a = Rigid3::from_rotation_vector({0.3, -0.2, 1.1}, {0.1, 0.2, -0.3});
  const Rigid3 b = Rigid3::from_rotation_vector({-1.5, 0.4, 0.05}, {-0.02, 0.5, 0.01});
  const Eigen::Vector3d p(0.3, -0.7, 2.0);
  EXPECT_LT(((a * b) * p - a * (b * p)).norm(), 1e-14);
  EXPECT_LT((a.inverse() * (a * p) - p).norm(), 1e-14);
  EXPECT_LT((Rigid3::from_vector(a.to_vector()).R - a.R).norm(), 1e-14);
  EXPECT_LT((rotation_from_vector({1e-14, 0, 0}) - Eigen::Matrix3d::Identity()).norm(), 1e-13);
}
