// The least-squares encoder calibration and the device axes on simulated sweeps of the twin, against its truth (the
// chosen encoder errors, config/rig_sim.yaml's device axes) and against the thesis's method on the same run.
#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <cmath>
#include <cstdio>

#include "stiffscope/calibration/encoder_fit.hpp"
#include "stiffscope/calibration/encoder_report.hpp"
#include "stiffscope/twin/encoder_sim.hpp"

using namespace stiffscope;
using namespace stiffscope::calibration;
using namespace stiffscope::twin;

namespace {

const analysis::DeviceModel& device() {
  static const analysis::DeviceModel d = analysis::load_device(analysis::default_device_path());
  return d;
}
const vision::StereoRig& rig() {
  static const vision::StereoRig r = vision::load_default_sim_rig();
  return r;
}

// RMS over rows of |calibration's wrist - true wrist| (device frame): what the operator sees, counts' quantisation
// included.
double wrist_rms_vs_truth(const SimulatedSweep& s, const std::vector<size_t>& rows, const EncoderCalibration& c) {
  double sq = 0;
  for (size_t k : rows) sq += (c.wrist_m(s.run.rows[k].counts) - s.truth[k].wrist_m).squaredNorm();
  return std::sqrt(sq / rows.size());
}

// RMS over rows of |calibration's wrist - the true calibration's wrist| at the rows' counts: the error of the map
// itself, without the quantisation.
double map_rms_vs_truth(const SimulatedSweep& s, const std::vector<size_t>& rows, const EncoderCalibration& c) {
  double sq = 0;
  for (size_t k : rows)
    sq += (c.wrist_m(s.run.rows[k].counts) - s.true_calibration.wrist_m(s.run.rows[k].counts)).squaredNorm();
  return std::sqrt(sq / rows.size());
}

// Mahalanobis distance squared of the fitted device_from_rig from the truth, under the fit's covariance.
double axes_chi2(const DeviceAxesResult& d, const vision::DeviceAxes& truth) {
  const Eigen::Matrix<double, 6, 1> e = d.axes.device_from_rig.to_vector() - truth.device_from_rig.to_vector();
  return e.dot(d.axes.covariance.ldlt().solve(e));
}

std::vector<size_t> all_rows(const EncoderRun& run) {
  std::vector<size_t> r(run.rows.size());
  for (size_t k = 0; k < r.size(); ++k) r[k] = k;
  return r;
}

// Normalised errors (fit - truth) / sd of gain, offset and crank length of the three axes.
std::vector<double> encoder_z(const EncoderFitResult& f, const EncoderCalibration& truth) {
  std::vector<double> z;
  for (int i = 0; i < 3; ++i) {
    const auto& a = f.axes[i];
    const auto& t = truth.axes[i];
    z.push_back((a.model.gain_rad_per_count - t.gain_rad_per_count) / a.gain_sd);
    z.push_back((a.model.offset_rad - t.offset_rad) / a.offset_sd);
    z.push_back((a.model.crank_length_m - t.crank_length_m) / a.crank_length_sd_m);
  }
  return z;
}

double sd_of(const std::vector<double>& v) {
  double s = 0;
  for (double x : v) s += x * x;
  return std::sqrt(s / v.size());
}

}  // namespace

// Issue 9 "What must be shown": on a simulated sweep with a known gain and offset error the least-squares method's
// held-out wrist error is at most half the thesis method's. The twin's errors (EncoderSweepSpec defaults, chosen):
// gain +0.5 / -0.8 / +0.3 %, offset +12 / -20 / +8 mrad, crank lengths 65.08 / 64.91 / 65.05 mm (the thesis's method
// assumes 65), set-square 1-2 mrad from theta = 0, 0.01 px image noise, integer counts.
TEST(EncoderFit, LeastSquaresHalvesTheThesisMethodsHeldOutError) {
  const SimulatedSweep s = simulate_sweep(device(), rig(), EncoderSweepSpec{});
  const EncoderReport r = calibrate_encoders(s.run, device(), rig(), EncoderReportOptions{});
  ASSERT_TRUE(r.thesis.has_value());
  ASSERT_GE(r.split.held_out.size(), 30u);
  const double thesis = wrist_rms_vs_truth(s, r.split.held_out, r.thesis->calibration);
  const double lsq = wrist_rms_vs_truth(s, r.split.held_out, r.least_squares.calibration);
  const double thesis_map = map_rms_vs_truth(s, r.split.held_out, r.thesis->calibration);
  const double lsq_map = map_rms_vs_truth(s, r.split.held_out, r.least_squares.calibration);
  std::printf("held-out rows %zu, wrist RMS against the twin's truth: thesis %.4f mm, least squares %.4f mm (ratio %.3f)\n",
              r.split.held_out.size(), thesis * 1e3, lsq * 1e3, lsq / thesis);
  std::printf("the maps without quantisation: thesis %.4f mm, least squares %.4f mm\n", thesis_map * 1e3, lsq_map * 1e3);
  std::printf("against the cameras (no truth): thesis %.4f mm, least squares %.4f mm; fit RMS %.4f mm, chi2/dof %.3f\n",
              r.held_out_thesis.rms_m * 1e3, r.held_out_least_squares.rms_m * 1e3, r.least_squares.rms_m * 1e3,
              r.least_squares.chi2_per_dof);
  for (int i = 0; i < 3; ++i)
    std::printf("axis %d counts per turn: truth %.2f, least squares %.2f +- %.2f, thesis %.2f\n", i + 1,
                s.true_calibration.axes[i].counts_per_turn(), r.least_squares.axes[i].model.counts_per_turn(),
                r.least_squares.axes[i].counts_per_turn_sd, r.thesis->axes[i].counts_per_turn());
  EXPECT_LE(lsq, 0.5 * thesis);
  EXPECT_LE(r.held_out_least_squares.rms_m, 0.5 * r.held_out_thesis.rms_m);
  // The camera-based figure (all a lab has) agrees with the truth-based one.
  EXPECT_NEAR(r.held_out_least_squares.rms_m, lsq, 0.2 * lsq);
  EXPECT_NEAR(r.held_out_thesis.rms_m, thesis, 0.2 * thesis);
  // The fit's weights (camera covariance + a count's quantisation) are honest.
  EXPECT_GT(r.least_squares.chi2_per_dof, 0.75);
  EXPECT_LT(r.least_squares.chi2_per_dof, 1.3);
}

// Gain, offset and crank length of every axis and the device axes against the twin's truth, over 20 simulated runs:
// the normalised errors have an sd near 1 (the covariance is honest), and device_from_rig's chi2 (6 dof) averages ~6.
TEST(EncoderFit, RecoversTheTwinsEncodersAndAxesWithinTheirUncertainty) {
  std::vector<double> z, chi2;
  for (int seed = 1; seed <= 20; ++seed) {
    EncoderSweepSpec spec;
    spec.seed = seed;
    const SimulatedSweep s = simulate_sweep(device(), rig(), spec);
    const EncoderFitResult f = fit_encoders(s.run, all_rows(s.run), thesis_method(s.run, device()).calibration, device(),
                                            {std::nullopt, rig().plate->wrist_from_plate_m});
    for (double v : encoder_z(f, s.true_calibration)) z.push_back(v);
    chi2.push_back(axes_chi2(f.device, s.true_axes));
  }
  double mean_chi2 = 0;
  for (double c : chi2) mean_chi2 += c / chi2.size();
  std::printf("encoder parameters: sd of the normalised errors %.3f over %zu; device axes: mean chi2 %.2f (6 dof)\n",
              sd_of(z), z.size(), mean_chi2);
  EXPECT_GT(sd_of(z), 0.75);
  EXPECT_LT(sd_of(z), 1.3);
  EXPECT_GT(mean_chi2, 6 * 0.6);
  EXPECT_LT(mean_chi2, 6 * 1.5);
}

void print_axes(const char* what, const DeviceAxesResult& d, const vision::DeviceAxes& truth) {
  const Eigen::Matrix<double, 6, 1> e = d.axes.device_from_rig.to_vector() - truth.device_from_rig.to_vector();
  std::printf("%s: rotation error (%.4f %.4f %.4f) mrad, sd (%.4f %.4f %.4f); translation error (%.4f %.4f %.4f) mm, "
              "sd (%.4f %.4f %.4f); chi2 %.2f; non-orthogonality (%.3f %.3f %.3f) +- (%.3f %.3f %.3f) mrad; fit RMS "
              "%.4f mm\n",
              what, e[0] * 1e3, e[1] * 1e3, e[2] * 1e3, d.rotation_sd_rad[0] * 1e3, d.rotation_sd_rad[1] * 1e3,
              d.rotation_sd_rad[2] * 1e3, e[3] * 1e3, e[4] * 1e3, e[5] * 1e3, d.translation_sd_m[0] * 1e3,
              d.translation_sd_m[1] * 1e3, d.translation_sd_m[2] * 1e3, axes_chi2(d, truth), d.non_orthogonality_rad[0] * 1e3,
              d.non_orthogonality_rad[1] * 1e3, d.non_orthogonality_rad[2] * 1e3, d.non_orthogonality_sd_rad[0] * 1e3,
              d.non_orthogonality_sd_rad[1] * 1e3, d.non_orthogonality_sd_rad[2] * 1e3, d.axes.fit_rms_m * 1e3);
}

// The rotation part of axes_chi2 (3 dof).
double rotation_chi2(const DeviceAxesResult& d, const vision::DeviceAxes& truth) {
  const Eigen::Vector3d e = d.axes.device_from_rig.rotation_vector() - truth.device_from_rig.rotation_vector();
  return e.dot(d.axes.covariance.topLeftCorner<3, 3>().ldlt().solve(e));
}

// Issue 9 "What must be shown": the device axes recovered on a simulated sweep against rig_sim.yaml's truth within
// their reported uncertainty; non-orthogonality reported (zero in truth: the twin's axes are orthogonal).
//  - the joint least-squares fit (encoders and axes together): its covariance is the whole chain's;
//  - the linear fit of section 4 with positions from the twin's true encoders: exact inputs, the covariance is the
//    cameras' and the counts' quantisation;
//  - the linear fit with the least-squares calibration: its covariance is conditional on that calibration, so only
//    the rotation (which the calibration's offsets do not move) is held to it; the translation follows the offsets.
TEST(EncoderFit, DeviceAxesMatchTheSimRigWithinTheirUncertainty) {
  const SimulatedSweep s = simulate_sweep(device(), rig(), EncoderSweepSpec{});
  const auto rows = all_rows(s.run);
  const Eigen::Vector3d wp = rig().plate->wrist_from_plate_m;
  const EncoderFitResult f = fit_encoders(s.run, rows, thesis_method(s.run, device()).calibration, device(), {std::nullopt, wp});
  const DeviceAxesResult exact = fit_device_axes(s.run, rows, s.true_calibration, {wp});
  const DeviceAxesResult lin = fit_device_axes(s.run, rows, f.calibration, {wp});
  print_axes("joint fit", f.device, s.true_axes);
  print_axes("linear fit, true encoders", exact, s.true_axes);
  print_axes("linear fit, least-squares encoders", lin, s.true_axes);
  EXPECT_LT(axes_chi2(f.device, s.true_axes), 22.46);  // chi2(6) 99.9 % quantile
  EXPECT_LT(axes_chi2(exact, s.true_axes), 22.46);
  EXPECT_LT(rotation_chi2(lin, s.true_axes), 16.27);   // chi2(3) 99.9 % quantile
  for (const DeviceAxesResult* d : {&f.device, &exact, &lin})
    for (int k = 0; k < 3; ++k) {
      EXPECT_LT(std::abs(d->non_orthogonality_rad[k]), 3.5 * d->non_orthogonality_sd_rad[k]);
      EXPECT_LT(d->non_orthogonality_sd_rad[k], 0.2e-3);  // the sweep pins each right angle to 0.2 mrad or better
    }
  // The linear fit's axis scales: the encoders' lengths agree with the cameras' lengths.
  for (int k = 0; k < 3; ++k) {
    EXPECT_LT(std::abs(exact.axis_scale[k] - 1), 3.5 * exact.axis_scale_sd[k]);
    EXPECT_LT(std::abs(lin.axis_scale[k] - 1), 3.5 * lin.axis_scale_sd[k]);
  }
  // With the thesis's calibration the cameras see its gain errors as axis scales far from 1.
  const DeviceAxesResult thesis = fit_device_axes(s.run, rows, thesis_method(s.run, device()).calibration, {wp});
  std::printf("linear fit, thesis encoders: axis scales %.5f %.5f %.5f (+- %.5f), chi2/dof %.2f\n", thesis.axis_scale[0],
              thesis.axis_scale[1], thesis.axis_scale[2], thesis.axis_scale_sd[0], thesis.chi2_per_dof);
  EXPECT_GT((thesis.axis_scale - Eigen::Vector3d::Ones()).cwiseAbs().maxCoeff(), 10 * thesis.axis_scale_sd.maxCoeff());
}

// Non-orthogonal axes: the twin's platform moves along sheared axes (K = 0.5, -0.3, 0.8 mrad: pairs 1.0, -0.6, 1.6
// mrad from orthogonal, minus the second-order terms). Both fits report the non-orthogonality within its uncertainty,
// and the rig-to-device rotation is still the truth's (the shear is symmetric, so the polar factor is unchanged).
TEST(EncoderFit, NonOrthogonalAxesAreMeasured) {
  EncoderSweepSpec spec;
  spec.axis_shear_rad = Eigen::Vector3d(0.5e-3, -0.3e-3, 0.8e-3);
  const SimulatedSweep s = simulate_sweep(device(), rig(), spec);
  const Eigen::Matrix3d& A = s.true_axes.measured_axes_in_rig;
  const Eigen::Vector3d truth(std::acos(A.col(0).dot(A.col(1))) - M_PI / 2, std::acos(A.col(0).dot(A.col(2))) - M_PI / 2,
                              std::acos(A.col(1).dot(A.col(2))) - M_PI / 2);
  const auto rows = all_rows(s.run);
  const Eigen::Vector3d wp = rig().plate->wrist_from_plate_m;
  const EncoderFitResult f = fit_encoders(s.run, rows, thesis_method(s.run, device()).calibration, device(), {std::nullopt, wp});
  const DeviceAxesResult lin = fit_device_axes(s.run, rows, f.calibration, {wp});  // measures the axes itself
  print_axes("sheared, joint fit", f.device, s.true_axes);
  for (const DeviceAxesResult* d : {&f.device, &lin}) {
    std::printf("non-orthogonality (mrad): truth (%.3f %.3f %.3f), %s (%.3f %.3f %.3f) +- (%.3f %.3f %.3f)\n",
                truth[0] * 1e3, truth[1] * 1e3, truth[2] * 1e3, d == &lin ? "linear" : "joint",
                d->non_orthogonality_rad[0] * 1e3, d->non_orthogonality_rad[1] * 1e3, d->non_orthogonality_rad[2] * 1e3,
                d->non_orthogonality_sd_rad[0] * 1e3, d->non_orthogonality_sd_rad[1] * 1e3,
                d->non_orthogonality_sd_rad[2] * 1e3);
    for (int k = 0; k < 3; ++k)
      EXPECT_LT(std::abs(d->non_orthogonality_rad[k] - truth[k]), 3.5 * d->non_orthogonality_sd_rad[k]) << k;
  }
  EXPECT_LT(axes_chi2(f.device, s.true_axes), 22.46);
  EXPECT_LT(rotation_chi2(lin, s.true_axes), 16.27);
  // The calibration carries the measured axes, so its wrist positions follow the sheared device.
  EXPECT_LT(map_rms_vs_truth(s, rows, f.calibration), 50e-6);
  EncoderCalibration unsheared = f.calibration;
  unsheared.axes_in_device.setIdentity();
  EXPECT_GT(map_rms_vs_truth(s, rows, unsheared), map_rms_vs_truth(s, rows, f.calibration));
}

// With the rig's device axes given (kept), the fit finds S_i - E instead (the twin's are off by +0.3 / -0.2 / +0.5 mm).
TEST(EncoderFit, WithTheRigsAxesKeptTheFitFindsSMinusE) {
  EncoderSweepSpec spec;
  spec.s_minus_e_error_m = Eigen::Vector3d(0.3e-3, -0.2e-3, 0.5e-3);
  const SimulatedSweep s = simulate_sweep(device(), rig(), spec);
  EncoderFitOptions o;
  o.given_axes = rig().device;
  o.wrist_from_plate_m = rig().plate->wrist_from_plate_m;
  const EncoderFitResult f = fit_encoders(s.run, all_rows(s.run), thesis_method(s.run, device()).calibration, device(), o);
  for (int i = 0; i < 3; ++i) {
    const auto& a = f.axes[i];
    ASSERT_TRUE(a.s_minus_e_fitted);
    const double truth = s.true_calibration.axes[i].s_minus_e_m;
    std::printf("axis %d: S - E %.4f +- %.4f mm (truth %.4f)\n", i + 1, a.model.s_minus_e_m * 1e3, a.s_minus_e_sd_m * 1e3,
                truth * 1e3);
    EXPECT_LT(std::abs(a.model.s_minus_e_m - truth), 4 * a.s_minus_e_sd_m);
    EXPECT_LT(a.s_minus_e_sd_m, 0.1e-3);
  }
  EXPECT_TRUE(f.device.axes.device_from_rig.R.isApprox(rig().device->device_from_rig.R, 1e-15));
}

// Without the thesis's rows the fit starts from the nominal gain with each axis's zero count at the middle of its
// counts, and lands on the same solution.
TEST(EncoderFit, StartsWithoutTheThesisRows) {
  EncoderSweepSpec spec;
  spec.thesis_rows = false;
  const SimulatedSweep s = simulate_sweep(device(), rig(), spec);
  const EncoderReport r = calibrate_encoders(s.run, device(), rig(), EncoderReportOptions{});
  EXPECT_FALSE(r.thesis.has_value());
  EXPECT_FALSE(r.thesis_skipped.empty());
  const auto z = encoder_z(r.least_squares, s.true_calibration);
  for (double v : z) EXPECT_LT(std::abs(v), 4);
  EXPECT_LT(axes_chi2(r.least_squares.device, s.true_axes), 22.46);
}

// The fitted axes go into the rig file and come back from it.
TEST(EncoderFit, FittedAxesRoundTripThroughTheRigFile) {
  const SimulatedSweep s = simulate_sweep(device(), rig(), EncoderSweepSpec{});
  const EncoderReport r = calibrate_encoders(s.run, device(), rig(), EncoderReportOptions{});
  const vision::StereoRig out = with_device_axes(rig(), r.least_squares.device);
  const vision::StereoRig back = vision::parse_rig(vision::rig_to_yaml(out), "out.yaml");
  ASSERT_TRUE(back.device.has_value());
  const auto& a = *back.device;
  const auto& b = r.least_squares.device.axes;
  EXPECT_TRUE(a.device_from_rig.R.isApprox(b.device_from_rig.R, 1e-12));
  EXPECT_TRUE(a.device_from_rig.t_m.isApprox(b.device_from_rig.t_m, 1e-12));
  EXPECT_TRUE(a.measured_axes_in_rig.isApprox(b.measured_axes_in_rig, 1e-12));
  EXPECT_NEAR(a.fit_rms_m, b.fit_rms_m, 1e-15);
  EXPECT_TRUE(a.covariance.isApprox(b.covariance, 1e-9));
  EXPECT_EQ(back.cameras.size(), rig().cameras.size());
}

// When the thesis's method cannot run on the run (here the cranks are 70 mm, so a limit lies farther than the 65 mm it
// assumes), the report says why and least squares still calibrates, starting from the nominal gain.
TEST(EncoderFit, AThesisMethodThatFailsDoesNotStopLeastSquares) {
  EncoderSweepSpec spec;
  spec.crank_length_m = Eigen::Vector3d::Constant(0.070);
  spec.stop_plus_rad = spec.stop_minus_rad = Eigen::Vector3d::Constant(1.2);  // 68.8 deg: Wc = 65.2 mm
  spec.points_per_axis = 25;
  const SimulatedSweep s = simulate_sweep(device(), rig(), spec);
  const EncoderReport r = calibrate_encoders(s.run, device(), rig(), EncoderReportOptions{});
  EXPECT_FALSE(r.thesis.has_value());
  EXPECT_NE(r.thesis_skipped.find("wc_plus must be between 0 and the crank length"), std::string::npos) << r.thesis_skipped;
  for (double z : encoder_z(r.least_squares, s.true_calibration)) EXPECT_LT(std::abs(z), 4);
}
