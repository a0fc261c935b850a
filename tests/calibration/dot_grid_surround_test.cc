// The dot-grid detector on views a person would call perfect: a white card of 17 x 13 dots (3 mm on 6 mm pitch,
// no markers) wholly in view on a dark surround, as an independent renderer drew them for issue 22 (which the
// detector refused: the surround's ring of "dark" around the card hid every dot inside it). Fronto-parallel and
// tilted, rows along the image rows and turned; 40 random fully-visible stereo views; and what a refusal says.
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <random>
#include <regex>

#include "sim_fixture.hpp"
#include "stiffscope/calibration/targets.hpp"
#include "stiffscope/twin/sim_camera.hpp"

namespace dot_grid_surround {

using namespace stiffscope;
using simcal::kDeg;

calibration::TargetSpec card_spec() {
  calibration::TargetSpec s = calibration::parse_target_spec("dots:17x13:6mm");
  s.dot_diameter_m = 0.003;
  return s;
}

// A Genie C1600 of the twin's rig (1600 x 1200 px, 4.4 um pixels) with a 12 mm lens (f = 2727 px, so that the card
// turned by 40 degrees fits the image at 290 mm), its lens a little barrel.
vision::CameraModel genie(double cx_shift_px = 0) {
  vision::CameraModel c = vision::CameraModel::pinhole(1600, 1200, 1, 800, 600);
  c.params = {2727.0, 2728.0, 801.7 + cx_shift_px, 597.2, -0.05, 0.018, 1e-4, -8e-5, 0.0};
  return c;
}

// The optics: 8-bit, blur 1 px, a little vignetting and noise, a white card on a dark surround.
twin::RenderOptions card_optics(uint64_t seed) {
  twin::RenderOptions o = simcal::sim_optics(seed);
  o.white_dn8 = 215, o.contrast_dn8 = 185, o.blur_sigma_px = 1.0, o.vignetting = 0.6, o.read_noise_dn8 = 2;
  o.surround_darkness = 0.9, o.card_margin_m = 0.006;
  return o;
}

// The card's centre at `centre_m` in the camera frame, tilted by `tilt_rad` about `tilt_axis_rad` (in its plane)
// and turned by `turn_rad` in its plane (turn 0: rows along the image rows).
vision::Rigid3 card_pose(const calibration::TargetSpec& s, Eigen::Vector3d centre_m, double tilt_rad, double tilt_axis_rad, double turn_rad) {
  const Eigen::Vector2d mid(0.5 * (s.cols - 1) * s.pitch_m, 0.5 * (s.rows - 1) * s.pitch_m);
  vision::Rigid3 T;
  T.R = (Eigen::AngleAxisd(tilt_rad, Eigen::Vector3d(std::cos(tilt_axis_rad), std::sin(tilt_axis_rad), 0)) *
         Eigen::AngleAxisd(turn_rad, Eigen::Vector3d::UnitZ()))
            .toRotationMatrix();
  T.t_m = centre_m - T.R * Eigen::Vector3d(mid.x(), mid.y(), 0);
  return T;
}

// Whether the whole card (its edge, margin included, plus a few pixels) projects inside the image.
bool card_in_view(const calibration::TargetSpec& s, const vision::Rigid3& cam_from_card, const vision::CameraModel& cam, double m) {
  for (int k = 0; k <= 40; ++k) {
    const double t = k / 40.0;
    const double x0 = -m, x1 = (s.cols - 1) * s.pitch_m + m, y0 = -m, y1 = (s.rows - 1) * s.pitch_m + m;
    const Eigen::Vector3d edge[4] = {{x0 + t * (x1 - x0), y0, 0}, {x0 + t * (x1 - x0), y1, 0}, {x0, y0 + t * (y1 - y0), 0}, {x1, y0 + t * (y1 - y0), 0}};
    for (const auto& p : edge) {
      const Eigen::Vector3d pc = cam_from_card * p;
      if (pc.z() < 0.05 || !cam.in_image(cam.project(pc), 8)) return false;
    }
  }
  return true;
}

// Detects the card and checks every point against the renderer's truth: the right id, within 0.15 px. Returns the
// detection (found or not) and counts the points that are wrong.
calibration::TargetDetection detect_and_check(const calibration::TargetSpec& s, const vision::Rigid3& cam_from_card,
                                              const vision::CameraModel& cam, uint64_t seed, int* wrong) {
  const auto r = twin::render_calibration_target(s, cam_from_card, cam, card_optics(seed));
  const auto d = calibration::make_target(s)->detect(r.image);
  for (const auto& p : d.points) {
    const auto it = std::find(r.ids.begin(), r.ids.end(), p.id);
    if (it == r.ids.end() || (p.uv_px - r.truth[it - r.ids.begin()].ellipse_center_px).norm() > 0.15) ++*wrong;
  }
  return d;
}

TEST(DotGridSurround, TheRendererDrawsTheCardsEdgeAndADarkSurround) {
  const auto s = card_spec();
  const auto cam = genie();
  const auto pose = card_pose(s, {0, 0, 0.35}, 0, 0, 0);
  const auto r = twin::render_calibration_target(s, pose, cam, card_optics(1));
  // The card's edge 6 mm beyond the outer dot centres: 2727 px x 54 mm / 350 mm = 420.7 px right of the centre.
  const double edge_px = 801.7 + 2727.0 * (0.048 + 0.006) / 0.35;
  const int row = 600;
  EXPECT_GT(r.image.at<uint8_t>(row, static_cast<int>(edge_px) - 6), 150);  // the card
  EXPECT_LT(r.image.at<uint8_t>(row, static_cast<int>(edge_px) + 6), 60);   // the surround
  EXPECT_LT(r.image.at<uint8_t>(20, 20), 60);
}

TEST(DotGridSurround, FrontoParallelCardWhollyInViewIsFoundWithEveryDot) {
  // The cleanest view: 5 degrees of tilt at 350 mm, rows along the image rows.
  const auto s = card_spec();
  const auto cam = genie();
  const auto pose = card_pose(s, {0.004, -0.003, 0.35}, 5 * kDeg, 0.3, 0);
  ASSERT_TRUE(card_in_view(s, pose, cam, 0.006));
  int wrong = 0;
  const auto d = detect_and_check(s, pose, cam, 2, &wrong);
  ASSERT_TRUE(d.found) << d.reason;
  EXPECT_EQ(d.points.size(), 221u);
  EXPECT_EQ(wrong, 0);
}

TEST(DotGridSurround, TiltedAndTurnedCardsWhollyInViewAreFound) {
  const auto s = card_spec();
  const auto cam = genie();
  struct Case { double z_m, tilt_deg, axis_rad, turn_deg; };
  const Case cases[] = {{0.35, 0, 0, 0}, {0.30, 30, 0, 0}, {0.33, 37, 1.9, 0}, {0.36, 20, 0.7, 25}, {0.38, 35, 2.8, -35}, {0.40, 10, 4.0, 40}};
  for (const auto& c : cases) {
    const auto pose = card_pose(s, {0, 0, c.z_m}, c.tilt_deg * kDeg, c.axis_rad, c.turn_deg * kDeg);
    ASSERT_TRUE(card_in_view(s, pose, cam, 0.006)) << c.z_m << " m, tilt " << c.tilt_deg;
    int wrong = 0;
    const auto d = detect_and_check(s, pose, cam, 3, &wrong);
    EXPECT_TRUE(d.found) << "tilt " << c.tilt_deg << " deg, turn " << c.turn_deg << " deg at " << c.z_m << " m: " << d.reason;
    EXPECT_EQ(d.points.size(), d.found ? 221u : 0u) << "tilt " << c.tilt_deg << " turn " << c.turn_deg;
    EXPECT_EQ(wrong, 0) << "tilt " << c.tilt_deg << " turn " << c.turn_deg;
  }
}

TEST(DotGridSurround, FortyRandomFullyVisibleStereoViewsAreUsedInBothCameras) {
  // Two Genie cameras 180 mm apart converging on a point 345 mm away (15 degrees each); the card at 290-400 mm,
  // tilted up to 40 degrees, turned up to 40 degrees in its plane, wholly in view of both (else redrawn).
  const auto s = card_spec();
  const vision::CameraModel cams[2] = {genie(), genie(-6)};
  const double b = 0.18, D = 0.345, toe = std::atan(b / 2 / D);
  vision::Rigid3 cam_from_rig[2];
  for (int c = 0; c < 2; ++c) {
    const double sgn = c == 0 ? 1 : -1;
    vision::Rigid3 rig_from_cam;
    rig_from_cam.R = Eigen::AngleAxisd(sgn * toe, Eigen::Vector3d::UnitY()).toRotationMatrix();  // camera 0 looks to +x
    rig_from_cam.t_m = Eigen::Vector3d(-sgn * b / 2, 0, 0);
    cam_from_rig[c] = rig_from_cam.inverse();
  }
  std::mt19937 g(2022);
  std::uniform_real_distribution<double> U(0, 1);
  int used = 0, wrong = 0, views = 0;
  std::string refused;
  int draws = 0;
  while (views < 40) {
    ASSERT_LT(++draws, 20000) << "no fully visible pose found";
    const double z = 0.29 + 0.11 * U(g);
    const Eigen::Vector3d centre((U(g) - 0.5) * 0.03, (U(g) - 0.5) * 0.03, z);
    const auto pose = card_pose(s, centre, 40 * kDeg * std::sqrt(U(g)), 2 * M_PI * U(g), (U(g) - 0.5) * 80 * kDeg);
    if (!card_in_view(s, cam_from_rig[0] * pose, cams[0], 0.006) || !card_in_view(s, cam_from_rig[1] * pose, cams[1], 0.006)) continue;
    ++views;
    bool both = true;
    for (int c = 0; c < 2; ++c) {
      const auto d = detect_and_check(s, cam_from_rig[c] * pose, cams[c], 1000 + 2 * views + c, &wrong);
      both = both && d.found && d.points.size() == 221;
      if (!d.found) refused += "view " + std::to_string(views) + " camera " + std::to_string(c) + ": " + d.reason + "\n";
    }
    used += both;
  }
  std::printf("%d of %d random fully-visible views used in both cameras (every dot), %d points wrong\n%s", used, views, wrong, refused.c_str());
  EXPECT_GE(used, 39);
  EXPECT_EQ(wrong, 0);
}

TEST(DotGridSurround, ARefusalNamesTheBlobsItSawAndWhyTheyAreNoGrid) {
  // No card in view: a white field with five dark marks of 12 to 70 px. The refusal says how many dark blobs it
  // saw, their sizes, and why they are no grid.
  const auto s = card_spec();
  const auto cam = genie();
  auto o = card_optics(5);
  o.surround_darkness = 0;
  const double sizes[5] = {12, 20, 30, 45, 70};
  for (int k = 0; k < 5; ++k) o.specks.push_back({{200.0 + 280 * k, 300.0 + 120 * k}, sizes[k], 1});
  const auto away = card_pose(s, {2.0, 0, 0.35}, 0, 0, 0);  // far to the side: no dot in the image
  const auto r = twin::render_calibration_target(s, away, cam, o);
  ASSERT_TRUE(r.truth.empty());
  const auto d = calibration::make_target(s)->detect(r.image);
  ASSERT_FALSE(d.found);
  std::printf("refusal: %s\n", d.reason.c_str());
  std::smatch m;
  ASSERT_TRUE(std::regex_search(d.reason, m, std::regex("([0-9]+) dark blobs? \\(([0-9.]+)-([0-9.]+) px across")))
      << d.reason;
  EXPECT_EQ(std::stoi(m[1]), 5);
  EXPECT_NEAR(std::stod(m[2]), 12, 3);
  EXPECT_NEAR(std::stod(m[3]), 70, 8);
  EXPECT_NE(d.reason.find("similar"), std::string::npos) << d.reason;  // why: no group of similar size
  EXPECT_EQ(d.reason.find('\n'), std::string::npos);

  // Many dots of one size but scattered: seen, similar, and not on a lattice.
  o.specks.clear();
  std::mt19937 g(8);
  std::uniform_real_distribution<double> U(0, 1);
  for (int k = 0; k < 12; ++k) o.specks.push_back({{100 + 1400 * U(g), 100 + 1000 * U(g)}, 30, 1});
  const auto d2 = calibration::make_target(s)->detect(twin::render_calibration_target(s, away, cam, o).image);
  ASSERT_FALSE(d2.found);
  std::printf("refusal: %s\n", d2.reason.c_str());
  ASSERT_TRUE(std::regex_search(d2.reason, m, std::regex("([0-9]+) dark blobs? \\(([0-9.]+)-([0-9.]+) px across"))) << d2.reason;
  EXPECT_GE(std::stoi(m[1]), 10);  // a mark that lands on another merges with it
  EXPECT_LE(std::stoi(m[1]), 12);
  EXPECT_NE(d2.reason.find("lattice"), std::string::npos) << d2.reason;
}

}  // namespace dot_grid_surround
