// The acceptance test's figures (calibration/verify.hpp) against moves with a known truth: a true rig passes with its
// scale error within its own uncertainty of 0; a 0.1 % scale error (a baseline or target spacing off by 0.1 %) and a
// 0.2 mrad rotation read back by a pure translation fail, each naming its cause.
#include <gtest/gtest.h>

#include <random>

#include "plate_study.hpp"
#include "stiffscope/calibration/verify.hpp"

namespace verify_test {

using namespace stiffscope::calibration;

// 24 moves of 3-20 mm in random directions, measured with `scale` and 0.3 um of noise per component.
std::vector<VerifyMove> moves(double scale, double rotation_rad, uint32_t seed) {
  std::mt19937 g(seed);
  std::normal_distribution<double> n(0, 1);
  std::uniform_real_distribution<double> u(0.003, 0.020);
  std::vector<VerifyMove> out;
  for (int k = 0; k < 24; ++k) {
    VerifyMove m;
    m.predicted_m = Eigen::Vector3d(n(g), n(g), n(g)).normalized() * u(g);
    m.measured_m = scale * m.predicted_m + 0.3e-6 * Eigen::Vector3d(n(g), n(g), n(g));
    m.rotation_rad = Eigen::Vector3d(0, rotation_rad, 0) + 5e-6 * Eigen::Vector3d(n(g), n(g), n(g));
    out.push_back(m);
  }
  return out;
}

TEST(VerifyMoves, ATrueRigPassesWithItsScaleErrorWithinItsUncertainty) {
  const VerifyResult r = verify_moves(moves(1.0, 0, 3), VerifyLimits{});
  std::printf("true rig: length error max %.2f um, RMS %.2f um, scale %.1f +- %.1f ppm, rotation %.3f mrad\n", r.max_length_error_m * 1e6,
              r.rms_length_error_m * 1e6, r.scale_error_ppm, r.scale_sigma_ppm, r.max_rotation_rad * 1e3);
  EXPECT_TRUE(r.pass) << (r.causes.empty() ? "" : r.causes[0]);
  EXPECT_EQ(r.moves, 24);
  EXPECT_LT(std::abs(r.scale_error_ppm), 3 * r.scale_sigma_ppm);
  EXPECT_GT(r.scale_sigma_ppm, 0);
  // the noise is 0.3 um per component, so the length error is about that (RMS of the component along the move)
  EXPECT_NEAR(r.rms_length_error_m, 0.3e-6, 0.15e-6);
}

TEST(VerifyMoves, AScaleErrorOfATenthOfAPercentFailsNamingTheScale) {
  const VerifyResult r = verify_moves(moves(1.001, 0, 4), VerifyLimits{});
  EXPECT_FALSE(r.pass);
  EXPECT_NEAR(r.scale_error_ppm, 1000, 3 * r.scale_sigma_ppm);
  ASSERT_FALSE(r.causes.empty());
  bool named = false;
  for (const auto& c : r.causes) named |= c.find("scale error") != std::string::npos && c.find("longer") != std::string::npos;
  EXPECT_TRUE(named) << r.causes[0];
  // a 20 mm move read 1000 ppm long is 20 um long: the length error names it too
  EXPECT_GT(r.max_length_error_m, 10e-6);
}

TEST(VerifyMoves, ARotationReadBackByAPureTranslationFailsNamingTheCamerasPose) {
  const VerifyResult r = verify_moves(moves(1.0, 0.2e-3 + 0.1e-3, 5), VerifyLimits{});  // 0.3 mrad, limit 0.2 mrad
  EXPECT_FALSE(r.pass);
  ASSERT_EQ(r.causes.size(), 1u);
  EXPECT_NE(r.causes[0].find("rotation"), std::string::npos) << r.causes[0];
  EXPECT_NEAR(r.max_rotation_rad, 0.3e-3, 0.03e-3);
}

TEST(VerifyMoves, RefusesUnusableLimitsAndMovesNamingTheField) {
  VerifyLimits l;
  l.max_length_error_m = 0;
  try {
    verify_moves(moves(1.0, 0, 6), l);
    FAIL() << "no throw";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("max_length_error_m"), std::string::npos) << e.what();
  }
  auto m = moves(1.0, 0, 7);
  m[2].predicted_m.setZero();
  EXPECT_THROW(verify_moves(m, VerifyLimits{}), std::invalid_argument);
}

}  // namespace verify_test

// On the twin: the unloaded plate moved by 15 mm from the centre node along +-u1, +-u2, +-u3 and four diagonals (the
// encoders' moves, exact here), rendered by the twin's cameras and measured with the rig as calibrated. The true
// rig passes; the rig file's baseline 0.1 % long reads every length 0.1 % long and fails naming the scale.
namespace verify_twin_test {

using namespace stiffscope;
using stiffscope::calibration::VerifyMove;

std::vector<VerifyMove> twin_moves(const vision::StereoRig& truth, const vision::StereoRig& used) {
  const vision::Target tgt = vision::hiphad_four_circle_target();
  const Eigen::Vector3d node = stiffscope_test::centre_node_m();
  auto capture = [&](const Eigen::Vector3d& wrist, uint64_t seed) {
    std::vector<vision::Detection> d;
    const vision::Rigid3 dp = vision::device_from_plate(*truth.plate, wrist);
    for (size_t c = 0; c < truth.cameras.size(); ++c)
      d.push_back(vision::detect_target(
          acquisition::render(tgt, vision::cam_from_plate(truth, static_cast<int>(c), dp), truth.cameras[c].model,
                              stiffscope_test::study_render_options(seed * 7 + c)).image, tgt));
    return d;
  };
  const Eigen::Matrix3d rig_from_device = truth.device->device_from_rig.R.transpose();
  calibration::PlatePose ref = calibration::estimate_plate_pose(used, tgt, capture(node, 1));
  ref.capture = 0;
  const double a = 0.015, b = a / std::sqrt(3.0);
  const Eigen::Vector3d moves[10] = {{a, 0, 0}, {-a, 0, 0}, {0, a, 0}, {0, -a, 0}, {0, 0, a}, {0, 0, -a}, {b, b, b}, {-b, b, -b}, {b, -b, -b}, {-b, -b, b}};
  std::vector<VerifyMove> out;
  for (int k = 0; k < 10; ++k) {
    calibration::PlatePose p = calibration::estimate_plate_pose(used, tgt, capture(node + moves[k], 10 + k));
    p.capture = k + 1;
    const calibration::PlateDisplacement d = calibration::plate_displacement(used, ref, p);
    out.push_back({rig_from_device * moves[k], d.plate.translation_m, d.plate.rotation_rad});
  }
  return out;
}

TEST(VerifyOnTheTwin, TheTrueRigPassesAndABaselineOffByATenthOfAPercentFailsNamingTheScale) {
  const vision::StereoRig truth = vision::load_default_sim_rig();
  const calibration::VerifyResult ok = calibration::verify_moves(twin_moves(truth, truth), {});
  std::printf("twin, true rig: length error max %.2f um, RMS %.2f um, scale %.0f +- %.0f ppm, rotation %.3f mrad: %s\n",
              ok.max_length_error_m * 1e6, ok.rms_length_error_m * 1e6, ok.scale_error_ppm, ok.scale_sigma_ppm,
              ok.max_rotation_rad * 1e3, ok.pass ? "pass" : ok.causes[0].c_str());
  EXPECT_TRUE(ok.pass);
  EXPECT_LT(std::abs(ok.scale_error_ppm), 3 * ok.scale_sigma_ppm + 20);
  vision::StereoRig long_baseline = truth;
  long_baseline.cameras[1].cam_from_rig.t_m *= 1.001;
  const calibration::VerifyResult bad = calibration::verify_moves(twin_moves(truth, long_baseline), {});
  std::printf("twin, baseline 0.1 %% long: length error max %.2f um, scale %.0f +- %.0f ppm: %s\n", bad.max_length_error_m * 1e6,
              bad.scale_error_ppm, bad.scale_sigma_ppm, bad.pass ? "pass" : bad.causes[0].c_str());
  EXPECT_FALSE(bad.pass);
  EXPECT_NEAR(bad.scale_error_ppm, 1000, 3 * bad.scale_sigma_ppm + 50);
  bool named = false;
  for (const auto& c : bad.causes) named |= c.find("scale error") != std::string::npos;
  EXPECT_TRUE(named);
  // A camera turned by 0.2 mrad since calibration: what these figures make of it is printed, not yet held (issue 22
  // asks verify to fail naming it; the moves alone may not show it: the rigid-motion and bias-growth checks are next).
  vision::StereoRig turned = truth;
  turned.cameras[1].cam_from_rig.R = vision::rotation_from_vector({0, 0.2e-3, 0}) * turned.cameras[1].cam_from_rig.R;
  const calibration::VerifyResult moved = calibration::verify_moves(twin_moves(truth, turned), {});
  std::printf("twin, camera 1 turned 0.2 mrad: length error max %.2f um, scale %.0f +- %.0f ppm, rotation %.3f mrad, direction %.3f mrad: %s\n",
              moved.max_length_error_m * 1e6, moved.scale_error_ppm, moved.scale_sigma_ppm, moved.max_rotation_rad * 1e3,
              moved.direction_error_rad * 1e3, moved.pass ? "pass" : moved.causes[0].c_str());
}

}  // namespace verify_twin_test
