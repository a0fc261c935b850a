// The renderer's calibration targets: dot grids whose donut markers are rings, placed by calibration::printed_layout,
// with exact coverage (summed darkness = area) and the ids of the drawn dots.
#include <gtest/gtest.h>

#include <cmath>

#include "stiffscope/twin/sim_camera.hpp"

using namespace stiffscope;
using namespace stiffscope::twin;

namespace {
calibration::TargetSpec grid() {
  calibration::TargetSpec s = calibration::parse_target_spec("dots:9x7:20mm:donut");
  s.dot_diameter_m = 0.010;
  s.hole_diameter_m = 0.005;
  s.markers = calibration::MarkerLayout{{2, 2}, {6, 2}, {2, 4}};
  return s;
}
}  // namespace

TEST(CalibrationRender, DotsAndDonutRingsHaveTheirExactAreaAndTheLayoutsIds) {
  CameraModel cam = vision::genie_c1600_16mm_no_distortion();
  const calibration::TargetSpec spec = grid();
  vision::Rigid3 pose;
  pose.t_m = Eigen::Vector3d(-0.06, -0.04, 0.9);  // fronto-parallel: every dot is a circle of known size
  RenderOptions o;
  o.noise = false, o.vignetting = 0, o.bits = 16, o.blur_sigma_px = 1.0;
  const CalibrationRendered r = render_calibration_target(spec, pose, cam, o);
  ASSERT_EQ(r.truth.size(), 63u);
  ASSERT_EQ(r.ids.size(), r.truth.size());
  const double white = 220 * 65535.0 / 255, contrast = 200 * 65535.0 / 255;
  int rings = 0;
  for (size_t k = 0; k < r.truth.size(); ++k) {
    const auto& t = r.truth[k];
    double sum = 0;
    const int R = static_cast<int>(t.a_px + 8);
    for (int y = static_cast<int>(t.ellipse_center_px.y()) - R; y <= static_cast<int>(t.ellipse_center_px.y()) + R; ++y)
      for (int x = static_cast<int>(t.ellipse_center_px.x()) - R; x <= static_cast<int>(t.ellipse_center_px.x()) + R; ++x)
        sum += (white - r.image.at<uint16_t>(y, x)) / contrast;
    const double disc = M_PI * t.a_px * t.b_px;
    if (r.ids[k] < 0) {
      ++rings;
      EXPECT_NEAR(sum / (disc * (1 - 0.25)), 1.0, 1e-3);  // the ring: dot minus a hole of half its diameter
    } else {
      EXPECT_NEAR(sum / disc, 1.0, 1e-3);
      const Eigen::Vector2i ij = calibration::point_index(r.ids[k]);
      const Eigen::Vector3d p(ij.x() * 0.02, ij.y() * 0.02, 0);
      EXPECT_LT((cam.project(pose * p) - t.center_px).norm(), 1e-9) << "id " << calibration::point_label(r.ids[k]);
    }
  }
  EXPECT_EQ(rings, 3);
}

TEST(CalibrationRender, DrawsOnlyTheDotsThatReachTheImage) {
  CameraModel cam = vision::genie_c1600_16mm_no_distortion();
  vision::Rigid3 pose;
  pose.t_m = Eigen::Vector3d(0.0, 0.0, 0.3);  // the corner marker at the image centre: much of the grid is out of view
  RenderOptions o;
  o.noise = false;
  const CalibrationRendered r = render_calibration_target(grid(), pose, cam, o);
  EXPECT_LT(r.truth.size(), 63u);
  EXPECT_GT(r.truth.size(), 4u);
  for (const auto& t : r.truth) EXPECT_TRUE(cam.in_image(t.center_px, -(1.2 * t.a_px + 10))) << t.center_px.transpose();
}
