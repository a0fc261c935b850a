// analysis/diagnosis/fit.cc - candidate fits, bounded linear steps, held-out predictions (diagnosis/fit.hpp).
#include "stiffscope/analysis/diagnosis/fit.hpp"

#include <ceres/ceres.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <nlohmann/json.hpp>

namespace stiffscope::analysis {
namespace {

struct Residual {
  const CampaignModel* model;
  std::vector<int> set;
  std::vector<size_t> rows;
  std::vector<bool> mask;
  bool operator()(double const* const* p, double* r) const {
    std::vector<Vec3> pr;
    try {
      pr = model->predict(set, p[0]);
    } catch (const std::exception&) {
      return false;
    }
    const Eigen::VectorXd w = model->whitened_residual(pr, mask);
    for (size_t k = 0; k < rows.size(); ++k)
      for (int a = 0; a < 3; ++a) r[3 * k + a] = w[3 * rows[k] + a];
    return true;
  }
};

bool on_bound(double v, double b) { return std::isfinite(b) && std::abs(v - b) <= 1e-6 * std::max(1.0, std::abs(b)); }

}  // namespace

FitResult fit_candidates(const CampaignModel& model, const std::vector<int>& set, const std::vector<bool>& mask,
                         const std::vector<double>& warm, bool uncertainty) {
  const CandidateTable& table = model.table();
  FitResult f;
  f.candidates = set;
  const int k = model.nparams(set);
  f.params = warm.size() == static_cast<size_t>(k) ? warm : std::vector<double>(k, 0.0);
  for (int ci : set)
    for (const CandidateParam& q : table[ci].params) f.lower.push_back(q.lower), f.upper.push_back(q.upper);
  for (int o = 0; o < k; ++o) f.params[o] = std::clamp(f.params[o], f.lower[o], f.upper[o]);
  std::vector<size_t> rows;
  for (size_t i = 0; i < model.size(); ++i)
    if (mask.empty() || mask[i]) rows.push_back(i);
  f.n_residuals = model.known_components(mask);  // the unmeasured components are zero rows
  if (k > 0) {
    ceres::Problem problem;
    auto* fn = new ceres::DynamicNumericDiffCostFunction<Residual, ceres::CENTRAL>(new Residual{&model, set, rows, mask});
    fn->AddParameterBlock(k);
    fn->SetNumResiduals(static_cast<int>(3 * rows.size()));
    problem.AddResidualBlock(fn, nullptr, f.params.data());
    for (int o = 0; o < k; ++o) {
      if (std::isfinite(f.lower[o])) problem.SetParameterLowerBound(f.params.data(), o, f.lower[o]);
      if (std::isfinite(f.upper[o])) problem.SetParameterUpperBound(f.params.data(), o, f.upper[o]);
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
  f.chi2 = model.chi2(model.predict(set, f.params.data()), mask);
  f.bic = f.chi2 + k * std::log(static_cast<double>(std::max(1, f.n_residuals)));
  f.sigma.assign(k, std::numeric_limits<double>::quiet_NaN());
  f.at_bound.assign(k, false);
  for (int o = 0; o < k; ++o) f.at_bound[o] = on_bound(f.params[o], f.lower[o]) || on_bound(f.params[o], f.upper[o]);
  f.correlation = Eigen::MatrixXd::Identity(k, k);
  if (uncertainty && k > 0) {
    // A parameter on its bound is held there: the others' covariance is that of the free ones.
    const Eigen::MatrixXd j = model.jacobian(set, f.params, mask);
    std::vector<int> free;
    for (int o = 0; o < k; ++o)
      if (!f.at_bound[o]) free.push_back(o);
    const int m = static_cast<int>(free.size());
    if (m > 0) {
      Eigen::MatrixXd jf(j.rows(), m);
      for (int a = 0; a < m; ++a) jf.col(a) = j.col(free[a]);
      const Eigen::MatrixXd jtj = jf.transpose() * jf;
      Eigen::JacobiSVD<Eigen::MatrixXd> svd(jtj);
      if (svd.singularValues()(m - 1) > 1e-12 * svd.singularValues()(0)) {
        const Eigen::MatrixXd cov = jtj.inverse();
        for (int a = 0; a < m; ++a) f.sigma[free[a]] = std::sqrt(cov(a, a));
        for (int a = 0; a < m; ++a)
          for (int b = 0; b < m; ++b) f.correlation(free[a], free[b]) = cov(a, b) / std::sqrt(cov(a, a) * cov(b, b));
      }
    }
  }
  return f;
}

FitResult fit_candidates(const DiagnosisContext& ctx, const std::vector<int>& set, const std::vector<bool>& mask) {
  check_candidate_set(ctx.table(), set, "fit_candidates", false);
  const CampaignModel model(ctx);
  return fit_candidates(model, set, mask, {}, true);
}

std::vector<Vec3> predict_with(const DiagnosisContext& ctx, const std::vector<int>& set, const std::vector<double>& params) {
  check_candidate_set(ctx.table(), set, "predict_with", true);
  const CampaignModel model(ctx);
  if (params.size() != static_cast<size_t>(model.nparams(set)))
    throw std::invalid_argument("predict_with: " + std::to_string(params.size()) + " parameters for a set that has " +
                                std::to_string(model.nparams(set)));
  return model.predict(set, params.data());
}

LinearStep bounded_linear_step(const Eigen::MatrixXd& j, const Eigen::VectorXd& r, const std::vector<double>& base,
                               const std::vector<double>& lo, const std::vector<double>& hi) {
  const int k = static_cast<int>(j.cols());
  LinearStep s;
  s.delta = Eigen::VectorXd::Zero(k);
  if (k == 0) return s;
  const Eigen::MatrixXd jtj = j.transpose() * j;
  const Eigen::VectorXd jtr = j.transpose() * r;
  std::vector<int> fixed(k, 0);  // 0 free, -1 at lower, +1 at upper
  for (int iter = 0; iter <= k; ++iter) {
    std::vector<int> fr;
    Eigen::VectorXd d = Eigen::VectorXd::Zero(k);
    for (int a = 0; a < k; ++a) {
      if (fixed[a] < 0) d[a] = lo[a] - base[a];
      else if (fixed[a] > 0) d[a] = hi[a] - base[a];
      else fr.push_back(a);
    }
    if (!fr.empty()) {
      const int m = static_cast<int>(fr.size());
      Eigen::MatrixXd a(m, m);
      Eigen::VectorXd b(m);
      for (int x = 0; x < m; ++x) {
        b[x] = jtr[fr[x]] - jtj.row(fr[x]).dot(d);
        for (int y = 0; y < m; ++y) a(x, y) = jtj(fr[x], fr[y]);
      }
      const Eigen::VectorXd sol = a.completeOrthogonalDecomposition().solve(b);
      for (int x = 0; x < m; ++x) d[fr[x]] = sol[x];
    }
    // the worst bound violation becomes active; stop when there is none
    int worst = -1;
    double excess = 0;
    for (int a = 0; a < k; ++a) {
      if (fixed[a]) continue;
      const double v = base[a] + d[a];
      const double e = std::max(lo[a] - v, v - hi[a]);
      if (e > excess) excess = e, worst = a;
    }
    s.delta = d;
    if (worst < 0) break;
    fixed[worst] = base[worst] + d[worst] < lo[worst] ? -1 : 1;
  }
  s.chi2_drop = 2 * jtr.dot(s.delta) - s.delta.dot(jtj * s.delta);
  return s;
}

int plane_of(const Vec3& n) {
  const double v[3] = {0.160, 0.220, 0.280};
  for (int i = 0; i < 3; ++i)
    if (std::abs(n.y() - v[i]) < 1e-6) return i + 1;
  return 0;
}

std::vector<int> node_groups(const CampaignModel& model, int* n_groups) {
  *n_groups = static_cast<int>(model.nodes().size());
  return model.node_of();
}

std::vector<int> plane_groups(const CampaignModel& model, int* n_groups) {
  std::vector<int> g(model.size());
  for (size_t i = 0; i < g.size(); ++i) g[i] = plane_of(model.measurements()[i].node_m);
  *n_groups = 4;
  return g;
}

namespace {
double whitened_rms(const CampaignModel& model, const std::vector<Vec3>& pred) {
  return std::sqrt(model.chi2(pred) / std::max(1, model.known_components()));
}
}  // namespace

HeldOut held_out_refit(const CampaignModel& model, const FitResult& full, const std::vector<int>& group, int n_groups) {
  HeldOut h;
  h.prediction.assign(model.size(), Vec3::Zero());
  if (full.candidates.empty()) {
    h.prediction = model.nominal();
  } else {
    for (int g = 0; g < n_groups; ++g) {
      std::vector<bool> mask(model.size());
      bool any = false;
      for (size_t i = 0; i < model.size(); ++i) {
        mask[i] = group[i] != g;
        any = any || !mask[i];
      }
      if (!any) continue;
      const FitResult f = fit_candidates(model, full.candidates, mask, full.params, false);
      const auto pr = model.predict(full.candidates, f.params.data());
      for (size_t i = 0; i < model.size(); ++i)
        if (!mask[i]) h.prediction[i] = pr[i];
    }
  }
  h.whitened_rms = whitened_rms(model, h.prediction);
  return h;
}

HeldOut held_out_linear(const CampaignModel& model, const FitResult& full, const std::vector<int>& group, int n_groups) {
  HeldOut h;
  const auto pred = model.predict(full.candidates, full.params.data());
  h.prediction = pred;
  if (!full.candidates.empty()) {
    const Eigen::MatrixXd raw = model.raw_jacobian(full.candidates, full.params);
    const Eigen::MatrixXd jw = model.whiten_columns(raw);
    const Eigen::VectorXd rw = model.whitened_residual(pred);
    for (int g = 0; g < n_groups; ++g) {
      // the whitening is block diagonal over correlated groups, which never straddle a node: dropping a hold-out
      // group's rows is dropping its whitened rows
      Eigen::MatrixXd j = jw;
      Eigen::VectorXd r = rw;
      bool any = false;
      for (size_t i = 0; i < model.size(); ++i)
        if (group[i] == g) {
          j.middleRows<3>(3 * i).setZero();
          r.segment<3>(3 * i).setZero();
          any = true;
        }
      if (!any) continue;
      const LinearStep s = bounded_linear_step(j, r, full.params, full.lower, full.upper);
      const Eigen::VectorXd change = raw * s.delta;
      for (size_t i = 0; i < model.size(); ++i)
        if (group[i] == g) h.prediction[i] += change.segment<3>(3 * i);
    }
  }
  h.whitened_rms = whitened_rms(model, h.prediction);
  return h;
}

std::vector<Vec3> leave_one_node_out(const DiagnosisContext& ctx, const std::vector<int>& set, const std::vector<double>& warm) {
  const CampaignModel model(ctx);
  FitResult f = fit_candidates(model, set, {}, warm, false);
  int n = 0;
  const std::vector<int> g = node_groups(model, &n);
  return held_out_refit(model, f, g, n).prediction;
}

std::string fit_to_json(const CandidateTable& table, const StatementContext& sc, const FitResult& f) {
  nlohmann::json j;
  j["converged"] = f.converged;
  j["chi2"] = f.chi2;
  j["n_residuals"] = f.n_residuals;
  j["bic"] = f.bic;
  j["effects"] = nlohmann::json::array();
  int o = 0;
  for (int ci : f.candidates) {
    const Candidate& c = table[ci];
    nlohmann::json e{{"name", c.name}, {"meaning", c.meaning}, {"effect", c.effect}, {"location", c.location}};
    e["params"] = nlohmann::json::array();
    const int o0 = o;
    for (const CandidateParam& q : c.params) {
      nlohmann::json p{{"name", q.name}, {"unit", q.unit}, {"value", f.params[o]}, {"at_bound", static_cast<bool>(f.at_bound[o])}};
      p["sigma"] = std::isfinite(f.sigma[o]) ? nlohmann::json(f.sigma[o])
                                             : nlohmann::json(f.at_bound[o] ? "at its fit bound" : "not identifiable");
      p["bounds"] = {std::isfinite(q.lower) ? nlohmann::json(q.lower) : nlohmann::json(nullptr),
                     std::isfinite(q.upper) ? nlohmann::json(q.upper) : nlohmann::json(nullptr)};
      e["params"].push_back(p);
      ++o;
    }
    const std::vector<bool> b(f.at_bound.begin() + o0, f.at_bound.begin() + o);
    e["device_terms"] = nlohmann::json::array();
    for (const DeviceStatement& s : c.state(f.params.data() + o0, f.sigma.data() + o0, b, sc)) {
      nlohmann::json x{{"quantity", s.quantity}, {"value", s.value}, {"unit", s.unit}, {"at_bound", s.at_bound}, {"text", s.text()}};
      x["sigma"] = std::isfinite(s.sigma) && !s.at_bound ? nlohmann::json(s.sigma) : nlohmann::json(nullptr);
      if (std::isfinite(s.nominal)) {
        x["nominal"] = s.nominal;
        x["nominal_source"] = s.nominal_source;
        x["ratio_to_nominal"] = s.ratio();
      }
      e["device_terms"].push_back(x);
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

Reduced without_member(const CandidateTable& table, const FitResult& fit, size_t k) {
  Reduced r;
  size_t o = 0;
  for (size_t q = 0; q < fit.candidates.size(); ++q) {
    const size_t np = static_cast<size_t>(table[fit.candidates[q]].nparams());
    if (q != k) {
      r.set.push_back(fit.candidates[q]);
      r.warm.insert(r.warm.end(), fit.params.begin() + static_cast<long>(o), fit.params.begin() + static_cast<long>(o + np));
    }
    o += np;
  }
  return r;
}

}  // namespace stiffscope::analysis
