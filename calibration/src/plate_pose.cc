#include "stiffscope/calibration/plate_pose.hpp"

#include <ceres/autodiff_cost_function.h>
#include <ceres/ceres.h>
#include <ceres/rotation.h>

#include <Eigen/Dense>
#include <cmath>
#include <cstring>
#include <stdexcept>

namespace stiffscope::calibration {
namespace {

using vision::BrownConrady;
using vision::Rigid3;
constexpr int kNI = BrownConrady::kNumParams;

// The pose about which the local coordinates are taken (shared by the residuals of one fit).
struct PoseCentre {
  Eigen::Matrix3d R = Eigen::Matrix3d::Identity();
  Eigen::Vector3d t = Eigen::Vector3d::Zero();
};

// Solves the symmetric positive definite 5x5 system N x = b by Cholesky (templated: Ceres Jets go through it).
template <typename T>
bool solve5(T N[5][5], T b[5], T x[5]) {
  using std::sqrt;
  T L[5][5];
  for (int i = 0; i < 5; ++i)
    for (int j = 0; j <= i; ++j) {
      T s = N[i][j];
      for (int k = 0; k < j; ++k) s -= L[i][k] * L[j][k];
      if (i == j) {
        if (!(s > T(0))) return false;
        L[i][i] = sqrt(s);
      } else {
        L[i][j] = s / L[j][j];
      }
    }
  T y[5];
  for (int i = 0; i < 5; ++i) {
    T s = b[i];
    for (int k = 0; k < i; ++k) s -= L[i][k] * y[k];
    y[i] = s / L[i][i];
  }
  for (int i = 4; i >= 0; --i) {
    T s = y[i];
    for (int k = i + 1; k < 5; ++k) s -= L[k][i] * x[k];
    x[i] = s / L[i][i];
  }
  return true;
}

// The predicted ellipse centre of `circle` in a camera (intrinsics, cam_from_rig as rotation vector + translation m)
// for the pose exp([delta_rot]x) R + (t + delta_t): the rim's points go through BrownConrady::image_from_camera, and
// the centre is that of the conic fitted to them (algebraic fit A x^2 + B xy + C y^2 + D x + E y = 1 about their mean:
// exact for an ellipse, and for the slightly non-elliptic outline that distortion makes it is the centre the
// detector's ellipse fit finds, to < 1e-4 px).
template <typename T>
bool predict_centre(const T* intrinsics, const T* cam_from_rig, const T* delta, const PoseCentre& centre,
                    const vision::TargetCircle& circle, int rim_points, T* uv) {
  std::vector<std::array<T, 2>> pts(static_cast<size_t>(rim_points));
  T mean[2] = {T(0), T(0)};
  const double r = circle.diameter_m / 2;
  for (int k = 0; k < rim_points; ++k) {
    const double a = 2 * M_PI * k / rim_points;
    const Eigen::Vector3d q = centre.R * Eigen::Vector3d(circle.center_m.x() + r * std::cos(a), circle.center_m.y() + r * std::sin(a), 0);
    const T qt[3] = {T(q.x()), T(q.y()), T(q.z())};
    T p_rig[3], p_cam[3];
    ceres::AngleAxisRotatePoint(delta, qt, p_rig);
    for (int i = 0; i < 3; ++i) p_rig[i] += T(centre.t[i]) + delta[3 + i];
    ceres::AngleAxisRotatePoint(cam_from_rig, p_rig, p_cam);
    for (int i = 0; i < 3; ++i) p_cam[i] += cam_from_rig[3 + i];
    if (!(p_cam[2] > T(0))) return false;
    BrownConrady::image_from_camera(intrinsics, p_cam, pts[k].data());
    mean[0] += pts[k][0] / double(rim_points);
    mean[1] += pts[k][1] / double(rim_points);
  }
  T spread = T(0);
  for (const auto& p : pts) spread += (p[0] - mean[0]) * (p[0] - mean[0]) + (p[1] - mean[1]) * (p[1] - mean[1]);
  using std::sqrt;
  const T s = sqrt(spread / double(rim_points));  // ~ the radius in px: for conditioning only (the fit is scale free)
  T N[5][5], b[5], c[5];
  for (int i = 0; i < 5; ++i) {
    b[i] = T(0);
    for (int j = 0; j < 5; ++j) N[i][j] = T(0);
  }
  for (const auto& p : pts) {
    const T x = (p[0] - mean[0]) / s, y = (p[1] - mean[1]) / s;
    const T row[5] = {x * x, x * y, y * y, x, y};
    for (int i = 0; i < 5; ++i) {
      b[i] += row[i];
      for (int j = 0; j <= i; ++j) N[i][j] += row[i] * row[j];
    }
  }
  for (int i = 0; i < 5; ++i)
    for (int j = i + 1; j < 5; ++j) N[i][j] = N[j][i];
  if (!solve5(N, b, c)) return false;
  // Centre: gradient of the conic is zero, [2A B; B 2C] x = -[D; E].
  const T det = T(4) * c[0] * c[2] - c[1] * c[1];
  if (!(det > T(0))) return false;
  uv[0] = mean[0] + s * (c[1] * c[4] - T(2) * c[2] * c[3]) / det;
  uv[1] = mean[1] + s * (c[1] * c[3] - T(2) * c[0] * c[4]) / det;
  return true;
}

struct Observation {
  int camera = 0;
  int circle = 0;
  Eigen::Vector2d uv_px = Eigen::Vector2d::Zero();
  Eigen::Matrix2d cov_px2 = Eigen::Matrix2d::Identity();
  Eigen::Matrix2d sqrt_info = Eigen::Matrix2d::Identity();  // U with U^T U = cov^-1
};

// The whitened residual U (predicted - observed) with the rig's parameters as blocks (for d pose / d rig).
struct FullResidual {
  const PoseCentre* centre;
  const vision::TargetCircle* circle;
  const Observation* obs;
  int rim_points;
  template <typename T>
  bool operator()(const T* intrinsics, const T* cam_from_rig, const T* delta, T* res) const {
    T uv[2];
    if (!predict_centre(intrinsics, cam_from_rig, delta, *centre, *circle, rim_points, uv)) return false;
    const T e[2] = {uv[0] - obs->uv_px.x(), uv[1] - obs->uv_px.y()};
    res[0] = obs->sqrt_info(0, 0) * e[0] + obs->sqrt_info(0, 1) * e[1];
    res[1] = obs->sqrt_info(1, 0) * e[0] + obs->sqrt_info(1, 1) * e[1];
    return true;
  }
};

// The same with the rig fixed (the fit itself: 6 derivatives per evaluation instead of 21).
struct PoseResidual {
  FullResidual full;
  std::array<double, kNI> intrinsics;
  Eigen::Matrix<double, 6, 1> cam_from_rig;
  template <typename T>
  bool operator()(const T* delta, T* res) const {
    T in[kNI], ex[6];
    for (int k = 0; k < kNI; ++k) in[k] = T(intrinsics[k]);
    for (int k = 0; k < 6; ++k) ex[k] = T(cam_from_rig[k]);
    return full(in, ex, delta, res);
  }
};

Eigen::Matrix3d skew(const Eigen::Vector3d& v) {
  Eigen::Matrix3d S;
  S << 0, -v.z(), v.y(), v.z(), 0, -v.x(), -v.y(), v.x(), 0;
  return S;
}

// The inverse of SO(3)'s left Jacobian: log(exp(e) exp(w)) = w + J_l^-1(w) e + O(e^2).
Eigen::Matrix3d left_jacobian_inverse(const Eigen::Vector3d& w) {
  const double th = w.norm();
  const Eigen::Matrix3d W = skew(w);
  const double c = th < 1e-4 ? 1.0 / 12 + th * th / 720 : (1 / (th * th) - (1 + std::cos(th)) / (2 * th * std::sin(th)));
  return Eigen::Matrix3d::Identity() - 0.5 * W + c * W * W;
}

// Rigid transform from plate points to rig points (least squares, Kabsch).
Rigid3 fit_rigid(const std::vector<Eigen::Vector3d>& plate, const std::vector<Eigen::Vector3d>& rig) {
  Eigen::Vector3d mp = Eigen::Vector3d::Zero(), mr = Eigen::Vector3d::Zero();
  for (size_t i = 0; i < plate.size(); ++i) mp += plate[i] / plate.size(), mr += rig[i] / rig.size();
  Eigen::Matrix3d S = Eigen::Matrix3d::Zero();
  for (size_t i = 0; i < plate.size(); ++i) S += (rig[i] - mr) * (plate[i] - mp).transpose();
  Eigen::JacobiSVD<Eigen::Matrix3d> svd(S, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Eigen::Matrix3d D = Eigen::Matrix3d::Identity();
  if ((svd.matrixU() * svd.matrixV().transpose()).determinant() < 0) D(2, 2) = -1;
  Rigid3 T;
  T.R = svd.matrixU() * D * svd.matrixV().transpose();
  T.t_m = mr - T.R * mp;
  return T;
}

uint64_t fnv1a(uint64_t h, const void* data, size_t n) {
  const auto* p = static_cast<const unsigned char*>(data);
  for (size_t i = 0; i < n; ++i) h = (h ^ p[i]) * 1099511628211ull;
  return h;
}

}  // namespace

void PlatePoseOptions::check() const {
  auto fail = [](const std::string& why) { throw std::invalid_argument("plate pose options: " + why + "."); };
  if (rim_points < 6 || rim_points > 360) fail("rim_points must be 6 to 360");
  if (max_iterations < 1) fail("max_iterations must be at least 1");
}

uint64_t rig_fingerprint(const vision::StereoRig& rig) {
  uint64_t h = 1469598103934665603ull;
  for (const auto& c : rig.cameras) {
    h = fnv1a(h, c.name.data(), c.name.size() + 1);
    h = fnv1a(h, &c.model.width_px, sizeof(int));
    h = fnv1a(h, &c.model.height_px, sizeof(int));
  }
  const Eigen::VectorXd v = rig.parameter_vector();
  return fnv1a(h, v.data(), sizeof(double) * v.size());
}

Eigen::Vector2d predicted_ellipse_center_px(const vision::StereoRig& rig, int camera, const Rigid3& rig_from_plate,
                                            const vision::TargetCircle& circle, int rim_points) {
  const auto& c = rig.cameras.at(static_cast<size_t>(camera));
  const PoseCentre centre{rig_from_plate.R, rig_from_plate.t_m};
  const Eigen::Matrix<double, 6, 1> ext = c.cam_from_rig.to_vector();
  const double delta[6] = {0, 0, 0, 0, 0, 0};
  double uv[2];
  if (!predict_centre(c.model.params.data(), ext.data(), delta, centre, circle, std::max(rim_points, 6), uv))
    throw std::invalid_argument("predicted_ellipse_center_px: circle " + std::to_string(circle.id) + " is not in front of camera '" +
                                c.name + "'.");
  return {uv[0], uv[1]};
}

PlatePose estimate_plate_pose(const vision::StereoRig& rig, const vision::Target& target,
                              const std::vector<vision::Detection>& detections, const PlatePoseOptions& options) {
  options.check();
  if (detections.size() != rig.cameras.size())
    throw std::invalid_argument("the plate pose needs one detection per camera of the rig (" + std::to_string(rig.cameras.size()) +
                                "), not " + std::to_string(detections.size()) + ".");
  const size_t nc = target.circles.size();
  if (nc < 3) throw std::invalid_argument("the plate pose needs a target of at least three circles.");
  PlatePose out;
  out.rig_fingerprint = rig_fingerprint(rig);
  std::vector<Observation> obs;
  for (size_t k = 0; k < detections.size(); ++k) {
    const auto& d = detections[k];
    if (!d.ok || d.circles.size() != nc) continue;
    out.cameras.push_back(static_cast<int>(k));
    for (size_t i = 0; i < nc; ++i) {
      Observation o;
      o.camera = static_cast<int>(k);
      o.circle = d.circles[i].id;
      o.uv_px = d.circles[i].fit.ellipse.center_px;
      o.cov_px2 = d.circles[i].fit.center_cov_px2;
      Eigen::LLT<Eigen::Matrix2d> llt(o.cov_px2.inverse());
      if (o.circle < 0 || o.circle >= static_cast<int>(nc) || !o.uv_px.allFinite() || llt.info() != Eigen::Success)
        throw std::invalid_argument("camera '" + rig.cameras[k].name + "': circle " + std::to_string(o.circle) +
                                    " has no usable centre or covariance.");
      o.sqrt_info = llt.matrixU();
      obs.push_back(o);
    }
  }
  if (out.cameras.size() < 2)
    throw std::invalid_argument("the plate pose needs the plate found by at least two cameras (found by " +
                                std::to_string(out.cameras.size()) + ").");
  // Start: each circle triangulated from its ellipse centres, then the rigid plate -> rig fit of those points.
  std::vector<Eigen::Vector3d> plate_pts, rig_pts;
  for (size_t i = 0; i < nc; ++i) {
    std::vector<vision::PixelObservation> po;
    for (const auto& o : obs)
      if (o.circle == static_cast<int>(i)) po.push_back({o.camera, o.uv_px, o.cov_px2});
    rig_pts.push_back(vision::triangulate(rig, po).p_rig_m);
    plate_pts.emplace_back(target.circles[i].center_m.x(), target.circles[i].center_m.y(), 0);
  }
  const Rigid3 start = fit_rigid(plate_pts, rig_pts);
  PoseCentre centre{start.R, start.t_m};

  // The fit: Ceres, one auto-differentiated residual per circle and camera, on the local coordinates.
  double delta[6] = {0, 0, 0, 0, 0, 0};
  ceres::Problem::Options po;
  ceres::Problem problem(po);
  for (const auto& o : obs) {
    const auto& cam = rig.cameras[o.camera];
    auto* f = new PoseResidual{{&centre, &target.circles[o.circle], &o, options.rim_points}, cam.model.params,
                               cam.cam_from_rig.to_vector()};
    problem.AddResidualBlock(new ceres::AutoDiffCostFunction<PoseResidual, 2, 6>(f), nullptr, delta);
  }
  ceres::Solver::Options so;
  so.linear_solver_type = ceres::DENSE_QR;
  so.max_num_iterations = options.max_iterations;
  so.function_tolerance = 1e-12;
  so.gradient_tolerance = 1e-14;
  so.parameter_tolerance = 1e-12;
  so.logging_type = ceres::SILENT;
  so.num_threads = 1;
  ceres::Solver::Summary summary;
  ceres::Solve(so, &problem, &summary);
  if (summary.termination_type != ceres::CONVERGENCE && summary.termination_type != ceres::NO_CONVERGENCE)
    throw std::invalid_argument("the plate pose fit failed (" + summary.message + ").");
  out.iterations = static_cast<int>(summary.iterations.size());
  // Re-centre the local coordinates on the minimum (the covariance is about it).
  centre.R = vision::rotation_from_vector(Eigen::Vector3d(delta[0], delta[1], delta[2])) * centre.R;
  centre.t += Eigen::Vector3d(delta[3], delta[4], delta[5]);
  std::fill(delta, delta + 6, 0.0);
  out.rig_from_plate.R = centre.R;
  out.rig_from_plate.t_m = centre.t;

  // Covariance and d pose / d rig at the minimum: H = J^T J (whitened), dpose/drig = -H^-1 J^T J_rig.
  const int np = rig.parameter_count();
  Matrix6d H = Matrix6d::Zero();
  Eigen::MatrixXd G = Eigen::MatrixXd::Zero(6, np);
  double sse = 0;
  for (const auto& o : obs) {
    const auto& cam = rig.cameras[o.camera];
    ceres::AutoDiffCostFunction<FullResidual, 2, kNI, 6, 6> cost(
        new FullResidual{&centre, &target.circles[o.circle], &o, options.rim_points});
    const Eigen::Matrix<double, 6, 1> ext = cam.cam_from_rig.to_vector();
    const double* params[3] = {cam.model.params.data(), ext.data(), delta};
    Eigen::Matrix<double, 2, kNI, Eigen::RowMajor> Ji;
    Eigen::Matrix<double, 2, 6, Eigen::RowMajor> Je, Jp;
    double* jac[3] = {Ji.data(), Je.data(), Jp.data()};
    Eigen::Vector2d r;
    if (!cost.Evaluate(params, r.data(), jac))
      throw std::invalid_argument("the plate lies behind camera '" + cam.name + "'.");
    H += Jp.transpose() * Jp;
    G.middleCols(rig.intrinsics_offset(o.camera), kNI) += Jp.transpose() * Ji;
    if (o.camera > 0) G.middleCols(rig.pose_offset(o.camera), 6) += Jp.transpose() * Je;
    CircleResidual cr;
    cr.camera = o.camera;
    cr.id = o.circle;
    cr.residual_px = -o.sqrt_info.triangularView<Eigen::Upper>().solve(r);  // detected - predicted
    cr.normalized = r.norm();
    sse += cr.residual_px.squaredNorm();
    out.chi2 += r.squaredNorm();
    out.residuals.push_back(cr);
  }
  out.rms_px = std::sqrt(sse / obs.size());
  out.dof = static_cast<int>(2 * obs.size()) - 6;
  Eigen::LDLT<Matrix6d> ldlt(H);
  if (ldlt.info() != Eigen::Success || !ldlt.isPositive())
    throw std::invalid_argument("the plate pose is not determined by the detections (degenerate geometry).");
  out.covariance_pixels = ldlt.solve(Matrix6d::Identity());
  out.covariance_pixels = 0.5 * (out.covariance_pixels + out.covariance_pixels.transpose()).eval();
  out.jacobian_rig = -out.covariance_pixels * G;
  out.covariance = out.covariance_pixels;
  if (rig.covariance.size() != 0) out.covariance += out.jacobian_rig * rig.covariance * out.jacobian_rig.transpose();
  return out;
}

Vector6d Displacement::vector() const {
  Vector6d v;
  v << translation_m, rotation_rad;
  return v;
}

Vector6d Displacement::standard_deviation() const { return covariance.diagonal().cwiseMax(0).cwiseSqrt(); }

namespace {

// The device-frame displacement at W_r as a function of device_from_rig's rotation vector (for its Jacobian).
struct WristInDevice {
  Eigen::Vector3d d_plate_rig, rotation_rig, wrist_from_plate;
  Eigen::Matrix3d Q;  // R_after R_before^T
  template <typename T>
  bool operator()(const T* rv, T* out) const {
    // r = R_dr^T w (the lever in rig axes), d_W = d_P + (Q - I) r, out = (R_dr d_W, R_dr omega)
    const T w[3] = {T(wrist_from_plate.x()), T(wrist_from_plate.y()), T(wrist_from_plate.z())};
    const T minus_rv[3] = {-rv[0], -rv[1], -rv[2]};
    T r[3];
    ceres::AngleAxisRotatePoint(minus_rv, w, r);
    T dW[3];
    for (int i = 0; i < 3; ++i) {
      dW[i] = T(d_plate_rig[i]) - r[i];
      for (int j = 0; j < 3; ++j) dW[i] += T(Q(i, j)) * r[j];
    }
    const T om[3] = {T(rotation_rig.x()), T(rotation_rig.y()), T(rotation_rig.z())};
    ceres::AngleAxisRotatePoint(rv, dW, out);
    ceres::AngleAxisRotatePoint(rv, om, out + 3);
    return true;
  }
};

void finish_covariance(const vision::StereoRig& rig, const Matrix6d& device_cov, Displacement& d, bool same_capture) {
  if (same_capture) {
    const Matrix6d J = d.jacobian_before + d.jacobian_after;
    d.covariance_pixels = J * d.covariance_before_pixels * J.transpose();
  } else {
    d.covariance_pixels = d.jacobian_before * d.covariance_before_pixels * d.jacobian_before.transpose() +
                          d.jacobian_after * d.covariance_after_pixels * d.jacobian_after.transpose();
  }
  d.covariance = d.covariance_pixels;
  if (rig.covariance.size() != 0) d.covariance += d.jacobian_rig * rig.covariance * d.jacobian_rig.transpose();
  d.covariance += d.jacobian_device * device_cov * d.jacobian_device.transpose();
  d.covariance = (0.5 * (d.covariance + d.covariance.transpose())).eval();
}

}  // namespace

PlateDisplacement plate_displacement(const vision::StereoRig& rig, const PlatePose& before, const PlatePose& after) {
  const uint64_t fp = rig_fingerprint(rig);
  if (before.rig_fingerprint != after.rig_fingerprint)
    throw std::invalid_argument("the before and after poses were measured with different rigs (or calibrations).");
  if (before.rig_fingerprint != fp)
    throw std::invalid_argument("the poses were measured with another rig (or calibration) than " +
                                (rig.name.empty() ? std::string("the one given") : "'" + rig.name + "'") + ".");
  const int np = rig.parameter_count();
  if (before.jacobian_rig.rows() != 6 || before.jacobian_rig.cols() != np || after.jacobian_rig.cols() != np)
    throw std::invalid_argument("the poses carry no Jacobian for this rig's parameters.");
  const bool same = before.capture >= 0 && before.capture == after.capture;
  const Eigen::Matrix3d Q = after.rig_from_plate.R * before.rig_from_plate.R.transpose();
  const Eigen::Vector3d omega = Rigid3{Q, Eigen::Vector3d::Zero()}.rotation_vector();
  const Eigen::Matrix3d Jli = left_jacobian_inverse(omega);

  PlateDisplacement out;
  Displacement& p = out.plate;
  p.frame = DisplacementFrame::Rig;
  p.point_m = before.rig_from_plate.t_m;
  p.translation_m = after.rig_from_plate.t_m - before.rig_from_plate.t_m;
  p.rotation_rad = omega;
  // Columns: (d_rot, d_t) of each pose; rows: (translation, rotation).
  p.jacobian_after.block<3, 3>(0, 3) = Eigen::Matrix3d::Identity();
  p.jacobian_after.block<3, 3>(3, 0) = Jli;
  p.jacobian_before.block<3, 3>(0, 3) = -Eigen::Matrix3d::Identity();
  p.jacobian_before.block<3, 3>(3, 0) = -Jli * Q;
  p.covariance_before_pixels = before.covariance_pixels;
  p.covariance_after_pixels = after.covariance_pixels;
  p.jacobian_rig = p.jacobian_before * before.jacobian_rig + p.jacobian_after * after.jacobian_rig;
  p.before_capture = before.capture;
  p.after_capture = after.capture;
  p.rig_fingerprint = fp;
  finish_covariance(rig, Matrix6d::Zero(), p, same);

  if (rig.device && rig.plate) {
    const auto& dev = *rig.device;
    const Eigen::Matrix3d& Rdr = dev.device_from_rig.R;
    const Eigen::Vector3d w = rig.plate->wrist_from_plate_m;
    const Eigen::Vector3d r = Rdr.transpose() * w;  // W - P in rig axes
    Displacement d = p;
    d.frame = DisplacementFrame::Device;
    d.point_m = Rdr * before.rig_from_plate.t_m + w + dev.device_from_rig.t_m;
    const Eigen::Vector3d dW_rig = p.translation_m + (Q - Eigen::Matrix3d::Identity()) * r;
    d.translation_m = Rdr * dW_rig;
    d.rotation_rad = Rdr * omega;
    // d(d_W)/d pose: after: d_rot -> -[Q r]x, d_t -> I; before: d_rot -> Q [r]x, d_t -> -I. Then rotate into the device.
    Matrix6d A = p.jacobian_after, B = p.jacobian_before;
    A.block<3, 3>(0, 0) = -skew(Q * r);
    B.block<3, 3>(0, 0) = Q * skew(r);
    Matrix6d Rot = Matrix6d::Zero();
    Rot.block<3, 3>(0, 0) = Rdr;
    Rot.block<3, 3>(3, 3) = Rdr;
    d.jacobian_after = Rot * A;
    d.jacobian_before = Rot * B;
    d.jacobian_rig = d.jacobian_before * before.jacobian_rig + d.jacobian_after * after.jacobian_rig;
    // The device axes' rotation (its translation does not move a displacement).
    ceres::AutoDiffCostFunction<WristInDevice, 6, 3> f(new WristInDevice{p.translation_m, omega, w, Q});
    const Eigen::Vector3d rv = dev.device_from_rig.rotation_vector();
    const double* params[1] = {rv.data()};
    Eigen::Matrix<double, 6, 3, Eigen::RowMajor> Jrv;
    double* jac[1] = {Jrv.data()};
    Vector6d check;
    f.Evaluate(params, check.data(), jac);
    d.jacobian_device.setZero();
    d.jacobian_device.leftCols<3>() = Jrv;
    finish_covariance(rig, dev.covariance, d, same);
    out.wrist = d;
  }
  return out;
}

Matrix6d cross_covariance(const vision::StereoRig& rig, const Displacement& a, const Displacement& b) {
  if (a.frame != b.frame) throw std::invalid_argument("cross_covariance: the displacements are in different frames.");
  if (a.rig_fingerprint != b.rig_fingerprint || a.rig_fingerprint != rig_fingerprint(rig))
    throw std::invalid_argument("cross_covariance: the displacements were measured with different rigs (or calibrations).");
  Matrix6d C = Matrix6d::Zero();
  const std::pair<int, const Matrix6d*> ca[2] = {{a.before_capture, &a.jacobian_before}, {a.after_capture, &a.jacobian_after}};
  const std::pair<int, const Matrix6d*> cb[2] = {{b.before_capture, &b.jacobian_before}, {b.after_capture, &b.jacobian_after}};
  const Matrix6d* cov_a[2] = {&a.covariance_before_pixels, &a.covariance_after_pixels};
  for (int i = 0; i < 2; ++i)
    for (int j = 0; j < 2; ++j)
      if (ca[i].first >= 0 && ca[i].first == cb[j].first) C += *ca[i].second * *cov_a[i] * cb[j].second->transpose();
  if (rig.covariance.size() != 0 && a.jacobian_rig.size() != 0 && b.jacobian_rig.size() != 0)
    C += a.jacobian_rig * rig.covariance * b.jacobian_rig.transpose();
  if (a.frame == DisplacementFrame::Device && rig.device)
    C += a.jacobian_device * rig.device->covariance * b.jacobian_device.transpose();
  return C;
}

Eigen::Vector3d thesis_translation_m(const vision::StereoRig& rig, const std::vector<vision::Detection>& before,
                                     const std::vector<vision::Detection>& after) {
  if (before.size() != rig.cameras.size() || after.size() != rig.cameras.size())
    throw std::invalid_argument("thesis_translation_m: one detection per camera before and after.");
  Eigen::MatrixXd A(0, 3);
  Eigen::VectorXd b(0);
  for (size_t k = 0; k < rig.cameras.size(); ++k) {
    const auto &db = before[k], &da = after[k];
    if (!db.ok || !da.ok || db.circles.size() != da.circles.size() || db.circles.empty()) continue;
    Eigen::Vector2d m = Eigen::Vector2d::Zero();
    for (size_t i = 0; i < db.circles.size(); ++i)
      m += (da.circles[i].fit.ellipse.center_px - db.circles[i].fit.ellipse.center_px) / db.circles.size();
    const double scale = 0.5 * (db.scale_m_per_px + da.scale_m_per_px);
    const Eigen::Matrix3d& R = rig.cameras[k].cam_from_rig.R;
    A.conservativeResize(A.rows() + 2, 3);
    b.conservativeResize(b.rows() + 2);
    A.row(A.rows() - 2) = R.row(0);
    A.row(A.rows() - 1) = R.row(1);
    b.tail<2>() = m * scale;
  }
  if (A.rows() < 4) throw std::invalid_argument("thesis_translation_m: needs the plate in at least two cameras before and after.");
  return A.colPivHouseholderQr().solve(b);
}

}  // namespace stiffscope::calibration
