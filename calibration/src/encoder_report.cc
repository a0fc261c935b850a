#include "stiffscope/calibration/encoder_report.hpp"

#include <cmath>
#include <cstdarg>
#include <cstdio>
#include <nlohmann/json.hpp>
#include <stdexcept>

namespace stiffscope::calibration {

namespace {

constexpr double kDeg = 180 / 3.14159265358979323846;

nlohmann::json vec(const Eigen::Vector3d& v, double scale = 1) { return {v[0] * scale, v[1] * scale, v[2] * scale}; }

nlohmann::json pairs(const Eigen::Vector3d& v, double scale) {
  return {{"u1_u2", v[0] * scale}, {"u1_u3", v[1] * scale}, {"u2_u3", v[2] * scale}};
}

nlohmann::json held(const HeldOutError& h) {
  return {{"rows", h.count}, {"rms_mm", h.rms_m * 1e3}, {"max_mm", h.max_m * 1e3}, {"chi_rms", h.chi_rms}};
}

double percent_vs_nominal(double counts_per_turn) { return (counts_per_turn / kNominalCountsPerTurn - 1) * 100; }

}  // namespace

void EncoderReportOptions::check() const {
  auto fail = [](const std::string& why) { throw std::invalid_argument("encoder calibration options: " + why + "."); };
  if (!(holdout_fraction >= 0 && holdout_fraction < 1)) fail("holdout_fraction must be in [0, 1)");
  if (!(count_step >= 0 && std::isfinite(count_step))) fail("count_step must be finite and not negative");
}

EncoderReport calibrate_encoders(const EncoderRun& run, const analysis::DeviceModel& device,
                                 const std::optional<vision::StereoRig>& rig, const EncoderReportOptions& opt) {
  opt.check();
  EncoderReport r;
  r.run_source = run.source;
  r.options = opt;
  r.split = split_rows(run, opt.holdout_fraction, opt.seed);
  if (rig && rig->plate) r.wrist_from_plate_m = rig->plate->wrist_from_plate_m;
  else
    r.notes.push_back("no plate mount (no rig, or the rig has none): wrist_from_plate is taken as zero, so the device "
                      "axes' translation and the held-out wrist are those of the plate origin");

  // Start from the thesis's method when the run has its rows, else from the nominal gain with the zero count at the
  // middle of each axis's counts.
  EncoderCalibration start;
  if (has_thesis_rows(run)) {
    try {
      r.thesis = thesis_method(run, device);
      start = r.thesis->calibration;
    } catch (const std::runtime_error& e) {
      r.thesis_skipped = e.what();  // e.g. a limit farther than the crank reaches; least squares still runs
    }
  } else {
    r.thesis_skipped = "the run has no mid and limit rows (u1+ .. u3-)";
  }
  if (!r.thesis) {
    Eigen::Vector3d lo = Eigen::Vector3d::Constant(1e300), hi = -lo;
    for (size_t k : r.split.fit) lo = lo.cwiseMin(run.rows[k].counts), hi = hi.cwiseMax(run.rows[k].counts);
    start = nominal_calibration(device, r.split.fit.empty() ? Eigen::Vector3d::Zero() : Eigen::Vector3d(0.5 * (lo + hi)));
  }
  EncoderFitOptions fo;
  fo.wrist_from_plate_m = r.wrist_from_plate_m;
  fo.count_step = opt.count_step;
  if (opt.keep_rig_axes) {
    if (!rig || !rig->device)
      throw std::runtime_error("rig " + (rig ? rig->source : std::string("(none)")) +
                               ": keeping the rig's device axes needs a rig file with a device block.");
    fo.given_axes = rig->device;
  }
  r.least_squares = fit_encoders(run, r.split.fit, start, device, fo);

  // Both calibrations are judged against the wrist the cameras see through the fitted device axes.
  const vision::DeviceAxes& axes = r.least_squares.device.axes;
  r.held_out_least_squares =
      held_out_error(run, r.split.held_out, r.least_squares.calibration, axes, r.wrist_from_plate_m);
  if (r.thesis)
    r.held_out_thesis = held_out_error(run, r.split.held_out, r.thesis->calibration, axes, r.wrist_from_plate_m);
  return r;
}

nlohmann::json to_json(const ThesisMethodResult& t) {
  nlohmann::json axes = nlohmann::json::array();
  for (int i = 0; i < 3; ++i) {
    const auto& in = t.inputs[i];
    const auto& a = t.axes[i];
    axes.push_back({{"axis", i + 1},
                    {"wc_plus_mm", in.wc_plus_m * 1e3},
                    {"wc_minus_mm", in.wc_minus_m * 1e3},
                    {"crank_length_mm", in.crank_length_m * 1e3},
                    {"theta_plus_deg", a.theta_plus_rad * kDeg},
                    {"theta_minus_deg", a.theta_minus_rad * kDeg},
                    {"pulses_min", in.pulses_min},
                    {"pulses_mid", in.pulses_mid},
                    {"pulses_max", in.pulses_max},
                    {"pulse_range", a.pulse_range},
                    {"gain_rad_per_count", a.gain_rad_per_pulse},
                    {"gain_deg_per_count", a.gain_rad_per_pulse * kDeg},
                    {"counts_per_turn", a.counts_per_turn()},
                    {"counts_per_turn_vs_4096_percent", percent_vs_nominal(a.counts_per_turn())},
                    {"limit_mismatch_plus_deg", t.limit_mismatch_plus_rad[i] * kDeg},
                    {"limit_mismatch_minus_deg", t.limit_mismatch_minus_rad[i] * kDeg}});
  }
  return {{"axes", axes}, {"calibration", to_json(t.calibration)}};
}

nlohmann::json to_json(const DeviceAxesResult& d, bool linear_fit) {
  const auto& a = d.axes;
  nlohmann::json axes = nlohmann::json::array();
  for (int i = 0; i < 3; ++i) axes.push_back(vec(a.measured_axes_in_rig.col(i)));
  nlohmann::json cov = nlohmann::json::array();
  for (int i = 0; i < 6; ++i) {
    nlohmann::json row = nlohmann::json::array();
    for (int j = 0; j < 6; ++j) row.push_back(a.covariance(i, j) * (i >= 3 ? 1e3 : 1) * (j >= 3 ? 1e3 : 1));
    cov.push_back(row);
  }
  nlohmann::json j = {{"device_from_rig",
                       {{"rotation_vector_rad", vec(a.device_from_rig.rotation_vector())},
                        {"translation_mm", vec(a.device_from_rig.t_m, 1e3)}}},
                      {"rotation_sd_mrad", vec(d.rotation_sd_rad, 1e3)},
                      {"translation_sd_mm", vec(d.translation_sd_m, 1e3)},
                      {"covariance_rad_mm", cov},
                      {"measured_axes_in_rig", axes},
                      {"non_orthogonality_mrad", pairs(d.non_orthogonality_rad, 1e3)},
                      {"non_orthogonality_sd_mrad", pairs(d.non_orthogonality_sd_rad, 1e3)},
                      {"fit_rms_mm", a.fit_rms_m * 1e3},
                      {"chi2_per_dof", d.chi2_per_dof},
                      {"rows", d.rows}};
  if (linear_fit) {
    j["axis_scale"] = vec(d.axis_scale);
    j["axis_scale_sd"] = vec(d.axis_scale_sd);
  }
  return j;
}

nlohmann::json to_json(const EncoderReport& r) {
  nlohmann::json j;
  j["format"] = "stiffscope-encoders-1";
  j["run"] = r.run_source;
  j["rows"] = {{"fitted", r.split.fit.size()}, {"held_out", r.split.held_out.size()}};
  j["holdout_fraction"] = r.options.holdout_fraction;
  j["seed"] = r.options.seed;
  j["count_step"] = r.options.count_step;
  j["wrist_from_plate_mm"] = vec(r.wrist_from_plate_m, 1e3);
  j["notes"] = r.notes;
  if (r.thesis) {
    j["thesis"] = to_json(*r.thesis);
  } else {
    j["thesis"] = nullptr;
    j["thesis_skipped"] = r.thesis_skipped;
  }
  const EncoderFitResult& ls = r.least_squares;
  nlohmann::json axes = nlohmann::json::array();
  for (int i = 0; i < 3; ++i) {
    const AxisFit& f = ls.axes[i];
    nlohmann::json a = {{"axis", i + 1},
                        {"gain_rad_per_count", f.model.gain_rad_per_count},
                        {"gain_sd_rad_per_count", f.gain_sd},
                        {"offset_rad", f.model.offset_rad},
                        {"offset_sd_rad", f.offset_sd},
                        {"zero_count", f.model.zero_count()},
                        {"zero_count_sd", f.zero_count_sd},
                        {"crank_length_mm", f.model.crank_length_m * 1e3},
                        {"crank_length_sd_mm", f.crank_length_sd_m * 1e3},
                        {"s_minus_e_mm", f.model.s_minus_e_m * 1e3},
                        {"counts_per_turn", f.model.counts_per_turn()},
                        {"counts_per_turn_sd", f.counts_per_turn_sd},
                        {"counts_per_turn_vs_4096_percent", percent_vs_nominal(f.model.counts_per_turn())}};
    if (f.s_minus_e_fitted) a["s_minus_e_sd_mm"] = f.s_minus_e_sd_m * 1e3;
    else a["s_minus_e_source"] = "device file (the origin of the device frame)";
    axes.push_back(a);
  }
  nlohmann::json residuals = nlohmann::json::array();
  for (size_t k = 0; k < ls.rows.size(); ++k)
    residuals.push_back({{"row", ls.rows[k]}, {"residual_mm", vec(ls.residuals_m[k], 1e3)}});
  j["least_squares"] = {{"axes", axes},
                        {"device_axes", to_json(ls.device, false)},
                        {"device_axes_fitted", !r.options.keep_rig_axes},
                        {"rms_mm", ls.rms_m * 1e3},
                        {"chi2_per_dof", ls.chi2_per_dof},
                        {"iterations", ls.iterations},
                        {"residuals", residuals},
                        {"calibration", to_json(ls.calibration)}};
  nlohmann::json h = {{"rows", r.split.held_out.size()}, {"least_squares", held(r.held_out_least_squares)}};
  if (r.thesis) {
    h["thesis"] = held(r.held_out_thesis);
    if (r.held_out_thesis.rms_m > 0) h["least_squares_over_thesis"] = r.held_out_least_squares.rms_m / r.held_out_thesis.rms_m;
  }
  j["held_out"] = h;
  j["calibration"] = to_json(ls.calibration);
  return j;
}

namespace {
std::string vformat(const char* format, va_list args) {
  char buf[512];
  std::vsnprintf(buf, sizeof buf, format, args);
  return buf;
}
// printf into a string, and the same as a line.
std::string printf_text(const char* format, ...) __attribute__((format(printf, 1, 2)));
std::string printf_text(const char* format, ...) {
  va_list args;
  va_start(args, format);
  std::string s = vformat(format, args);
  va_end(args);
  return s;
}
std::string printf_line(const char* format, ...) __attribute__((format(printf, 1, 2)));
std::string printf_line(const char* format, ...) {
  va_list args;
  va_start(args, format);
  std::string s = vformat(format, args);
  va_end(args);
  return s + "\n";
}
}  // namespace

std::string summary_text(const DeviceAxesResult& d, bool linear_fit) {
  const auto& a = d.axes;
  const Eigen::Vector3d rv = a.device_from_rig.rotation_vector(), t = a.device_from_rig.t_m * 1e3;
  std::string s;
  s += printf_line("device axes (%s, %d rows): fit RMS %.4f mm, chi2/dof %.2f", linear_fit ? "linear fit" : "joint fit",
                   d.rows, a.fit_rms_m * 1e3, d.chi2_per_dof);
  s += printf_line("  device_from_rig rotation (%.6f, %.6f, %.6f) rad +- (%.4f, %.4f, %.4f) mrad", rv[0], rv[1], rv[2],
                   d.rotation_sd_rad[0] * 1e3, d.rotation_sd_rad[1] * 1e3, d.rotation_sd_rad[2] * 1e3);
  s += printf_line("  device_from_rig translation (%.4f, %.4f, %.4f) mm +- (%.4f, %.4f, %.4f)", t[0], t[1], t[2],
                   d.translation_sd_m[0] * 1e3, d.translation_sd_m[1] * 1e3, d.translation_sd_m[2] * 1e3);
  s += printf_line("  non-orthogonality (angle - 90 deg) u1-u2 %+.3f +- %.3f, u1-u3 %+.3f +- %.3f, u2-u3 %+.3f +- %.3f mrad",
                   d.non_orthogonality_rad[0] * 1e3, d.non_orthogonality_sd_rad[0] * 1e3, d.non_orthogonality_rad[1] * 1e3,
                   d.non_orthogonality_sd_rad[1] * 1e3, d.non_orthogonality_rad[2] * 1e3, d.non_orthogonality_sd_rad[2] * 1e3);
  if (linear_fit)
    s += printf_line("  axis scale (camera length / encoder length) %.5f %.5f %.5f +- %.5f %.5f %.5f", d.axis_scale[0],
                     d.axis_scale[1], d.axis_scale[2], d.axis_scale_sd[0], d.axis_scale_sd[1], d.axis_scale_sd[2]);
  return s;
}

std::string summary_text(const EncoderReport& r) {
  std::string s;
  s += printf_line("run %s: %zu rows fitted, %zu held out", r.run_source.c_str(), r.split.fit.size(), r.split.held_out.size());
  for (const auto& n : r.notes) s += "note: " + n + "\n";
  if (r.thesis) {
    s += "thesis's method (eqs 3.63-3.65)\n";
    s += "  axis  Wc+_mm   Wc-_mm   theta+_deg theta-_deg  Pmin      Pmid      Pmax      gain_deg/count counts/turn (vs 4096)  mid_mismatch_deg\n";
    for (int i = 0; i < 3; ++i) {
      const auto& in = r.thesis->inputs[i];
      const auto& a = r.thesis->axes[i];
      s += printf_line("  %d     %7.3f  %7.3f  %9.3f  %9.3f  %8.2f  %8.2f  %8.2f  %.6f       %8.2f (%+.2f %%)     %+.3f", i + 1,
                       in.wc_plus_m * 1e3, in.wc_minus_m * 1e3, a.theta_plus_rad * kDeg, a.theta_minus_rad * kDeg,
                       in.pulses_min, in.pulses_mid, in.pulses_max, a.gain_rad_per_pulse * kDeg, a.counts_per_turn(),
                       percent_vs_nominal(a.counts_per_turn()), r.thesis->limit_mismatch_plus_rad[i] * kDeg);
    }
  } else {
    s += "thesis's method: not run (" + r.thesis_skipped + ")\n";
  }
  const EncoderFitResult& ls = r.least_squares;
  s += printf_line("least squares (%s): RMS %.4f mm, chi2/dof %.3f", r.options.keep_rig_axes ? "the rig's axes kept" : "axes fitted",
                   ls.rms_m * 1e3, ls.chi2_per_dof);
  s += "  axis  counts/turn (vs 4096)        zero_count        offset_mrad          crank_mm            S-E_mm\n";
  for (int i = 0; i < 3; ++i) {
    const AxisFit& f = ls.axes[i];
    const double cpt = f.model.counts_per_turn();
    s += printf_line("  %d     %8.2f +- %.2f (%+.2f %%)  %8.2f +- %.2f  %9.2f +- %.2f  %8.4f +- %.4f  %8.4f %s", i + 1, cpt,
                     f.counts_per_turn_sd, percent_vs_nominal(cpt), f.model.zero_count(), f.zero_count_sd,
                     f.model.offset_rad * 1e3, f.offset_sd * 1e3, f.model.crank_length_m * 1e3, f.crank_length_sd_m * 1e3,
                     f.model.s_minus_e_m * 1e3,
                     f.s_minus_e_fitted ? printf_text("+- %.4f", f.s_minus_e_sd_m * 1e3).c_str() : "(device file)");
  }
  s += summary_text(ls.device, false);
  s += printf_line("held-out wrist error (%d rows, against the cameras): least squares %.4f mm RMS (max %.4f)",
                   r.held_out_least_squares.count, r.held_out_least_squares.rms_m * 1e3, r.held_out_least_squares.max_m * 1e3);
  if (r.thesis && r.held_out_thesis.rms_m > 0)
    s += printf_line("  thesis's method %.4f mm RMS (max %.4f); least squares / thesis = %.3f", r.held_out_thesis.rms_m * 1e3,
                     r.held_out_thesis.max_m * 1e3, r.held_out_least_squares.rms_m / r.held_out_thesis.rms_m);
  return s;
}

vision::StereoRig with_device_axes(vision::StereoRig rig, const DeviceAxesResult& axes) {
  rig.device = axes.axes;
  return rig;
}

}  // namespace stiffscope::calibration
