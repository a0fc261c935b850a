// The acceptance test's figures (calibration/verify.hpp) against moves with a known truth: a true rig passes with its
// scale error within its own uncertainty of 0; a 0.1 % scale error (a baseline or target spacing off by 0.1 %) and a
// 0.2 mrad rotation read back by a pure translation fail, each naming its cause.
#include <gtest/gtest.h>

#include <random>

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
