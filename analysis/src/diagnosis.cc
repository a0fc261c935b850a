// analysis/diagnosis.cc - residuals, candidate fits (Ceres), identifiability, forward selection (diagnosis.hpp).
#include "stiffscope/analysis/diagnosis.hpp"

#include <ceres/ceres.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <map>
#include <nlohmann/json.hpp>
#include <set>
#include <sstream>

namespace stiffscope::analysis {
namespace {

const char* kLegName[3] = {"leg 1", "leg 2", "leg 3"};

std::vector<Candidate> make_library() {
  std::vector<Candidate> l;
  auto joint = [&](const std::string& jn, const std::string& dofs, int leg) {
    Candidate c;
    c.name = jn + "_" + dofs + (leg < 0 ? std::string("_all") : "_leg" + std::to_string(leg + 1));
    c.effect = "joint_stiffness";
    c.location = (leg < 0 ? std::string("all legs") : std::string(kLegName[leg])) + " " + jn + " " + dofs;
    c.params = {"relative compliance increase of " + jn + " " + dofs + " (stiffness x 1/(1+p))"};
    c.unit = {1};
    c.touches_stiffness = true;
    l.push_back(c);
  };
  for (int leg = -1; leg < 3; ++leg) {
    joint("j1", "rz", leg);
    joint("j5", "tilt", leg);
    joint("j6", "tilt", leg);
  }
  l.push_back({"modulus", "link_modulus", "all links", {"relative compliance increase of the links (E x 1/(1+p))"}, {1}, false, true});
  l.push_back({"compliance_scale", "compliance_scale", "whole device", {"compliance scale - 1"}, {1}, false, false});
  l.push_back({"camera_scale", "camera_scale", "camera rig", {"scale - 1"}, {1}, false, false});
  l.push_back({"camera_rotation", "camera_axis", "camera rig", {"rx (mrad)", "ry (mrad)", "rz (mrad)"}, {1e-3, 1e-3, 1e-3}, false, false});
  l.push_back({"base_compliance", "base_compliance", "base / fixture (at W_r, base axes)",
               {"cx (0.01 mm/N)", "cy (0.01 mm/N)", "cz (0.01 mm/N)"}, {1e-5, 1e-5, 1e-5}, true, false});
  l.push_back({"load_tilt", "load_misalignment", "pulley / load line", {"rx (mrad)", "ry (mrad)", "rz (mrad)"}, {1e-3, 1e-3, 1e-3}, false, false});
  l.push_back({"clearance", "clearance", "gap at W_r (base axes)", {"c1 (0.01 mm)", "c2 (0.01 mm)", "c3 (0.01 mm)"}, {1e-5, 1e-5, 1e-5}, true, false});
  l.push_back({"encoder", "encoder_error", "crank encoders", {"leg 1 (mrad)", "leg 2 (mrad)", "leg 3 (mrad)"}, {1e-3, 1e-3, 1e-3}, false, true});
  for (int leg = 0; leg < 3; ++leg)
    l.push_back({"backlash_j1_leg" + std::to_string(leg + 1), "joint_backlash",
                 std::string(kLegName[leg]) + " j1 rz (braked actuator dead zone)", {"half-gap (mrad)"}, {1e-3}, true, false});
  for (int leg = 0; leg < 3; ++leg)  // the same, measured from the state under the device's weight (EFFECTS.md)
    l.push_back({"gravity_backlash_j1_leg" + std::to_string(leg + 1), "joint_backlash_preloaded",
                 std::string(kLegName[leg]) + " j1 rz (braked actuator dead zone, gravity-preloaded)", {"half-gap (mrad)"},
                 {1e-3}, true, false});
  l.push_back({"drift", "drift", "camera (capture order)", {"x (0.1 um/capture)", "y (0.1 um/capture)", "z (0.1 um/capture)"},
               {1e-7, 1e-7, 1e-7}, false, false});
  return l;
}

int nparams(const std::vector<int>& set) {
  int k = 0;
  for (int c : set) k += static_cast<int>(candidate_library()[c].params.size());
  return k;
}

// Everything that does not change between evaluations.
struct Engine {
  const DiagnosisContext& ctx;
  std::vector<Vec3> nodes;        // unique nodes
  std::vector<int> node_of;       // per measurement
  std::vector<Mat3> c_nominal;    // device compliance per node (nominal)
  std::vector<Mat3> whiten;       // L^-1 per measurement (cov = L L^T)
  explicit Engine(const DiagnosisContext& c) : ctx(c) {
    for (const Measurement& x : ctx.campaign->measurements) {
      int id = -1;
      for (size_t i = 0; i < nodes.size(); ++i)
        if ((nodes[i] - x.node_m).norm() < 1e-9) id = static_cast<int>(i);
      if (id < 0) {
        id = static_cast<int>(nodes.size());
        nodes.push_back(x.node_m);
      }
      node_of.push_back(id);
      const Eigen::LLT<Mat3> llt(x.covariance_m2);
      whiten.push_back(llt.matrixL().solve(Mat3::Identity()));
    }
    const Effects none;
    for (const Vec3& n : nodes) c_nominal.push_back(device_compliance(ctx.kind, *ctx.device, ctx.joints, none, n));
  }
  std::vector<Vec3> predict(const std::vector<int>& set, const double* p) const {
    Effects e;
    bool model = false;
    int o = 0;
    for (int ci : set) {
      const Candidate& c = candidate_library()[ci];
      apply_candidate(c, p + o, e);
      o += static_cast<int>(c.params.size());
      model = model || c.touches_stiffness;
    }
    std::vector<Mat3> cn(nodes.size());
    if (model) {
      const DeviceModel dm = apply_modulus(*ctx.device, e.modulus_scale);
      for (size_t i = 0; i < nodes.size(); ++i) cn[i] = device_compliance(ctx.kind, dm, ctx.joints, e, nodes[i]);
    } else {
      for (size_t i = 0; i < nodes.size(); ++i) cn[i] = c_nominal[i] * e.compliance_scale;
    }
    // Joint gaps use the nominal model's response even beside stiffness candidates: exact for the braked-actuator
    // gaps of the library (beta = 1, their step is kinematic), except for the pose change of an encoder offset.
    const bool nonlinear = !e.joint_gaps.empty() || e.gravity_preload;
    std::vector<NodeResponse> nr(nonlinear ? nodes.size() : 0);
    for (const JointGap& g : e.joint_gaps) {
      const auto& resp = nominal_gap(g);
      for (size_t i = 0; i < nodes.size(); ++i) nr[i].gaps.push_back(resp[i]);
    }
    std::vector<Vec3> out;
    out.reserve(ctx.campaign->measurements.size());
    for (size_t i = 0; i < ctx.campaign->measurements.size(); ++i) {
      const Measurement& x = ctx.campaign->measurements[i];
      out.push_back(twin_displacement_from_compliance(cn[node_of[i]], e, x.load_n, x.capture_index,
                                                      nonlinear ? &nr[node_of[i]] : nullptr));
    }
    return out;
  }
  // The nominal model's response of one joint gap at every node (it does not depend on the gap's size), computed
  // on first use. vjm-thesis has no per-leg joints: the gap has no effect there (the audit calls it insensitive).
  mutable std::map<std::array<int, 4>, std::vector<JointGapResponse>> gap_cache;
  const std::vector<JointGapResponse>& nominal_gap(const JointGap& g) const {
    auto& v = gap_cache[{g.joint, g.dof, g.leg, g.preloaded ? 1 : 0}];
    if (v.empty()) {
      Effects one;
      one.joint_gaps = {g};
      for (const Vec3& n : nodes)
        v.push_back(ctx.kind == ModelKind::VjmThesis ? JointGapResponse{}
                                                     : node_response(ctx.kind, *ctx.device, ctx.joints, one, n).gaps[0]);
    }
    return v;
  }
  Vec3 wres(size_t i, const Vec3& pred) const { return whiten[i] * (ctx.campaign->measurements[i].displacement_m - pred); }
};

struct Residual {
  const Engine* eng;
  std::vector<int> set;
  std::vector<size_t> rows;
  bool operator()(double const* const* p, double* r) const {
    std::vector<Vec3> pr;
    try {
      pr = eng->predict(set, p[0]);
    } catch (const std::exception&) {
      return false;
    }
    for (size_t k = 0; k < rows.size(); ++k) {
      const Vec3 w = eng->wres(rows[k], pr[rows[k]]);
      r[3 * k] = w[0];
      r[3 * k + 1] = w[1];
      r[3 * k + 2] = w[2];
    }
    return true;
  }
};

double chi2_of(const Engine& eng, const std::vector<Vec3>& pred, const std::vector<bool>& mask) {
  double s = 0;
  for (size_t i = 0; i < pred.size(); ++i)
    if (mask.empty() || mask[i]) s += eng.wres(i, pred[i]).squaredNorm();
  return s;
}

// Whitened residual Jacobian (all measurements in rows) with respect to the set's parameters at p.
Eigen::MatrixXd jacobian(const Engine& eng, const std::vector<int>& set, const std::vector<double>& p,
                         const std::vector<bool>& mask) {
  const size_t n = eng.ctx.campaign->measurements.size();
  std::vector<size_t> rows;
  for (size_t i = 0; i < n; ++i)
    if (mask.empty() || mask[i]) rows.push_back(i);
  Eigen::MatrixXd j(3 * rows.size(), p.size());
  const double h = 1e-3;
  for (size_t q = 0; q < p.size(); ++q) {
    std::vector<double> a = p, b = p;
    a[q] += h;
    b[q] -= h;
    const auto pa = eng.predict(set, a.data()), pb = eng.predict(set, b.data());
    for (size_t k = 0; k < rows.size(); ++k) {
      // d(residual)/dp = -W d(pred)/dp
      const Vec3 d = -eng.whiten[rows[k]] * (pa[rows[k]] - pb[rows[k]]) / (2 * h);
      j.block<3, 1>(3 * k, q) = d;
    }
  }
  return j;
}

FitResult fit_engine(const Engine& eng, const std::vector<int>& set, const std::vector<bool>& mask,
                     const std::vector<double>& warm, bool want_sigma) {
  FitResult f;
  f.candidates = set;
  const int k = nparams(set);
  f.params = warm.size() == static_cast<size_t>(k) ? warm : std::vector<double>(k, 0.0);
  const size_t n = eng.ctx.campaign->measurements.size();
  std::vector<size_t> rows;
  for (size_t i = 0; i < n; ++i)
    if (mask.empty() || mask[i]) rows.push_back(i);
  f.n_residuals = static_cast<int>(3 * rows.size());
  if (k > 0) {
    ceres::Problem problem;
    auto* fn = new ceres::DynamicNumericDiffCostFunction<Residual, ceres::CENTRAL>(new Residual{&eng, set, rows});
    fn->AddParameterBlock(k);
    fn->SetNumResiduals(f.n_residuals);
    problem.AddResidualBlock(fn, nullptr, f.params.data());
    int o = 0;
    for (int ci : set) {
      const Candidate& c = candidate_library()[ci];
      for (size_t q = 0; q < c.params.size(); ++q, ++o) {
        if (c.lower_zero) {
          problem.SetParameterLowerBound(f.params.data(), o, 0.0);
          f.params[o] = std::max(f.params[o], 0.0);
        } else if (c.effect == "encoder_error") {
          problem.SetParameterLowerBound(f.params.data(), o, -20.0);  // mrad: beyond this the node is elsewhere
          problem.SetParameterUpperBound(f.params.data(), o, 20.0);
        } else if (c.touches_stiffness) {
          problem.SetParameterLowerBound(f.params.data(), o, -0.9);
        } else if (c.effect == "camera_axis" || c.effect == "load_misalignment") {
          problem.SetParameterLowerBound(f.params.data(), o, -50.0);  // mrad: a misalignment, not a different axis
          problem.SetParameterUpperBound(f.params.data(), o, 50.0);
        }
      }
    }
    ceres::Solver::Options so;
    so.linear_solver_type = ceres::DENSE_QR;
    so.max_num_iterations = 50;
    so.function_tolerance = 1e-10;
    so.num_threads = 1;
    so.logging_type = ceres::SILENT;
    ceres::Solver::Summary sum;
    ceres::Solve(so, &problem, &sum);
    f.converged = sum.IsSolutionUsable();
  } else {
    f.converged = true;
  }
  f.chi2 = chi2_of(eng, eng.predict(set, f.params.data()), mask);
  f.bic = f.chi2 + k * std::log(static_cast<double>(f.n_residuals));
  f.sigma.assign(k, std::numeric_limits<double>::infinity());
  f.correlation = Eigen::MatrixXd::Identity(k, k);
  if (want_sigma && k > 0) {
    const Eigen::MatrixXd j = jacobian(eng, set, f.params, mask);
    const Eigen::MatrixXd jtj = j.transpose() * j;
    Eigen::JacobiSVD<Eigen::MatrixXd> svd(jtj, Eigen::ComputeFullU | Eigen::ComputeFullV);
    const double smax = svd.singularValues()(0);
    if (svd.singularValues()(k - 1) > 1e-12 * smax) {
      const Eigen::MatrixXd cov = jtj.inverse();
      for (int a = 0; a < k; ++a) f.sigma[a] = std::sqrt(cov(a, a));
      for (int a = 0; a < k; ++a)
        for (int b = 0; b < k; ++b) f.correlation(a, b) = cov(a, b) / std::sqrt(cov(a, a) * cov(b, b));
    }
  }
  return f;
}

std::string advice_for(const Candidate& a, const Candidate& b) {
  auto is = [&](const std::string& e) { return a.effect == e || b.effect == e; };
  if (is("joint_backlash") || is("joint_backlash_preloaded"))
    return "add nodes at several u_i levels (a backlash step follows cos theta_i1 over the workspace) and both load signs";
  if (is("clearance")) return "add both load signs and a second load level at every node (the gap is a force-independent step)";
  if ((is("camera_scale") || is("compliance_scale") || is("link_modulus") || is("joint_stiffness")) &&
      (a.effect == "camera_scale" || b.effect == "camera_scale"))
    return "no load plan separates them: calibrate the camera-rig scale against an independent length reference";
  if (is("drift")) return "repeat nodes in a different capture order (e.g. a reversed second pass)";
  if (is("load_misalignment") || is("camera_axis")) return "add both load signs and rotations (or a second load line)";
  return "add nodes where the two sensitivities differ (more planes, both load signs, all three directions)";
}

int plane_of(const Vec3& n) {
  const double v[3] = {0.160, 0.220, 0.280};
  for (int i = 0; i < 3; ++i)
    if (std::abs(n.y() - v[i]) < 1e-6) return i + 1;
  return 0;
}

std::vector<PlaneAxisRmse> rmse_table(const Campaign& c, const std::vector<Vec3>& res) {
  std::map<std::pair<std::string, int>, std::pair<double, int>> acc;
  for (size_t i = 0; i < res.size(); ++i) {
    const Measurement& x = c.measurements[i];
    const int axis = parse_direction(x.direction).first;
    auto& a = acc[{x.direction, plane_of(x.node_m)}];
    a.first += res[i][axis] * res[i][axis];
    a.second++;
  }
  std::vector<PlaneAxisRmse> out;
  for (const auto& [k, v] : acc) out.push_back({k.first, k.second, std::sqrt(v.first / v.second), v.second});
  return out;
}

// Components entered as unknown (sigma above 1 mm, e.g. the off-load axes of the thesis values) are left out.
bool known(const Measurement& x, int a) { return x.covariance_m2(a, a) < 1e-6; }

double rms_m(const Campaign& c, const std::vector<Vec3>& r) {
  double s = 0;
  int n = 0;
  for (size_t i = 0; i < r.size(); ++i)
    for (int a = 0; a < 3; ++a)
      if (known(c.measurements[i], a)) s += r[i][a] * r[i][a], ++n;
  return n ? std::sqrt(s / n) : 0;
}

std::string fmt(double v, int prec = 3) {
  std::ostringstream s;
  s.precision(prec);
  s << v;
  return s.str();
}

}  // namespace

const std::vector<Candidate>& candidate_library() {
  static const std::vector<Candidate> l = make_library();
  return l;
}

int find_candidate(const std::string& name) {
  const auto& l = candidate_library();
  for (size_t i = 0; i < l.size(); ++i)
    if (l[i].name == name) return static_cast<int>(i);
  return -1;
}

void apply_candidate(const Candidate& c, const double* p, Effects& e) {
  if (c.effect == "joint_stiffness") {
    const int leg = c.name.back() == 'l' ? -1 : c.name.back() - '1';
    const double s = 1.0 / (1.0 + p[0]);
    const int joint = c.name[1] - '1';
    if (c.name.find("_rz") != std::string::npos) {
      e.joint_scales.push_back({joint, 5, leg, s});
    } else {
      e.joint_scales.push_back({joint, 3, leg, s});
      e.joint_scales.push_back({joint, 4, leg, s});
    }
  } else if (c.effect == "link_modulus") {
    e.modulus_scale /= (1.0 + p[0]);
  } else if (c.effect == "compliance_scale") {
    e.compliance_scale *= 1.0 + p[0];
  } else if (c.effect == "camera_scale") {
    e.camera_scale *= 1.0 + p[0];
  } else if (c.effect == "camera_axis") {
    e.camera_rotation_rad += Vec3(p[0], p[1], p[2]) * 1e-3;
  } else if (c.effect == "base_compliance") {
    e.base_compliance_m_per_n += Vec3(p[0], p[1], p[2]) * 1e-5;
  } else if (c.effect == "load_misalignment") {
    e.load_tilt_rad += Vec3(p[0], p[1], p[2]) * 1e-3;
  } else if (c.effect == "clearance") {
    e.clearance_m += Vec3(p[0], p[1], p[2]) * 1e-5;
  } else if (c.effect == "encoder_error") {
    e.encoder_rad += Vec3(p[0], p[1], p[2]) * 1e-3;
  } else if (c.effect == "joint_backlash" || c.effect == "joint_backlash_preloaded") {
    e.joint_gaps.push_back({0, 5, c.name.back() - '1', p[0] * 1e-3, c.effect == "joint_backlash_preloaded"});
  } else if (c.effect == "drift") {
    e.drift_m_per_capture += Vec3(p[0], p[1], p[2]) * 1e-7;
  }
}

FitResult fit_candidates(const DiagnosisContext& ctx, const std::vector<int>& set, const std::vector<bool>& mask) {
  const Engine eng(ctx);
  return fit_engine(eng, set, mask, {}, true);
}

std::vector<Vec3> predict_with(const DiagnosisContext& ctx, const std::vector<int>& set, const std::vector<double>& params) {
  const Engine eng(ctx);
  return eng.predict(set, params.data());
}

namespace {

// Held-out predictions: each group of measurements predicted by a fit without that group.
std::vector<Vec3> held_out(const Engine& eng, const std::vector<int>& set, const std::vector<double>& warm,
                           const std::vector<int>& group, int n_groups) {
  const auto& ms = eng.ctx.campaign->measurements;
  std::vector<Vec3> out(ms.size());
  if (set.empty()) return eng.predict(set, nullptr);
  for (int g = 0; g < n_groups; ++g) {
    std::vector<bool> mask(ms.size());
    bool any = false;
    for (size_t i = 0; i < ms.size(); ++i) {
      mask[i] = group[i] != g;
      any = any || !mask[i];
    }
    if (!any) continue;
    const FitResult f = fit_engine(eng, set, mask, warm, false);
    const auto pr = eng.predict(set, f.params.data());
    for (size_t i = 0; i < ms.size(); ++i)
      if (!mask[i]) out[i] = pr[i];
  }
  return out;
}

std::vector<Vec3> lono(const Engine& eng, const std::vector<int>& set, const std::vector<double>& warm) {
  return held_out(eng, set, warm, eng.node_of, static_cast<int>(eng.nodes.size()));
}

double cv_whitened_rms(const Engine& eng, const std::vector<Vec3>& pred) {
  return std::sqrt(chi2_of(eng, pred, {}) / (3.0 * pred.size()));
}

Identifiability audit_engine(const Engine& eng, const std::vector<int>& set) {
  Identifiability a;
  const auto& lib = candidate_library();
  std::vector<double> zero(nparams(set), 0.0);
  const Eigen::MatrixXd j = jacobian(eng, set, zero, {});
  std::vector<Eigen::MatrixXd> q(set.size());
  std::vector<bool> seen(set.size());
  int o = 0;
  Eigen::MatrixXd jn = j;
  for (int c = 0; c < j.cols(); ++c) {
    const double nc = j.col(c).norm();
    if (nc > 0) jn.col(c) /= nc;
  }
  for (size_t s = 0; s < set.size(); ++s) {
    const int k = static_cast<int>(lib[set[s]].params.size());
    a.names.push_back(lib[set[s]].name);
    const Eigen::MatrixXd b = j.middleCols(o, k);
    o += k;
    Eigen::JacobiSVD<Eigen::MatrixXd> svd(b, Eigen::ComputeThinU);
    const double smax = svd.singularValues()(0);
    int rank = 0;
    for (int r = 0; r < svd.singularValues().size(); ++r)
      if (svd.singularValues()(r) > 1e-6 * smax && svd.singularValues()(r) > 1e-9) ++rank;
    seen[s] = rank > 0;
    if (!seen[s]) a.insensitive.push_back(lib[set[s]].name);
    q[s] = svd.matrixU().leftCols(rank);
  }
  Eigen::JacobiSVD<Eigen::MatrixXd> svd(jn);
  const auto& sv = svd.singularValues();
  a.condition_number = sv(sv.size() - 1) > 0 ? sv(0) / sv(sv.size() - 1) : std::numeric_limits<double>::infinity();
  const int n = static_cast<int>(set.size());
  a.principal_cos = Eigen::MatrixXd::Identity(n, n);
  for (int x = 0; x < n; ++x)
    for (int y = x + 1; y < n; ++y) {
      double c = 0;
      if (seen[x] && seen[y]) {
        Eigen::JacobiSVD<Eigen::MatrixXd> s2(q[x].transpose() * q[y]);
        c = std::min(1.0, s2.singularValues()(0));
      }
      a.principal_cos(x, y) = a.principal_cos(y, x) = c;
      if (c > 0.999) a.not_separable.push_back({lib[set[x]].name, lib[set[y]].name, c, advice_for(lib[set[x]], lib[set[y]])});
    }
  return a;
}

}  // namespace

std::vector<Vec3> leave_one_node_out(const DiagnosisContext& ctx, const std::vector<int>& set, const std::vector<double>& warm) {
  const Engine eng(ctx);
  return lono(eng, set, warm);
}

Identifiability audit_identifiability(const DiagnosisContext& ctx, const std::vector<int>& set) {
  const Engine eng(ctx);
  return audit_engine(eng, set);
}

Diagnosis diagnose(const DiagnosisContext& ctx, const DiagnoseOptions& opt) {
  const Engine eng(ctx);
  const auto& lib = candidate_library();
  const auto& ms = ctx.campaign->measurements;
  Diagnosis d;
  std::vector<int> library = opt.library;
  if (library.empty())
    for (size_t i = 0; i < lib.size(); ++i) library.push_back(static_cast<int>(i));

  // Where: noise floor and residuals against the nominal model.
  // rms of each measurement's best-measured axis (= sigma for isotropic noise; ignores axes entered as unknown)
  double tr = 0;
  for (const auto& x : ms) tr += x.covariance_m2.diagonal().minCoeff();
  d.noise_sigma_m = std::sqrt(tr / ms.size());
  {
    std::map<std::tuple<long, long, long, std::string, long>, std::vector<Vec3>> groups;
    for (const auto& x : ms)
      groups[{std::lround(x.node_m.x() * 1e6), std::lround(x.node_m.y() * 1e6), std::lround(x.node_m.z() * 1e6), x.direction,
              std::lround(x.load_level_n * 1e4)}]
          .push_back(x.displacement_m);
    double ss = 0;
    int dof = 0;
    for (const auto& [k, v] : groups) {
      if (v.size() < 2) continue;
      Vec3 mean = Vec3::Zero();
      for (const Vec3& x : v) mean += x;
      mean /= static_cast<double>(v.size());
      for (const Vec3& x : v) ss += (x - mean).squaredNorm();
      dof += 3 * static_cast<int>(v.size() - 1);
    }
    if (dof > 0) d.noise_sigma_repeat_m = std::sqrt(ss / dof);
  }
  const std::vector<Vec3> nominal = eng.predict({}, nullptr);
  for (size_t i = 0; i < ms.size(); ++i) d.residual_nominal.push_back(ms[i].displacement_m - nominal[i]);
  d.rmse_nominal = rmse_table(*ctx.campaign, d.residual_nominal);
  for (int a = 0; a < 3; ++a) {
    double s = 0;
    int n = 0;
    for (size_t i = 0; i < ms.size(); ++i)
      if (known(ms[i], a)) s += d.residual_nominal[i][a] * d.residual_nominal[i][a], ++n;
    d.rmse_axis_nominal[a] = n ? std::sqrt(s / n) : std::numeric_limits<double>::quiet_NaN();
  }

  // The load dimension: per node and axis with several signed loads along that axis.
  {
    std::map<std::pair<int, int>, std::vector<size_t>> groups;
    for (size_t i = 0; i < ms.size(); ++i) groups[{eng.node_of[i], parse_direction(ms[i].direction).first}].push_back(i);
    for (const auto& [key, rows] : groups) {
      std::set<long> levels, pos_levels, neg_levels;
      for (size_t i : rows) {
        const double f = ms[i].load_n[key.second];
        levels.insert(std::lround(f * 1e4));
        (f > 0 ? pos_levels : neg_levels).insert(std::lround(f * 1e4));
      }
      if (levels.size() < 2) continue;
      LoadSeries ls;
      ls.node_m = eng.nodes[key.first];
      ls.axis = key.second;
      ls.n = static_cast<int>(rows.size());
      const bool both = !pos_levels.empty() && !neg_levels.empty();
      const bool curv = pos_levels.size() >= 3 || neg_levels.size() >= 3 || (both && levels.size() >= 4);
      ls.terms = {"slope_m_per_n"};
      if (both) ls.terms.push_back("step_m");
      if (levels.size() >= 3 || both) ls.terms.push_back("intercept_m");
      if (curv) ls.terms.push_back("curvature_m_per_n2");
      const int k = static_cast<int>(ls.terms.size());
      if (static_cast<int>(levels.size()) < k) ls.terms.resize(levels.size());
      const int kk = static_cast<int>(ls.terms.size());
      Eigen::MatrixXd a(rows.size(), kk);
      Eigen::VectorXd b(rows.size());
      for (size_t r = 0; r < rows.size(); ++r) {
        const Measurement& x = ms[rows[r]];
        const double f = x.load_n[key.second], w = 1.0 / std::sqrt(x.covariance_m2(key.second, key.second));
        for (int c = 0; c < kk; ++c) {
          const std::string& t = ls.terms[c];
          a(r, c) = w * (t == "slope_m_per_n" ? f : t == "step_m" ? (f > 0 ? 1.0 : -1.0) : t == "intercept_m" ? 1.0 : f * f);
        }
        b[r] = w * d.residual_nominal[rows[r]][key.second];
      }
      const Eigen::MatrixXd ata = a.transpose() * a;
      Eigen::JacobiSVD<Eigen::MatrixXd> svd(ata);
      if (svd.singularValues()(kk - 1) < 1e-12 * svd.singularValues()(0)) continue;
      const Eigen::MatrixXd cov = ata.inverse();
      const Eigen::VectorXd x = cov * a.transpose() * b;
      for (int c = 0; c < kk; ++c) {
        ls.value.push_back(x[c]);
        ls.sigma.push_back(std::sqrt(cov(c, c)));
      }
      d.load_series.push_back(ls);
    }
  }

  // Correlation of the residual with coordinates, capture order and joint angles.
  {
    Eigen::MatrixXd v(ms.size(), 7), r(ms.size(), 3);
    std::vector<std::array<double, 3>> theta(eng.nodes.size());
    for (size_t k = 0; k < eng.nodes.size(); ++k) {
      const DevicePose pose = inverse_kinematics(*ctx.device, eng.nodes[k]);
      for (int l = 0; l < 3; ++l) theta[k][l] = pose.legs[l].theta1;
    }
    for (size_t i = 0; i < ms.size(); ++i) {
      v.row(i) << ms[i].node_m.x(), ms[i].node_m.y(), ms[i].node_m.z(), static_cast<double>(ms[i].capture_index),
          theta[eng.node_of[i]][0], theta[eng.node_of[i]][1], theta[eng.node_of[i]][2];
      r.row(i) = d.residual_nominal[i].transpose();
    }
    for (int a = 0; a < 3; ++a)
      for (int b = 0; b < 7; ++b) {
        const Eigen::VectorXd x = r.col(a).array() - r.col(a).mean(), y = v.col(b).array() - v.col(b).mean();
        const double den = x.norm() * y.norm();
        d.residual_correlation(a, b) = den > 0 ? x.dot(y) / den : 0;
      }
  }

  // Which: audit, then forward selection.
  d.audit = audit_engine(eng, library);
  std::vector<int> current;
  FitResult cur = fit_engine(eng, current, {}, {}, false);
  double cur_cv = cv_whitened_rms(eng, nominal);
  d.steps.push_back({"(nominal model)", cur.bic, cur_cv});
  std::vector<FitResult> last_round;
  for (int step = 0; step < opt.max_effects; ++step) {
    std::vector<std::pair<double, FitResult>> trials;
    for (int c : library) {
      if (std::find(current.begin(), current.end(), c) != current.end()) continue;
      if (std::find(d.audit.insensitive.begin(), d.audit.insensitive.end(), lib[c].name) != d.audit.insensitive.end()) continue;
      std::vector<int> s = current;
      s.push_back(c);
      std::vector<double> warm = cur.params;
      warm.resize(nparams(s), 0.0);
      FitResult f = fit_engine(eng, s, {}, warm, false);
      trials.emplace_back(f.bic, f);
    }
    if (trials.empty()) break;
    std::sort(trials.begin(), trials.end(), [](const auto& a, const auto& b) { return a.first < b.first; });
    const FitResult& best = trials[0].second;
    if (best.bic > cur.bic - opt.bic_threshold) break;
    double cv = cur_cv;
    if (opt.cross_validate) {
      cv = cv_whitened_rms(eng, lono(eng, best.candidates, best.params));
      if (cv >= cur_cv) break;
    }
    const int added = best.candidates.back();
    // Equally good alternatives that this plan cannot tell apart from the chosen one.
    for (size_t t = 1; t < trials.size(); ++t) {
      if (trials[t].first > best.bic + 2) break;
      const int other = trials[t].second.candidates.back();
      const auto ia = std::find(library.begin(), library.end(), added) - library.begin();
      const auto ib = std::find(library.begin(), library.end(), other) - library.begin();
      if (d.audit.principal_cos(ia, ib) > 0.999)
        d.confounded_alternatives.push_back(lib[other].name + " (not separable from " + lib[added].name + " with this plan)");
    }
    current = best.candidates;
    cur = best;
    cur_cv = cv;
    d.steps.push_back({lib[added].name, cur.bic, cur_cv});
  }
  // Backward elimination: an effect whose removal costs less than the threshold in BIC was only riding along
  // (e.g. it absorbed what a later effect explains, or a slightly better converged refit).
  for (bool changed = true; changed && current.size() > 1;) {
    changed = false;
    double best_loss = opt.bic_threshold;
    FitResult best_without;
    int drop = -1;
    for (size_t k = 0; k < current.size(); ++k) {
      std::vector<int> s;
      std::vector<double> warm;
      int o = 0;
      for (size_t q = 0; q < current.size(); ++q) {
        const int np = static_cast<int>(lib[current[q]].params.size());
        if (q != k) {
          s.push_back(current[q]);
          warm.insert(warm.end(), cur.params.begin() + o, cur.params.begin() + o + np);
        }
        o += np;
      }
      FitResult f = fit_engine(eng, s, {}, warm, false);
      const double loss = f.bic - cur.bic;
      if (loss < best_loss) {
        best_loss = loss;
        best_without = f;
        drop = static_cast<int>(k);
      }
    }
    if (drop >= 0) {
      d.steps.push_back({"(removed " + lib[current[drop]].name + ")", best_without.bic, cur_cv});
      current = best_without.candidates;
      cur = best_without;
      changed = true;
    }
  }
  d.final_fit = fit_engine(eng, current, {}, cur.params, true);
  const int dof = d.final_fit.n_residuals - nparams(current);
  d.reduced_chi2_final = d.final_fit.chi2 / std::max(1, dof);
  d.explained = d.reduced_chi2_final < 1 + 4 * std::sqrt(2.0 / std::max(1, dof));

  // How far: held-out (leave-one-node-out) RMSE before and after.
  d.heldout_rmse_before_m = rms_m(*ctx.campaign, d.residual_nominal);
  std::vector<Vec3> after_pred = current.empty() ? nominal : (opt.cross_validate ? lono(eng, current, d.final_fit.params)
                                                                                  : eng.predict(current, d.final_fit.params.data()));
  std::vector<Vec3> after_res;
  for (size_t i = 0; i < ms.size(); ++i) after_res.push_back(ms[i].displacement_m - after_pred[i]);
  d.heldout_rmse_after_m = rms_m(*ctx.campaign, after_res);
  d.rmse_heldout_after = rmse_table(*ctx.campaign, after_res);
  if (opt.cross_validate && !current.empty()) {
    // leave-one-plane-out (planes u2 = 160 / 220 / 280 mm; other nodes form group 0)
    std::vector<int> plane(ms.size());
    for (size_t i = 0; i < ms.size(); ++i) plane[i] = plane_of(ms[i].node_m);
    const auto lopo = held_out(eng, current, d.final_fit.params, plane, 4);
    std::vector<Vec3> r;
    for (size_t i = 0; i < ms.size(); ++i) r.push_back(ms[i].displacement_m - lopo[i]);
    d.heldout_plane_rmse_after_m = rms_m(*ctx.campaign, r);
  } else {
    d.heldout_plane_rmse_after_m = d.heldout_rmse_after_m;
  }
  const double gap = d.heldout_rmse_before_m - d.noise_sigma_m;
  d.gap_closed = gap > 0 ? (d.heldout_rmse_before_m - d.heldout_rmse_after_m) / gap : 0;

  // Verdict.
  std::ostringstream v;
  const double chi0 = cur_cv;
  (void)chi0;
  if (current.empty()) {
    if (d.explained)
      v << "No effect detected: the residual against the nominal model (rms " << fmt(d.heldout_rmse_before_m * 1e3)
        << " mm) is consistent with the noise floor (sigma " << fmt(d.noise_sigma_m * 1e3) << " mm, chi2/dof "
        << fmt(d.reduced_chi2_final) << ").";
    else
      v << "Not explained by any candidate: the residual (rms " << fmt(d.heldout_rmse_before_m * 1e3) << " mm, chi2/dof "
        << fmt(d.reduced_chi2_final) << ") is far above the noise floor (sigma " << fmt(d.noise_sigma_m * 1e3)
        << " mm) and no library effect lowers both BIC and the leave-one-node-out error.";
  } else {
    v << (d.explained ? "Explained by " : "Not explained by any candidate; the best partial account is ");
    int o = 0;
    for (size_t s = 0; s < current.size(); ++s) {
      const Candidate& c = lib[current[s]];
      v << (s ? "; " : "") << c.name << " (" << c.location << ":";
      for (size_t q = 0; q < c.params.size(); ++q, ++o)
        v << " " << c.params[q] << " = " << fmt(d.final_fit.params[o]) << " +- " << fmt(d.final_fit.sigma[o], 2);
      v << ")";
    }
    v << ". Held-out RMSE " << fmt(d.heldout_rmse_before_m * 1e3) << " -> " << fmt(d.heldout_rmse_after_m * 1e3)
      << " mm (sigma " << fmt(d.noise_sigma_m * 1e3) << " mm), gap closed " << fmt(100 * d.gap_closed, 3) << " %, chi2/dof "
      << fmt(d.reduced_chi2_final) << ".";
    if (!d.explained) v << " The remaining residual is not accounted for by the library.";
  }
  for (const auto& alt : d.confounded_alternatives) v << " Alternative: " << alt << ".";
  d.verdict = v.str();
  return d;
}

std::string fit_to_json(const FitResult& f) {
  nlohmann::json j;
  const auto& lib = candidate_library();
  j["converged"] = f.converged;
  j["chi2"] = f.chi2;
  j["n_residuals"] = f.n_residuals;
  j["bic"] = f.bic;
  j["effects"] = nlohmann::json::array();
  int o = 0;
  for (int ci : f.candidates) {
    const Candidate& c = lib[ci];
    nlohmann::json e{{"name", c.name}, {"effect", c.effect}, {"location", c.location}};
    for (size_t q = 0; q < c.params.size(); ++q, ++o) {
      nlohmann::json p{{"name", c.params[q]}, {"value", f.params[o]}};
      p["sigma"] = std::isfinite(f.sigma[o]) ? nlohmann::json(f.sigma[o]) : nlohmann::json("not identifiable");
      e["params"].push_back(p);
    }
    j["effects"].push_back(e);
  }
  std::vector<std::vector<double>> corr;
  for (int a = 0; a < f.correlation.rows(); ++a) {
    corr.emplace_back();
    for (int b = 0; b < f.correlation.cols(); ++b) corr.back().push_back(f.correlation(a, b));
  }
  j["correlation"] = corr;
  return j.dump();
}

std::string diagnosis_to_json(const DiagnosisContext& ctx, const Diagnosis& d) {
  nlohmann::json j;
  const auto& ms = ctx.campaign->measurements;
  j["model"] = model_name(ctx.kind);
  j["measurements"] = ms.size();
  j["noise_floor_mm"] = {{"from_covariances", d.noise_sigma_m * 1e3},
                         {"from_repetitions", d.noise_sigma_repeat_m < 0 ? nlohmann::json(nullptr) : nlohmann::json(d.noise_sigma_repeat_m * 1e3)}};
  auto table = [](const std::vector<PlaneAxisRmse>& t) {
    nlohmann::json a = nlohmann::json::array();
    for (const auto& r : t) a.push_back({{"direction", r.direction}, {"plane", r.plane}, {"rmse_mm", r.rmse_m * 1e3}, {"n", r.n}});
    return a;
  };
  j["rmse_nominal_per_plane_direction"] = table(d.rmse_nominal);
  j["rmse_nominal_per_axis_mm"] = {d.rmse_axis_nominal.x() * 1e3, d.rmse_axis_nominal.y() * 1e3, d.rmse_axis_nominal.z() * 1e3};
  j["residuals"] = nlohmann::json::array();
  for (size_t i = 0; i < ms.size(); ++i) {
    const auto& x = ms[i];
    const Vec3& r = d.residual_nominal[i];
    j["residuals"].push_back({{"node_mm", {x.node_m.x() * 1e3, x.node_m.y() * 1e3, x.node_m.z() * 1e3}},
                              {"direction", x.direction},
                              {"load_level_n", x.load_level_n},
                              {"residual_mm", {r.x() * 1e3, r.y() * 1e3, r.z() * 1e3}}});
  }
  nlohmann::json au;
  au["candidates"] = d.audit.names;
  au["condition_number"] = std::isfinite(d.audit.condition_number) ? nlohmann::json(d.audit.condition_number) : nlohmann::json("infinite");
  au["not_separable_with_this_plan"] = nlohmann::json::array();
  for (const auto& p : d.audit.not_separable)
    au["not_separable_with_this_plan"].push_back({{"a", p.a}, {"b", p.b}, {"principal_cos", p.cos}, {"add", p.advice}});
  au["insensitive"] = d.audit.insensitive;
  j["identifiability"] = au;
  {
    const char* cols[7] = {"u1", "u2", "u3", "capture_index", "theta1_leg1", "theta1_leg2", "theta1_leg3"};
    const char* rows[3] = {"x", "y", "z"};
    for (int a = 0; a < 3; ++a)
      for (int b = 0; b < 7; ++b) j["residual_correlation"][rows[a]][cols[b]] = d.residual_correlation(a, b);
  }
  j["load_dimension"] = nlohmann::json::array();
  for (const auto& ls : d.load_series) {
    nlohmann::json e{{"node_mm", {ls.node_m.x() * 1e3, ls.node_m.y() * 1e3, ls.node_m.z() * 1e3}},
                     {"axis", "u" + std::to_string(ls.axis + 1)},
                     {"n", ls.n},
                     {"model", "residual along the axis = intercept + slope F + step sign(F) + curvature F^2 (SI)"}};
    for (size_t t = 0; t < ls.terms.size(); ++t) e["terms"][ls.terms[t]] = {{"value", ls.value[t]}, {"sigma", ls.sigma[t]}};
    j["load_dimension"].push_back(e);
  }
  j["selection"] = nlohmann::json::array();
  for (const auto& s : d.steps) j["selection"].push_back({{"added", s.added}, {"bic", s.bic}, {"lono_whitened_rms", s.cv_rms}});
  j["fit"] = nlohmann::json::parse(fit_to_json(d.final_fit));
  j["explained"] = d.explained;
  j["reduced_chi2"] = d.reduced_chi2_final;
  j["confounded_alternatives"] = d.confounded_alternatives;
  j["verdict"] = d.verdict;
  j["heldout"] = {{"rmse_before_mm", d.heldout_rmse_before_m * 1e3},
                  {"rmse_after_mm", d.heldout_rmse_after_m * 1e3},
                  {"gap_closed", d.gap_closed},
                  {"method", "leave-one-node-out"},
                  {"rmse_after_leave_one_plane_out_mm", d.heldout_plane_rmse_after_m * 1e3},
                  {"rmse_after_per_plane_direction", table(d.rmse_heldout_after)}};
  return j.dump(1) + "\n";
}

}  // namespace stiffscope::analysis
