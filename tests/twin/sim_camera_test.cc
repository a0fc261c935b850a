#include <gtest/gtest.h>

#include <cmath>

#include "stiffscope/twin/sim_camera.hpp"

using namespace stiffscope;
using namespace stiffscope::twin;

namespace {
constexpr double kDegSimCamera = M_PI / 180;
RenderOptions clean() {
  RenderOptions o;
  o.noise = false;
  o.vignetting = 0;
  o.bits = 16;  // fine quantisation: the image is (almost) the exact irradiance
  return o;
}
}  // namespace

TEST(SimCamera, EllipseCentreFromBoundaryFitEqualsClosedFormConic) {
  CameraModel cam = vision::genie_c1600_16mm_no_distortion();  // no distortion: the projected circle is exactly a conic
  const auto tgt = vision::hiphad_four_circle_target();
  for (double tilt : {0.0, 10.0, 20.0}) {
    const Pose pose = make_pose(tgt, 0.32, tilt * kDegSimCamera, -0.5 * tilt * kDegSimCamera, 0.3, 0.02, -0.01);
    const auto truth = project_truth(tgt, pose, cam);
    for (size_t i = 0; i < tgt.circles.size(); ++i) {
      EXPECT_LT((truth[i].ellipse_center_px - conic_center_px(tgt.circles[i], pose, cam)).norm(), 1e-7);
      const double offset = (truth[i].ellipse_center_px - truth[i].center_px).norm();
      if (tilt == 0) EXPECT_LT(offset, 1e-7);  // fronto-parallel: no perspective offset
      if (tilt == 20) EXPECT_GT(offset, 0.005);  // tilted: the ellipse centre is not the projected centre
    }
  }
}

TEST(SimCamera, DistortionRoundTrips) {
  CameraModel cam = vision::genie_c1600_16mm();
  cam.params[vision::BrownConrady::kK2] = 0.02, cam.params[vision::BrownConrady::kP1] = 1e-4,
  cam.params[vision::BrownConrady::kP2] = -2e-4;
  for (double x : {-0.25, 0.0, 0.1, 0.22})
    for (double y : {-0.17, 0.05, 0.16}) {
      const Eigen::Vector2d p(x, y);
      EXPECT_LT((cam.undistort(cam.distort(p)) - p).norm(), 1e-12);
    }
}

TEST(SimCamera, AreaCoverageIsExactAndBlurConservesIt) {
  CameraModel cam = vision::genie_c1600_16mm_no_distortion();
  const auto tgt = vision::hiphad_four_circle_target();
  const Pose pose = make_pose(tgt, 0.35, 0, 0, 0.1, 0.00123, 0.00077);
  for (double blur : {0.0, 1.0}) {
    RenderOptions o = clean();
    o.blur_sigma_px = blur;
    const Rendered r = render(tgt, pose, cam, o);
    const double white = 220 * 65535.0 / 255, contrast = 200 * 65535.0 / 255;
    for (const auto& t : r.truth) {
      // darkness d = (white - I) / contrast, summed around the circle = its area; its centroid = its centre
      double sum = 0, sx = 0, sy = 0;
      const int R = static_cast<int>(t.a_px + 8);
      for (int y = static_cast<int>(t.ellipse_center_px.y()) - R; y <= static_cast<int>(t.ellipse_center_px.y()) + R; ++y)
        for (int x = static_cast<int>(t.ellipse_center_px.x()) - R; x <= static_cast<int>(t.ellipse_center_px.x()) + R; ++x) {
          const double d = (white - r.image.at<uint16_t>(y, x)) / contrast;
          sum += d, sx += d * x, sy += d * y;
        }
      EXPECT_NEAR(sum / (M_PI * t.a_px * t.b_px), 1.0, 2e-4) << "blur " << blur;
      EXPECT_LT((Eigen::Vector2d(sx / sum, sy / sum) - t.ellipse_center_px).norm(), 2e-3) << "blur " << blur;
    }
  }
}

TEST(SimCamera, NoiseIsSeededAndHasTheRequestedLevels) {
  CameraModel cam = vision::genie_c1600_16mm_no_distortion();
  const auto tgt = vision::hiphad_four_circle_target();
  const Pose pose = make_pose(tgt, 0.35, 0, 0, 0);
  RenderOptions o;
  o.vignetting = 0;
  o.read_noise_dn8 = 2;
  o.seed = 11;
  const Rendered a = render(tgt, pose, cam, o), b = render(tgt, pose, cam, o);
  EXPECT_EQ(cv::norm(a.image, b.image, cv::NORM_INF), 0);
  o.seed = 12;
  const Rendered c = render(tgt, pose, cam, o);
  EXPECT_GT(cv::norm(a.image, c.image, cv::NORM_L1), 1e5);
  // flat white corner: mean 220, sd sqrt(2^2 + 1/12)
  cv::Scalar mean, sd;
  cv::meanStdDev(a.image(cv::Rect(0, 0, 200, 200)), mean, sd);
  EXPECT_NEAR(mean[0], 220, 0.05);
  EXPECT_NEAR(sd[0], std::sqrt(4 + 1.0 / 12), 0.1);
  // 12-bit with shot noise: variance = read^2 + signal / gain
  o.bits = 12;
  o.full_well_e = 10000;
  const Rendered d = render(tgt, pose, cam, o);
  EXPECT_EQ(d.full_scale, 4095);
  cv::meanStdDev(d.image(cv::Rect(0, 0, 200, 200)), mean, sd);
  const double s = 4095 / 255.0, signal = 220 * s, gain = 10000 / 4095.0;
  EXPECT_NEAR(mean[0], signal, 0.5);
  EXPECT_NEAR(sd[0], std::sqrt(std::pow(2 * s, 2) + signal / gain), 0.03 * sd[0]);
}

TEST(SimCamera, VignettingAndGradientShapeTheBackground) {
  CameraModel cam = vision::genie_c1600_16mm_no_distortion();
  vision::Target empty;
  RenderOptions o = clean();
  o.bits = 16;
  o.vignetting = 1;
  o.illumination_gradient = {0.1, 0};
  const Rendered r = render(empty, Pose{}, cam, o);
  const double s = 65535.0 / 255;
  const double f = cam.fx();
  auto expect = [&](int x, int y) {
    const double dx = x - cam.cx(), dy = y - cam.cy();
    return 220 * s * (1 + 0.1 * dx / cam.width_px) * std::pow(1 + (dx * dx + dy * dy) / (f * f), -2);
  };
  for (auto [x, y] : {std::pair{0, 0}, {1599, 1199}, {800, 600}, {1500, 100}})
    EXPECT_NEAR(r.image.at<uint16_t>(y, x), expect(x, y), 0.51);
}
