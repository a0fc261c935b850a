#include <gtest/gtest.h>

#include <cmath>

#include <nlohmann/json.hpp>

#include "common/refusal.hpp"
#include "stiffscope/calibration/encoder.hpp"
#include "stiffscope/calibration/encoder_fit.hpp"

using namespace stiffscope;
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

// Table 3.5 exactly as printed: the thesis truncates asin(Wc / 65 mm) to two decimals (70.129 -> 70.12, 70.338 ->
// 70.33; rounding would print 70.13 and 70.34).
TEST(EncoderCalibration, Table35IsAsinTruncatedToTwoDecimals) {
  struct Row { double wc_mm, printed_deg; };
  const Row rows[] = {{60.98, 69.74}, {61.01, 69.82}, {60.11, 67.63}, {60.44, 68.41}, {61.13, 70.12}, {61.21, 70.33}};
  for (const auto& r : rows) {
    EncoderAxisRun run{r.wc_mm * 1e-3, 30e-3, 0, 800, 1600, 0.065};
    const double deg = calibrate_encoder_axis(run, "axis").theta_plus_rad * 180 / M_PI;
    EXPECT_DOUBLE_EQ(std::floor(deg * 100) / 100, r.printed_deg) << r.wc_mm;
  }
}

// Table 3.6 with eq 3.64: the pulse ranges, the gains and the counts per turn they imply against the encoders'
// nominal 4096. By hand from the printed numbers (theta in Table 3.5's printed degrees): K = (theta+ + theta-) / Sr,
// counts per turn = 360 deg / K:
//   axis 1: 139.56 deg / 1593.3 = 0.087592 deg/count -> 4109.97 (+0.34 %)
//   axis 2: 136.04 deg / 1595.8 = 0.085249 deg/count -> 4222.93 (+3.10 %)
//   axis 3: 140.45 deg / 1593.9 = 0.088117 deg/count -> 4085.47 (-0.26 %)
// From Table 3.5's Wc (the degrees untruncated) and Pmax - Pmin (axis 2: 1595.85, which the table prints as 1595.8):
// 0.0875944 / 0.0852489 / 0.0881278 deg/count, 4109.85 / 4222.93 / 4084.98 counts per turn.
// The third point (Pmid) does not sit where the gain and the limits put theta = 0: K (Pmax - Pmid) - theta+ is
// 0.770, 2.611 and 0.073 deg (identically K (Pmin - Pmid) + theta-), i.e. 8.8, 30.6 and 0.8 counts, or 0.87, 2.96
// and 0.08 mm at the wrist near the mid position.
TEST(EncoderCalibration, ReproducesThesisTable36GainsAndCountsPerTurn) {
  struct Row {
    double wp_mm, wm_mm, pmin, pmid, pmax, printed_range, hand_gain_deg, hand_counts_per_turn, gain_deg,
        counts_per_turn, mismatch_deg;
  };
  const Row rows[] = {{60.98, 61.01, 6.8, 795.1, 1600.1, 1593.3, 0.087592, 4109.97, 0.0875944, 4109.85, 0.770},
                      {60.11, 60.44, -4.25, 767.6, 1591.6, 1595.8, 0.085249, 4222.93, 0.0852489, 4222.93, 2.611},
                      {61.13, 61.21, 0.8, 798.1, 1594.7, 1593.9, 0.088117, 4085.47, 0.0881278, 4084.98, 0.073}};
  const analysis::DeviceModel device = analysis::load_device(analysis::default_device_path());
  std::array<EncoderAxisRun, 3> in;
  for (int i = 0; i < 3; ++i) in[i] = {rows[i].wp_mm * 1e-3, rows[i].wm_mm * 1e-3, rows[i].pmin, rows[i].pmid, rows[i].pmax, 0.065};
  const ThesisMethodResult t = thesis_method(in, device);
  for (int i = 0; i < 3; ++i) {
    SCOPED_TRACE("encoder " + std::to_string(i + 1));
    const auto& a = t.axes[i];
    EXPECT_DOUBLE_EQ(a.pulse_range, rows[i].pmax - rows[i].pmin);
    EXPECT_NEAR(a.pulse_range, rows[i].printed_range, 0.05 + 1e-9);
    EXPECT_NEAR(a.gain_rad_per_pulse * 180 / M_PI, rows[i].gain_deg, 1e-6 * rows[i].gain_deg);
    EXPECT_NEAR(a.counts_per_turn(), rows[i].counts_per_turn, 0.01);
    // Against the hand values from the printed degrees and ranges (the truncation to 0.01 deg moves theta+ + theta- by
    // up to 0.017 deg, 1.2e-4 of it).
    EXPECT_NEAR(a.gain_rad_per_pulse * 180 / M_PI, rows[i].hand_gain_deg, 1.5e-4 * rows[i].hand_gain_deg);
    EXPECT_NEAR(a.counts_per_turn(), rows[i].hand_counts_per_turn, 0.6);
    EXPECT_NEAR(t.limit_mismatch_plus_rad[i] * 180 / M_PI, rows[i].mismatch_deg, 0.001);
    EXPECT_NEAR(t.limit_mismatch_minus_rad[i], t.limit_mismatch_plus_rad[i], 1e-12);
    // eq 3.65 in the calibration: theta = K (P - Pmid), so the mid pulse is theta = 0 and W = S - E.
    EXPECT_NEAR(t.calibration.axes[i].angle_rad(rows[i].pmid), 0, 1e-12);
    EXPECT_NEAR(t.calibration.axes[i].wrist_m(rows[i].pmid), device.geometry.s_m[i] - device.geometry.platform_offset_e_m, 1e-12);
  }
}

// The calibration file: written, read back, and refused with one sentence naming the field.
TEST(EncoderCalibration, CalibrationFileRoundTripAndRefusals) {
  EncoderCalibration c;
  c.method = "least-squares";
  for (int i = 0; i < 3; ++i) c.axes[i] = {1.53e-3 * (1 + 0.01 * i), -1.2 + 0.1 * i, 0.065 + 1e-4 * i, 0.22 + 1e-3 * i};
  c.axes_in_device.col(1) = Eigen::Vector3d(1e-3, 1, 0).normalized();
  const nlohmann::json j = to_json(c);
  const EncoderCalibration back = encoder_calibration_from_json(j, "cal.json");
  for (int i = 0; i < 3; ++i) {
    EXPECT_DOUBLE_EQ(back.axes[i].gain_rad_per_count, c.axes[i].gain_rad_per_count);
    EXPECT_DOUBLE_EQ(back.axes[i].offset_rad, c.axes[i].offset_rad);
    EXPECT_NEAR(back.axes[i].crank_length_m, c.axes[i].crank_length_m, 1e-15);
    EXPECT_NEAR(back.axes[i].s_minus_e_m, c.axes[i].s_minus_e_m, 1e-15);
  }
  EXPECT_TRUE(back.axes_in_device.isApprox(c.axes_in_device, 1e-15));
  auto refusal = [](const nlohmann::json& bad) { return test::refusal_of([&] { encoder_calibration_from_json(bad, "cal.json"); }); };
  nlohmann::json bad = j;
  bad["axes"][1].erase("crank_length_mm");
  bad["axes"][1]["crank_length_m"] = 0.065;
  EXPECT_EQ(refusal(bad), "encoder calibration cal.json: axes[1].crank_length_m is not a field of the format (units are "
                          "part of the names: crank_length_mm, s_minus_e_mm).");
  bad = j;
  bad["axes"][2]["crank_length_mm"] = 0.065;  // metres under a mm key
  EXPECT_NE(refusal(bad).find("axes[2].crank_length_mm must be 1-1000 mm"), std::string::npos);
  bad = j;
  bad["axes"][0]["gain_rad_per_count"] = 0.0879;  // degrees per count
  EXPECT_NE(refusal(bad).find("axes[0].gain_rad_per_count must be in (0, 0.05]"), std::string::npos);
  bad = j;
  bad["format"] = "stiffscope-encoder-calibration-2";
  EXPECT_NE(refusal(bad).find("format is \"stiffscope-encoder-calibration-2\""), std::string::npos);
  // The result of `stiffscope encoders --json` is read through its "calibration" member.
  EXPECT_NO_THROW(encoder_calibration_from_json(nlohmann::json{{"calibration", j}}, "result.json"));
}
