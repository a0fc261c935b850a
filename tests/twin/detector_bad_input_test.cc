// Every kind of bad image gets !ok and a sentence naming what is wrong (never a crash or a wrong answer).
#include <gtest/gtest.h>

#include <cmath>

#include "stiffscope/twin/sim_camera.hpp"
#include "stiffscope/vision/detector.hpp"

using namespace stiffscope;
using namespace stiffscope::twin;

namespace {
constexpr double kRadPerDeg = M_PI / 180;
const vision::Target kTarget = vision::hiphad_four_circle_target();
const Pose kPose = make_pose(kTarget, 0.35, 6 * kRadPerDeg, -4 * kRadPerDeg, 0.3);

Rendered render_with(RenderOptions o, const vision::Target& scene = kTarget, const Pose& pose = kPose) {
  return render(scene, pose, vision::genie_c1600_16mm(), o);
}
void expect_error(const cv::Mat& img, const std::string& needle) {
  const auto d = vision::detect_target(img, kTarget);
  EXPECT_FALSE(d.ok) << "expected an error containing '" << needle << "'";
  EXPECT_NE(d.error.find(needle), std::string::npos) << "error was: " << d.error;
  EXPECT_TRUE(d.circles.empty() || !d.ok);
}
}  // namespace

TEST(DetectorBadInput, GoodImageIsAccepted) {
  const auto r = render_with({});
  const auto d = vision::detect_target(r.image, kTarget);
  ASSERT_TRUE(d.ok) << d.error;
}

TEST(DetectorBadInput, EmptyBlackSaturatedAndUniformImages) {
  expect_error(cv::Mat(), "empty");
  expect_error(cv::Mat(1200, 1600, CV_8U, cv::Scalar(0)), "black");
  expect_error(cv::Mat(1200, 1600, CV_8U, cv::Scalar(3)), "black");
  expect_error(cv::Mat(1200, 1600, CV_8U, cv::Scalar(180)), "uniform");
  RenderOptions o;
  o.white_dn8 = 400;  // overexposed: the white plate clips
  o.contrast_dn8 = 300;
  expect_error(render_with(o).image, "saturated");
  // 16-bit black image too
  expect_error(cv::Mat(600, 800, CV_16U, cv::Scalar(0)), "black");
}

TEST(DetectorBadInput, SaturatedAroundOneCircleOnly) {
  RenderOptions o;
  o.white_dn8 = 250;
  o.illumination_gradient = {0.15, 0.0};  // the bright side clips, most of the image does not
  const auto r = render_with(o);
  const auto d = vision::detect_target(r.image, kTarget);
  EXPECT_FALSE(d.ok);
  EXPECT_NE(d.error.find("saturated"), std::string::npos) << d.error;
}

TEST(DetectorBadInput, PatternMissing) {
  vision::Target none;
  expect_error(render_with({}, none).image, "pattern is missing");
}

TEST(DetectorBadInput, OnlyThreeCircles) {
  vision::Target three = kTarget;
  three.circles.pop_back();
  expect_error(render_with({}, three).image, "only 3 circle-like blobs");
}

TEST(DetectorBadInput, FifthCircleLikeBlobIsDust) {
  RenderOptions o;
  o.specks.push_back({{300, 250}, 24, 0.9});  // a round dust speck the size of a circle
  expect_error(render_with(o).image, "extra circle-like blob");
}

TEST(DetectorBadInput, SmallSpecksAwayFromTheCirclesAreHarmless) {
  RenderOptions o;
  o.specks = {{{300, 250}, 4, 0.8}, {{1200, 900}, 6, 0.5}, {{100, 1100}, 3, 1.0}};
  const auto r = render_with(o);
  const auto d = vision::detect_target(r.image, kTarget);
  ASSERT_TRUE(d.ok) << d.error;
  for (int i = 0; i < 4; ++i) EXPECT_LT((d.circles[i].fit.ellipse.center_px - r.truth[i].ellipse_center_px).norm(), 0.02);
}

TEST(DetectorBadInput, DustOnACircleEdge) {
  const auto truth = project_truth(kTarget, kPose, vision::genie_c1600_16mm());
  RenderOptions o;
  const Eigen::Vector2d edge = truth[2].ellipse_center_px + Eigen::Vector2d(truth[2].a_px, 0);
  o.specks.push_back({edge, 5, 1.0});
  expect_error(render_with(o).image, "is not an ellipse");
}

TEST(DetectorBadInput, CircleCutByTheBorder) {
  // shift the plate so that the 4 mm circle is half outside the image
  const auto truth = project_truth(kTarget, kPose, vision::genie_c1600_16mm());
  const double shift_px = 1599 - truth[3].ellipse_center_px.x();
  const Pose p = make_pose(kTarget, 0.35, 6 * kRadPerDeg, -4 * kRadPerDeg, 0.3, shift_px * 0.35 / vision::genie_c1600_16mm().fx(), 0);
  expect_error(render_with({}, kTarget, p).image, "cut by the image border");
}

TEST(DetectorBadInput, TwoCandidatesForOneId) {
  vision::Target scene = kTarget;
  vision::TargetCircle extra = scene.circles[1];  // a second 3.08 mm circle 4.5 mm from the real one
  extra.id = 4;
  extra.center_m += Eigen::Vector2d(0, 4.5e-3);
  scene.circles.push_back(extra);
  expect_error(render_with({}, scene).image, "two candidates for circle id 1");
}

TEST(DetectorBadInput, MotionBlur) {
  RenderOptions o;
  o.motion_px = {6, 2};
  expect_error(render_with(o).image, "motion blur");
  // a small smear (0.5 px) is not flagged
  o.motion_px = {0.5, 0};
  EXPECT_TRUE(vision::detect_target(render_with(o).image, kTarget).ok);
}

TEST(DetectorBadInput, OutOfFocus) {
  RenderOptions o;
  o.blur_sigma_px = 5;
  expect_error(render_with(o).image, "out of focus");
}

TEST(DetectorBadInput, WrongTargetLayout) {
  vision::Target moved = kTarget;
  moved.circles[3].center_m = {22e-3, 12e-3};  // a different plate
  expect_error(render_with({}, moved).image, "match the target's layout");
}
