#include "stiffscope/calibration/encoder_fit.hpp"

#include <ceres/ceres.h>

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <random>
#include <set>
#include <sstream>
#include <stdexcept>

#include "stiffscope/core/text.hpp"

namespace stiffscope::calibration {

namespace {

constexpr double kPi = 3.14159265358979323846;

[[noreturn]] void fail(const EncoderRun& run, const std::string& what) {
  throw std::runtime_error("run file " + run.source + ": " + what + ".");
}

// J Sigma J^T for y = f(x), J by central differences (steps a small fraction of each parameter's sd; parameters
// with zero variance are not stepped).
Eigen::MatrixXd propagate(const std::function<Eigen::VectorXd(const Eigen::VectorXd&)>& f, const Eigen::VectorXd& x,
                          const Eigen::MatrixXd& cov) {
  const Eigen::VectorXd y0 = f(x);
  Eigen::MatrixXd J = Eigen::MatrixXd::Zero(y0.size(), x.size());
  for (int j = 0; j < x.size(); ++j) {
    const double sd = std::sqrt(std::max(cov(j, j), 0.0));
    if (!(sd > 0)) continue;
    const double h = 1e-3 * sd;
    Eigen::VectorXd xp = x, xm = x;
    xp[j] += h;
    xm[j] -= h;
    J.col(j) = (f(xp) - f(xm)) / (2 * h);
  }
  return J * cov * J.transpose();
}

// The device axes from the measured directions (unit columns of A, rig frame) and the plate's rig position at
// theta = 0 (q): the rig-from-device rotation is the polar factor of A (the rotation nearest to A, symmetric in the
// three axes); t follows from plate_device = W - wrist_from_plate with W = S - E at theta = 0.
struct Axes {
  vision::Rigid3 device_from_rig;
  Eigen::Vector3d non_orthogonality_rad;
};
Axes axes_from(const Eigen::Matrix3d& A, const Eigen::Vector3d& q, const Eigen::Vector3d& s_minus_e,
               const Eigen::Vector3d& wrist_from_plate) {
  Eigen::JacobiSVD<Eigen::Matrix3d> svd(A, Eigen::ComputeFullU | Eigen::ComputeFullV);
  const Eigen::Matrix3d rig_from_device = svd.matrixU() * svd.matrixV().transpose();
  Axes a;
  a.device_from_rig.R = rig_from_device.transpose();
  a.device_from_rig.t_m = s_minus_e - wrist_from_plate - a.device_from_rig.R * q;
  const int pairs[3][2] = {{0, 1}, {0, 2}, {1, 2}};
  for (int k = 0; k < 3; ++k)
    a.non_orthogonality_rad[k] = std::acos(std::clamp(A.col(pairs[k][0]).dot(A.col(pairs[k][1])), -1.0, 1.0)) - kPi / 2;
  return a;
}

Eigen::Vector3d s_minus_e_of(const EncoderCalibration& c) {
  return {c.axes[0].s_minus_e_m, c.axes[1].s_minus_e_m, c.axes[2].s_minus_e_m};
}

// Row covariance plus the counts' quantisation seen through dp/dc_i = axis_i * dW_i/dc_i.
Eigen::Matrix3d row_covariance(const RunRow& r, const Eigen::Matrix3d& axis_scaled, const Eigen::Vector3d& dw_dc,
                               double step) {
  Eigen::Matrix3d c = r.cov_m2;
  for (int i = 0; i < 3; ++i) {
    const double s = dw_dc[i] * step;
    c += axis_scaled.col(i) * axis_scaled.col(i).transpose() * (s * s / 12);
  }
  return c;
}

Eigen::Vector3d dwrist_dcounts(const EncoderCalibration& cal, const Eigen::Vector3d& counts) {
  Eigen::Vector3d d;
  for (int i = 0; i < 3; ++i) {
    const auto& a = cal.axes[i];
    d[i] = a.crank_length_m * a.gain_rad_per_count * std::cos(a.angle_rad(counts[i]));
  }
  return d;
}

void check_axis_motion(const EncoderRun& run, const std::vector<size_t>& rows, const EncoderCalibration& cal,
                       int min_distinct, double min_span_rad, const std::string& purpose) {
  for (int i = 0; i < 3; ++i) {
    std::set<double> distinct;
    double lo = 1e300, hi = -1e300;
    for (size_t k : rows) {
      const double c = run.rows[k].counts[i];
      distinct.insert(c);
      lo = std::min(lo, c), hi = std::max(hi, c);
    }
    const double span = rows.empty() ? 0 : (hi - lo) * cal.axes[i].gain_rad_per_count;
    if (static_cast<int>(distinct.size()) < min_distinct || span < min_span_rad)
      fail(run, "too few positions for " + purpose + ": axis " + std::to_string(i + 1) + " has " +
                    std::to_string(distinct.size()) + " distinct counts spanning " + core::fixed(span * 180 / kPi, 1) +
                    " deg among the " + std::to_string(rows.size()) + " rows used (at least " +
                    std::to_string(min_distinct) + " spanning " + core::fixed(min_span_rad * 180 / kPi, 0) + " deg are needed)");
  }
}

// Two unit vectors orthogonal to a (and to each other).
void tangent_basis(const Eigen::Vector3d& a, Eigen::Vector3d& e1, Eigen::Vector3d& e2) {
  const Eigen::Vector3d helper = std::abs(a.x()) < 0.9 ? Eigen::Vector3d::UnitX() : Eigen::Vector3d::UnitY();
  e1 = a.cross(helper).normalized();
  e2 = a.cross(e1).normalized();
}

// The least-squares residual of one row: whitened (measured - model). Parameter blocks: per axis [gain, offset at
// the centred count, crank length] (3 x 3), per axis a direction chart [alpha, beta] (3 x 2), the plate's rig position
// at theta = 0 (3).
struct SweepResidual {
  Eigen::Vector3d dc;        // counts - centre counts
  Eigen::Vector3d p;         // measured, rig
  Eigen::Matrix3d whiten;    // L^-1 of the row covariance
  std::array<Eigen::Vector3d, 3> a0, e1, e2;

  template <typename T>
  bool operator()(const T* ax0, const T* ax1, const T* ax2, const T* d0, const T* d1, const T* d2, const T* q,
                  T* residual) const {
    const T* ax[3] = {ax0, ax1, ax2};
    const T* dir[3] = {d0, d1, d2};
    Eigen::Matrix<T, 3, 1> model(q[0], q[1], q[2]);
    for (int i = 0; i < 3; ++i) {
      Eigen::Matrix<T, 3, 1> a = a0[i].cast<T>() + e1[i].cast<T>() * dir[i][0] + e2[i].cast<T>() * dir[i][1];
      a /= a.norm();
      const T theta = ax[i][0] * T(dc[i]) + ax[i][1];
      model += a * (ax[i][2] * sin(theta));  // eq 3.1 along the axis as swept
    }
    const Eigen::Matrix<T, 3, 1> e = p.cast<T>() - model;
    Eigen::Map<Eigen::Matrix<T, 3, 1>> r(residual);
    r = whiten.cast<T>() * e;
    return true;
  }
};

Eigen::Matrix3d whitening(const Eigen::Matrix3d& cov) {
  Eigen::LLT<Eigen::Matrix3d> llt(cov);
  return llt.matrixL().solve(Eigen::Matrix3d::Identity());
}

}  // namespace

// ---- the thesis's method ------------------------------------------------------------------------------------------

bool has_thesis_rows(const EncoderRun& run) {
  bool mid = false;
  int limits[3][2] = {{0, 0}, {0, 0}, {0, 0}};
  for (const auto& r : run.rows) {
    if (r.role.kind == RunRole::Kind::Mid) mid = true;
    if (r.role.kind == RunRole::Kind::Limit) ++limits[r.role.axis][r.role.sign > 0];
  }
  for (auto& l : limits)
    if (!l[0] || !l[1]) return false;
  return mid;
}

ThesisMethodResult thesis_method(const std::array<EncoderAxisRun, 3>& inputs, const analysis::DeviceModel& device) {
  ThesisMethodResult t;
  t.inputs = inputs;
  for (int i = 0; i < 3; ++i) {
    t.axes[i] = calibrate_encoder_axis(inputs[i], "encoder " + std::to_string(i + 1));
    const auto& a = t.axes[i];
    t.limit_mismatch_plus_rad[i] = a.angle_rad(inputs[i].pulses_max) - a.theta_plus_rad;
    t.limit_mismatch_minus_rad[i] = a.angle_rad(inputs[i].pulses_min) + a.theta_minus_rad;
  }
  t.calibration = from_thesis(t.axes, device);
  return t;
}

ThesisMethodResult thesis_method(const EncoderRun& run, const analysis::DeviceModel& device) {
  Eigen::Vector3d mid_p = Eigen::Vector3d::Zero(), mid_c = Eigen::Vector3d::Zero();
  int n_mid = 0;
  Eigen::Vector3d lim_p[3][2], lim_c[3][2];
  int n_lim[3][2] = {{0, 0}, {0, 0}, {0, 0}};
  for (auto& a : lim_p) a[0] = a[1] = Eigen::Vector3d::Zero();
  for (auto& a : lim_c) a[0] = a[1] = Eigen::Vector3d::Zero();
  for (const auto& r : run.rows) {
    if (r.role.kind == RunRole::Kind::Mid) mid_p += r.p_rig_m, mid_c += r.counts, ++n_mid;
    if (r.role.kind == RunRole::Kind::Limit) {
      const int s = r.role.sign > 0;
      lim_p[r.role.axis][s] += r.p_rig_m, lim_c[r.role.axis][s] += r.counts, ++n_lim[r.role.axis][s];
    }
  }
  if (!n_mid) fail(run, "the thesis's method needs a row with role mid (the set-square position), and there is none");
  mid_p /= n_mid, mid_c /= n_mid;
  std::array<EncoderAxisRun, 3> in;
  for (int i = 0; i < 3; ++i) {
    for (int s = 0; s < 2; ++s) {
      if (!n_lim[i][s])
        fail(run, "the thesis's method needs a row with role u" + std::to_string(i + 1) + (s ? "+" : "-") +
                      " (that axis's workspace limit), and there is none");
      lim_p[i][s] /= n_lim[i][s], lim_c[i][s] /= n_lim[i][s];
    }
    in[i].crank_length_m = device.geometry.crank_length_m;
    in[i].wc_plus_m = (lim_p[i][1] - mid_p).norm();
    in[i].wc_minus_m = (lim_p[i][0] - mid_p).norm();
    in[i].pulses_min = lim_c[i][0][i];
    in[i].pulses_mid = mid_c[i];
    in[i].pulses_max = lim_c[i][1][i];
  }
  try {
    return thesis_method(in, device);
  } catch (const std::invalid_argument& e) {
    fail(run, std::string("the thesis's method: ") + e.what());
  }
}

// ---- device axes (linear) -----------------------------------------------------------------------------------------

void DeviceAxesOptions::check() const {
  if (!wrist_from_plate_m.allFinite()) throw std::invalid_argument("device axes options: wrist_from_plate_m must be finite.");
  if (!(count_step >= 0 && std::isfinite(count_step)))
    throw std::invalid_argument("device axes options: count_step must be finite and not negative.");
}

void EncoderFitOptions::check() const {
  auto fail = [](const std::string& why) { throw std::invalid_argument("encoder fit options: " + why + "."); };
  if (!wrist_from_plate_m.allFinite()) fail("wrist_from_plate_m must be finite");
  if (!(count_step >= 0 && std::isfinite(count_step))) fail("count_step must be finite and not negative");
  if (reweight_iterations < 0) fail("reweight_iterations must not be negative");
  if (max_iterations < 1) fail("max_iterations must be at least 1");
  if (min_distinct_counts < 1) fail("min_distinct_counts must be at least 1");
  if (!(min_span_rad >= 0 && std::isfinite(min_span_rad))) fail("min_span_rad must be finite and not negative");
}

DeviceAxesResult fit_device_axes(const EncoderRun& run, const std::vector<size_t>& rows, const EncoderCalibration& given,
                                 const DeviceAxesOptions& opt) {
  opt.check();
  if (const std::string c = given.check(); !c.empty()) fail(run, "the encoder calibration is not usable: " + c);
  EncoderCalibration cal = given;  // the per-axis coordinates of eq 3.1: the axes are what this fit measures
  cal.axes_in_device.setIdentity();
  const Eigen::Vector3d d = s_minus_e_of(cal);
  const int n = static_cast<int>(rows.size());
  for (int i = 0; i < 3; ++i) {
    double lo = 1e300, hi = -1e300;
    for (size_t k : rows) {
      const double w = cal.axes[i].wrist_m(run.rows[k].counts[i]);
      lo = std::min(lo, w), hi = std::max(hi, w);
    }
    if (n < 6 || hi - lo < 5e-3)
      fail(run, "too few positions for the device axes: axis " + std::to_string(i + 1) + " moves over " +
                    core::fixed(n ? (hi - lo) * 1e3 : 0.0, 1) + " mm among the " + std::to_string(n) +
                    " rows used (at least 6 rows moving every axis by 5 mm or more are needed)");
  }
  // x = [q; m1; m2; m3]: p = q + M (W - d).
  Eigen::Matrix<double, 12, 1> x = Eigen::Matrix<double, 12, 1>::Zero();
  Eigen::Matrix<double, 12, 12> H;
  auto design = [&](size_t k) {
    const Eigen::Vector3d w = cal.wrist_m(run.rows[k].counts) - d;
    Eigen::Matrix<double, 3, 12> J = Eigen::Matrix<double, 3, 12>::Zero();
    J.block<3, 3>(0, 0).setIdentity();
    for (int i = 0; i < 3; ++i) J.block<3, 3>(0, 3 + 3 * i) = w[i] * Eigen::Matrix3d::Identity();
    return J;
  };
  auto M_of = [](const Eigen::Matrix<double, 12, 1>& v) {
    Eigen::Matrix3d M;
    for (int i = 0; i < 3; ++i) M.col(i) = v.segment<3>(3 + 3 * i);
    return M;
  };
  std::vector<Eigen::Matrix3d> weight(rows.size());
  for (int iter = 0; iter < 3; ++iter) {
    H.setZero();
    Eigen::Matrix<double, 12, 1> b = Eigen::Matrix<double, 12, 1>::Zero();
    const Eigen::Matrix3d M = M_of(x);
    for (size_t r = 0; r < rows.size(); ++r) {
      const RunRow& row = run.rows[rows[r]];
      weight[r] = row_covariance(row, M, dwrist_dcounts(cal, row.counts), opt.count_step).inverse();
      const auto J = design(rows[r]);
      H += J.transpose() * weight[r] * J;
      b += J.transpose() * weight[r] * row.p_rig_m;
    }
    // Scale-free rank test (the columns have very different units).
    const Eigen::Matrix<double, 12, 1> s = H.diagonal().cwiseSqrt().cwiseInverse();
    const Eigen::Matrix<double, 12, 12> Hn = s.asDiagonal() * H * s.asDiagonal();
    Eigen::SelfAdjointEigenSolver<Eigen::Matrix<double, 12, 12>> eig(Hn);
    if (!(eig.eigenvalues()[0] > 1e-10 * eig.eigenvalues()[11]))
      fail(run, "the device-axes fit is degenerate: the rows do not move the three axes independently");
    x = H.ldlt().solve(b);
  }
  const Eigen::MatrixXd cov = H.inverse();
  DeviceAxesResult res;
  res.rows = n;
  double chi2 = 0, sq = 0;
  const Eigen::Matrix3d M = M_of(x);
  for (size_t r = 0; r < rows.size(); ++r) {
    const RunRow& row = run.rows[rows[r]];
    const Eigen::Vector3d e = row.p_rig_m - (x.head<3>() + M * (cal.wrist_m(row.counts) - d));
    chi2 += e.dot(weight[r] * e);
    sq += e.squaredNorm();
  }
  res.chi2_per_dof = chi2 / std::max(1, 3 * n - 12);
  res.axes.fit_rms_m = std::sqrt(sq / n);
  // Derived: [rotation vector, t, non-orthogonality, axis scales].
  auto derived = [&](const Eigen::VectorXd& v) {
    Eigen::Matrix3d A = M_of(v);
    Eigen::Vector3d scale;
    for (int i = 0; i < 3; ++i) scale[i] = A.col(i).norm(), A.col(i) /= scale[i];
    const Axes a = axes_from(A, v.head<3>(), d, opt.wrist_from_plate_m);
    Eigen::VectorXd y(12);
    y << a.device_from_rig.rotation_vector(), a.device_from_rig.t_m, a.non_orthogonality_rad, scale;
    return y;
  };
  Eigen::Matrix3d A = M;
  for (int i = 0; i < 3; ++i) A.col(i).normalize();
  if (A.determinant() <= 0)
    fail(run, "the measured axes form a left-handed frame: an encoder counts down along its axis (negate its counts)");
  const Eigen::VectorXd y = derived(x);
  const Eigen::MatrixXd cy = propagate(derived, x, cov);
  const Axes a = axes_from(A, x.head<3>(), d, opt.wrist_from_plate_m);
  res.axes.device_from_rig = a.device_from_rig;
  res.axes.measured_axes_in_rig = A;
  res.axes.covariance = cy.topLeftCorner<6, 6>();
  res.non_orthogonality_rad = a.non_orthogonality_rad;
  res.axis_scale = y.tail<3>();
  for (int k = 0; k < 3; ++k) {
    res.rotation_sd_rad[k] = std::sqrt(cy(k, k));
    res.translation_sd_m[k] = std::sqrt(cy(3 + k, 3 + k));
    res.non_orthogonality_sd_rad[k] = std::sqrt(cy(6 + k, 6 + k));
    res.axis_scale_sd[k] = std::sqrt(cy(9 + k, 9 + k));
  }
  return res;
}

// ---- least squares ------------------------------------------------------------------------------------------------

Eigen::Vector3d EncoderFitResult::plate_in_rig(const Eigen::Vector3d& counts) const {
  Eigen::Vector3d p = plate_at_zero_rig_m;
  for (int i = 0; i < 3; ++i) {
    const auto& a = calibration.axes[i];
    p += device.axes.measured_axes_in_rig.col(i) * (a.crank_length_m * std::sin(a.angle_rad(counts[i])));
  }
  return p;
}

namespace {

// The least-squares fit's parameter blocks (SweepResidual's order) and what they are relative to: the centre counts,
// the nominal S - E and each axis's start direction a0 with its tangent basis (e1, e2).
struct SweepBlocks {
  Eigen::Vector3d centre = Eigen::Vector3d::Zero();
  Eigen::Vector3d d_nominal;
  double ax[3][3], dir[3][2] = {{0, 0}, {0, 0}, {0, 0}}, q[3];
  std::array<Eigen::Vector3d, 3> a0, e1, e2;

  Eigen::Vector3d axis_dir(int i, const double* dv) const {
    return Eigen::Vector3d(a0[i] + e1[i] * dv[0] + e2[i] * dv[1]).normalized();
  }
  Eigen::Matrix3d axes() const {
    Eigen::Matrix3d A;
    for (int i = 0; i < 3; ++i) A.col(i) = axis_dir(i, dir[i]);
    return A;
  }
  // The encoder calibration the current axis blocks give.
  EncoderCalibration calibration() const {
    EncoderCalibration c;
    c.method = "least-squares";
    for (int i = 0; i < 3; ++i) {
      c.axes[i].gain_rad_per_count = ax[i][0];
      c.axes[i].offset_rad = ax[i][1] - ax[i][0] * centre[i];
      c.axes[i].crank_length_m = ax[i][2];
      c.axes[i].s_minus_e_m = d_nominal[i];
    }
    return c;
  }
};

// The start: the initial calibration's axis parameters at the centred counts, the axes and q from the linear fit (or
// the given axes).
SweepBlocks start_blocks(const EncoderRun& run, const std::vector<size_t>& rows, const EncoderCalibration& initial,
                         const analysis::DeviceModel& device, const EncoderFitOptions& opt) {
  SweepBlocks B;
  for (int i = 0; i < 3; ++i) B.d_nominal[i] = device.geometry.s_m[i] - device.geometry.platform_offset_e_m;
  for (size_t k : rows) B.centre += run.rows[k].counts / double(rows.size());
  for (int i = 0; i < 3; ++i) {
    const auto& a = initial.axes[i];
    B.ax[i][0] = a.gain_rad_per_count;
    B.ax[i][1] = a.angle_rad(B.centre[i]);
    B.ax[i][2] = a.crank_length_m;
  }
  Eigen::Matrix3d A0;
  Eigen::Vector3d q0;
  if (!opt.given_axes) {
    EncoderCalibration start = initial;
    for (int i = 0; i < 3; ++i) start.axes[i].s_minus_e_m = B.d_nominal[i];
    const DeviceAxesResult lin = fit_device_axes(run, rows, start, {opt.wrist_from_plate_m, opt.count_step});
    A0 = lin.axes.measured_axes_in_rig;
    q0 = lin.axes.device_from_rig.inverse() * (B.d_nominal - opt.wrist_from_plate_m);
  } else {
    A0 = opt.given_axes->measured_axes_in_rig;
    // q = rig position of the plate at theta = 0, with S - E from the initial calibration.
    q0 = opt.given_axes->device_from_rig.inverse() * (s_minus_e_of(initial) - opt.wrist_from_plate_m);
  }
  for (int k = 0; k < 3; ++k) B.q[k] = q0[k];
  for (int i = 0; i < 3; ++i) {
    B.a0[i] = A0.col(i).normalized();
    tangent_basis(B.a0[i], B.e1[i], B.e2[i]);
  }
  return B;
}

// Solves the sweep's least squares, re-weighting the rows' covariances at the current solution between rounds;
// leaves the last round's problem and whitening (for the covariance and chi2). Returns the solver's iterations.
int solve_sweep(const EncoderRun& run, const std::vector<size_t>& rows, const EncoderFitOptions& opt, SweepBlocks& B,
                std::vector<Eigen::Matrix3d>& whiten, std::unique_ptr<ceres::Problem>& problem) {
  ceres::Solver::Summary summary;
  whiten.assign(rows.size(), Eigen::Matrix3d());
  int iterations = 0;
  for (int outer = 0; outer < std::max(1, opt.reweight_iterations); ++outer) {
    const EncoderCalibration cal = B.calibration();
    const Eigen::Matrix3d A = B.axes();
    ceres::Problem::Options po;
    problem = std::make_unique<ceres::Problem>(po);
    for (size_t r = 0; r < rows.size(); ++r) {
      const RunRow& row = run.rows[rows[r]];
      whiten[r] = whitening(row_covariance(row, A, dwrist_dcounts(cal, row.counts), opt.count_step));
      auto* f = new SweepResidual{row.counts - B.centre, row.p_rig_m, whiten[r], B.a0, B.e1, B.e2};
      problem->AddResidualBlock(new ceres::AutoDiffCostFunction<SweepResidual, 3, 3, 3, 3, 2, 2, 2, 3>(f), nullptr,
                                B.ax[0], B.ax[1], B.ax[2], B.dir[0], B.dir[1], B.dir[2], B.q);
    }
    if (opt.given_axes)
      for (auto& dv : B.dir) problem->SetParameterBlockConstant(dv);
    ceres::Solver::Options so;
    so.linear_solver_type = ceres::DENSE_QR;
    so.max_num_iterations = opt.max_iterations;
    so.function_tolerance = 1e-14;
    so.gradient_tolerance = 1e-14;
    so.parameter_tolerance = 1e-14;
    so.logging_type = ceres::SILENT;
    ceres::Solve(so, problem.get(), &summary);
    iterations += static_cast<int>(summary.iterations.size());
    if (summary.termination_type == ceres::FAILURE || !summary.IsSolutionUsable())
      fail(run, "the least-squares fit failed (" + summary.message + ")");
  }
  if (summary.termination_type != ceres::CONVERGENCE)
    fail(run, "the least-squares fit did not converge in " + std::to_string(opt.max_iterations) + " iterations");
  return iterations;
}

// The covariance of the free blocks in the 18-parameter layout [ax0 ax1 ax2 dir0 dir1 dir2 q] (zero for the
// directions when the axes are given).
Eigen::MatrixXd sweep_covariance(const EncoderRun& run, ceres::Problem& problem, const SweepBlocks& B, bool fit_axes) {
  std::vector<const double*> blocks = {B.ax[0], B.ax[1], B.ax[2]};
  std::vector<int> offsets = {0, 3, 6};
  if (fit_axes) blocks.insert(blocks.end(), {B.dir[0], B.dir[1], B.dir[2]}), offsets.insert(offsets.end(), {9, 11, 13});
  blocks.push_back(B.q);
  offsets.push_back(15);
  ceres::Covariance::Options co;
  // SPARSE_QR (SuiteSparse), not DENSE_SVD: Ceres is linked statically and its dense SVD (Eigen's BDCSVD) shares
  // Eigen's weak template kernels with our -march=native objects; in the stiffscope binary that mix corrupted the heap.
  co.algorithm_type = ceres::SPARSE_QR;
  ceres::Covariance covariance(co);
  std::vector<std::pair<const double*, const double*>> pairs;
  for (size_t a = 0; a < blocks.size(); ++a)
    for (size_t b = a; b < blocks.size(); ++b) pairs.emplace_back(blocks[a], blocks[b]);
  if (!covariance.Compute(pairs, &problem))
    fail(run, "the least-squares fit is rank deficient: the sweep does not determine every gain, offset and crank "
              "length (sweep each axis over a wide angle)");
  const int nfree = fit_axes ? 18 : 12;
  Eigen::MatrixXd cfree(nfree, nfree);
  covariance.GetCovarianceMatrix(blocks, cfree.data());  // row-major; symmetric, so the layout does not matter
  Eigen::MatrixXd cov = Eigen::MatrixXd::Zero(18, 18);
  std::vector<int> map;
  for (size_t b = 0; b < blocks.size(); ++b) {
    const int size = b < 3 ? 3 : (fit_axes && b < 6 ? 2 : 3);
    for (int k = 0; k < size; ++k) map.push_back(offsets[b] + k);
  }
  for (int i = 0; i < nfree; ++i)
    for (int j = 0; j < nfree; ++j) cov(map[i], map[j]) = cfree(i, j);
  return cov;
}

// The derived quantities of the parameters v (18-parameter layout): per axis [gain, offset at count 0, crank, counts
// per turn, zero count] (15), device_from_rig [rv, t] (6), non-orthogonality (3), S - E (3).
Eigen::VectorXd derived_quantities(const SweepBlocks& B, const EncoderFitOptions& opt, const Eigen::VectorXd& v) {
  Eigen::VectorXd y(27);
  Eigen::Matrix3d A;
  for (int i = 0; i < 3; ++i) {
    const double g = v[3 * i], oc = v[3 * i + 1], l = v[3 * i + 2];
    const double o0 = oc - g * B.centre[i];
    y.segment<5>(5 * i) << g, o0, l, 2 * kPi / g, -o0 / g;
    const double dv[2] = {v[9 + 2 * i], v[10 + 2 * i]};
    A.col(i) = B.axis_dir(i, dv);
  }
  const Eigen::Vector3d qv = v.segment<3>(15);
  Eigen::Vector3d d = B.d_nominal;
  vision::Rigid3 dfr;
  Eigen::Vector3d nonorth;
  if (!opt.given_axes) {
    const Axes a = axes_from(A, qv, B.d_nominal, opt.wrist_from_plate_m);
    dfr = a.device_from_rig;
    nonorth = a.non_orthogonality_rad;
  } else {
    dfr = opt.given_axes->device_from_rig;
    nonorth = axes_from(A, qv, B.d_nominal, opt.wrist_from_plate_m).non_orthogonality_rad;
    d = dfr * qv + opt.wrist_from_plate_m;  // plate_device = W - wrist_from_plate at theta = 0
  }
  y.segment<6>(15) << dfr.rotation_vector(), dfr.t_m;
  y.segment<3>(21) = nonorth;
  y.segment<3>(24) = d;
  return y;
}

// The result's calibration and device axes from the derived quantities y and their covariance cy.
void fill_fit(const EncoderRun& run, const SweepBlocks& B, const EncoderFitOptions& opt, const Eigen::VectorXd& y,
              const Eigen::MatrixXd& cy, EncoderFitResult& res) {
  const bool fit_axes = !opt.given_axes.has_value();
  auto sd = [&](int k) { return std::sqrt(std::max(0.0, cy(k, k))); };
  res.calibration.method = "least-squares";
  for (int i = 0; i < 3; ++i) {
    AxisFit& f = res.axes[i];
    f.model.gain_rad_per_count = y[5 * i];
    f.model.offset_rad = y[5 * i + 1];
    f.model.crank_length_m = y[5 * i + 2];
    f.model.s_minus_e_m = y[24 + i];
    f.gain_sd = sd(5 * i), f.offset_sd = sd(5 * i + 1), f.crank_length_sd_m = sd(5 * i + 2);
    f.counts_per_turn_sd = sd(5 * i + 3), f.zero_count_sd = sd(5 * i + 4);
    f.s_minus_e_fitted = !fit_axes;
    f.s_minus_e_sd_m = fit_axes ? 0 : sd(24 + i);
    res.calibration.axes[i] = f.model;
  }
  const Eigen::Matrix3d A = B.axes();
  if (fit_axes && A.determinant() <= 0)
    fail(run, "the measured axes form a left-handed frame: an encoder counts down along its axis (negate its counts)");
  DeviceAxesResult& dev = res.device;
  dev.axes.device_from_rig = vision::Rigid3::from_vector(y.segment<6>(15));
  if (!fit_axes) dev.axes.device_from_rig = opt.given_axes->device_from_rig;
  dev.axes.measured_axes_in_rig = A;
  dev.axes.covariance = fit_axes ? Eigen::Matrix<double, 6, 6>(cy.block<6, 6>(15, 15)) : opt.given_axes->covariance;
  for (int k = 0; k < 3; ++k) {
    dev.rotation_sd_rad[k] = std::sqrt(std::max(0.0, dev.axes.covariance(k, k)));
    dev.translation_sd_m[k] = std::sqrt(std::max(0.0, dev.axes.covariance(3 + k, 3 + k)));
    dev.non_orthogonality_rad[k] = y[21 + k];
    dev.non_orthogonality_sd_rad[k] = sd(21 + k);
  }
  res.calibration.axes_in_device = dev.axes.device_from_rig.R * A;
}

// The residuals of the fitted rows, their RMS and chi2 per degree of freedom.
void fit_residuals(const EncoderRun& run, const std::vector<size_t>& rows, const std::vector<Eigen::Matrix3d>& whiten, int nfree,
                   EncoderFitResult& res) {
  double chi2 = 0, sq = 0;
  for (size_t r = 0; r < rows.size(); ++r) {
    const RunRow& row = run.rows[rows[r]];
    const Eigen::Vector3d e = row.p_rig_m - res.plate_in_rig(row.counts);
    res.residuals_m.push_back(e);
    chi2 += (whiten[r] * e).squaredNorm();
    sq += e.squaredNorm();
  }
  const int n = static_cast<int>(rows.size());
  res.rms_m = std::sqrt(sq / n);
  res.chi2_per_dof = chi2 / std::max(1, 3 * n - nfree);
  res.device.axes.fit_rms_m = res.rms_m;
  res.device.chi2_per_dof = res.chi2_per_dof;
  res.device.rows = n;
}

}  // namespace

EncoderFitResult fit_encoders(const EncoderRun& run, const std::vector<size_t>& rows, const EncoderCalibration& initial,
                              const analysis::DeviceModel& device, const EncoderFitOptions& opt) {
  opt.check();
  if (const std::string c = initial.check(); !c.empty()) fail(run, "the initial encoder calibration is not usable: " + c);
  check_axis_motion(run, rows, initial, opt.min_distinct_counts, opt.min_span_rad, "the least-squares fit");
  const bool fit_axes = !opt.given_axes.has_value();
  SweepBlocks B = start_blocks(run, rows, initial, device, opt);
  std::vector<Eigen::Matrix3d> whiten;
  std::unique_ptr<ceres::Problem> problem;
  const int iterations = solve_sweep(run, rows, opt, B, whiten, problem);
  const Eigen::MatrixXd cov = sweep_covariance(run, *problem, B, fit_axes);
  Eigen::VectorXd x(18);
  for (int i = 0; i < 3; ++i) x.segment<3>(3 * i) = Eigen::Vector3d(B.ax[i][0], B.ax[i][1], B.ax[i][2]);
  for (int i = 0; i < 3; ++i) x.segment<2>(9 + 2 * i) = Eigen::Vector2d(B.dir[i][0], B.dir[i][1]);
  x.segment<3>(15) = Eigen::Vector3d(B.q[0], B.q[1], B.q[2]);
  auto derived = [&](const Eigen::VectorXd& v) { return derived_quantities(B, opt, v); };
  const Eigen::VectorXd y = derived(x);
  const Eigen::MatrixXd cy = propagate(derived, x, cov);
  EncoderFitResult res;
  res.rows = rows;
  res.iterations = iterations;
  fill_fit(run, B, opt, y, cy, res);
  res.plate_at_zero_rig_m = x.segment<3>(15);
  fit_residuals(run, rows, whiten, fit_axes ? 18 : 12, res);
  return res;
}

// ---- held-out rows ------------------------------------------------------------------------------------------------

RowSplit split_rows(const EncoderRun& run, double fraction, std::uint64_t seed) {
  RowSplit s;
  std::vector<size_t> sweep;
  bool checks = false;
  for (size_t k = 0; k < run.rows.size(); ++k) checks = checks || run.rows[k].role.kind == RunRole::Kind::Check;
  for (size_t k = 0; k < run.rows.size(); ++k) {
    const auto kind = run.rows[k].role.kind;
    if (kind == RunRole::Kind::Check) s.held_out.push_back(k);
    else if (kind == RunRole::Kind::Sweep && !checks) sweep.push_back(k);
    else s.fit.push_back(k);
  }
  std::mt19937_64 g(seed);
  for (size_t i = sweep.size(); i > 1; --i) std::swap(sweep[i - 1], sweep[g() % i]);  // Fisher-Yates
  const size_t h = static_cast<size_t>(std::lround(std::clamp(fraction, 0.0, 1.0) * double(sweep.size())));
  s.held_out.insert(s.held_out.end(), sweep.begin(), sweep.begin() + static_cast<long>(h));
  s.fit.insert(s.fit.end(), sweep.begin() + static_cast<long>(h), sweep.end());
  std::sort(s.fit.begin(), s.fit.end());
  std::sort(s.held_out.begin(), s.held_out.end());
  return s;
}

HeldOutError held_out_error(const EncoderRun& run, const std::vector<size_t>& rows, const EncoderCalibration& cal,
                            const vision::DeviceAxes& axes, const Eigen::Vector3d& wrist_from_plate_m) {
  HeldOutError h;
  double sq = 0, chi = 0;
  const Eigen::Matrix3d& R = axes.device_from_rig.R;
  for (size_t k : rows) {
    const RunRow& r = run.rows[k];
    const Eigen::Vector3d seen = axes.device_from_rig * r.p_rig_m + wrist_from_plate_m;  // W_r as the cameras see it
    const Eigen::Vector3d e = cal.wrist_m(r.counts) - seen;
    sq += e.squaredNorm();
    chi += e.dot((R * r.cov_m2 * R.transpose()).ldlt().solve(e));
    h.max_m = std::max(h.max_m, e.norm());
    ++h.count;
  }
  if (h.count) h.rms_m = std::sqrt(sq / h.count), h.chi_rms = std::sqrt(chi / h.count);
  return h;
}

}  // namespace stiffscope::calibration
