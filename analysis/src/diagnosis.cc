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

#include "stiffscope/analysis/lie.hpp"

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
  l.push_back({"base_compliance", "base_compliance", "base / fixture (translation, base axes)",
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
  l.push_back({"drift", "drift", "cameras (between each reference and loaded capture)",
               {"x (um/min)", "y (um/min)", "z (um/min)"}, {1e-6 / 60, 1e-6 / 60, 1e-6 / 60}, false, false});
  // Linear effects of issue 3 section 1 (EFFECTS.md).
  l.push_back({"j1_rz_slope_all", "joint_stiffness_slope", "all legs j1 rz (varies with the crank angle)",
               {"log of the j1 rz compliance factor at the workspace edge (exp(q s), s linear in the crank angle, 0 at home)"},
               {1}, false, true});
  l.push_back({"load_offset", "load_offset", "load attachment point (offset from W_r, base axes)",
               {"rx (mm)", "ry (mm)", "rz (mm)"}, {1e-3, 1e-3, 1e-3}, false, false});
  l.push_back({"base_rotation", "base_rotation", "base / fixture rotation (at the bracket centroid, base axes)",
               {"crx (urad/(N m))", "cry (urad/(N m))", "crz (urad/(N m))"}, {1e-6, 1e-6, 1e-6}, true, false});
  // Hysteresis: joint friction lumped at W_r (history-dependent; Engine::predict walks the load path).
  l.push_back({"friction", "joint_friction", "joint friction (at W_r, base axes)",
               {"f1 (0.01 N)", "f2 (0.01 N)", "f3 (0.01 N)"}, {1e-2, 1e-2, 1e-2}, true, false});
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
  std::vector<Mat6> c_nominal;    // device compliance per node (nominal, 6x6 at W_r)
  Vec3 base_point;                // where the base spring acts
  // Whitening: per group of correlated measurements (campaign.hpp correlated_groups) L^-1 of the joint translation
  // covariance (cov = L L^T, block Cholesky per group) over the measured components (Measurement::unknown_axis: an
  // unmeasured component has no row, its whitened value is 0).
  std::vector<std::vector<int>> groups;
  std::vector<int> group_of;
  std::vector<Eigen::MatrixXd> linv;
  std::vector<int> n_known;  // measured components per measurement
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
      int measured = 0;
      for (int a = 0; a < 3; ++a) measured += x.unknown_axis[a] ? 0 : 1;
      n_known.push_back(measured);
    }
    groups = correlated_groups(*ctx.campaign);
    group_of.assign(ctx.campaign->measurements.size(), -1);
    for (size_t g = 0; g < groups.size(); ++g) {
      for (int i : groups[g]) group_of[i] = static_cast<int>(g);
      linv.push_back(inverse_cholesky(measured_block(joint_covariance(*ctx.campaign, groups[g], false), measured_rows(groups[g]))));
    }
    const Effects none;
    for (const Vec3& n : nodes) c_nominal.push_back(device_compliance6(ctx.kind, *ctx.device, ctx.joints, none, n));
    base_point = base_reference_point(*ctx.device);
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
    std::vector<Mat6> cn(nodes.size());
    if (model) {
      const DeviceModel dm = apply_modulus(*ctx.device, e.modulus_scale);
      for (size_t i = 0; i < nodes.size(); ++i) cn[i] = device_compliance6(ctx.kind, dm, ctx.joints, e, nodes[i]);
    } else {
      for (size_t i = 0; i < nodes.size(); ++i) cn[i] = c_nominal[i] * e.compliance_scale;
    }
    if ((e.base_compliance.array() != 0).any())
      for (size_t i = 0; i < nodes.size(); ++i)
        cn[i] = with_base_spring(cn[i], e, true_node(*ctx.device, nodes[i], e) - base_point);
    const auto& ms = ctx.campaign->measurements;
    std::vector<Vec3> phi(ms.size(), Vec3::Zero());
    if ((e.friction_n.array() != 0).any()) {  // friction depends on the load path: walk it in capture order
      std::vector<LoadStep> path;
      path.reserve(ms.size());
      for (size_t i = 0; i < ms.size(); ++i)
        path.push_back({ms[i].node_m, ms[i].direction, ms[i].load_n, ms[i].capture_index, cn[node_of[i]].topLeftCorner<3, 3>(),
                        ms[i].reference_capture});
      phi = friction_forces(path, e);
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
    out.reserve(ms.size());
    for (size_t i = 0; i < ms.size(); ++i)
      out.push_back(twin_displacement_from_compliance(cn[node_of[i]], e, ms[i].load_n, ms[i].seconds_since_reference(), phi[i],
                                                      nonlinear ? &nr[node_of[i]] : nullptr, ms[i].node_m));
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
  // The rows (3 k + axis) of the stacked translations of measurements `in` that were measured.
  std::vector<int> measured_rows(const std::vector<int>& in) const {
    std::vector<int> rows;
    for (size_t k = 0; k < in.size(); ++k)
      for (int a = 0; a < 3; ++a)
        if (!ctx.campaign->measurements[in[k]].unknown_axis[a]) rows.push_back(static_cast<int>(3 * k) + a);
    return rows;
  }
  static Eigen::MatrixXd measured_block(const Eigen::MatrixXd& cov, const std::vector<int>& rows) {
    Eigen::MatrixXd b(rows.size(), rows.size());
    for (size_t r = 0; r < rows.size(); ++r)
      for (size_t c = 0; c < rows.size(); ++c) b(r, c) = cov(rows[r], rows[c]);
    return b;
  }
  static Eigen::MatrixXd inverse_cholesky(const Eigen::MatrixXd& cov) {
    const Eigen::LLT<Eigen::MatrixXd> llt(cov);
    return llt.matrixL().solve(Eigen::MatrixXd::Identity(cov.rows(), cov.cols()));
  }
  // The whitened stack (3 per measurement, measurement order) of per-measurement vectors v (a residual or a change
  // of the prediction); measurements outside `mask` get zeros and are left out of their group's covariance.
  Eigen::VectorXd whiten(const std::vector<Vec3>& v, const std::vector<bool>& mask = {}) const {
    Eigen::VectorXd out = Eigen::VectorXd::Zero(3 * v.size());
    for (size_t g = 0; g < groups.size(); ++g) {
      std::vector<int> in;
      for (int i : groups[g])
        if (mask.empty() || mask[i]) in.push_back(i);
      if (in.empty()) continue;
      const std::vector<int> rows = measured_rows(in);
      Eigen::VectorXd r(rows.size());
      for (size_t k = 0; k < rows.size(); ++k) r[k] = v[in[rows[k] / 3]][rows[k] % 3];
      const Eigen::VectorXd w =
          in.size() == groups[g].size()
              ? Eigen::VectorXd(linv[g].triangularView<Eigen::Lower>() * r)
              : Eigen::VectorXd(inverse_cholesky(measured_block(joint_covariance(*ctx.campaign, in, false), rows)) * r);
      for (size_t k = 0; k < rows.size(); ++k) out[3 * in[rows[k] / 3] + rows[k] % 3] = w[k];
    }
    return out;
  }
  std::vector<Vec3> residual(const std::vector<Vec3>& pred) const {
    std::vector<Vec3> r(pred.size());
    for (size_t i = 0; i < pred.size(); ++i) r[i] = ctx.campaign->measurements[i].displacement_m - pred[i];
    return r;
  }
  Eigen::VectorXd wres(const std::vector<Vec3>& pred, const std::vector<bool>& mask = {}) const { return whiten(residual(pred), mask); }
};

struct Residual {
  const Engine* eng;
  std::vector<int> set;
  std::vector<size_t> rows;
  std::vector<bool> mask;
  bool operator()(double const* const* p, double* r) const {
    std::vector<Vec3> pr;
    try {
      pr = eng->predict(set, p[0]);
    } catch (const std::exception&) {
      return false;
    }
    const Eigen::VectorXd w = eng->wres(pr, mask);
    for (size_t k = 0; k < rows.size(); ++k) {
      r[3 * k] = w[3 * rows[k]];
      r[3 * k + 1] = w[3 * rows[k] + 1];
      r[3 * k + 2] = w[3 * rows[k] + 2];
    }
    return true;
  }
};

double chi2_of(const Engine& eng, const std::vector<Vec3>& pred, const std::vector<bool>& mask) {
  return eng.wres(pred, mask).squaredNorm();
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
    std::vector<Vec3> dp(n);
    for (size_t i = 0; i < n; ++i) dp[i] = (pa[i] - pb[i]) / (2 * h);
    const Eigen::VectorXd w = eng.whiten(dp, mask);
    for (size_t k = 0; k < rows.size(); ++k) j.block<3, 1>(3 * k, q) = -w.segment<3>(3 * rows[k]);  // d(residual)/dp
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
  f.n_residuals = 0;  // measured components (the others are zero rows)
  for (size_t i : rows) f.n_residuals += eng.n_known[i];
  if (k > 0) {
    ceres::Problem problem;
    auto* fn = new ceres::DynamicNumericDiffCostFunction<Residual, ceres::CENTRAL>(new Residual{&eng, set, rows, mask});
    fn->AddParameterBlock(k);
    fn->SetNumResiduals(static_cast<int>(3 * rows.size()));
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
        } else if (c.effect == "joint_stiffness_slope") {
          problem.SetParameterLowerBound(f.params.data(), o, -5.0);  // as load_effects: a factor e^5 at the edge
          problem.SetParameterUpperBound(f.params.data(), o, 5.0);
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
  if (is("joint_friction")) return "add loading/unloading series (`unloading: true`): friction is the gap between the branches";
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

// Components that were not measured (Measurement::unknown_axis, e.g. the off-load axes of the thesis values) are left out.
bool known(const Measurement& x, int a) { return !x.unknown_axis[a]; }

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

void check_candidate_set(const std::vector<int>& set, const char* where, bool allow_empty) {
  const auto& lib = candidate_library();
  if (set.empty() && !allow_empty) throw std::invalid_argument(std::string(where) + ": the candidate list is empty");
  std::set<int> seen;
  for (int c : set) {
    if (c < 0 || c >= static_cast<int>(lib.size()))
      throw std::invalid_argument(std::string(where) + ": candidate index " + std::to_string(c) + " is not in the library");
    if (!seen.insert(c).second)
      throw std::invalid_argument(std::string(where) + ": candidate " + lib[c].name + " appears twice in the list");
  }
}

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
    e.base_compliance.diagonal().head<3>() += Vec3(p[0], p[1], p[2]) * 1e-5;
  } else if (c.effect == "load_misalignment") {
    e.load_tilt_rad += Vec3(p[0], p[1], p[2]) * 1e-3;
  } else if (c.effect == "clearance") {
    e.clearance_m += Vec3(p[0], p[1], p[2]) * 1e-5;
  } else if (c.effect == "encoder_error") {
    e.encoder_rad += Vec3(p[0], p[1], p[2]) * 1e-3;
  } else if (c.effect == "joint_backlash" || c.effect == "joint_backlash_preloaded") {
    e.joint_gaps.push_back({0, 5, c.name.back() - '1', p[0] * 1e-3, c.effect == "joint_backlash_preloaded"});
  } else if (c.effect == "drift") {
    e.drift_m_per_s += Vec3(p[0], p[1], p[2]) * (1e-6 / 60);
  } else if (c.effect == "joint_stiffness_slope") {
    e.joint_slopes.push_back({0, 5, -1, p[0]});
  } else if (c.effect == "load_offset") {
    e.load_offset_m += Vec3(p[0], p[1], p[2]) * 1e-3;
  } else if (c.effect == "base_rotation") {
    e.base_compliance.diagonal().tail<3>() += Vec3(p[0], p[1], p[2]) * 1e-6;
  } else if (c.effect == "joint_friction") {
    e.friction_n += Vec3(p[0], p[1], p[2]) * 1e-2;
  }
}

FitResult fit_candidates(const DiagnosisContext& ctx, const std::vector<int>& set, const std::vector<bool>& mask) {
  check_candidate_set(set, "fit_candidates", false);
  const Engine eng(ctx);
  return fit_engine(eng, set, mask, {}, true);
}

std::vector<Vec3> predict_with(const DiagnosisContext& ctx, const std::vector<int>& set, const std::vector<double>& params) {
  check_candidate_set(set, "predict_with", true);
  if (params.size() != static_cast<size_t>(nparams(set)))
    throw std::invalid_argument("predict_with: " + std::to_string(params.size()) + " parameters for a set that has " +
                                std::to_string(nparams(set)));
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

// The fitted parameters are determined by the data: the whitened Jacobian at the fit has full column rank.
bool parameters_identifiable(const Engine& eng, const FitResult& f) {
  if (f.params.empty()) return true;
  const Eigen::MatrixXd j = jacobian(eng, f.candidates, f.params, {});
  const Eigen::MatrixXd jtj = j.transpose() * j;
  Eigen::JacobiSVD<Eigen::MatrixXd> svd(jtj);
  const auto& sv = svd.singularValues();
  return sv(0) > 0 && sv(sv.size() - 1) > 1e-12 * sv(0);
}

double cv_whitened_rms(const Engine& eng, const std::vector<Vec3>& pred) {
  int n = 0;
  for (int k : eng.n_known) n += k;
  return std::sqrt(chi2_of(eng, pred, {}) / std::max(1, n));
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

// ---- residual whiteness ------------------------------------------------------------------------------------------

double p_two_sided(double z) { return std::erfc(std::abs(z) / std::sqrt(2.0)); }

Whiteness whiteness_engine(const Engine& eng, const std::vector<Vec3>& pred, int k, double alpha) {
  const auto& ms = eng.ctx.campaign->measurements;
  const size_t n = ms.size();
  static const char* kAx[3] = {"u1", "u2", "u3"};
  const Eigen::VectorXd we = eng.wres(pred);
  std::vector<Vec3> e(n);
  for (size_t i = 0; i < n; ++i) e[i] = we.segment<3>(3 * i);
  Whiteness w;
  w.alpha_family = alpha;
  // Capture order: lag-1 autocorrelation (with Durbin-Watson) and a runs test of the signs, per axis.
  std::vector<size_t> order(n);
  for (size_t i = 0; i < n; ++i) order[i] = i;
  std::stable_sort(order.begin(), order.end(), [&](size_t a, size_t b) { return ms[a].capture_index < ms[b].capture_index; });
  int n_known = 0;
  for (int a = 0; a < 3; ++a) {
    std::vector<double> s;
    for (size_t i : order)
      if (known(ms[i], a)) s.push_back(e[i][a]);
    n_known += static_cast<int>(s.size());
    const int m = static_cast<int>(s.size());
    if (m < 10) continue;
    double ss = 0, lag = 0, dd = 0;
    int runs = 1, pos = 0;
    for (int t = 0; t < m; ++t) {
      ss += s[t] * s[t];
      pos += s[t] > 0;
      if (t > 0) {
        lag += s[t] * s[t - 1];
        dd += (s[t] - s[t - 1]) * (s[t] - s[t - 1]);
        runs += (s[t] > 0) != (s[t - 1] > 0);
      }
    }
    WhitenessTest lt;
    lt.test = "lag1_capture_order";
    lt.where = std::string("capture order, ") + kAx[a];
    lt.n = m - 1;
    lt.statistic = ss > 0 ? (lag / (m - 1)) / (ss / m) : 0;
    lt.durbin_watson = ss > 0 ? dd / ss : 2;
    lt.z = lt.statistic * std::sqrt(m - 1.0);
    lt.p_value = p_two_sided(lt.z);
    w.tests.push_back(lt);
    const double np = pos, nn = m - pos;
    if (np > 0 && nn > 0) {
      WhitenessTest rt;
      rt.test = "runs_capture_order";
      rt.where = lt.where;
      rt.n = m;
      rt.statistic = runs;
      rt.expected = 2 * np * nn / m + 1;
      const double var = (rt.expected - 1) * (rt.expected - 2) / (m - 1);
      rt.z = var > 0 ? (runs - rt.expected) / std::sqrt(var) : 0;
      rt.p_value = p_two_sided(rt.z);
      w.tests.push_back(rt);
    }
  }
  // Neighbouring nodes: same direction, load level and repetition at nodes no farther apart than 1.01 x the nearer
  // one's nearest-neighbour distance.
  {
    const auto& nodes = eng.nodes;
    std::vector<double> nn(nodes.size(), std::numeric_limits<double>::infinity());
    for (size_t a = 0; a < nodes.size(); ++a)
      for (size_t b = 0; b < nodes.size(); ++b)
        if (a != b) nn[a] = std::min(nn[a], (nodes[a] - nodes[b]).norm());
    for (int a = 0; a < 3; ++a) {
      double lag = 0, ss = 0;
      int pairs = 0, cnt = 0;
      for (size_t i = 0; i < n; ++i) {
        if (!known(ms[i], a)) continue;
        ss += e[i][a] * e[i][a];
        ++cnt;
        for (size_t j = i + 1; j < n; ++j) {
          const int ni = eng.node_of[i], nj = eng.node_of[j];
          if (ni == nj || !known(ms[j], a) || ms[i].direction != ms[j].direction || ms[i].repetition != ms[j].repetition ||
              std::abs(ms[i].load_level_n - ms[j].load_level_n) > 1e-6)
            continue;
          if ((nodes[ni] - nodes[nj]).norm() > 1.01 * std::min(nn[ni], nn[nj])) continue;
          lag += e[i][a] * e[j][a];
          ++pairs;
        }
      }
      if (pairs < 10) continue;
      WhitenessTest t;
      t.test = "lag1_neighbouring_nodes";
      t.where = std::string("neighbouring nodes, ") + kAx[a];
      t.n = pairs;
      t.statistic = ss > 0 ? (lag / pairs) / (ss / cnt) : 0;
      t.z = t.statistic * std::sqrt(static_cast<double>(pairs));  // distinct pairs of iid terms: var(sum) = pairs
      t.p_value = p_two_sided(t.z);
      w.tests.push_back(t);
    }
  }
  // chi2 per u2 plane and axis (upper tail, Wilson-Hilferty), dof shared out pro rata for the fitted parameters.
  {
    std::map<std::pair<int, int>, std::pair<double, int>> acc;
    for (size_t i = 0; i < n; ++i)
      for (int a = 0; a < 3; ++a)
        if (known(ms[i], a)) {
          auto& g = acc[{plane_of(ms[i].node_m), a}];
          g.first += e[i][a] * e[i][a];
          g.second++;
        }
    const double keep = n_known > 0 ? std::max(0.0, 1.0 - static_cast<double>(k) / n_known) : 1.0;
    static const char* kPlane[4] = {"nodes off the u2 planes", "plane u2 = 160 mm", "plane u2 = 220 mm", "plane u2 = 280 mm"};
    for (const auto& [key, v] : acc) {
      if (v.second < 3) continue;
      WhitenessTest t;
      t.test = "chi2_plane_axis";
      t.where = std::string(kPlane[key.first]) + ", " + kAx[key.second];
      t.n = v.second;
      t.statistic = v.first;
      t.expected = std::max(1.0, v.second * keep);
      const double nu = t.expected, c = 2.0 / (9.0 * nu);
      t.z = (std::cbrt(v.first / nu) - (1 - c)) / std::sqrt(c);
      t.p_value = 0.5 * std::erfc(t.z / std::sqrt(2.0));
      w.tests.push_back(t);
    }
  }
  w.alpha_each = w.tests.empty() ? alpha : alpha / static_cast<double>(w.tests.size());
  for (auto& t : w.tests) {
    t.passed = t.p_value >= w.alpha_each;
    w.white = w.white && t.passed;
  }
  return w;
}

// ---- element sensitivities ---------------------------------------------------------------------------------------

std::vector<ElementProjection> element_list(const DiagnosisContext& ctx) {
  std::vector<ElementProjection> out;
  if (ctx.kind == ModelKind::VjmThesis) return out;
  static const char* kDof[6] = {"tx", "ty", "tz", "rx", "ry", "rz"};
  for (int leg = 0; leg < 3; ++leg) {
    const std::string lg = "leg" + std::to_string(leg + 1);
    for (int j = 0; j < kJointsPerLeg; ++j)
      for (int q = 0; q < 6; ++q) {
        const double v = ctx.joints[j][q];
        if (!std::isfinite(v) || v <= 0) continue;  // rigid and free DoFs have no compliance to scale
        ElementProjection e;
        const std::string jn = "j" + std::to_string(j + 1);
        e.name = lg + "_" + jn + "_" + kDof[q];
        e.kind = "joint";
        e.location = std::string(kLegName[leg]) + " " + jn + " " + kDof[q];
        e.leg = leg;
        e.index = j;
        e.dof = q;
        out.push_back(e);
      }
    for (int l = 0; l < kLinksPerLeg; ++l) {
      ElementProjection e;
      const std::string ln = link_name(static_cast<Link>(l));
      e.name = lg + "_" + ln + "_modulus";
      e.kind = "link";
      e.location = std::string(kLegName[leg]) + " link " + ln + " (E and G)";
      e.leg = leg;
      e.index = l;
      out.push_back(e);
    }
  }
  return out;
}

// Per element, per measurement: d(displacement)/dp at the nominal model (central differences in p, one leg's
// stiffness replaced, the legs assembled at W_r as in wrist_stiffness_per_leg).
std::vector<std::vector<Vec3>> sensitivities_engine(const Engine& eng, const std::vector<ElementProjection>& el) {
  const DiagnosisContext& ctx = eng.ctx;
  const auto& ms = ctx.campaign->measurements;
  std::vector<std::vector<Mat3>> dc(el.size(), std::vector<Mat3>(eng.nodes.size()));
  const double h = 1e-3;
  for (size_t k = 0; k < eng.nodes.size(); ++k) {
    const DevicePose pose = inverse_kinematics(*ctx.device, eng.nodes[k]);
    const std::array<Mat6, 3> kl0 = leg_stiffness(ctx.kind, *ctx.device, pose, ctx.joints);
    std::array<Mat6, 3> t;
    for (int i = 0; i < 3; ++i) t[i] = twist_transport(pose.legs[i].tip() - pose.wrist);
    auto compliance = [&](int leg, const Mat6& kleg) {
      Mat6 kw = Mat6::Zero();
      for (int i = 0; i < 3; ++i) kw += t[i].transpose() * (i == leg ? kleg : kl0[i]) * t[i];
      const Mat6 c = Eigen::LDLT<Mat6>(0.5 * (kw + kw.transpose())).solve(Mat6::Identity());
      return Mat3(0.5 * (c.topLeftCorner<3, 3>() + c.topLeftCorner<3, 3>().transpose()));
    };
    for (size_t x = 0; x < el.size(); ++x) {
      Mat3 c[2];
      for (int sgn = 0; sgn < 2; ++sgn) {
        const double s = 1.0 / (1.0 + (sgn ? -h : h));
        Mat6 kleg;
        if (el[x].kind == "joint") {
          JointSet js = ctx.joints;
          js[el[x].index][el[x].dof] *= s;
          kleg = leg_stiffness(ctx.kind, *ctx.device, pose, js)[el[x].leg];
        } else {
          DeviceModel dm = *ctx.device;
          Section& sec = dm.sections[el[x].index];
          sec.area_m2 *= s;  // E A, E I, G J (and a shear area) all scale with the section: = E and G x s
          sec.iy_m4 *= s;
          sec.iz_m4 *= s;
          sec.j_m4 *= s;
          kleg = leg_stiffness(ctx.kind, dm, pose, ctx.joints)[el[x].leg];
        }
        c[sgn] = compliance(el[x].leg, kleg);
      }
      dc[x][k] = (c[0] - c[1]) / (2 * h);
    }
  }
  std::vector<std::vector<Vec3>> out(el.size(), std::vector<Vec3>(ms.size()));
  for (size_t x = 0; x < el.size(); ++x)
    for (size_t i = 0; i < ms.size(); ++i) out[x][i] = dc[x][eng.node_of[i]] * ms[i].load_n;
  return out;
}

std::vector<ElementProjection> projections_engine(const Engine& eng, const std::vector<Vec3>& residual) {
  std::vector<ElementProjection> el = element_list(eng.ctx);
  const auto sens = sensitivities_engine(eng, el);
  const size_t n = residual.size();
  const Eigen::VectorXd r = eng.whiten(residual);
  for (size_t x = 0; x < el.size(); ++x) {
    const Eigen::VectorXd s = eng.whiten(sens[x]);
    const double ss = s.squaredNorm(), sr = s.dot(r), rr = r.squaredNorm();
    el[x].cos2 = ss > 0 && rr > 0 ? sr * sr / (ss * rr) : 0;
    el[x].magnitude = ss > 0 ? sr / ss : 0;
    el[x].sigma = ss > 0 ? 1 / std::sqrt(ss) : std::numeric_limits<double>::infinity();
  }
  std::stable_sort(el.begin(), el.end(), [](const auto& a, const auto& b) { return a.cos2 > b.cos2; });
  return el;
}

}  // namespace

std::vector<Vec3> leave_one_node_out(const DiagnosisContext& ctx, const std::vector<int>& set, const std::vector<double>& warm) {
  const Engine eng(ctx);
  return lono(eng, set, warm);
}

Identifiability audit_identifiability(const DiagnosisContext& ctx, const std::vector<int>& set) {
  check_candidate_set(set, "audit_identifiability", false);
  const Engine eng(ctx);
  return audit_engine(eng, set);
}

Whiteness residual_whiteness(const DiagnosisContext& ctx, const std::vector<int>& set, const std::vector<double>& params,
                             double alpha_family) {
  const Engine eng(ctx);
  return whiteness_engine(eng, eng.predict(set, params.data()), nparams(set), alpha_family);
}

std::vector<ElementProjection> element_projections(const DiagnosisContext& ctx, const std::vector<Vec3>& residual) {
  const Engine eng(ctx);
  return projections_engine(eng, residual);
}

std::vector<std::vector<Vec3>> element_sensitivities(const DiagnosisContext& ctx, std::vector<ElementProjection>* elements) {
  const Engine eng(ctx);
  const std::vector<ElementProjection> el = element_list(ctx);
  if (elements) *elements = el;
  return sensitivities_engine(eng, el);
}

Plan plan_of_campaign(const Campaign& c) {
  Plan p;
  p.name = p.source = c.source;
  p.directions = c.directions;
  p.timed = c.has_time();
  for (size_t i : capture_order(c)) {
    const Measurement& x = c.measurements[i];
    p.items.push_back({x.node_m, x.direction, x.load_level_n, x.repetition, x.capture_index, x.branch});
    if (std::find(p.directions.begin(), p.directions.end(), x.direction) == p.directions.end()) p.directions.push_back(x.direction);
  }
  number_captures(p);
  return p;
}

namespace {

std::string opposite(const std::string& dir) { return (dir[0] == '+' ? "-" : "+") + dir.substr(1); }

// `base` plus the items of `extra` it does not already hold (same node, direction, level and repetition), captured
// after it in the order given.
Plan augmented(const Plan& base, const std::vector<PlannedMeasurement>& extra, int* added) {
  Plan p = base;
  int next = 0;
  for (const auto& it : p.items) next = std::max(next, it.capture_index + 1);
  *added = 0;
  for (PlannedMeasurement x : extra) {
    bool dup = false;
    for (const auto& it : p.items)
      dup = dup || ((it.node_m - x.node_m).norm() < 1e-9 && it.direction == x.direction &&
                    std::abs(it.load_level_n - x.load_level_n) < 1e-9 && it.repetition == x.repetition);
    if (dup) continue;
    x.capture_index = next++;
    p.items.push_back(x);
    if (std::find(p.directions.begin(), p.directions.end(), x.direction) == p.directions.end()) p.directions.push_back(x.direction);
    ++*added;
  }
  number_captures(p);
  return p;
}

}  // namespace

DesignReport design_plan(ModelKind kind, const DeviceModel& m, const JointSet& joints, const Plan& plan,
                         const std::vector<int>& library_in, double noise_sigma_m) {
  const auto& lib = candidate_library();
  check_candidate_set(library_in, "design_plan", true);
  std::vector<int> library = library_in;
  if (library.empty())
    for (size_t i = 0; i < lib.size(); ++i) library.push_back(static_cast<int>(i));
  if (plan.items.empty()) throw std::runtime_error(plan.source + ": the plan has no measurements");
  Effects none;
  none.noise_sigma_m = noise_sigma_m;
  auto audit_of = [&](const Plan& p) {
    const Campaign c = simulate(kind, m, joints, none, p, 1);
    const DiagnosisContext ctx{kind, &m, joints, &c};
    return audit_identifiability(ctx, library);
  };
  DesignReport r;
  r.plan = plan.name.empty() ? plan.source : plan.name;
  r.n_measurements = static_cast<int>(plan.items.size());
  const Identifiability base = audit_of(plan);
  r.insensitive = base.insensitive;
  const int seen = static_cast<int>(base.names.size() - base.insensitive.size());
  r.n_pairs = seen * (seen - 1) / 2;
  r.n_separable = r.n_pairs - static_cast<int>(base.not_separable.size());
  for (size_t x = 0; x < base.names.size(); ++x)
    for (size_t y = x + 1; y < base.names.size(); ++y) {
      const double c = base.principal_cos(x, y);
      if (c > 0.99 && c <= 0.999) r.weak.push_back({base.names[x], base.names[y], c, ""});
    }

  // The candidate additions, each built from the plan's own nodes, directions and levels.
  Vec3 centre = Vec3::Zero();
  double top = 0;
  std::vector<Vec3> nodes;
  for (const auto& it : plan.items) {
    top = std::max(top, it.load_level_n);
    bool have = false;
    for (const Vec3& n : nodes) have = have || (n - it.node_m).norm() < 1e-9;
    if (!have) nodes.push_back(it.node_m);
  }
  Vec3 mean = Vec3::Zero();
  for (const Vec3& n : nodes) mean += n;
  mean /= static_cast<double>(nodes.size());
  centre = nodes[0];
  for (const Vec3& n : nodes)
    if ((n - mean).norm() < (centre - mean).norm()) centre = n;
  const auto at_centre = [&](const PlannedMeasurement& x) { return (x.node_m - centre).norm() < 1e-9; };
  const auto everywhere = [](const PlannedMeasurement&) { return true; };
  auto flipped = [&](auto where) {
    std::vector<PlannedMeasurement> v;
    for (const auto& it : plan.items)
      if (where(it)) v.push_back({it.node_m, opposite(it.direction), it.load_level_n, it.repetition, 0});
    return v;
  };
  auto half_level = [&](auto where) {
    std::vector<PlannedMeasurement> v;
    for (const auto& it : plan.items)
      if (where(it)) v.push_back({it.node_m, it.direction, 0.5 * top, it.repetition, 0});
    return v;
  };
  std::vector<std::pair<DesignAddition, std::vector<PlannedMeasurement>>> cands;
  cands.push_back({{"opposite_sign_centre", "the opposite load sign of every measurement at the centre node", 0},
                   flipped(at_centre)});
  cands.push_back({{"second_level_centre", "a second load level (half the largest) for every measurement at the centre node", 0},
                   half_level(at_centre)});
  cands.push_back({{"opposite_sign_all", "the opposite load sign of every measurement", 0}, flipped(everywhere)});
  cands.push_back({{"second_level_all", "a second load level (half the largest) for every measurement", 0}, half_level(everywhere)});
  {
    // more nodes: the midpoints between the plan's distinct coordinates (cell centres of a grid), reachable ones only
    std::array<std::set<long>, 3> coord;
    for (const Vec3& n : nodes)
      for (int a = 0; a < 3; ++a) coord[a].insert(std::lround(n[a] * 1e6));
    std::array<std::vector<double>, 3> mid;
    for (int a = 0; a < 3; ++a)
      for (auto it = coord[a].begin(); it != coord[a].end() && std::next(it) != coord[a].end(); ++it)
        mid[a].push_back(0.5 * (*it + *std::next(it)) * 1e-6);
    std::vector<PlannedMeasurement> v;
    for (double x : mid[0])
      for (double y : mid[1])
        for (double z : mid[2]) {
          const Vec3 n(x, y, z);
          try {
            inverse_kinematics(m, n);
          } catch (const std::exception&) {
            continue;
          }
          for (const auto& d : plan.directions) v.push_back({n, d, top, 0, 0});
        }
    cands.push_back({{"more_nodes", "the cell-centre nodes between the plan's nodes, each with every planned direction at the largest load", 0}, v});
  }
  {
    std::vector<PlannedMeasurement> v;
    int rep = 0;
    for (const auto& it : plan.items) rep = std::max(rep, it.repetition + 1);
    for (auto it = plan.items.rbegin(); it != plan.items.rend(); ++it) v.push_back({it->node_m, it->direction, it->load_level_n, rep, 0});
    cands.push_back({{"reversed_repeat", "a second pass over every measurement in reversed capture order", 0}, v});
  }
  {
    std::vector<PlannedMeasurement> v = flipped(everywhere), h = half_level(everywhere);
    v.insert(v.end(), h.begin(), h.end());
    for (const auto& x : h) v.push_back({x.node_m, opposite(x.direction), x.load_level_n, x.repetition, 0});
    cands.push_back({{"both_signs_two_levels_all", "both load signs and a second load level (half the largest) for every measurement", 0}, v});
  }
  std::vector<std::pair<DesignAddition, Plan>> plans;
  for (auto& [info, extra] : cands) {
    int added = 0;
    Plan p = augmented(plan, extra, &added);
    if (added == 0) continue;
    info.extra_measurements = added;
    plans.emplace_back(info, std::move(p));
  }
  std::stable_sort(plans.begin(), plans.end(),
                   [](const auto& a, const auto& b) { return a.first.extra_measurements < b.first.extra_measurements; });
  std::vector<Identifiability> audits;
  for (const auto& [info, p] : plans) {
    r.additions.push_back(info);
    audits.push_back(audit_of(p));
  }
  auto index = [](const Identifiability& a, const std::string& n) {
    return static_cast<int>(std::find(a.names.begin(), a.names.end(), n) - a.names.begin());
  };
  for (const auto& pr : base.not_separable) {
    DesignReport::PairHelp h;
    h.a = pr.a;
    h.b = pr.b;
    h.cos = pr.cos;
    h.advice = pr.advice;
    for (size_t k = 0; k < audits.size(); ++k) {
      const double c = audits[k].principal_cos(index(audits[k], pr.a), index(audits[k], pr.b));
      h.cos_after.push_back(c);
      if (h.cheapest < 0 && c <= 0.999) h.cheapest = static_cast<int>(k);
    }
    r.confounded.push_back(h);
  }
  return r;
}

std::string design_to_json(const DesignReport& r) {
  nlohmann::json j;
  j["plan"] = r.plan;
  j["measurements"] = r.n_measurements;
  j["candidate_pairs"] = r.n_pairs;
  j["separable_pairs"] = r.n_separable;
  j["insensitive"] = r.insensitive;
  j["weakly_separable"] = nlohmann::json::array();
  for (const auto& w : r.weak) j["weakly_separable"].push_back({{"a", w.a}, {"b", w.b}, {"principal_cos", w.cos}});
  j["separated_when"] = "principal cosine of the two sensitivity subspaces <= 0.999 (nominal model, whitened)";
  j["not_available"] = {"loading/unloading (no hysteresis effect in the twin or the library yet)"};
  j["additions"] = nlohmann::json::array();
  for (const auto& a : r.additions)
    j["additions"].push_back({{"name", a.name}, {"adds", a.description}, {"extra_measurements", a.extra_measurements}});
  j["confounded"] = nlohmann::json::array();
  for (const auto& h : r.confounded) {
    nlohmann::json e{{"a", h.a}, {"b", h.b}, {"principal_cos", h.cos}, {"advice", h.advice}};
    nlohmann::json after = nlohmann::json::object();
    for (size_t k = 0; k < h.cos_after.size(); ++k) after[r.additions[k].name] = h.cos_after[k];
    e["principal_cos_after"] = after;
    if (h.cheapest >= 0)
      e["cheapest_addition"] = {{"name", r.additions[h.cheapest].name},
                                {"adds", r.additions[h.cheapest].description},
                                {"extra_measurements", r.additions[h.cheapest].extra_measurements}};
    else
      e["cheapest_addition"] = nullptr;
    e["separable_by_these_additions"] = h.cheapest >= 0;
    j["confounded"].push_back(e);
  }
  return j.dump(1) + "\n";
}

Diagnosis diagnose(const DiagnosisContext& ctx, const DiagnoseOptions& opt) {
  const Engine eng(ctx);
  const auto& lib = candidate_library();
  const auto& ms = ctx.campaign->measurements;
  Diagnosis d;
  check_candidate_set(opt.library, "diagnose", true);
  std::vector<int> library = opt.library;
  if (library.empty())
    for (size_t i = 0; i < lib.size(); ++i) library.push_back(static_cast<int>(i));

  // Where: noise floor and residuals against the nominal model.
  // rms of each measurement's best-measured axis (= sigma for isotropic noise; ignores axes entered as unknown)
  double tr = 0;
  for (const auto& x : ms) {
    double best = std::numeric_limits<double>::infinity();
    for (int a = 0; a < 3; ++a)
      if (known(x, a)) best = std::min(best, x.covariance(a, a));
    tr += best;
  }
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
      // Hysteresis: unloading minus loading branch along the load (sign(F)) at a level both branches hold.
      {
        std::set<long> on_loading, on_unloading;
        for (size_t i : rows)
          (ms[i].branch == "unloading" ? on_unloading : on_loading).insert(std::lround(ms[i].load_n[key.second] * 1e4));
        bool shared = false;
        for (long l : on_unloading) shared = shared || on_loading.count(l);
        if (shared) ls.terms.push_back("hysteresis_m");
      }
      const int kk = static_cast<int>(ls.terms.size());
      Eigen::MatrixXd a(rows.size(), kk);
      Eigen::VectorXd b(rows.size());
      for (size_t r = 0; r < rows.size(); ++r) {
        const Measurement& x = ms[rows[r]];
        const double f = x.load_n[key.second], w = 1.0 / std::sqrt(x.covariance(key.second, key.second));
        for (int c = 0; c < kk; ++c) {
          const std::string& t = ls.terms[c];
          const double sg = f > 0 ? 1.0 : -1.0;
          a(r, c) = w * (t == "slope_m_per_n" ? f : t == "step_m" ? sg : t == "intercept_m" ? 1.0
                         : t == "hysteresis_m" ? (x.branch == "unloading" ? sg : 0.0) : f * f);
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
      v.row(i) << ms[i].node_m.x(), ms[i].node_m.y(), ms[i].node_m.z(), ms[i].seconds_since_reference(),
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
  // leave-one-plane-out groups (planes u2 = 160 / 220 / 280 mm; other nodes form group 0); used only if there are two
  std::vector<int> plane(ms.size());
  std::set<int> planes_present;
  for (size_t i = 0; i < ms.size(); ++i) planes_present.insert(plane[i] = plane_of(ms[i].node_m));
  const bool by_plane = opt.cross_validate && opt.hold_out_planes && planes_present.size() >= 2;
  double cur_cv_plane = cur_cv;
  d.steps.push_back({"(nominal model)", cur.bic, cur_cv, cur_cv_plane});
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
    // A set whose parameters the data cannot determine (singular normal matrix: every sigma infinite) explains
    // nothing, however low its chi2: such trials are not candidates for selection.
    trials.erase(std::remove_if(trials.begin(), trials.end(),
                                [&](const auto& t) { return !parameters_identifiable(eng, t.second); }),
                 trials.end());
    if (trials.empty()) break;
    std::sort(trials.begin(), trials.end(), [](const auto& a, const auto& b) { return a.first < b.first; });
    // One step of look-ahead: greedy selection can lock in an effect that mimics a combination (a global scale
    // picked first where two joint stiffnesses are the truth). Among the best few distinct first choices, take the
    // one whose best continuation by one more effect has the lowest BIC. Only while the best single choice leaves
    // much unexplained (reduced chi2 above lookahead_chi2): that is where greedy goes wrong, and it keeps the cost low.
    const FitResult& first = trials[0].second;
    const double first_red_chi2 = first.chi2 / std::max(1, first.n_residuals - nparams(first.candidates));
    if (opt.lookahead > 1 && step + 1 < opt.max_effects && first_red_chi2 > opt.lookahead_chi2) {
      std::vector<size_t> heads;
      for (size_t t = 0; t < trials.size() && static_cast<int>(heads.size()) < opt.lookahead; ++t) {
        if (trials[t].first > cur.bic - opt.bic_threshold) break;
        const int c = trials[t].second.candidates.back();
        const auto ic = std::find(library.begin(), library.end(), c) - library.begin();
        bool twin = false;
        for (size_t h : heads) {
          const auto ih = std::find(library.begin(), library.end(), trials[h].second.candidates.back()) - library.begin();
          twin = twin || d.audit.principal_cos(ic, ih) > 0.999;
        }
        if (!twin) heads.push_back(t);
      }
      double best_score = std::numeric_limits<double>::infinity();
      size_t pick = 0;
      for (size_t h : heads) {
        const FitResult& head = trials[h].second;
        double score = head.bic;
        for (int c2 : library) {
          if (std::find(head.candidates.begin(), head.candidates.end(), c2) != head.candidates.end()) continue;
          if (std::find(d.audit.insensitive.begin(), d.audit.insensitive.end(), lib[c2].name) != d.audit.insensitive.end()) continue;
          std::vector<int> s2 = head.candidates;
          s2.push_back(c2);
          std::vector<double> warm = head.params;
          warm.resize(nparams(s2), 0.0);
          score = std::min(score, fit_engine(eng, s2, {}, warm, false).bic);
        }
        if (score < best_score) best_score = score, pick = h;
      }
      if (pick != 0) std::swap(trials[0], trials[pick]);
    }
    const FitResult& best = trials[0].second;
    if (best.bic > cur.bic - opt.bic_threshold) break;
    double cv = cur_cv;
    if (opt.cross_validate) {
      cv = cv_whitened_rms(eng, lono(eng, best.candidates, best.params));
      if (cv >= cur_cv) break;
    }
    double cv_plane = cv;
    if (by_plane) {
      cv_plane = cv_whitened_rms(eng, held_out(eng, best.candidates, best.params, plane, 4));
      if (cv_plane >= cur_cv_plane) break;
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
    cur_cv_plane = cv_plane;
    d.steps.push_back({lib[added].name, cur.bic, cur_cv, cur_cv_plane});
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
      d.steps.push_back({"(removed " + lib[current[drop]].name + ")", best_without.bic, cur_cv, cur_cv_plane});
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
    const auto lopo = held_out(eng, current, d.final_fit.params, plane, 4);
    std::vector<Vec3> r;
    for (size_t i = 0; i < ms.size(); ++i) r.push_back(ms[i].displacement_m - lopo[i]);
    d.heldout_plane_rmse_after_m = rms_m(*ctx.campaign, r);
  } else {
    d.heldout_plane_rmse_after_m = d.heldout_rmse_after_m;
  }
  const double gap = d.heldout_rmse_before_m - d.noise_sigma_m;
  d.gap_closed = gap > 0 ? (d.heldout_rmse_before_m - d.heldout_rmse_after_m) / gap : 0;

  // Is what is left white? Which structural elements could absorb the nominal residual? What would the plan need?
  d.whiteness = whiteness_engine(eng, eng.predict(current, d.final_fit.params.data()), nparams(current), opt.whiteness_alpha);
  d.elements = projections_engine(eng, d.residual_nominal);
  if (opt.design) {
    d.design = design_plan(ctx.kind, *ctx.device, ctx.joints, plan_of_campaign(*ctx.campaign), library, d.noise_sigma_m);
    d.has_design = true;
  }

  // Verdict.
  std::ostringstream v;
  if (current.empty()) {
    if (d.explained)
      v << "No effect detected: the residual against the nominal model (rms " << fmt(d.heldout_rmse_before_m * 1e3)
        << " mm) is consistent with the noise floor (sigma " << fmt(d.noise_sigma_m * 1e3) << " mm, chi2/dof "
        << fmt(d.reduced_chi2_final) << ").";
    else
      v << "Not explained by any candidate: the residual (rms " << fmt(d.heldout_rmse_before_m * 1e3) << " mm, chi2/dof "
        << fmt(d.reduced_chi2_final) << ") is far above the noise floor (sigma " << fmt(d.noise_sigma_m * 1e3)
        << " mm) and no library effect lowers BIC and both held-out errors (leave-one-node-out and leave-one-plane-out).";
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
  if (d.whiteness.tests.empty()) v << " Residual whiteness not tested: too few residual components per test.";
  if (!d.whiteness.white) {
    v << " Residual not white: structure left at ";
    bool first = true;
    for (const auto& t : d.whiteness.tests)
      if (!t.passed) v << (first ? "" : "; ") << t.where << " (" << t.test << ", p = " << fmt(t.p_value, 2) << ")", first = false;
    v << " (each test at " << fmt(d.whiteness.alpha_each, 2) << ", family-wise false-alarm level " << fmt(d.whiteness.alpha_family, 2)
      << ").";
  }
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
    const char* cols[7] = {"u1", "u2", "u3", "seconds_since_reference", "theta1_leg1", "theta1_leg2", "theta1_leg3"};
    const char* rows[3] = {"x", "y", "z"};
    for (int a = 0; a < 3; ++a)
      for (int b = 0; b < 7; ++b) j["residual_correlation"][rows[a]][cols[b]] = d.residual_correlation(a, b);
  }
  j["load_dimension"] = nlohmann::json::array();
  for (const auto& ls : d.load_series) {
    nlohmann::json e{{"node_mm", {ls.node_m.x() * 1e3, ls.node_m.y() * 1e3, ls.node_m.z() * 1e3}},
                     {"axis", "u" + std::to_string(ls.axis + 1)},
                     {"n", ls.n},
                     {"model", "residual along the axis = intercept + slope F + step sign(F) + curvature F^2 "
                               "+ hysteresis sign(F) [unloading branch] (SI)"}};
    for (size_t t = 0; t < ls.terms.size(); ++t) e["terms"][ls.terms[t]] = {{"value", ls.value[t]}, {"sigma", ls.sigma[t]}};
    j["load_dimension"].push_back(e);
  }
  j["selection"] = nlohmann::json::array();
  for (const auto& s : d.steps)
    j["selection"].push_back(
        {{"added", s.added}, {"bic", s.bic}, {"lono_whitened_rms", s.cv_rms}, {"lopo_whitened_rms", s.cv_plane_rms}});
  j["selection_rule"] = "accept the best effect by BIC if BIC drops by more than the threshold and both the "
                        "leave-one-node-out and the leave-one-plane-out (u2 planes, when there are two or more) whitened "
                        "rms fall";
  {
    nlohmann::json w{{"white", d.whiteness.white}, {"alpha_family", d.whiteness.alpha_family},
                     {"alpha_each", d.whiteness.alpha_each}, {"tests", nlohmann::json::array()}};
    for (const auto& t : d.whiteness.tests) {
      nlohmann::json e{{"test", t.test}, {"where", t.where}, {"n", t.n}, {"statistic", t.statistic}, {"expected", t.expected},
                       {"z", t.z}, {"p_value", t.p_value}, {"passed", t.passed}};
      if (t.durbin_watson >= 0) e["durbin_watson"] = t.durbin_watson;
      w["tests"].push_back(e);
    }
    j["residual_whiteness"] = w;
  }
  j["element_projections"] = nlohmann::json::array();
  for (const auto& e : d.elements)
    j["element_projections"].push_back({{"name", e.name},
                                        {"kind", e.kind},
                                        {"location", e.location},
                                        {"cos2", e.cos2},
                                        {"relative_compliance_increase", e.magnitude},
                                        {"physically_possible", e.magnitude > -1},
                                        {"sigma", std::isfinite(e.sigma) ? nlohmann::json(e.sigma) : nlohmann::json("not seen")}});
  if (d.has_design) j["design"] = nlohmann::json::parse(design_to_json(d.design));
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
