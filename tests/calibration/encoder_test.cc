#include <gtest/gtest.h>

#include <cmath>

#include "stiffscope/calibration/encoder.hpp"

using namespace stiffscope::calibration;

// Table 3.5 of the thesis: Wc -> joint limits with l_i = 65 mm.
TEST(EncoderCalibration, ReproducesThesisTable35JointLimits) {
  struct Row { double wp_mm, wm_mm, tp_deg, tm_deg; };
  const Row rows[] = {{60.98, 61.01, 69.74, 69.82}, {60.11, 60.44, 67.63, 68.41}, {61.13, 61.21, 70.12, 70.33}};
  for (const auto& r : rows) {
    EncoderAxisRun run{r.wp_mm * 1e-3, r.wm_mm * 1e-3, 0, 800, 1600, 0.065};
    auto c = calibrate_encoder_axis(run, "axis");
    EXPECT_NEAR(c.theta_plus_rad * 180 / M_PI, r.tp_deg, 0.01);
    EXPECT_NEAR(c.theta_minus_rad * 180 / M_PI, r.tm_deg, 0.01);
  }
}

// Table 3.6 pulses with eq 3.64/3.65: the limits map back to the joint limits.
TEST(EncoderCalibration, GainMapsPulseRangeOntoJointRange) {
  EncoderAxisRun run{60.98e-3, 61.01e-3, 6.8, 795.1, 1600.1, 0.065};
  auto c = calibrate_encoder_axis(run, "encoder 1");
  EXPECT_NEAR(c.pulse_range, 1593.3, 1e-9);
  EXPECT_NEAR(c.angle_rad(run.pulses_max) - c.angle_rad(run.pulses_min), c.theta_plus_rad + c.theta_minus_rad, 1e-12);
  EXPECT_NEAR(c.angle_rad(795.1), 0.0, 1e-15);
}

TEST(EncoderCalibration, RejectsLimitBeyondCrank) {
  EncoderAxisRun run{66e-3, 61e-3, 0, 800, 1600, 0.065};
  try {
    calibrate_encoder_axis(run, "encoder 2");
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("wc_plus"), std::string::npos);
  }
  EncoderAxisRun empty{60e-3, 61e-3, 10, 800, 10, 0.065};
  EXPECT_THROW(calibrate_encoder_axis(empty, "encoder 3"), std::invalid_argument);
}
