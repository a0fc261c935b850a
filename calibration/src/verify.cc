// The acceptance test's figures and their causes (calibration/verify.hpp).
#include "stiffscope/calibration/verify.hpp"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <stdexcept>

namespace stiffscope::calibration {
namespace {

Eigen::Matrix3d skew(const Eigen::Vector3d& v) {
  Eigen::Matrix3d m;
  m << 0, -v.z(), v.y(), v.z(), 0, -v.x(), -v.y(), v.x(), 0;
  return m;
}

// Judges a figure against its limit, or k_sigma x its own u when no limit is given.
void judge(VerifyFigure& f, const std::optional<double>& limit, double k_sigma) {
  f.limit = limit ? *limit : k_sigma * f.sigma;
  f.exceeded = std::abs(f.value) > f.limit;
}

// The sd of a vector estimate along its own direction (sqrt of the covariance's mean eigenvalue when it is ~0).
double sigma_along(const Eigen::Vector3d& x, const Eigen::Matrix3d& cov) {
  if (x.norm() < 1e-300) return std::sqrt(cov.trace() / 3);
  const Eigen::Vector3d n = x.normalized();
  return std::sqrt(n.dot(cov * n));
}

// The moves' lengths (verify_move_pairs): E = |measured| - |predicted| and u(E) along the move.
void move_lengths(const std::vector<VerifyPosition>& p, const Eigen::MatrixXd& rig_cov, VerifyResult& r) {
  r.move_pairs = verify_move_pairs(static_cast<int>(p.size()));
  double sum_e2 = 0;
  size_t worst = 0;
  for (const auto& [a, b] : r.move_pairs) {
    const Eigen::Vector3d pred = p[b].predicted_m - p[a].predicted_m, meas = p[b].measured_m - p[a].measured_m;
    const double len = pred.norm();
    if (!(len > 0)) throw std::invalid_argument("verify: the move from position " + std::to_string(a) + " to " + std::to_string(b) + " has no predicted length.");
    const Eigen::Vector3d n = pred / len;
    const Eigen::Matrix3d cov = p[a].predicted_cov_m2 + p[b].predicted_cov_m2 + p[a].measured_cov_m2 + p[b].measured_cov_m2;
    double var_rig = 0;
    if (rig_cov.size() > 0 && p[a].measured_jacobian_rig.size() > 0 && p[b].measured_jacobian_rig.size() > 0) {
      const Eigen::RowVectorXd g = n.transpose() * (p[b].measured_jacobian_rig - p[a].measured_jacobian_rig);
      var_rig = g * rig_cov * g.transpose();
    }
    const double e = meas.norm() - len;
    r.length_m.push_back(len);
    r.length_error_m.push_back(e);
    r.length_sigma_m.push_back(std::sqrt(n.dot(cov * n) + var_rig));
    if (std::abs(e) >= std::abs(r.length_error_m[worst])) worst = r.length_error_m.size() - 1;
    sum_e2 += e * e;
  }
  r.moves = static_cast<int>(r.move_pairs.size());
  r.rms_length_error_m = std::sqrt(sum_e2 / r.moves);
  r.max_length_error_m.value = std::abs(r.length_error_m[worst]);
  r.max_length_error_m.sigma = r.length_sigma_m[worst];
}

// The largest rotation a move reads back, with that move's u (the two poses' rotation covariances).
void move_rotations(const std::vector<VerifyPosition>& p, const Eigen::MatrixXd& rig_cov, VerifyResult& r) {
  double worst_z = -1;
  for (const auto& [a, b] : r.move_pairs) {
    const Eigen::Vector3d rot = vision::Rigid3{p[b].measured_R * p[a].measured_R.transpose(), Eigen::Vector3d::Zero()}.rotation_vector();
    Eigen::Matrix3d cov = p[a].rotation_cov_rad2 + p[b].rotation_cov_rad2;
    if (rig_cov.size() > 0 && p[a].rotation_jacobian_rig.cols() == rig_cov.rows() && p[b].rotation_jacobian_rig.cols() == rig_cov.rows()) {
      const Eigen::MatrixXd d = p[b].rotation_jacobian_rig - p[a].rotation_jacobian_rig;
      cov += d * rig_cov * d.transpose();
    }
    const double s = sigma_along(rot, cov), z = s > 0 ? rot.norm() / s : rot.norm();
    if (z > worst_z) worst_z = z, r.max_rotation_rad.value = rot.norm(), r.max_rotation_rad.sigma = s;
  }
}

// measured - predicted = c + s d + D v (v . d) + omega x d over the positions (generalised least squares).
void fit_positions(const std::vector<VerifyPosition>& p, const Eigen::Vector3d& v, const Eigen::MatrixXd& rig_cov, VerifyResult& r) {
  Eigen::Matrix<double, 8, 8> A = Eigen::Matrix<double, 8, 8>::Zero();
  Eigen::Matrix<double, 8, 1> b = Eigen::Matrix<double, 8, 1>::Zero();
  std::vector<Eigen::Matrix<double, 3, 8>> Js;
  std::vector<Eigen::Matrix3d> Ws;
  for (size_t k = 0; k < p.size(); ++k) {
    const Eigen::Vector3d d = p[k].predicted_m - p[0].predicted_m, res = p[k].measured_m - p[k].predicted_m;
    Eigen::Matrix<double, 3, 8> J;
    J << Eigen::Matrix3d::Identity(), d, v * v.dot(d), -skew(d);
    const Eigen::Matrix3d C = p[k].predicted_cov_m2 + p[k].measured_cov_m2;
    Eigen::LDLT<Eigen::Matrix3d> ldlt(C);
    if (ldlt.info() != Eigen::Success || !(C.determinant() > 0))
      throw std::invalid_argument("verify: position " + std::to_string(k) + " has a covariance that is not positive definite.");
    const Eigen::Matrix3d W = ldlt.solve(Eigen::Matrix3d::Identity());
    A += J.transpose() * W * J;
    b += J.transpose() * W * res;
    Js.push_back(J), Ws.push_back(W);
  }
  Eigen::FullPivLU<Eigen::Matrix<double, 8, 8>> lu(A);
  if (!lu.isInvertible()) throw std::invalid_argument("verify: the positions do not span the volume (the scale and direction fit is singular).");
  Eigen::Matrix<double, 8, 8> cov = lu.inverse();
  const Eigen::Matrix<double, 8, 1> x = cov * b;
  // The rig's calibration, shared by every position: x moves by cov sum_k J_k^T W_k (d measured_k / d rig).
  bool jacobians = rig_cov.size() > 0;
  for (const auto& q : p) jacobians = jacobians && q.measured_jacobian_rig.rows() == 3 && q.measured_jacobian_rig.cols() == rig_cov.rows();
  if (jacobians) {
    Eigen::MatrixXd M = Eigen::MatrixXd::Zero(8, rig_cov.rows());
    for (size_t k = 0; k < p.size(); ++k) M += Js[k].transpose() * Ws[k] * p[k].measured_jacobian_rig;
    const Eigen::MatrixXd G = cov * M;
    cov += G * rig_cov * G.transpose();
  }
  r.positions_chi2 = 0;
  for (size_t k = 0; k < p.size(); ++k) {
    const Eigen::Vector3d e = p[k].measured_m - p[k].predicted_m - Js[k] * x;
    r.positions_chi2 += e.dot(Ws[k] * e);
  }
  r.positions_dof = 3 * static_cast<int>(p.size()) - 8;
  r.scale_error_ppm = {x[3] * 1e6, std::sqrt(cov(3, 3)) * 1e6};
  r.along_minus_across_ppm = {x[4] * 1e6, std::sqrt(cov(4, 4)) * 1e6};
  r.direction_rotation_rad = x.tail<3>();
  r.direction_error_rad = {x.tail<3>().norm(), sigma_along(x.tail<3>(), cov.bottomRightCorner<3, 3>())};
}

std::string fmt(const char* f, double a, double b = 0, double c = 0, double d = 0) {
  char buf[512];
  std::snprintf(buf, sizeof buf, f, a, b, c, d);
  return buf;
}

}  // namespace

std::string VerifyLimits::check() const {
  auto bad = [](const std::optional<double>& v, double max) { return v && !(*v > 0 && *v < max); };
  if (bad(max_length_error_m, 1e-2)) return "max_length_error_m must be above 0 and below 0.01 m.";
  if (bad(max_scale_error_ppm, 1e5)) return "max_scale_error_ppm must be above 0 and below 100000.";
  if (bad(max_direction_error_rad, 0.1)) return "max_direction_error_rad must be above 0 and below 0.1 rad.";
  if (bad(max_rotation_rad, 0.1)) return "max_rotation_rad must be above 0 and below 0.1 rad.";
  if (bad(max_ray_residual_px, 100)) return "max_ray_residual_px must be above 0 and below 100 px.";
  if (bad(max_artefact_error_m, 1e-2)) return "max_artefact_error_m must be above 0 and below 0.01 m.";
  if (!(k_sigma >= 1 && k_sigma <= 10)) return "k_sigma must be between 1 and 10.";
  return "";
}

VerifyLimits verify_limits_of(const vision::StereoRig& rig, const VerifyLimits& given) {
  VerifyLimits l = given;
  if (!rig.verify_limits) return l;
  const vision::RigVerifyLimits& f = *rig.verify_limits;
  auto pick = [](std::optional<double>& out, const std::optional<double>& file, double unit) {
    if (!out && file) out = *file * unit;
  };
  pick(l.max_length_error_m, f.max_length_error_um, 1e-6);
  pick(l.max_scale_error_ppm, f.max_scale_error_ppm, 1);
  pick(l.max_direction_error_rad, f.max_direction_error_mrad, 1e-3);
  pick(l.max_rotation_rad, f.max_rotation_mrad, 1e-3);
  pick(l.max_ray_residual_px, f.max_ray_residual_px, 1);
  pick(l.max_artefact_error_m, f.max_artefact_error_um, 1e-6);
  return l;
}

std::vector<std::pair<int, int>> verify_move_pairs(int positions) {
  std::vector<std::pair<int, int>> out;
  for (int k = 1; k < positions; ++k) out.emplace_back(0, k);
  if (positions >= 3 && (positions - 1) % 2 == 0) {
    const int h = (positions - 1) / 2;
    for (int k = 1; k <= h; ++k) out.emplace_back(k, k + h);
  }
  return out;
}

VerifyResult verify_positions(const std::vector<VerifyPosition>& positions, const VerifyLimits& limits,
                              const Eigen::Vector3d& viewing_direction, const Eigen::MatrixXd& rig_covariance) {
  const std::string why = limits.check();
  if (!why.empty()) throw std::invalid_argument("verify limits: " + why);
  if (positions.size() < 4) throw std::invalid_argument("verify: at least 4 positions are needed, " + std::to_string(positions.size()) + " given.");
  VerifyResult r;
  r.positions = static_cast<int>(positions.size());
  move_lengths(positions, rig_covariance, r);
  move_rotations(positions, rig_covariance, r);
  fit_positions(positions, viewing_direction.normalized(), rig_covariance, r);
  const double k = limits.k_sigma;
  judge(r.max_length_error_m, limits.max_length_error_m, k);
  judge(r.scale_error_ppm, limits.max_scale_error_ppm, k);
  judge(r.along_minus_across_ppm, limits.max_scale_error_ppm, k);
  judge(r.direction_error_rad, limits.max_direction_error_rad, k);
  judge(r.max_rotation_rad, limits.max_rotation_rad, k);
  r.causes = verify_causes(r, k);
  r.pass = r.causes.empty();
  return r;
}

std::vector<std::string> verify_causes(const VerifyResult& r, double k_sigma) {
  std::vector<std::string> c;
  const bool rays = r.ray_residual_px.exceeded, moves = r.scale_error_ppm.exceeded, art = r.artefact_scale_ppm.exceeded;
  const bool aniso = r.along_minus_across_ppm.exceeded;
  const bool have_artefact = r.distances > 0;
  const double s = r.scale_error_ppm.value, sa = r.artefact_scale_ppm.value;
  const double u_diff = std::hypot(r.scale_error_ppm.sigma, r.artefact_scale_ppm.sigma);
  if (rays)
    c.push_back(fmt("A camera has moved since calibration: the two cameras' rays to each circle miss each other by %.3f px RMS where the "
                    "detector allows %.3f px (limit %.3f px), so the rig file's relative pose of the cameras no longer holds.",
                    r.ray_residual_px.value, r.ray_residual_px.sigma, r.ray_residual_px.limit));
  const bool depth = r.artefact_depth_slope_ppm.exceeded;
  if (!rays && depth)
    c.push_back(fmt("A camera has turned in the plane of the baseline since calibration (the cameras' convergence): the rays still meet, "
                    "but the circles' scale changes by %.0f +- %.0f ppm per 100 mm of depth (limit %.0f), where a baseline or a target "
                    "file error would scale them alike at every depth.",
                    r.artefact_depth_slope_ppm.value, r.artefact_depth_slope_ppm.sigma, r.artefact_depth_slope_ppm.limit));
  else if (!rays && aniso)
    c.push_back(fmt("A camera has turned in the plane of the baseline since calibration (the cameras' convergence): the rays still meet, "
                    "but depth reads %.0f +- %.0f ppm against the scale across the view (limit %.0f ppm).",
                    r.along_minus_across_ppm.value, r.along_minus_across_ppm.sigma, r.along_minus_across_ppm.limit));
  else if (!rays && moves && (!have_artefact || (art && std::abs(s - sa) <= k_sigma * u_diff)))
    c.push_back(fmt(have_artefact ? "The rig's stereo scale is off (the rig file's baseline): the encoders' moves read %.0f +- %.0f ppm and "
                                    "the plate's circle spacing %.0f +- %.0f ppm, alike at every depth, and the rays meet."
                                  : "The rig's stereo scale is off (the rig file's baseline, or the encoders): the moves read %.0f +- %.0f ppm.",
                    s, r.scale_error_ppm.sigma, sa, r.artefact_scale_ppm.sigma));
  else if (!rays && art && !moves)
    c.push_back(fmt("The target file's circle spacing is off: the circles triangulated one by one are %.0f +- %.0f ppm from the file's "
                    "distances (limit %.0f ppm) while the encoders' moves read true (%.0f ppm).",
                    sa, r.artefact_scale_ppm.sigma, r.artefact_scale_ppm.limit, s));
  else if (!rays && moves && have_artefact && !art)
    c.push_back(fmt("The encoders' moves read %.0f +- %.0f ppm (limit %.0f ppm) while the plate's circles read true: the encoder "
                    "calibration (gains, crank lengths) or the device is off, not the cameras.",
                    s, r.scale_error_ppm.sigma, r.scale_error_ppm.limit));
  else if (!rays && moves && art)
    c.push_back(fmt("Two scales are off at once: the encoders' moves read %.0f ppm and the plate's circles %.0f ppm (they differ by more "
                    "than %.0f of their u), so both the rig's baseline and the target file's spacing are suspect.",
                    s, sa, k_sigma));
  if (r.direction_error_rad.exceeded)
    c.push_back(fmt("The moves read turned by %.3f +- %.3f mrad against the encoders' (limit %.3f mrad): the cameras have turned against "
                    "the device since its axes were measured (device-axes fit, or a camera moved).",
                    r.direction_error_rad.value * 1e3, r.direction_error_rad.sigma * 1e3, r.direction_error_rad.limit * 1e3));
  if (r.max_rotation_rad.exceeded)
    c.push_back(fmt("A pure translation reads back a rotation of %.3f +- %.3f mrad (limit %.3f mrad): the pose fit cannot reconcile the "
                    "target file with the cameras' geometry (any cause above), or the plate is not rigid on its mount.",
                    r.max_rotation_rad.value * 1e3, r.max_rotation_rad.sigma * 1e3, r.max_rotation_rad.limit * 1e3));
  if (r.max_artefact_error_m.exceeded && !art && !rays)
    c.push_back(fmt("A circle distance reads %.2f +- %.2f um from the target file's (limit %.2f um) with no common scale: one circle is "
                    "misplaced in the file or badly detected.",
                    r.max_artefact_error_m.value * 1e6, r.max_artefact_error_m.sigma * 1e6, r.max_artefact_error_m.limit * 1e6));
  if (r.max_length_error_m.exceeded && c.empty())
    c.push_back(fmt("The length measurement error reaches %.2f +- %.2f um (limit %.2f um) with no scale, direction or ray error behind it: "
                    "a single move is off (the plate slipped, or an encoder reading).",
                    r.max_length_error_m.value * 1e6, r.max_length_error_m.sigma * 1e6, r.max_length_error_m.limit * 1e6));
  else if (r.max_length_error_m.exceeded)
    c.push_back(fmt("So the length measurement error reaches %.2f +- %.2f um (limit %.2f um).", r.max_length_error_m.value * 1e6,
                    r.max_length_error_m.sigma * 1e6, r.max_length_error_m.limit * 1e6));
  return c;
}

CircleArtefact circle_artefact(const vision::StereoRig& rig, const vision::Target& target, const PlatePose& pose,
                               const std::vector<vision::Detection>& detections, int position) {
  CircleArtefact out;
  std::vector<vision::TriangulatedPoint> pts;
  for (const auto& circle : target.circles) {
    std::vector<vision::PixelObservation> obs;
    for (int c : pose.cameras) {
      const auto& dc = detections[static_cast<size_t>(c)].circles[static_cast<size_t>(circle.id)];
      const Eigen::Vector3d centre_rig = pose.rig_from_plate * Eigen::Vector3d(circle.center_m.x(), circle.center_m.y(), 0);
      const Eigen::Vector2d offset = predicted_ellipse_center_px(rig, c, pose.rig_from_plate, circle) - vision::project_in_rig(rig, c, centre_rig);
      obs.push_back({c, dc.fit.ellipse.center_px - offset, dc.fit.center_cov_px2});
    }
    const vision::TriangulatedPoint t = vision::triangulate(rig, obs);
    for (const auto& o : obs) {
      const Eigen::Vector2d e = o.uv_px - vision::project_in_rig(rig, o.camera, t.p_rig_m);
      out.chi2 += e.dot(o.cov_px2.inverse() * e);
      out.sum_px2 += e.squaredNorm();
      ++out.residuals;
    }
    // E[sum e^2] = (2 cameras - 3) / (2 cameras) of the observations' total variance, for a well-conditioned point.
    double var = 0;
    for (const auto& o : obs) var += o.cov_px2.trace();
    out.expected_px2 += var * (2.0 * obs.size() - 3) / (2.0 * obs.size());
    out.dof += 2 * static_cast<int>(obs.size()) - 3;
    pts.push_back(t);
  }
  for (size_t i = 0; i < pts.size(); ++i)
    for (size_t j = i + 1; j < pts.size(); ++j) {
      const Eigen::Vector3d d = pts[j].p_rig_m - pts[i].p_rig_m;
      const Eigen::Vector3d n = d.normalized();
      VerifyDistance vd;
      vd.position = position, vd.circle_a = static_cast<int>(i), vd.circle_b = static_cast<int>(j);
      vd.measured_m = d.norm();
      vd.nominal_m = (target.circles[j].center_m - target.circles[i].center_m).norm();
      vd.sigma_m = std::sqrt(n.dot((pts[i].cov_m2 + pts[j].cov_m2) * n));
      vd.midpoint_rig_m = 0.5 * (pts[i].p_rig_m + pts[j].p_rig_m);
      out.distances.push_back(vd);
    }
  return out;
}

namespace {

// The circle artefact's figures over every capture: the weighted mean scale, the largest distance error, the rays.
// u_rig: the scale's u from the rig's calibration (0 without a covariance), a common scale of every distance.
// The circles' relative errors against depth (v . midpoint): weighted least squares e = a + b (depth - mean depth).
void artefact_depth_slope(const Eigen::Vector3d& v, double birge, VerifyResult& r) {
  double sw = 0, swz = 0;
  for (const auto& d : r.artefact) {
    const double w = std::pow(d.nominal_m / d.sigma_m, 2);
    sw += w, swz += w * v.dot(d.midpoint_rig_m);
  }
  const double zbar = swz / sw;
  double szz = 0, sze = 0;
  for (const auto& d : r.artefact) {
    const double w = std::pow(d.nominal_m / d.sigma_m, 2), dz = v.dot(d.midpoint_rig_m) - zbar;
    szz += w * dz * dz, sze += w * dz * (d.measured_m / d.nominal_m - 1);
  }
  if (!(szz > 0)) return;
  r.artefact_depth_slope_ppm = {sze / szz * 0.1 * 1e6, birge / std::sqrt(szz) * 0.1 * 1e6};
}

void artefact_figures(const std::vector<CircleArtefact>& a, double u_rig, const Eigen::Vector3d& v, VerifyResult& r) {
  double sw = 0, swe = 0, chi2 = 0, px2 = 0, expected = 0, worst_z = -1;
  int residuals = 0;
  for (const auto& ca : a) {
    for (const auto& d : ca.distances) {
      const double e = d.measured_m / d.nominal_m - 1, s = d.sigma_m / d.nominal_m;
      sw += 1 / (s * s), swe += e / (s * s);
      const double err = d.measured_m - d.nominal_m, u = std::hypot(d.sigma_m, u_rig * d.nominal_m);
      if (std::abs(err) / u > worst_z) worst_z = std::abs(err) / u, r.max_artefact_error_m = {std::abs(err), u};
      r.artefact.push_back(d);
    }
    chi2 += ca.chi2, px2 += ca.sum_px2, expected += ca.expected_px2, residuals += ca.residuals;
  }
  r.distances = static_cast<int>(r.artefact.size());
  // The distances of one capture share its four points, so the mean's u is taken from the scatter when it is the
  // larger (the points' errors are then not independent of each other across the six distances).
  double scatter = 0;
  const double mean = swe / sw;
  for (const auto& d : r.artefact) scatter += std::pow((d.measured_m / d.nominal_m - 1 - mean) / (d.sigma_m / d.nominal_m), 2);
  const double birge = r.distances > 1 ? std::max(1.0, std::sqrt(scatter / (r.distances - 1))) : 1.0;
  r.artefact_scale_ppm = {mean * 1e6, std::hypot(birge / std::sqrt(sw), u_rig) * 1e6};
  artefact_depth_slope(v, birge, r);
  r.ray_residual_px = {std::sqrt(px2 / residuals), std::sqrt(expected / residuals)};
  (void)chi2;
}

// The circles' weighted mean scale over every capture, triangulated with `rig`.
double artefact_scale(const vision::StereoRig& rig, const vision::Target& target, const std::vector<VerifyCapture>& captures,
                      const std::vector<PlatePose>& poses) {
  double sw = 0, swe = 0;
  for (size_t k = 0; k < captures.size(); ++k)
    for (const auto& d : circle_artefact(rig, target, poses[k], captures[k].detections, static_cast<int>(k)).distances) {
      const double s = d.sigma_m / d.nominal_m;
      sw += 1 / (s * s), swe += (d.measured_m / d.nominal_m - 1) / (s * s);
    }
  return swe / sw;
}

// The u the rig's calibration gives the circles' scale: its gradient in the rig's parameters (central differences,
// each parameter moved by its own sd), through the rig's covariance.
double artefact_scale_rig_sigma(const vision::StereoRig& rig, const vision::Target& target, const std::vector<VerifyCapture>& captures,
                                const std::vector<PlatePose>& poses) {
  const Eigen::VectorXd theta = rig.parameter_vector();
  Eigen::VectorXd g = Eigen::VectorXd::Zero(theta.size());
  for (int j = 0; j < theta.size(); ++j) {
    const double h = std::sqrt(std::max(0.0, rig.covariance(j, j)));
    if (!(h > 0)) continue;
    vision::StereoRig plus = rig, minus = rig;
    Eigen::VectorXd t = theta;
    t[j] += h, plus.set_parameter_vector(t);
    t[j] -= 2 * h, minus.set_parameter_vector(t);
    g[j] = (artefact_scale(plus, target, captures, poses) - artefact_scale(minus, target, captures, poses)) / (2 * h);
  }
  return std::sqrt(std::max(0.0, g.dot(rig.covariance * g)));
}

}  // namespace

VerifyResult verify_captures(const vision::StereoRig& rig, const vision::Target& target, const std::vector<VerifyCapture>& captures,
                             const VerifyLimits& limits) {
  if (!rig.device || !rig.plate)
    throw std::invalid_argument("verify: the rig " + rig.source + " does not know its device axes and plate mount (run the device-axes fit first).");
  if (captures.size() < 4) throw std::invalid_argument("verify: at least 4 positions are needed, " + std::to_string(captures.size()) + " given.");
  const vision::Rigid3 rig_from_device = rig.device->device_from_rig.inverse();
  Eigen::Vector3d centroid = Eigen::Vector3d::Zero();
  for (const auto& c : target.circles) centroid += Eigen::Vector3d(c.center_m.x(), c.center_m.y(), 0) / static_cast<double>(target.circles.size());
  // The plate's axes in the device: the mount's when the rig knows them, else those of the first pose (the platform
  // only translates, so they are the same at every position).
  Eigen::Matrix3d plate_R = rig.plate->device_from_plate_R ? *rig.plate->device_from_plate_R : Eigen::Matrix3d::Identity();
  bool plate_R_known = rig.plate->device_from_plate_R.has_value();
  std::vector<VerifyPosition> positions;
  std::vector<CircleArtefact> artefacts;
  std::vector<PlatePose> poses;
  for (size_t k = 0; k < captures.size(); ++k) {
    PlatePose pose;
    try {
      pose = estimate_plate_pose(rig, target, captures[k].detections);
    } catch (const std::invalid_argument& e) {
      throw std::invalid_argument("verify: position " + std::to_string(k) + ": " + e.what());
    }
    // The point followed is the circles' centroid, the pose's best-determined point (a rotation error of the fit moves
    // circle 0, 18 mm off it, by 18 um per mrad): measured R c + t, predicted W - mount + R_device_from_plate c.
    const Eigen::Vector3d rc = pose.rig_from_plate.R * centroid;
    Eigen::Matrix<double, 3, 6> G;  // d point / d local pose coordinates (d_rot, d_t)
    G << -skew(rc), Eigen::Matrix3d::Identity();
    if (!plate_R_known) plate_R = rig.device->device_from_rig.R * pose.rig_from_plate.R, plate_R_known = true;
    VerifyPosition p;
    p.predicted_m = rig_from_device * (captures[k].encoder_wrist_m - rig.plate->wrist_from_plate_m) + rig_from_device.R * plate_R * centroid;
    p.predicted_cov_m2 = rig_from_device.R * captures[k].encoder_cov_m2 * rig_from_device.R.transpose();
    p.measured_m = rc + pose.rig_from_plate.t_m;
    p.measured_cov_m2 = G * pose.covariance_pixels * G.transpose();
    p.measured_R = pose.rig_from_plate.R;
    p.rotation_cov_rad2 = pose.covariance_pixels.topLeftCorner<3, 3>();
    if (rig.covariance.size() > 0 && pose.jacobian_rig.rows() == 6)
      p.measured_jacobian_rig = G * pose.jacobian_rig, p.rotation_jacobian_rig = pose.jacobian_rig.topRows(3);
    positions.push_back(p);
    poses.push_back(pose);
    artefacts.push_back(circle_artefact(rig, target, pose, captures[k].detections, static_cast<int>(k)));
  }
  Eigen::Vector3d view = Eigen::Vector3d::Zero();
  for (const auto& c : rig.cameras) view += c.cam_from_rig.R.transpose().col(2);
  VerifyResult r = verify_positions(positions, limits, view.normalized(), rig.covariance);
  artefact_figures(artefacts, rig.covariance.size() > 0 ? artefact_scale_rig_sigma(rig, target, captures, poses) : 0.0, view.normalized(), r);
  judge(r.artefact_depth_slope_ppm, std::nullopt, limits.k_sigma);
  judge(r.artefact_scale_ppm, limits.max_scale_error_ppm, limits.k_sigma);
  judge(r.max_artefact_error_m, limits.max_artefact_error_m, limits.k_sigma);
  judge(r.ray_residual_px, limits.max_ray_residual_px, limits.k_sigma);
  r.causes = verify_causes(r, limits.k_sigma);
  r.pass = r.causes.empty();
  return r;
}

namespace {
nlohmann::json figure_json(const VerifyFigure& f, double unit) {
  return {{"value", f.value * unit}, {"sigma", f.sigma * unit}, {"limit", f.limit * unit}, {"exceeded", f.exceeded}};
}
}  // namespace

nlohmann::json verify_to_json(const VerifyResult& r) {
  nlohmann::json moves = nlohmann::json::array(), dist = nlohmann::json::array();
  for (size_t m = 0; m < r.move_pairs.size(); ++m)
    moves.push_back({{"from", r.move_pairs[m].first}, {"to", r.move_pairs[m].second}, {"length_mm", r.length_m[m] * 1e3},
                     {"length_error_um", r.length_error_m[m] * 1e6}, {"sigma_um", r.length_sigma_m[m] * 1e6}});
  for (const auto& d : r.artefact)
    dist.push_back({{"position", d.position}, {"circles", {d.circle_a, d.circle_b}}, {"nominal_mm", d.nominal_m * 1e3},
                    {"error_um", (d.measured_m - d.nominal_m) * 1e6}, {"sigma_um", d.sigma_m * 1e6}});
  return {{"format", "stiffscope-verify-1"},
          {"pass", r.pass},
          {"causes", r.causes},
          {"positions", r.positions},
          {"figures",
           {{"max_length_error_um", figure_json(r.max_length_error_m, 1e6)},
            {"rms_length_error_um", r.rms_length_error_m * 1e6},
            {"scale_error_ppm", figure_json(r.scale_error_ppm, 1)},
            {"along_minus_across_ppm", figure_json(r.along_minus_across_ppm, 1)},
            {"direction_error_mrad", figure_json(r.direction_error_rad, 1e3)},
            {"max_rotation_mrad", figure_json(r.max_rotation_rad, 1e3)},
            {"ray_residual_px", figure_json(r.ray_residual_px, 1)},
            {"artefact_scale_ppm", figure_json(r.artefact_scale_ppm, 1)},
            {"max_artefact_error_um", figure_json(r.max_artefact_error_m, 1e6)},
            {"artefact_depth_slope_ppm_per_100mm", figure_json(r.artefact_depth_slope_ppm, 1)},
            {"positions_chi2", r.positions_chi2},
            {"positions_dof", r.positions_dof}}},
          {"moves", moves},
          {"circle_distances", dist}};
}

}  // namespace stiffscope::calibration
