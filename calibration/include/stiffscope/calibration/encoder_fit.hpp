// calibration/encoder_fit.hpp - encoder calibration and device axes from a run file (calibration/README.md):
//  - the thesis's method (3.5, eqs 3.63-3.65) from the run's mid and limit rows;
//  - the device axes: a weighted linear fit of the camera-measured plate positions against the
//    wrist positions an encoder calibration gives, p_rig = q + M (W(c) - (S - E)); the axes' directions, their
//    non-orthogonality and the rig-to-device transform (polar factor of the directions);
//  - the least-squares encoder calibration (Ceres): gain, offset and crank length per axis, fitted jointly with the
//    device axes (or, with the rig's device axes given, S_i - E instead), with covariances (ceres::Covariance);
//  - the wrist-position error of a calibration on held-out rows.
#pragma once
#include <Eigen/Core>
#include <array>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "stiffscope/analysis/device.hpp"
#include "stiffscope/calibration/encoder.hpp"
#include "stiffscope/calibration/encoder_run.hpp"
#include "stiffscope/vision/rig.hpp"

namespace stiffscope::calibration {

// ---- the thesis's method ------------------------------------------------------------------------------------------

struct ThesisMethodResult {
  std::array<EncoderAxisRun, 3> inputs;        // Wc from the cameras (|p(limit) - p(mid)|), pulses (means of rows)
  std::array<EncoderAxisCalibration, 3> axes;  // eqs 3.63-3.64
  EncoderCalibration calibration;              // eq 3.65 with the device file's l_i and S_i - E
  // The calibration's angle at the limit pulses minus the camera-measured limit angles: the method uses three points
  // for two parameters (gain from the range, offset from the mid), so these show how consistent the three are.
  Eigen::Vector3d limit_mismatch_plus_rad = Eigen::Vector3d::Zero();   // K (Pmax - Pmid) - theta+
  Eigen::Vector3d limit_mismatch_minus_rad = Eigen::Vector3d::Zero();  // K (Pmin - Pmid) + theta-
};

// Whether the run has the rows the thesis's method needs (a mid row and u1+ .. u3- rows).
bool has_thesis_rows(const EncoderRun& run);
// Throws std::runtime_error naming the run file and the missing role, or (from calibrate_encoder_axis) the field.
ThesisMethodResult thesis_method(const EncoderRun& run, const analysis::DeviceModel& device);
// The same from three axes' inputs as the thesis's tables give them.
ThesisMethodResult thesis_method(const std::array<EncoderAxisRun, 3>& inputs, const analysis::DeviceModel& device);

// ---- device axes --------------------------------------------------------------------------------------------------

struct DeviceAxesResult {
  vision::DeviceAxes axes;  // device_from_rig (orthonormal: the polar factor of the measured axes), the measured axes,
                            // fit_rms_m, the 6x6 covariance of [rotation vector; translation]
  // angle(u_i, u_j) - 90 deg for the pairs (u1,u2), (u1,u3), (u2,u3), and their standard deviations.
  Eigen::Vector3d non_orthogonality_rad = Eigen::Vector3d::Zero();
  Eigen::Vector3d non_orthogonality_sd_rad = Eigen::Vector3d::Zero();
  // Linear fit only: camera length per encoder length along each axis (1 when the encoder calibration is exact).
  Eigen::Vector3d axis_scale = Eigen::Vector3d::Ones();
  Eigen::Vector3d axis_scale_sd = Eigen::Vector3d::Zero();
  Eigen::Vector3d rotation_sd_rad = Eigen::Vector3d::Zero();     // sqrt of the covariance's diagonal
  Eigen::Vector3d translation_sd_m = Eigen::Vector3d::Zero();
  double chi2_per_dof = 0;  // of the weighted fit (about 1 when the covariances are honest)
  int rows = 0;
};

struct DeviceAxesOptions {
  Eigen::Vector3d wrist_from_plate_m = Eigen::Vector3d::Zero();  // the rig's plate mount (W_r - plate origin)
  double count_step = 1;  // the counts' resolution; its variance step^2 / 12 (through dW/dc) is added to each row
  // Throws std::invalid_argument (one sentence naming the field) when a field is out of its range.
  void check() const;
};

// Section 4 with a given encoder calibration (its per-axis models; its axes_in_device are ignored, since the axes are
// what this fit measures). `rows` are indices into run.rows. Throws std::runtime_error naming the
// run file when the rows do not move every axis (too few positions, a degenerate sweep).
DeviceAxesResult fit_device_axes(const EncoderRun& run, const std::vector<size_t>& rows, const EncoderCalibration& cal,
                                 const DeviceAxesOptions& options = {});

// ---- least squares ------------------------------------------------------------------------------------------------

struct EncoderFitOptions {
  // Empty: fit the device axes jointly (then S_i - E is the device file's: the origin of the device frame is defined by
  // it, as the translation of the axes and S_i - E cannot both be seen by the cameras). Given: keep these axes and
  // fit S_i - E.
  std::optional<vision::DeviceAxes> given_axes;
  Eigen::Vector3d wrist_from_plate_m = Eigen::Vector3d::Zero();
  double count_step = 1;       // as DeviceAxesOptions
  int reweight_iterations = 3;  // the counts' variance depends on the fit (dW/dc): solve, reweight, solve again
  int max_iterations = 200;
  // Least positions per axis: distinct counts on each axis among the fitted rows, and the angle they span.
  int min_distinct_counts = 5;
  double min_span_rad = 0.7;  // 40 deg
  // Throws std::invalid_argument (one sentence naming the field) when a field is out of its range.
  void check() const;
};

struct AxisFit {
  EncoderAxisModel model;
  double gain_sd = 0, offset_sd = 0, crank_length_sd_m = 0;
  double counts_per_turn_sd = 0, zero_count_sd = 0;
  bool s_minus_e_fitted = false;  // false: the device file's (a gauge), sd 0
  double s_minus_e_sd_m = 0;
};

struct EncoderFitResult {
  EncoderCalibration calibration;
  std::array<AxisFit, 3> axes;
  DeviceAxesResult device;  // the fitted (or given) device axes; axis_scale stays 1
  // The fitted model in the rig frame: p_rig = plate_at_zero_rig + sum_i measured_axes.col(i) l_i sin(theta_i).
  Eigen::Vector3d plate_at_zero_rig_m = Eigen::Vector3d::Zero();
  std::vector<size_t> rows;                 // the fitted rows
  std::vector<Eigen::Vector3d> residuals_m;  // measured - model, per fitted row
  double rms_m = 0;                          // sqrt(mean |residual|^2)
  double chi2_per_dof = 0;
  int iterations = 0;
  // The model's plate position in the rig for a row's counts.
  Eigen::Vector3d plate_in_rig(const Eigen::Vector3d& counts) const;
};

// Starts from `initial` (the thesis's or the nominal calibration). Throws std::runtime_error naming the run file when
// there are too few positions, the fit does not converge or its covariance is rank deficient.
EncoderFitResult fit_encoders(const EncoderRun& run, const std::vector<size_t>& rows, const EncoderCalibration& initial,
                              const analysis::DeviceModel& device, const EncoderFitOptions& options = {});

// ---- held-out rows ------------------------------------------------------------------------------------------------

struct RowSplit {
  std::vector<size_t> fit, held_out;
};
// Held out: every `check` row, else a seeded random `fraction` of the sweep rows. mid and limit rows are always fitted.
RowSplit split_rows(const EncoderRun& run, double fraction, std::uint64_t seed);

// The wrist-position error of a calibration on rows: |W(counts) - W seen by the cameras|, the cameras' W being
// device_from_rig p_rig + wrist_from_plate (device frame). It includes the counts' quantisation (a count is 1.5 mrad,
// up to 0.1 mm at the wrist), which no calibration removes.
struct HeldOutError {
  int count = 0;
  double rms_m = 0, max_m = 0;
  double chi_rms = 0;  // RMS of the error whitened by the cameras' covariance alone
};
HeldOutError held_out_error(const EncoderRun& run, const std::vector<size_t>& rows, const EncoderCalibration& cal,
                            const vision::DeviceAxes& axes, const Eigen::Vector3d& wrist_from_plate_m);

}  // namespace stiffscope::calibration
