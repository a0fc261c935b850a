// The acceptance test (calibration/verify.hpp, twin/verify_twin.hpp) against an independent truth.
// Synthetic positions with known noise: a true rig passes with its scale error within its own u of 0; a 0.1 % stereo
// scale fails naming it. On the twin (the plate moved by the device over a 100 mm cube, rendered, detected): the true
// rig passes and its measured lengths agree with the twin's true lengths within the u it states; a rig file whose
// baseline is 0.1 % long, a camera tilted by 0.2 mrad since calibration and a target file whose circle spacing is
// 0.1 % wide each fail with their own cause, told apart by physics (see verify.hpp).
#include <gtest/gtest.h>

#include <random>

#include "stiffscope/analysis/device.hpp"
#include "stiffscope/calibration/verify.hpp"
#include "stiffscope/twin/verify_twin.hpp"

namespace verify_test {

using namespace stiffscope::calibration;

// 15 positions on a 100 mm cube about 0.5 m in front of the rig, measured with `scale` and 0.5 um of noise per
// component, predicted with 10 um (the encoders' counts).
std::vector<VerifyPosition> positions(double scale, uint32_t seed) {
  std::mt19937 g(seed);
  std::normal_distribution<double> n(0, 1);
  stiffscope::twin::TwinVerifyOptions o;
  o.centre_m = {0, 0, 0.5};
  std::vector<VerifyPosition> out;
  for (const Eigen::Vector3d& t : stiffscope::twin::verify_wrist_positions(o)) {
    VerifyPosition p;
    p.predicted_m = t + 10e-6 * Eigen::Vector3d(n(g), n(g), n(g));
    p.predicted_cov_m2 = Eigen::Matrix3d::Identity() * 1e-10;
    p.measured_m = scale * t + 0.5e-6 * Eigen::Vector3d(n(g), n(g), n(g));
    p.measured_cov_m2 = Eigen::Matrix3d::Identity() * 0.25e-12;
    p.measured_R = stiffscope::vision::rotation_from_vector(20e-6 * Eigen::Vector3d(n(g), n(g), n(g)));
    p.rotation_cov_rad2 = Eigen::Matrix3d::Identity() * 4e-10;
    out.push_back(p);
  }
  return out;
}

TEST(VerifyPositions, ATrueRigPassesWithItsScaleErrorWithinItsUncertainty) {
  const VerifyResult r = verify_positions(positions(1.0, 3), VerifyLimits{}, Eigen::Vector3d::UnitZ());
  std::printf("synthetic true rig: length error max %.2f +- %.2f um, RMS %.2f um, scale %.1f +- %.1f ppm\n", r.max_length_error_m.value * 1e6,
              r.max_length_error_m.sigma * 1e6, r.rms_length_error_m * 1e6, r.scale_error_ppm.value, r.scale_error_ppm.sigma);
  EXPECT_TRUE(r.pass) << (r.causes.empty() ? "" : r.causes[0]);
  EXPECT_EQ(r.positions, 15);
  EXPECT_EQ(r.moves, 21);
  // the scale's u from the covariances: 14 um per position over lengths of ~50-87 mm from the centre: tens of ppm
  EXPECT_GT(r.scale_error_ppm.sigma, 10);
  EXPECT_LT(r.scale_error_ppm.sigma, 200);
  EXPECT_LT(std::abs(r.scale_error_ppm.value), 3 * r.scale_error_ppm.sigma);
  // chi2 of the positions' fit near its dof: the stated covariances are the noise's
  EXPECT_NEAR(r.positions_chi2 / r.positions_dof, 1.0, 0.6);
}

TEST(VerifyPositions, AStereoScaleOfATenthOfAPercentFailsNamingTheScale) {
  const VerifyResult r = verify_positions(positions(1.001, 4), VerifyLimits{}, Eigen::Vector3d::UnitZ());
  EXPECT_FALSE(r.pass);
  EXPECT_NEAR(r.scale_error_ppm.value, 1000, 3 * r.scale_error_ppm.sigma);
  EXPECT_NEAR(r.along_minus_across_ppm.value, 0, 3 * r.along_minus_across_ppm.sigma);
  ASSERT_FALSE(r.causes.empty());
  EXPECT_NE(r.causes[0].find("stereo scale"), std::string::npos) << r.causes[0];
}

TEST(VerifyPositions, RefusesUnusableLimitsAndPositionsNamingTheField) {
  VerifyLimits l;
  l.max_length_error_m = 0.0;
  try {
    verify_positions(positions(1.0, 6), l, Eigen::Vector3d::UnitZ());
    FAIL() << "no throw";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("max_length_error_m"), std::string::npos) << e.what();
  }
  auto p = positions(1.0, 7);
  p[3].predicted_m = p[0].predicted_m;
  EXPECT_THROW(verify_positions(p, VerifyLimits{}, Eigen::Vector3d::UnitZ()), std::invalid_argument);
  p = positions(1.0, 7);
  p.resize(3);
  EXPECT_THROW(verify_positions(p, VerifyLimits{}, Eigen::Vector3d::UnitZ()), std::invalid_argument);
}

TEST(VerifyPositions, LimitsComeFromTheCommandLineElseTheRigFile) {
  stiffscope::vision::StereoRig rig = stiffscope::vision::load_default_sim_rig();
  EXPECT_FALSE(verify_limits_of(rig, {}).max_length_error_m);
  rig.verify_limits = stiffscope::vision::RigVerifyLimits{};
  rig.verify_limits->max_length_error_um = 120;
  rig.verify_limits->max_scale_error_ppm = 300;
  VerifyLimits given;
  given.max_scale_error_ppm = 50;
  const VerifyLimits l = verify_limits_of(rig, given);
  EXPECT_DOUBLE_EQ(*l.max_length_error_m, 120e-6);  // the rig file's, in SI
  EXPECT_DOUBLE_EQ(*l.max_scale_error_ppm, 50);     // the command line wins
  EXPECT_FALSE(l.max_rotation_rad);                 // neither: 4 u
}

}  // namespace verify_test

namespace verify_twin_test {

using namespace stiffscope;
namespace cal = stiffscope::calibration;

twin::TwinVerifyCaptures twin_captures(const vision::StereoRig& truth) {
  twin::TwinVerifyOptions o;
  o.render.illumination_gradient = {0.08, -0.05};
  o.threads = 2;
  return twin::twin_verify_captures(analysis::load_device(analysis::default_device_path()), truth, vision::hiphad_four_circle_target(), o);
}

// The simulated rig with its right camera turned by `rotation_rad` (a rotation vector in that camera's frame) since
// calibration: the truth the moved-camera tests render through, while the rig file still says where it was.
vision::StereoRig right_camera_turned(const Eigen::Vector3d& rotation_rad) {
  vision::StereoRig moved = vision::load_default_sim_rig();
  const Eigen::Matrix3d turn = vision::rotation_from_vector(rotation_rad);
  moved.cameras[1].cam_from_rig.R = turn * moved.cameras[1].cam_from_rig.R;
  moved.cameras[1].cam_from_rig.t_m = turn * moved.cameras[1].cam_from_rig.t_m;
  return moved;
}

// The true rig's captures, shared by the tests that judge other files against them.
const twin::TwinVerifyCaptures& true_captures() {
  static const twin::TwinVerifyCaptures c = twin_captures(vision::load_default_sim_rig());
  return c;
}

void print(const char* what, const cal::VerifyResult& r) {
  std::printf("%s: length error max %.2f +- %.2f um (limit %.2f), RMS %.2f um; moves' scale %.0f +- %.0f ppm, along-across %.0f +- %.0f ppm, "
              "direction %.4f +- %.4f mrad, rotation %.4f +- %.4f mrad; circles' scale %.0f +- %.0f ppm, %.1f +- %.1f ppm per 100 mm of depth, "
              "max %.2f +- %.2f um; rays %.4f px (detector %.4f px); %s\n",
              what, r.max_length_error_m.value * 1e6, r.max_length_error_m.sigma * 1e6, r.max_length_error_m.limit * 1e6,
              r.rms_length_error_m * 1e6, r.scale_error_ppm.value, r.scale_error_ppm.sigma, r.along_minus_across_ppm.value,
              r.along_minus_across_ppm.sigma, r.direction_error_rad.value * 1e3, r.direction_error_rad.sigma * 1e3,
              r.max_rotation_rad.value * 1e3, r.max_rotation_rad.sigma * 1e3, r.artefact_scale_ppm.value, r.artefact_scale_ppm.sigma,
              r.artefact_depth_slope_ppm.value, r.artefact_depth_slope_ppm.sigma, r.max_artefact_error_m.value * 1e6, r.max_artefact_error_m.sigma * 1e6, r.ray_residual_px.value, r.ray_residual_px.sigma,
              r.pass ? "PASS" : r.causes[0].c_str());
}

TEST(VerifyOnTheTwin, TheTrueRigPassesAndItsLengthsAgreeWithTheTruthWithinTheirStatedUncertainty) {
  const vision::StereoRig rig = vision::load_default_sim_rig();
  const vision::Target tgt = vision::hiphad_four_circle_target();
  const auto& tc = true_captures();
  const cal::VerifyResult r = cal::verify_captures(rig, tgt, tc.captures, {});
  print("twin, true rig", r);
  EXPECT_TRUE(r.pass) << (r.causes.empty() ? "" : r.causes[0]);
  EXPECT_EQ(r.positions, 15);
  EXPECT_EQ(r.moves, 21);
  EXPECT_EQ(r.distances, 90);
  // Against the twin's truth: each move's stereo-measured length minus its true length, in units of the stereo part
  // of the u the test states (the measured positions' covariances alone; the encoders are not in this comparison).
  std::vector<cal::PlatePose> poses;
  for (const auto& c : tc.captures) poses.push_back(cal::estimate_plate_pose(rig, tgt, c.detections));
  double sum_z2 = 0, worst_um = 0;
  for (const auto& [a, b] : r.move_pairs) {
    const Eigen::Vector3d truth = tc.true_wrist_m[b] - tc.true_wrist_m[a];
    const Eigen::Vector3d meas = poses[b].rig_from_plate.t_m - poses[a].rig_from_plate.t_m;
    const Eigen::Vector3d n = meas.normalized();
    const Eigen::Matrix3d cov = poses[a].covariance_pixels.bottomRightCorner<3, 3>() + poses[b].covariance_pixels.bottomRightCorner<3, 3>();
    const double e = meas.norm() - truth.norm(), u = std::sqrt(n.dot(cov * n));
    sum_z2 += e * e / (u * u);
    worst_um = std::max(worst_um, std::abs(e) * 1e6);
    EXPECT_LT(std::abs(e), 4 * u) << "move " << a << " -> " << b << ": " << e * 1e6 << " um against u " << u * 1e6 << " um";
  }
  const double rms_z = std::sqrt(sum_z2 / r.moves);
  std::printf("twin, true rig against the truth: worst |measured - true length| %.2f um, RMS of (error / stated u) %.2f\n", worst_um, rms_z);
  EXPECT_LT(rms_z, 2.0);
  // The encoders' stated covariance against the truth: chi2 of (encoder W_r - true W_r) over the positions.
  double enc_chi2 = 0, enc_worst_um = 0;
  for (size_t k = 0; k < tc.captures.size(); ++k) {
    const Eigen::Vector3d e = tc.captures[k].encoder_wrist_m - tc.true_wrist_m[k];
    enc_chi2 += e.dot(tc.captures[k].encoder_cov_m2.inverse() * e);
    enc_worst_um = std::max(enc_worst_um, e.cwiseAbs().maxCoeff() * 1e6);
  }
  const int enc_dof = 3 * static_cast<int>(tc.captures.size());
  std::printf("twin, encoders against the truth: chi2 %.1f for %d dof, worst axis error %.1f um\n", enc_chi2, enc_dof, enc_worst_um);
  EXPECT_LT(enc_chi2, enc_dof + 4 * std::sqrt(2.0 * enc_dof));
  // The reported length errors (against the encoders) within the u they state, which the encoders' counts dominate.
  for (size_t m = 0; m < r.length_error_m.size(); ++m) EXPECT_LT(std::abs(r.length_error_m[m]), 4 * r.length_sigma_m[m]);
  EXPECT_LT(std::abs(r.artefact_scale_ppm.value), 3 * r.artefact_scale_ppm.sigma + 1);
}

bool has(const cal::VerifyResult& r, const std::string& words) {
  return !r.causes.empty() && r.causes[0].find(words) != std::string::npos;
}

TEST(VerifyOnTheTwin, ABaselineOffByATenthOfAPercentFailsNamingTheStereoScale) {
  vision::StereoRig rig = vision::load_default_sim_rig();
  rig.cameras[1].cam_from_rig.t_m *= 1.001;
  const cal::VerifyResult r = cal::verify_captures(rig, vision::hiphad_four_circle_target(), true_captures().captures, {});
  print("twin, baseline 0.1 % long", r);
  EXPECT_FALSE(r.pass);
  EXPECT_TRUE(has(r, "stereo scale")) << (r.causes.empty() ? "" : r.causes[0]);
  // a similarity about camera 0: both artefacts read 1000 ppm long, the rays still meet
  EXPECT_NEAR(r.scale_error_ppm.value, 1000, 4 * r.scale_error_ppm.sigma);
  EXPECT_NEAR(r.artefact_scale_ppm.value, 1000, 4 * r.artefact_scale_ppm.sigma + 20);
  EXPECT_FALSE(r.ray_residual_px.exceeded);
  EXPECT_FALSE(r.artefact_depth_slope_ppm.exceeded);  // alike at every depth
  // The same rig file stating a calibration that knows its baseline only to 0.15 % (right.tx_m sd 0.41 mm): the
  // figures' u follow the stated uncertainty, so the 0.1 % is within it and the scale figures pass.
  vision::StereoRig loose = rig;
  loose.covariance = Eigen::MatrixXd::Zero(rig.parameter_count(), rig.parameter_count());
  const int tx = rig.pose_offset(1) + 3;
  loose.covariance(tx, tx) = std::pow(0.0015 * 275e-3, 2);
  const cal::VerifyResult l = cal::verify_captures(loose, vision::hiphad_four_circle_target(), true_captures().captures, {});
  print("twin, baseline 0.1 % long, stated sd 0.15 %", l);
  EXPECT_GT(l.artefact_scale_ppm.sigma, 500);
  EXPECT_GT(l.scale_error_ppm.sigma, 500);
  EXPECT_FALSE(l.artefact_scale_ppm.exceeded);
  EXPECT_FALSE(l.scale_error_ppm.exceeded);
}

TEST(VerifyOnTheTwin, ATargetFileWhoseSpacingIsATenthOfAPercentWideFailsNamingTheTargetFile) {
  vision::Target wide = vision::hiphad_four_circle_target();
  for (auto& c : wide.circles) c.center_m *= 1.001;
  const cal::VerifyResult r = cal::verify_captures(vision::load_default_sim_rig(), wide, true_captures().captures, {});
  print("twin, target spacing 0.1 % wide", r);
  EXPECT_FALSE(r.pass);
  EXPECT_TRUE(has(r, "target file's circle spacing")) << (r.causes.empty() ? "" : r.causes[0]);
  // the circles read 1000 ppm short of the file's; the moves, through the same poses, do not see the spacing
  EXPECT_NEAR(r.artefact_scale_ppm.value, -1000 / 1.001, 4 * r.artefact_scale_ppm.sigma + 20);
  EXPECT_FALSE(r.scale_error_ppm.exceeded);
}

TEST(VerifyOnTheTwin, ACameraTiltedByTwoTenthsOfAMilliradianFailsNamingTheMovedCamera) {
  // The twin's right camera turned by 0.2 mrad about its x axis since calibration; the rig file still says where it was.
  const vision::StereoRig moved = right_camera_turned({0.2e-3, 0, 0});
  const cal::VerifyResult r = cal::verify_captures(vision::load_default_sim_rig(), vision::hiphad_four_circle_target(),
                                                   twin_captures(moved).captures, {});
  print("twin, right camera tilted 0.2 mrad", r);
  EXPECT_FALSE(r.pass);
  EXPECT_TRUE(has(r, "camera has moved")) << (r.causes.empty() ? "" : r.causes[0]);
  EXPECT_TRUE(r.ray_residual_px.exceeded);
}

}  // namespace verify_twin_test

namespace verify_twin_pan_test {

using namespace stiffscope;
namespace cal = stiffscope::calibration;

// The right camera turned by 0.2 mrad about its own y axis (nearly the normal of the epipolar plane: the convergence).
// The rays barely miss (the turn is in their plane); it is a disparity offset, depth z read as z / (1 + z eps / b), so
// the circles' scale changes with depth by eps x 100 mm / b per 100 mm (closed form for parallel cameras: 70 ppm),
// where a baseline error scales them alike at every depth.
TEST(VerifyOnTheTwin, ACameraTurnedInTheBaselinesPlaneFailsNamingTheConvergenceByTheScaleChangingWithDepth) {
  const vision::StereoRig moved = verify_twin_test::right_camera_turned({0, 0.2e-3, 0});
  const cal::VerifyResult r = cal::verify_captures(vision::load_default_sim_rig(), vision::hiphad_four_circle_target(),
                                                   verify_twin_test::twin_captures(moved).captures, {});
  verify_twin_test::print("twin, right camera panned 0.2 mrad", r);
  EXPECT_FALSE(r.pass);
  EXPECT_TRUE(verify_twin_test::has(r, "turned in the plane of the baseline")) << (r.causes.empty() ? "" : r.causes[0]);
  EXPECT_FALSE(r.ray_residual_px.exceeded);
  const double closed_form_ppm = 0.2e-3 * 0.1 / 0.2847 * 1e6;
  EXPECT_NEAR(std::abs(r.artefact_depth_slope_ppm.value), closed_form_ppm, 3 * r.artefact_depth_slope_ppm.sigma);
}

// Turned about its optical axis (roll) by 0.2 mrad: the image turns about its centre, the plate ~100-300 px off it
// moves across the epipolar lines by 0.02-0.06 px, and the rays miss.
TEST(VerifyOnTheTwin, ACameraRolledByTwoTenthsOfAMilliradianFailsNamingTheMovedCamera) {
  const vision::StereoRig moved = verify_twin_test::right_camera_turned({0, 0, 0.2e-3});
  const cal::VerifyResult r = cal::verify_captures(vision::load_default_sim_rig(), vision::hiphad_four_circle_target(),
                                                   verify_twin_test::twin_captures(moved).captures, {});
  verify_twin_test::print("twin, right camera rolled 0.2 mrad", r);
  EXPECT_FALSE(r.pass);
  EXPECT_TRUE(verify_twin_test::has(r, "camera has moved")) << (r.causes.empty() ? "" : r.causes[0]);
}

}  // namespace verify_twin_pan_test
