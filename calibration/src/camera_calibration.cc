// Mono and stereo calibration in Ceres (see camera_calibration.hpp).
#include "stiffscope/calibration/camera_calibration.hpp"

#include <ceres/ceres.h>
#include <ceres/rotation.h>

#include <Eigen/Dense>
#include <algorithm>
#include <array>
#include <cmath>
#include <map>
#include <numeric>
#include <opencv2/calib3d.hpp>
#include <set>

#include "stiffscope/analysis/statistics.hpp"
#include "stiffscope/calibration/projected_circle.hpp"
#include "stiffscope/core/text.hpp"

namespace stiffscope::calibration {
namespace {

constexpr int kNI = vision::BrownConrady::kNumParams;
using Pose6 = std::array<double, 6>;
using Intr = std::array<double, kNI>;
using Point3 = std::array<double, 3>;

// ---- residuals ------------------------------------------------------------------------------------------------

struct ResidualBase {
  Eigen::Vector2d uv;
  Eigen::Matrix2d W;  // whitening: r = W (predicted - measured)
  double radius_m;
  template <typename T>
  bool finish(const T* intr, const T* R, const T* t, const T* point, T* res) const {
    T pred[2];
    project_circle_center(intr, R, t, point, radius_m, pred);
    const T e0 = pred[0] - uv.x(), e1 = pred[1] - uv.y();
    res[0] = W(0, 0) * e0 + W(0, 1) * e1;
    res[1] = W(1, 0) * e0 + W(1, 1) * e1;
    return true;
  }
};

// Camera 0 (the rig frame): cam0_from_target is the view's pose.
struct MonoResidual : ResidualBase {
  template <typename T>
  bool operator()(const T* intr, const T* pose, const T* point, T* res) const {
    T R[9];
    ceres::AngleAxisToRotationMatrix(pose, ceres::RowMajorAdapter3x3(R));
    return finish(intr, R, pose + 3, point, res);
  }
};

// Camera c > 0: cam_c_from_target = cam_c_from_cam0 (the extrinsic block) * cam0_from_target (the view's pose).
struct StereoResidual : ResidualBase {
  template <typename T>
  bool operator()(const T* intr, const T* pose, const T* extr, const T* point, T* res) const {
    T Rp[9], Re[9], R[9], t[3];
    ceres::AngleAxisToRotationMatrix(pose, ceres::RowMajorAdapter3x3(Rp));
    ceres::AngleAxisToRotationMatrix(extr, ceres::RowMajorAdapter3x3(Re));
    for (int i = 0; i < 3; ++i) {
      for (int j = 0; j < 3; ++j) R[i * 3 + j] = Re[i * 3 + 0] * Rp[0 * 3 + j] + Re[i * 3 + 1] * Rp[1 * 3 + j] + Re[i * 3 + 2] * Rp[2 * 3 + j];
      t[i] = Re[i * 3 + 0] * pose[3] + Re[i * 3 + 1] * pose[4] + Re[i * 3 + 2] * pose[5] + extr[3 + i];
    }
    return finish(intr, R, t, point, res);
  }
};

// The gauge of target-point refinement: inner constraints. The refined points' offsets from nominal have no mean
// translation, rotation or scale change (2-D: 4 conditions; 3-D: 7), held by a stiff linear penalty.
class GaugeCost : public ceres::CostFunction {
 public:
  GaugeCost(std::vector<Eigen::Vector3d> nominal, bool with_z) : nominal_(std::move(nominal)), z_(with_z) {
    Eigen::Vector3d c = Eigen::Vector3d::Zero();
    for (const auto& p : nominal_) c += p;
    c /= nominal_.size();
    double spread = 0;
    for (const auto& p : nominal_) spread += (p - c).squaredNorm();
    spread = std::sqrt(spread / nominal_.size());
    for (const auto& p : nominal_) {
      const Eigen::Vector3d q = (p - c) / spread;  // centred, unit spread: rotation/scale rows like translation rows
      Eigen::Matrix<double, 7, 3> G = Eigen::Matrix<double, 7, 3>::Zero();
      G(0, 0) = 1, G(1, 1) = 1;               // translation x, y
      G(2, 0) = -q.y(), G(2, 1) = q.x();      // rotation about z
      G(3, 0) = q.x(), G(3, 1) = q.y();       // scale
      G(4, 2) = 1;                            // translation z
      G(5, 2) = q.y();                        // rotation about x
      G(6, 2) = -q.x();                       // rotation about y
      G_.push_back(G * (kWeight / std::sqrt(double(nominal_.size()))));
    }
    set_num_residuals(z_ ? 7 : 4);
    for (size_t k = 0; k < nominal_.size(); ++k) mutable_parameter_block_sizes()->push_back(3);
  }
  bool Evaluate(double const* const* params, double* residuals, double** jacobians) const override {
    const int m = num_residuals();
    Eigen::Map<Eigen::VectorXd> r(residuals, m);
    r.setZero();
    for (size_t k = 0; k < nominal_.size(); ++k) {
      const Eigen::Vector3d d = Eigen::Map<const Eigen::Vector3d>(params[k]) - nominal_[k];
      r += G_[k].topRows(m) * d;
      if (jacobians && jacobians[k]) Eigen::Map<Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor>>(jacobians[k], m, 3) = G_[k].topRows(m);
    }
    return true;
  }

 private:
  static constexpr double kWeight = 1e8;  // 1 um of net offset -> a residual of ~100 (observations are ~1)
  std::vector<Eigen::Vector3d> nominal_;
  bool z_;
  std::vector<Eigen::Matrix<double, 7, 3>> G_;
};

// ---- problem state --------------------------------------------------------------------------------------------

struct Obs {
  int view, camera, id;
  Eigen::Vector2d uv;
  Eigen::Matrix2d cov;
};

struct State {
  std::vector<Intr> intr;                    // per camera
  std::vector<Pose6> extr;                   // per camera: cam_c_from_cam0 (identity for camera 0)
  std::vector<Pose6> pose;                   // per view: cam0_from_target
  std::map<int, Point3> points;              // target points by id (nominal, or refined)
  std::map<int, Eigen::Vector3d> nominal;    // their nominal positions
  std::set<int> refined;                     // ids whose position is estimated
};

Pose6 to_pose6(const vision::Rigid3& T) {
  const auto v = T.to_vector();
  Pose6 p;
  for (int k = 0; k < 6; ++k) p[k] = v[k];
  return p;
}
vision::Rigid3 from_pose6(const Pose6& p) {
  Eigen::Matrix<double, 6, 1> v;
  for (int k = 0; k < 6; ++k) v[k] = p[k];
  return vision::Rigid3::from_vector(v);
}

// Predicted pixel of an observation, through the same functors as the residuals.
Eigen::Vector2d predict(const State& s, const Obs& o, double radius) {
  const ResidualBase base{Eigen::Vector2d::Zero(), Eigen::Matrix2d::Identity(), radius};
  double r[2];
  const double* point = s.points.at(o.id).data();
  if (o.camera == 0) {
    MonoResidual{base}(s.intr[0].data(), s.pose[o.view].data(), point, r);
  } else {
    StereoResidual{base}(s.intr[o.camera].data(), s.pose[o.view].data(), s.extr[o.camera].data(), point, r);
  }
  return {r[0], r[1]};
}

// W with W^T W = (C + f^2 I)^-1.
Eigen::Matrix2d whitening(const Eigen::Matrix2d& cov_px2, double floor_px) {
  const Eigen::Matrix2d C = cov_px2 + Eigen::Matrix2d::Identity() * std::max(floor_px * floor_px, 1e-12);
  const Eigen::Matrix2d L = C.llt().matrixL();
  return L.inverse();
}

constexpr double kRayleighMedian = 1.1774100225154747;  // median of |r| for a 2-D unit Gaussian

struct Settings {
  double radius_m = 0;
  double floor_px = 0;
  double huber = 0;  // Huber threshold on the whitened residual norm (0: none)
  bool fix_k3 = false;
  bool refine_z = false;
  int max_iterations = 100;
  int threads = 1;
};

// One bundle adjustment over a set of observations; keeps the problem for the covariance.
class Adjustment {
 public:
  Adjustment(State& s, const std::vector<Obs>& obs, const Settings& st) : s_(s), st_(st) {
    ceres::Problem::Options po;
    po.enable_fast_removal = false;
    problem_ = std::make_unique<ceres::Problem>(po);
    for (const Obs& o : obs) {
      const ResidualBase base{o.uv, whitening(o.cov, st.floor_px), st.radius_m};
      ceres::LossFunction* loss = st.huber > 0 ? new ceres::HuberLoss(st.huber) : nullptr;
      double* point = s.points.at(o.id).data();
      if (o.camera == 0) {
        problem_->AddResidualBlock(new ceres::AutoDiffCostFunction<MonoResidual, 2, kNI, 6, 3>(new MonoResidual{base}), loss,
                                   s.intr[0].data(), s.pose[o.view].data(), point);
      } else {
        problem_->AddResidualBlock(new ceres::AutoDiffCostFunction<StereoResidual, 2, kNI, 6, 6, 3>(new StereoResidual{base}),
                                   loss, s.intr[o.camera].data(), s.pose[o.view].data(), s.extr[o.camera].data(), point);
      }
    }
    std::vector<Eigen::Vector3d> nominal;
    std::vector<double*> refined_blocks;
    for (auto& [id, p] : s.points) {
      if (!problem_->HasParameterBlock(p.data())) continue;
      if (!s.refined.count(id)) {
        problem_->SetParameterBlockConstant(p.data());
        continue;
      }
      if (!st.refine_z) problem_->SetManifold(p.data(), new ceres::SubsetManifold(3, {2}));
      nominal.push_back(s.nominal.at(id));
      refined_blocks.push_back(p.data());
    }
    if (!refined_blocks.empty()) problem_->AddResidualBlock(new GaugeCost(nominal, st.refine_z), nullptr, refined_blocks);
    if (st.fix_k3)
      for (auto& in : s.intr)
        if (problem_->HasParameterBlock(in.data()))
          problem_->SetManifold(in.data(), new ceres::SubsetManifold(kNI, {vision::BrownConrady::kK3}));
  }

  ceres::Solver::Summary solve() {
    ceres::Solver::Options o;
    o.linear_solver_type = ceres::DENSE_SCHUR;
    auto* ordering = new ceres::ParameterBlockOrdering;
    for (auto& p : s_.pose)
      if (problem_->HasParameterBlock(p.data())) ordering->AddElementToGroup(p.data(), 0);
    for (auto& in : s_.intr)
      if (problem_->HasParameterBlock(in.data())) ordering->AddElementToGroup(in.data(), 1);
    for (auto& e : s_.extr)
      if (problem_->HasParameterBlock(e.data())) ordering->AddElementToGroup(e.data(), 1);
    for (auto& [id, p] : s_.points)
      if (problem_->HasParameterBlock(p.data())) ordering->AddElementToGroup(p.data(), 1);
    o.linear_solver_ordering.reset(ordering);
    o.max_num_iterations = st_.max_iterations;
    o.num_threads = st_.threads;
    o.function_tolerance = 1e-10;
    o.gradient_tolerance = 1e-12;
    o.parameter_tolerance = 1e-10;
    o.logging_type = ceres::SILENT;
    ceres::Solver::Summary summary;
    ceres::Solve(o, problem_.get(), &summary);
    return summary;
  }

  ceres::Problem& problem() { return *problem_; }

 private:
  State& s_;
  Settings st_;
  std::unique_ptr<ceres::Problem> problem_;
};

// Residual statistics at the current state.
struct Stats {
  std::vector<Eigen::Vector2d> e;   // unweighted, px
  std::vector<double> rw;           // whitened norm
  double sigma = 1;                 // a-posteriori standard deviation of the whitened residuals (inliers)
  std::vector<char> inlier;
};

Stats residual_stats(const State& s, const std::vector<Obs>& obs, const Settings& st, double outlier_sigmas, int free_params) {
  Stats out;
  out.e.resize(obs.size());
  out.rw.resize(obs.size());
  for (size_t k = 0; k < obs.size(); ++k) {
    out.e[k] = predict(s, obs[k], st.radius_m) - obs[k].uv;
    out.rw[k] = (whitening(obs[k].cov, st.floor_px) * out.e[k]).norm();
  }
  double sigma = std::max(analysis::median(out.rw, 0) / kRayleighMedian, 1e-12);
  out.inlier.assign(obs.size(), 1);
  for (int it = 0; it < 3; ++it) {
    double ss = 0;
    int n = 0;
    for (size_t k = 0; k < obs.size(); ++k) {
      out.inlier[k] = out.rw[k] <= outlier_sigmas * sigma;
      if (out.inlier[k]) ss += out.rw[k] * out.rw[k], ++n;
    }
    const int dof = std::max(1, 2 * n - free_params);
    sigma = std::sqrt(ss / dof);
  }
  out.sigma = sigma;
  return out;
}

// The isotropic error beyond the detector's covariance (a variance component): the redundancy-corrected mean
// squared residual of the inliers minus what their covariances explain.
double estimate_floor_px(const std::vector<Obs>& obs, const Stats& st, int free_params) {
  double ee = 0, tr = 0;
  int n = 0;
  for (size_t k = 0; k < obs.size(); ++k) {
    if (!st.inlier[k]) continue;
    ee += st.e[k].squaredNorm();
    tr += obs[k].cov.trace();
    ++n;
  }
  if (n == 0) return 0;
  const double redundancy = std::max(0.05, double(2 * n - free_params) / (2.0 * n));
  return std::sqrt(std::max(0.0, (ee / redundancy - tr) / (2.0 * n)));
}

// The rotation that minimises the sum of angular distances to the others (a robust mean of a few rotations).
Pose6 medoid_pose(const std::vector<vision::Rigid3>& poses) {
  size_t best = 0;
  double best_cost = 1e300;
  for (size_t a = 0; a < poses.size(); ++a) {
    double c = 0;
    for (size_t b = 0; b < poses.size(); ++b)
      c += Eigen::AngleAxisd(poses[a].R.transpose() * poses[b].R).angle() + 10 * (poses[a].t_m - poses[b].t_m).norm();
    if (c < best_cost) best_cost = c, best = a;
  }
  return to_pose6(poses[best]);
}

struct Setup {
  int n_cams = 0;
  std::vector<int> used;            // indices of used views
  std::vector<Obs> obs;             // of the used views
};

int free_parameters(const State& s, const Setup& su, const Settings& st) {
  int p = su.n_cams * (kNI - (st.fix_k3 ? 1 : 0)) + (su.n_cams - 1) * 6 + 6 * static_cast<int>(su.used.size());
  if (!s.refined.empty()) p += static_cast<int>(s.refined.size()) * (st.refine_z ? 3 : 2) - (st.refine_z ? 7 : 4);
  return p;
}

std::vector<Obs> observations_of(const std::vector<CalibrationView>& views, const std::vector<int>& used,
                                 const std::vector<std::vector<char>>& seen) {
  std::vector<Obs> obs;
  for (int v : used)
    for (size_t c = 0; c < views[v].cameras.size(); ++c) {
      if (!seen[v][c]) continue;
      for (const auto& p : views[v].cameras[c]) obs.push_back({v, static_cast<int>(c), p.id, p.uv_px, p.cov_px2});
    }
  return obs;
}

// Iterates solve / floor estimate until the floor settles. Returns the final adjustment (for the covariance).
struct RunResult {
  std::unique_ptr<Adjustment> adjustment;
  double floor_px = 0;  // the last estimate of the floor (the solution's weights used settings.floor_px)
  Stats stats;
  Settings settings;
  int iterations = 0;
  bool converged = true;
};

RunResult run_adjustment(State& s, const Setup& su, Settings st, const CalibrationOptions& opt, bool chessboard) {
  RunResult out;
  const bool no_cov = std::all_of(su.obs.begin(), su.obs.end(), [](const Obs& o) { return o.cov.isZero(0); });
  if (st.floor_px <= 0) {
    // a first floor from the starting residuals (robust: the median-based scale of the unweighted errors)
    st.floor_px = 1;
    const Stats start = residual_stats(s, su.obs, st, opt.outlier_sigmas, free_parameters(s, su, st));
    st.floor_px = no_cov || chessboard ? std::max(start.sigma, 0.05) : std::max(estimate_floor_px(su.obs, start, free_parameters(s, su, st)), 1e-3);
  }
  for (int round = 0; round < 6; ++round) {
    const int P = free_parameters(s, su, st);
    // robust scale from the residuals at the start of this round
    const Stats pre = residual_stats(s, su.obs, st, opt.outlier_sigmas, P);
    st.huber = opt.huber_sigmas > 0 ? opt.huber_sigmas * pre.sigma : 0;
    out.adjustment = std::make_unique<Adjustment>(s, su.obs, st);
    const ceres::Solver::Summary sum = out.adjustment->solve();
    out.iterations += static_cast<int>(sum.iterations.size());
    out.converged = sum.termination_type == ceres::CONVERGENCE || sum.termination_type == ceres::USER_SUCCESS;
    out.stats = residual_stats(s, su.obs, st, opt.outlier_sigmas, P);
    const double floor = no_cov ? 0.0 : estimate_floor_px(su.obs, out.stats, P);
    out.settings = st;
    if (no_cov) break;  // equal weights: the floor only scales them
    // Stop when the new floor changes the weights only by a common factor (to 5 %): the solution would not move.
    double lo = 1e300, hi = 0;
    for (const Obs& o : su.obs) {
      const double q = (0.5 * o.cov.trace() + st.floor_px * st.floor_px) / (0.5 * o.cov.trace() + floor * floor + 1e-300);
      lo = std::min(lo, q), hi = std::max(hi, q);
    }
    out.floor_px = floor;
    if (hi <= 1.05 * lo) break;
    st.floor_px = floor;
  }
  return out;
}

}  // namespace

ProjectionDifference compare_projections(const vision::CameraModel& a, const vision::CameraModel& b, int grid,
                                         const std::vector<Eigen::Vector2d>& observed) {
  if (grid < 2) throw std::invalid_argument("compare_projections: the grid needs at least 2 x 2 cells.");
  std::vector<char> covered(static_cast<size_t>(grid) * grid, observed.empty() ? 1 : 0);
  for (const auto& uv : observed) {
    const int i = static_cast<int>(std::floor((uv.x() + 0.5) * grid / a.width_px));
    const int j = static_cast<int>(std::floor((uv.y() + 0.5) * grid / a.height_px));
    if (i >= 0 && j >= 0 && i < grid && j < grid) covered[static_cast<size_t>(j) * grid + i] = 1;
  }
  std::vector<Eigen::Vector2d> q;
  std::vector<Eigen::Vector3d> ray;
  std::vector<char> in;
  for (int j = 0; j < grid; ++j)
    for (int i = 0; i < grid; ++i) {
      const Eigen::Vector2d uv((i + 0.5) * a.width_px / grid - 0.5, (j + 0.5) * a.height_px / grid - 0.5);
      const Eigen::Vector2d xn = a.normalized_from_pixel(uv);
      q.push_back(uv);
      ray.push_back(Eigen::Vector3d(xn.x(), xn.y(), 1).normalized());
      in.push_back(covered[static_cast<size_t>(j) * grid + i]);
    }
  // Gauss-Newton on the rotation (b's frame from a's) that best aligns b's projections of a's rays with the pixels.
  Eigen::Vector3d w = Eigen::Vector3d::Zero();
  for (int it = 0; it < 10; ++it) {
    const Eigen::Matrix3d R = vision::rotation_from_vector(w);
    Eigen::Matrix3d H = Eigen::Matrix3d::Zero();
    Eigen::Vector3d g = Eigen::Vector3d::Zero();
    for (size_t k = 0; k < q.size(); ++k) {
      if (!in[k]) continue;
      const Eigen::Vector3d p = R * ray[k];
      const Eigen::Vector2d e = b.project(p) - q[k];
      Eigen::Matrix3d skew;  // d(exp(dw) p)/d(dw) = -[p]x
      skew << 0, p.z(), -p.y(), -p.z(), 0, p.x(), p.y(), -p.x(), 0;
      const Eigen::Matrix<double, 2, 3> J = b.project_jacobian(p) * skew;
      H += J.transpose() * J;
      g += J.transpose() * e;
    }
    const Eigen::Vector3d step = -H.ldlt().solve(g);
    if (!step.allFinite()) break;
    w = vision::Rigid3{vision::rotation_from_vector(step) * R, Eigen::Vector3d::Zero()}.rotation_vector();
    if (step.norm() < 1e-12) break;
  }
  ProjectionDifference out;
  out.rotation_rad = w;
  const Eigen::Matrix3d R = vision::rotation_from_vector(w);
  double ss = 0, ss_all = 0;
  for (size_t k = 0; k < q.size(); ++k) {
    const double d = (b.project(R * ray[k]) - q[k]).norm();
    ss_all += d * d;
    out.worst_whole_px = std::max(out.worst_whole_px, d);
    if (!in[k]) continue;
    ss += d * d;
    ++out.cells;
    out.worst_px = std::max(out.worst_px, d);
  }
  out.rms_px = std::sqrt(ss / std::max(1, out.cells));
  out.rms_whole_px = std::sqrt(ss_all / q.size());
  return out;
}

namespace {

// Names of the free parameters in the order the Jacobian columns come (for the rank-deficiency message).
std::string null_space_names(ceres::Problem& problem, const State& s, const std::vector<vision::RigCamera>& cams) {
  std::vector<double*> blocks;
  problem.GetParameterBlocks(&blocks);
  std::map<const double*, std::string> name;
  for (size_t c = 0; c < cams.size(); ++c) {
    name[s.intr[c].data()] = cams[c].name + ".";
    name[s.extr[c].data()] = cams[c].name + ".pose.";
  }
  for (size_t v = 0; v < s.pose.size(); ++v) name[s.pose[v].data()] = "view " + std::to_string(v + 1) + " pose.";
  for (const auto& [id, p] : s.points) name[p.data()] = "point " + point_label(id) + ".";
  static const char* kPose[6] = {"rx_rad", "ry_rad", "rz_rad", "tx_m", "ty_m", "tz_m"};
  std::vector<std::string> col;
  for (double* b : blocks) {
    if (problem.IsParameterBlockConstant(b)) continue;
    const int n = problem.ParameterBlockSize(b);
    const std::string base = name.count(b) ? name[b] : "?";
    for (int k = 0; k < n; ++k) {
      if (n == kNI) col.push_back(base + vision::BrownConrady::kNames[k]);
      else if (n == 6) col.push_back(base + kPose[k]);
      else col.push_back(base + "xyz"[k]);
    }
  }
  ceres::Problem::EvaluateOptions eo;
  for (double* b : blocks)
    if (!problem.IsParameterBlockConstant(b)) eo.parameter_blocks.push_back(b);
  eo.apply_loss_function = true;
  ceres::CRSMatrix crs;
  problem.Evaluate(eo, nullptr, nullptr, nullptr, &crs);
  Eigen::MatrixXd J = Eigen::MatrixXd::Zero(crs.num_rows, crs.num_cols);
  for (int r = 0; r < crs.num_rows; ++r)
    for (int k = crs.rows[r]; k < crs.rows[r + 1]; ++k) J(r, crs.cols[k]) = crs.values[k];
  // Column scaling (parameters have very different units), then the smallest right singular vector.
  Eigen::VectorXd scale = J.colwise().norm().cwiseMax(1e-300);
  J = J * scale.cwiseInverse().asDiagonal();
  Eigen::JacobiSVD<Eigen::MatrixXd> svd(J, Eigen::ComputeThinV);
  const Eigen::VectorXd v = svd.matrixV().col(svd.matrixV().cols() - 1);
  std::vector<int> order(v.size());
  std::iota(order.begin(), order.end(), 0);
  std::sort(order.begin(), order.end(), [&](int a, int b) { return std::abs(v[a]) > std::abs(v[b]); });
  std::string out;
  for (int k = 0; k < std::min<int>(4, static_cast<int>(order.size())); ++k) {
    if (std::abs(v[order[k]]) < 0.2) break;
    if (!out.empty()) out += ", ";
    out += order[k] < static_cast<int>(col.size()) ? col[order[k]] : "?";
  }
  return out;
}

struct Covariances {
  Eigen::MatrixXd rig;                      // parameter_names() order
  std::map<int, Eigen::Matrix3d> points;    // refined points
  std::string error;
};

Covariances covariance_of(ceres::Problem& problem, State& s, const std::vector<vision::RigCamera>& cams,
                          const vision::StereoRig& rig, double variance_factor, int threads) {
  Covariances out;
  const int n = static_cast<int>(cams.size());
  std::vector<const double*> blocks;
  std::vector<int> offset;
  for (int c = 0; c < n; ++c) blocks.push_back(s.intr[c].data()), offset.push_back(rig.intrinsics_offset(c));
  for (int c = 1; c < n; ++c) blocks.push_back(s.extr[c].data()), offset.push_back(rig.pose_offset(c));
  std::vector<std::pair<const double*, const double*>> pairs;
  for (size_t a = 0; a < blocks.size(); ++a)
    for (size_t b = a; b < blocks.size(); ++b) pairs.push_back({blocks[a], blocks[b]});
  for (const int id : s.refined) pairs.push_back({s.points.at(id).data(), s.points.at(id).data()});
  ceres::Covariance::Options co;
  co.algorithm_type = ceres::SPARSE_QR;
  co.num_threads = threads;
  co.apply_loss_function = true;
  ceres::Covariance cov(co);
  if (!cov.Compute(pairs, &problem)) {
    const std::string which = null_space_names(problem, s, cams);
    out.error = "the calibration is rank deficient: these views do not determine " +
                (which.empty() ? std::string("some parameters") : which) +
                " (add views with more tilt, nearer the image corners, or fix k3)";
    return out;
  }
  // Blocks are read in their tangent space and placed into the ambient parameters (Ceres 2.1's ambient lifting
  // corrupts the heap with SubsetManifold blocks); a parameter held fixed (k3 with fix_k3) gets zero variance.
  auto tangent_index = [&](const double* b) {
    std::vector<int> idx;
    const int n = problem.ParameterBlockSize(b);
    const bool k3_fixed = n == kNI && problem.GetManifold(b) != nullptr;
    for (int k = 0; k < n; ++k)
      if (!(k3_fixed && k == vision::BrownConrady::kK3)) idx.push_back(k);
    return idx;
  };
  out.rig = Eigen::MatrixXd::Zero(rig.parameter_count(), rig.parameter_count());
  for (size_t a = 0; a < blocks.size(); ++a)
    for (size_t b = a; b < blocks.size(); ++b) {
      const std::vector<int> ia = tangent_index(blocks[a]), ib = tangent_index(blocks[b]);
      Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> m(ia.size(), ib.size());
      cov.GetCovarianceBlockInTangentSpace(blocks[a], blocks[b], m.data());
      for (size_t i = 0; i < ia.size(); ++i)
        for (size_t j = 0; j < ib.size(); ++j) {
          out.rig(offset[a] + ia[i], offset[b] + ib[j]) = m(i, j) * variance_factor;
          out.rig(offset[b] + ib[j], offset[a] + ia[i]) = m(i, j) * variance_factor;
        }
    }
  for (const int id : s.refined) {
    const double* p = s.points.at(id).data();
    Eigen::Matrix3d C = Eigen::Matrix3d::Zero();
    const int t = problem.ParameterBlockTangentSize(p);
    Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> m(t, t);
    cov.GetCovarianceBlockInTangentSpace(p, p, m.data());  // in-plane points: (x, y); with z: (x, y, z)
    C.topLeftCorner(t, t) = m;
    out.points[id] = C * variance_factor;
  }
  return out;
}

// Fits one view's target pose with the cameras held fixed; returns the reprojection RMS (NaN when not possible).
double fit_view_pose(State& s, int v, const std::vector<Obs>& obs, double radius, const Pose6& start, int threads) {
  if (obs.empty()) return std::nan("");
  s.pose[v] = start;
  Settings st;
  st.radius_m = radius;
  st.floor_px = 1;
  st.threads = threads;
  Adjustment adj(s, obs, st);
  for (auto& in : s.intr)
    if (adj.problem().HasParameterBlock(in.data())) adj.problem().SetParameterBlockConstant(in.data());
  for (auto& e : s.extr)
    if (adj.problem().HasParameterBlock(e.data())) adj.problem().SetParameterBlockConstant(e.data());
  for (auto& [id, p] : s.points)
    if (adj.problem().HasParameterBlock(p.data())) adj.problem().SetParameterBlockConstant(p.data());
  adj.solve();
  double ss = 0;
  for (const Obs& o : obs) ss += (predict(s, o, radius) - o.uv).squaredNorm();
  return std::sqrt(ss / obs.size());
}

// OpenCV's solvePnP for a first pose of camera c (its model fixed).
std::optional<vision::Rigid3> pnp(const std::vector<PointObservation>& pts, const CalibrationTarget& target, const Intr& in) {
  if (pts.size() < 4) return std::nullopt;
  std::vector<cv::Point3f> o;
  std::vector<cv::Point2f> i;
  for (const auto& p : pts) {
    const Eigen::Vector3d P = target.nominal_point_m(p.id);
    o.emplace_back(static_cast<float>(P.x()), static_cast<float>(P.y()), static_cast<float>(P.z()));
    i.emplace_back(static_cast<float>(p.uv_px.x()), static_cast<float>(p.uv_px.y()));
  }
  const cv::Matx33d K(in[0], 0, in[2], 0, in[1], in[3], 0, 0, 1);
  const std::vector<double> D = {in[4], in[5], in[6], in[7], in[8]};
  cv::Vec3d rv, tv;
  if (!cv::solvePnP(o, i, K, D, rv, tv, false, cv::SOLVEPNP_ITERATIVE)) return std::nullopt;
  return vision::Rigid3::from_rotation_vector({rv[0], rv[1], rv[2]}, {tv[0], tv[1], tv[2]});
}

// Which cameras saw enough of the target in which views (seen[v][c]), and the views at least one camera saw.
struct ViewSelection {
  std::vector<std::vector<char>> seen;
  std::vector<int> used;
};

// Sorts the views into used and not (with the reason in R.views); refuses a view with the wrong number of cameras.
ViewSelection select_views(const std::vector<CalibrationView>& views, const std::vector<vision::RigCamera>& cams,
                           const CalibrationOptions& opt, CalibrationResult& R) {
  const int n = static_cast<int>(cams.size());
  ViewSelection sel;
  sel.seen.assign(views.size(), std::vector<char>(n, 0));
  R.views.resize(views.size());
  for (size_t v = 0; v < views.size(); ++v) {
    ViewResult& vr = R.views[v];
    vr.name = views[v].name;
    vr.points.assign(n, 0);
    vr.rms_px.assign(n, std::nan(""));
    vr.rms_all_px = std::nan("");
    if (static_cast<int>(views[v].cameras.size()) != n)
      throw CalibrationError("view " + views[v].name + " has observations for " + std::to_string(views[v].cameras.size()) +
                             " cameras, the rig has " + std::to_string(n) + ".");
    std::string why;
    for (int c = 0; c < n; ++c) {
      const size_t k = views[v].cameras[c].size();
      if (static_cast<int>(k) >= opt.min_points_per_view) sel.seen[v][c] = 1;
      else if (k > 0) why += (why.empty() ? "" : "; ") + std::string("camera '") + cams[c].name + "' has only " + std::to_string(k) + " target points";
    }
    if (std::any_of(sel.seen[v].begin(), sel.seen[v].end(), [](char x) { return x; })) {
      sel.used.push_back(static_cast<int>(v));
      vr.used = true;
    } else {
      vr.reason = why.empty() ? "the target was not found" : why;
    }
  }
  return sel;
}

// Up to three views camera c does not use, with their reasons (for a refusal).
std::string unused_views(const std::vector<CalibrationView>& views, const ViewSelection& sel, const CalibrationResult& R, int c) {
  std::string s;
  int k = 0;
  for (size_t v = 0; v < views.size(); ++v)
    if (!sel.seen[v][c] && k++ < 3) s += (s.empty() ? "" : "; ") + views[v].name + ": " + (R.views[v].reason.empty() ? "not seen by this camera" : R.views[v].reason);
  return s;
}

// Enough views per camera, and seen together with camera 0 for the stereo poses.
void check_view_counts(const std::vector<CalibrationView>& views, const std::vector<vision::RigCamera>& cams,
                       const CalibrationOptions& opt, const ViewSelection& sel, const CalibrationResult& R) {
  for (int c = 0; c < static_cast<int>(cams.size()); ++c) {
    int k = 0, common = 0;
    for (int v : sel.used) k += sel.seen[v][c], common += sel.seen[v][c] && sel.seen[v][0];
    if (k < opt.min_views)
      throw CalibrationError("camera '" + cams[c].name + "' saw the target in only " + std::to_string(k) + " of " +
                             std::to_string(views.size()) + " views (" + std::to_string(opt.min_views) + " needed)" +
                             (k < static_cast<int>(views.size()) ? "; not used: " + unused_views(views, sel, R, c) : "") + ".");
    if (c > 0 && common < std::min(opt.min_views, 2))
      throw CalibrationError("cameras '" + cams[0].name + "' and '" + cams[c].name + "' saw the target together in only " +
                             std::to_string(common) + " views; their relative pose needs at least " + std::to_string(std::min(opt.min_views, 2)) + ".");
  }
}

// The state before any start: identity extrinsics, unit-distance poses, the used views' target points at nominal.
State nominal_state(const std::vector<CalibrationView>& views, const CalibrationTarget& target, int n, const ViewSelection& sel) {
  State s;
  s.intr.resize(n);
  s.extr.assign(n, Pose6{0, 0, 0, 0, 0, 0});
  s.pose.assign(views.size(), Pose6{0, 0, 0, 0, 0, 1});
  for (int v : sel.used)
    for (int c = 0; c < n; ++c)
      if (sel.seen[v][c])
        for (const auto& p : views[v].cameras[c]) {
          const Eigen::Vector3d P = target.nominal_point_m(p.id);
          s.nominal[p.id] = P;
          if (!s.points.count(p.id)) s.points[p.id] = {P.x(), P.y(), P.z()};
        }
  return s;
}

// A previous solution as the start.
void start_from(const State& init, const ViewSelection& sel, State& s) {
  s.intr = init.intr;
  s.extr = init.extr;
  for (int v : sel.used) s.pose[v] = init.pose[v];
  for (auto& [id, p] : s.points)
    if (init.points.count(id)) p = init.points.at(id);
}

// OpenCV's calibrateCamera for camera c (k3 fixed: only a start): its intrinsics into s; the target's pose in each
// view it saw.
std::map<int, vision::Rigid3> opencv_camera_start(const std::vector<CalibrationView>& views, const CalibrationTarget& target,
                                                  const vision::RigCamera& cam, int c, const ViewSelection& sel, State& s) {
  std::vector<std::vector<cv::Point3f>> objs;
  std::vector<std::vector<cv::Point2f>> imgs;
  std::vector<int> which;
  for (int v : sel.used) {
    if (!sel.seen[v][c]) continue;
    std::vector<cv::Point3f> o;
    std::vector<cv::Point2f> im;
    for (const auto& p : views[v].cameras[c]) {
      const Eigen::Vector3d P = target.nominal_point_m(p.id);
      o.emplace_back(static_cast<float>(P.x()), static_cast<float>(P.y()), 0.f);
      im.emplace_back(static_cast<float>(p.uv_px.x()), static_cast<float>(p.uv_px.y()));
    }
    objs.push_back(o), imgs.push_back(im), which.push_back(v);
  }
  cv::Mat K, D;
  std::vector<cv::Mat> rv, tv;
  try {
    cv::calibrateCamera(objs, imgs, cv::Size(cam.model.width_px, cam.model.height_px), K, D, rv, tv, cv::CALIB_FIX_K3);
  } catch (const cv::Exception& e) {
    throw CalibrationError("camera '" + cam.name + "': the initial calibration (OpenCV calibrateCamera) failed: " + e.err + ".");
  }
  Intr in{K.at<double>(0, 0), K.at<double>(1, 1), K.at<double>(0, 2), K.at<double>(1, 2), 0, 0, 0, 0, 0};
  for (int k = 0; k < std::min(5, D.cols * D.rows); ++k) in[4 + k] = D.at<double>(k);
  if (!std::all_of(in.begin(), in.end(), [](double x) { return std::isfinite(x); }) || !(in[0] > 0) || !(in[1] > 0))
    throw CalibrationError("camera '" + cam.name + "': the initial calibration (OpenCV calibrateCamera) gave no usable camera.");
  s.intr[c] = in;
  std::map<int, vision::Rigid3> cam_from_target;
  for (size_t k = 0; k < which.size(); ++k)
    cam_from_target[which[k]] = vision::Rigid3::from_rotation_vector(
        {rv[k].at<double>(0), rv[k].at<double>(1), rv[k].at<double>(2)}, {tv[k].at<double>(0), tv[k].at<double>(1), tv[k].at<double>(2)});
  return cam_from_target;
}

// Degenerate views: the target's plane must change its orientation between views (parallel views cannot separate
// the focal length from the distance). Judged on the initial poses.
void check_view_spread(const std::map<int, vision::Rigid3>& cam_from_target, const vision::RigCamera& cam, const CalibrationOptions& opt) {
  std::vector<Eigen::Vector3d> normals;
  for (const auto& [v, T] : cam_from_target) normals.push_back(T.R.col(2));
  double spread = 0;
  for (size_t a = 0; a < normals.size(); ++a)
    for (size_t b = a + 1; b < normals.size(); ++b)
      spread = std::max(spread, std::acos(std::clamp(std::abs(normals[a].dot(normals[b])), -1.0, 1.0)));
  if (spread < opt.min_view_spread_deg * M_PI / 180)
    throw CalibrationError("camera '" + cam.name + "': the target has nearly the same orientation in all " +
                           std::to_string(normals.size()) + " views (within " + core::general(spread * 180 / M_PI, 2) +
                           " degrees), which cannot separate the focal length from the distance; tilt it by 10 to 50 degrees in some views.");
}

// The start from OpenCV: each camera's intrinsics, the extrinsics (the medoid of the views' relative poses) and each
// view's pose in camera 0 (through another camera when camera 0 did not see it).
void opencv_start(const std::vector<CalibrationView>& views, const CalibrationTarget& target, const std::vector<vision::RigCamera>& cams,
                  const CalibrationOptions& opt, const ViewSelection& sel, State& s) {
  const int n = static_cast<int>(cams.size());
  std::vector<std::map<int, vision::Rigid3>> cam_from_target(n);
  for (int c = 0; c < n; ++c) cam_from_target[c] = opencv_camera_start(views, target, cams[c], c, sel, s);
  for (int c = 0; c < n; ++c) check_view_spread(cam_from_target[c], cams[c], opt);
  for (int c = 1; c < n; ++c) {
    std::vector<vision::Rigid3> rel;
    for (int v : sel.used)
      if (sel.seen[v][0] && sel.seen[v][c]) rel.push_back(cam_from_target[c][v] * cam_from_target[0][v].inverse());
    s.extr[c] = medoid_pose(rel);
  }
  for (int v : sel.used) {
    if (sel.seen[v][0]) {
      s.pose[v] = to_pose6(cam_from_target[0][v]);
      continue;
    }
    for (int c = 1; c < n; ++c)
      if (sel.seen[v][c]) {
        s.pose[v] = to_pose6(from_pose6(s.extr[c]).inverse() * cam_from_target[c][v]);
        break;
      }
  }
}

// Target points to refine: observed often enough, in at least two views (none when fewer than four qualify).
void choose_refined_points(const std::vector<CalibrationView>& views, int n, const CalibrationOptions& opt, const ViewSelection& sel,
                           State& s) {
  std::map<int, int> count;
  std::map<int, std::set<int>> in_views;
  for (int v : sel.used)
    for (int c = 0; c < n; ++c)
      if (sel.seen[v][c])
        for (const auto& p : views[v].cameras[c]) ++count[p.id], in_views[p.id].insert(v);
  for (const auto& [id, k] : count)
    if (k >= opt.min_target_observations && in_views[id].size() >= 2) s.refined.insert(id);
  if (s.refined.size() < 4) s.refined.clear();
}

// Views whose observations are mostly outliers (a mislabelled grid, a different target) are not used: they are marked
// in R and sel, and the adjustment runs again without them.
void drop_outlier_views(const std::vector<CalibrationView>& views, const std::vector<vision::RigCamera>& cams,
                        const CalibrationOptions& opt, bool chessboard, ViewSelection& sel, State& s, Setup& su,
                        Settings& st, RunResult& run, CalibrationResult& R) {
  const int n = static_cast<int>(cams.size());
  std::map<int, int> total, bad;
  for (size_t k = 0; k < su.obs.size(); ++k) {
    ++total[su.obs[k].view];
    if (!run.stats.inlier[k]) ++bad[su.obs[k].view];
  }
  std::vector<int> keep;
  for (int v : sel.used) {
    if (bad[v] > opt.max_outlier_fraction * total[v]) {
      R.views[v].used = false;
      R.views[v].unused = ViewResult::Unused::outliers;
      R.views[v].reason = std::to_string(bad[v]) + " of its " + std::to_string(total[v]) + " target points are outliers (beyond " +
                          std::to_string(static_cast<int>(opt.outlier_sigmas)) + " sigma): a mislabelled or different target";
      for (int c = 0; c < n; ++c) sel.seen[v][c] = 0;
    } else {
      keep.push_back(v);
    }
  }
  if (keep.size() == sel.used.size()) return;
  sel.used = keep;
  for (int c = 0; c < n; ++c) {
    int k = 0;
    for (int v : sel.used) k += sel.seen[v][c];
    if (k < opt.min_views)
      throw CalibrationError("camera '" + cams[c].name + "' has only " + std::to_string(k) + " views left after removing views whose points were mostly outliers (" +
                             std::to_string(opt.min_views) + " needed); not used: " + unused_views(views, sel, R, c) + ".");
  }
  su.used = sel.used;
  su.obs = observations_of(views, sel.used, sel.seen);
  st.floor_px = run.settings.floor_px;
  run = run_adjustment(s, su, st, opt, chessboard);
}

// The residual summaries: overall, per camera, per view and camera; the outliers per view.
void residual_summaries(const Setup& su, const RunResult& run, const State& s, int n, CalibrationResult& R) {
  double ss_all = 0;
  std::vector<double> ss_cam(n, 0);
  std::vector<int> n_cam(n, 0);
  std::map<std::pair<int, int>, std::pair<double, int>> per;  // (view, camera) -> (ss, n)
  for (size_t k = 0; k < su.obs.size(); ++k) {
    const Obs& o = su.obs[k];
    const double e2 = run.stats.e[k].squaredNorm();
    ss_all += e2;
    ss_cam[o.camera] += e2, ++n_cam[o.camera];
    auto& pv = per[{o.view, o.camera}];
    pv.first += e2, ++pv.second;
    if (!run.stats.inlier[k]) R.views[o.view].outliers.push_back({o.camera, o.id, run.stats.e[k].norm()});
  }
  R.observations = static_cast<int>(su.obs.size());
  R.rms_px = std::sqrt(ss_all / std::max<size_t>(1, su.obs.size()));
  for (int c = 0; c < n; ++c) R.camera_rms_px.push_back(n_cam[c] ? std::sqrt(ss_cam[c] / n_cam[c]) : std::nan(""));
  for (int v : su.used) {
    ViewResult& vr = R.views[v];
    double ss = 0;
    int k = 0;
    for (int c = 0; c < n; ++c) {
      auto it = per.find({v, c});
      if (it == per.end()) continue;
      vr.points[c] = it->second.second;
      vr.rms_px[c] = std::sqrt(it->second.first / it->second.second);
      ss += it->second.first, k += it->second.second;
    }
    vr.rms_all_px = std::sqrt(ss / std::max(1, k));
    vr.cam0_from_target = from_pose6(s.pose[v]);
  }
}

TargetPointEstimate target_point_of(const State& s, int id) {
  TargetPointEstimate t;
  t.id = id;
  const Point3& p = s.points.at(id);
  t.offset_m = Eigen::Vector3d(p[0], p[1], p[2]) - s.nominal.at(id);
  return t;
}

// The covariance (rig and refined points) when asked for, the refined points' offsets and the print error.
void covariance_and_points(RunResult& run, State& s, const Setup& su, const std::vector<vision::RigCamera>& cams,
                           const CalibrationOptions& opt, CalibrationResult& R) {
  if (opt.covariance) {
    const Covariances cv = covariance_of(run.adjustment->problem(), s, cams, R.rig, R.variance_factor, opt.threads);
    if (cv.error.empty()) {
      R.rig.covariance = cv.rig;
      R.stddev = cv.rig.diagonal().cwiseMax(0).cwiseSqrt();
      for (const auto& [id, C] : cv.points) {
        TargetPointEstimate t = target_point_of(s, id);
        t.sigma_m = C.diagonal().cwiseMax(0).cwiseSqrt();
        R.target_points.push_back(t);
      }
    } else {
      R.covariance_error = cv.error;
    }
  }
  if (R.target_points.empty())
    for (const int id : s.refined) R.target_points.push_back(target_point_of(s, id));
  std::map<int, int> count;
  for (const Obs& o : su.obs) ++count[o.id];
  double ss = 0;
  for (auto& t : R.target_points) {
    t.observations = count[t.id];
    const double d = t.offset_m.head<2>().norm();
    ss += d * d;
    R.print_error_max_m = std::max(R.print_error_max_m, d);
  }
  if (!R.target_points.empty()) R.print_error_rms_m = std::sqrt(ss / R.target_points.size());
}

// The calibration proper (no cross-validation); `init` (a previous solution) skips OpenCV's initialisation.
CalibrationResult calibrate_impl(const std::vector<CalibrationView>& views, const CalibrationTarget& target,
                                 const std::vector<vision::RigCamera>& cams, const CalibrationOptions& opt,
                                 const State* init, State* final_state) {
  const int n = static_cast<int>(cams.size());
  CalibrationResult R;
  ViewSelection sel = select_views(views, cams, opt, R);
  check_view_counts(views, cams, opt, sel, R);
  const bool chessboard = target.spec().kind == TargetSpec::Kind::Chessboard;
  State s = nominal_state(views, target, n, sel);
  if (init) start_from(*init, sel, s);
  else opencv_start(views, target, cams, opt, sel, s);
  if (opt.refine_target) choose_refined_points(views, n, opt, sel, s);
  Settings st;
  st.radius_m = opt.projected_circles ? target.dot_radius_m() : 0.0;
  st.fix_k3 = opt.fix_k3;
  st.refine_z = opt.refine_target_z;
  st.max_iterations = opt.max_iterations;
  st.threads = opt.threads;
  Setup su;
  su.n_cams = n;
  su.used = sel.used;
  su.obs = observations_of(views, sel.used, sel.seen);
  RunResult run = run_adjustment(s, su, st, opt, chessboard);
  drop_outlier_views(views, cams, opt, chessboard, sel, s, su, st, run, R);
  R.iterations = run.iterations;
  R.floor_px = run.floor_px > 0 ? run.floor_px : run.settings.floor_px;
  R.variance_factor = run.stats.sigma * run.stats.sigma;
  // The rig.
  R.rig.cameras = cams;
  for (int c = 0; c < n; ++c) {
    std::copy(s.intr[c].begin(), s.intr[c].end(), R.rig.cameras[c].model.params.begin());
    R.rig.cameras[c].cam_from_rig = c == 0 ? vision::Rigid3{} : from_pose6(s.extr[c]);
  }
  residual_summaries(su, run, s, n, R);
  covariance_and_points(run, s, su, cams, opt, R);
  if (final_state) *final_state = s;
  return R;
}

}  // namespace

CalibrationResult calibrate_cameras(const std::vector<CalibrationView>& views, const CalibrationTarget& target,
                                    const std::vector<vision::RigCamera>& cameras, const CalibrationOptions& opt) {
  opt.check();
  if (cameras.empty() || cameras.size() > 8) throw std::invalid_argument("calibrate_cameras: 1 to 8 cameras.");
  for (const auto& c : cameras)
    if (c.model.width_px < 1 || c.model.height_px < 1) throw std::invalid_argument("calibrate_cameras: camera '" + c.name + "' has no image size.");
  State full;
  CalibrationResult R = calibrate_impl(views, target, cameras, opt, nullptr, &full);
  if (!opt.cross_validate) return R;
  // Cross-validation: the used views split alternately into two halves, each calibrated on its own (started from
  // the full solution), and the halves' projections compared across the image.
  CrossValidation& cv = R.cross_validation;
  std::vector<CalibrationView> a = views, b = views;
  int na = 0, nb = 0, k = 0;
  for (size_t v = 0; v < views.size(); ++v) {
    if (!R.views[v].used) {
      for (auto& c : a[v].cameras) c.clear();
      for (auto& c : b[v].cameras) c.clear();
      continue;
    }
    if (k++ % 2 == 0) {
      for (auto& c : b[v].cameras) c.clear();
      ++na;
    } else {
      for (auto& c : a[v].cameras) c.clear();
      ++nb;
    }
  }
  cv.views_a = na, cv.views_b = nb;
  CalibrationOptions half = opt;
  half.cross_validate = false;
  half.covariance = false;
  try {
    const CalibrationResult ra = calibrate_impl(a, target, cameras, half, &full, nullptr);
    const CalibrationResult rb = calibrate_impl(b, target, cameras, half, &full, nullptr);
    for (size_t c = 0; c < cameras.size(); ++c) {
      std::vector<Eigen::Vector2d> seen_px;
      for (size_t v = 0; v < views.size(); ++v)
        if (R.views[v].used && R.views[v].points[c] > 0)
          for (const auto& p : views[v].cameras[c]) seen_px.push_back(p.uv_px);
      cv.camera.push_back(compare_projections(ra.rig.cameras[c].model, rb.rig.cameras[c].model, 32, seen_px));
      cv.observed_px.push_back(std::move(seen_px));
      if (c == 0) continue;
      const vision::Rigid3& ta = ra.rig.cameras[c].cam_from_rig;
      const vision::Rigid3& tb = rb.rig.cameras[c].cam_from_rig;
      cv.extrinsic_rotation_rad.push_back(Eigen::AngleAxisd(ta.R.transpose() * tb.R).angle());
      cv.extrinsic_translation_m.push_back((ta.t_m - tb.t_m).norm());
    }
    cv.rig_a = ra.rig, cv.rig_b = rb.rig;
    cv.done = true;
  } catch (const CalibrationError& e) {
    cv.reason = std::string("a half of the views could not be calibrated on its own: ") + e.what();
  }
  return R;
}

std::vector<double> held_out_rms_px(const CalibrationResult& model, const std::vector<CalibrationView>& views,
                                    const CalibrationTarget& target, const CalibrationOptions& opt, bool refined) {
  const int n = static_cast<int>(model.rig.cameras.size());
  State s;
  s.intr.resize(n);
  s.extr.assign(n, Pose6{0, 0, 0, 0, 0, 0});
  s.pose.assign(views.size(), Pose6{0, 0, 0, 0, 0, 1});
  for (int c = 0; c < n; ++c) {
    std::copy(model.rig.cameras[c].model.params.begin(), model.rig.cameras[c].model.params.end(), s.intr[c].begin());
    if (c > 0) s.extr[c] = to_pose6(model.rig.cameras[c].cam_from_rig);
  }
  std::map<int, Eigen::Vector3d> offsets;
  if (refined)
    for (const auto& t : model.target_points) offsets[t.id] = t.offset_m;
  const double radius = opt.projected_circles ? target.dot_radius_m() : 0.0;
  std::vector<double> out;
  for (size_t v = 0; v < views.size(); ++v) {
    std::vector<Obs> obs;
    std::optional<vision::Rigid3> start;
    for (int c = 0; c < n && c < static_cast<int>(views[v].cameras.size()); ++c) {
      const auto& pts = views[v].cameras[c];
      if (static_cast<int>(pts.size()) < opt.min_points_per_view) continue;
      if (!start) {
        const auto p = pnp(pts, target, s.intr[c]);
        if (p) start = from_pose6(s.extr[c]).inverse() * *p;
      }
      for (const auto& p : pts) {
        Eigen::Vector3d P = target.nominal_point_m(p.id);
        if (offsets.count(p.id)) P += offsets[p.id];
        s.points[p.id] = {P.x(), P.y(), P.z()};
        obs.push_back({static_cast<int>(v), c, p.id, p.uv_px, p.cov_px2});
      }
    }
    out.push_back(start ? fit_view_pose(s, static_cast<int>(v), obs, radius, to_pose6(*start), opt.threads) : std::nan(""));
  }
  return out;
}

void CalibrationOptions::check() const {
  auto fail = [](const std::string& why) { throw std::invalid_argument("calibration options: " + why + "."); };
  if (!(huber_sigmas >= 0) || !std::isfinite(huber_sigmas)) fail("huber_sigmas must be 0 (no robust loss) or positive");
  if (!(outlier_sigmas > 1) || !std::isfinite(outlier_sigmas)) fail("outlier_sigmas must be above 1");
  if (!(max_outlier_fraction > 0 && max_outlier_fraction <= 1)) fail("max_outlier_fraction must be in (0, 1]");
  if (min_views < 2) fail("min_views must be at least 2");
  if (min_points_per_view < 4) fail("min_points_per_view must be at least 4");
  if (!(min_view_spread_deg >= 0 && min_view_spread_deg < 90)) fail("min_view_spread_deg must be in [0, 90)");
  if (min_target_observations < 3) fail("min_target_observations must be at least 3");
  if (max_iterations < 1) fail("max_iterations must be positive");
  if (threads < 1) fail("threads must be positive");
  if (refine_target_z && !refine_target) fail("refine_target_z needs refine_target");
}

}  // namespace stiffscope::calibration
