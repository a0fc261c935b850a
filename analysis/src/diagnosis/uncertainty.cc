// analysis/diagnosis/uncertainty.cc - stage 5: uncertainty and how far the gap shrinks (diagnosis/uncertainty.hpp).
#include "stiffscope/analysis/diagnosis/uncertainty.hpp"

#include <cmath>

namespace stiffscope::analysis {

std::vector<NamedEffect> named_effects(const CampaignModel& model, const FitResult& fit) {
  const CandidateTable& table = model.table();
  const StatementContext sc = model.statement_context();
  std::vector<NamedEffect> out;
  int o = 0;
  for (int ci : fit.candidates) {
    const Candidate& c = table[ci];
    NamedEffect e;
    e.candidate = ci;
    e.name = c.name;
    e.meaning = c.meaning;
    e.location = c.location;
    const int k = c.nparams();
    e.params.assign(fit.params.begin() + o, fit.params.begin() + o + k);
    e.sigma.assign(fit.sigma.begin() + o, fit.sigma.begin() + o + k);
    e.at_bound.assign(fit.at_bound.begin() + o, fit.at_bound.begin() + o + k);
    e.statements = c.state(e.params.data(), e.sigma.data(), e.at_bound, sc);
    out.push_back(e);
    o += k;
  }
  return out;
}

std::vector<NamedEffect> restate_truth(const CampaignModel& model, const FitResult& found, const std::vector<Vec3>& clean) {
  if (found.candidates.empty()) return {};
  Campaign exact = model.campaign();
  for (size_t i = 0; i < clean.size() && i < exact.measurements.size(); ++i) exact.measurements[i].displacement_m = clean[i];
  DiagnosisContext ctx = model.context();
  ctx.campaign = &exact;
  const CampaignModel m(ctx);
  FitResult f = fit_candidates(m, found.candidates, {}, found.params, false);
  f.sigma.assign(f.params.size(), std::nan(""));
  return named_effects(m, f);
}

Uncertainty quantify(const CampaignModel& model, const Selection& selection, const NoiseFloor& noise, const Where& where,
                     bool cross_validate, bool exact_held_out) {
  const Campaign& c = model.campaign();
  Uncertainty u;
  u.fit = fit_candidates(model, selection.fit.candidates, {}, selection.fit.params, true);
  u.effects = named_effects(model, u.fit);
  for (bool b : u.fit.at_bound) u.any_at_bound = u.any_at_bound || b;
  const int dof = u.fit.dof();
  u.reduced_chi2 = u.fit.reduced_chi2();
  u.chi2_consistent = u.reduced_chi2 < 1 + 4 * std::sqrt(2.0 / std::max(1, dof));
  u.nominal_rmse_m = where.rmse_nominal_m;
  u.nominal_rmse_axis_m = where.rmse_axis_nominal;
  const std::vector<Vec3> fitted = model.predict(u.fit.candidates, u.fit.params.data());
  u.insample_rmse_after_m = rmse_known(c, model.residual(fitted));
  int n_nodes = 0, n_planes = 0;
  const std::vector<int> by_node = node_groups(model, &n_nodes), by_plane = plane_groups(model, &n_planes);
  auto held = [&](const std::vector<int>& g, int n) {
    return exact_held_out ? held_out_refit(model, u.fit, g, n) : held_out_linear(model, u.fit, g, n);
  };
  u.heldout_prediction = u.fit.candidates.empty() || !cross_validate ? fitted : held(by_node, n_nodes).prediction;
  const std::vector<Vec3> after = model.residual(u.heldout_prediction);
  u.heldout_rmse_after_m = rmse_known(c, after);
  u.heldout_rmse_axis_after_m = rmse_per_axis(c, after);
  u.rmse_heldout_after = rmse_table(c, after);
  u.heldout_plane_rmse_after_m = u.fit.candidates.empty() || !cross_validate
                                     ? u.heldout_rmse_after_m
                                     : rmse_known(c, model.residual(held(by_plane, n_planes).prediction));
  // The share of the gap closed; an axis whose nominal RMSE is within a quarter sigma of the noise floor has no gap
  // to close (NaN), and over all axes a campaign without a gap closes none.
  auto closed = [&](double before, double after_) {
    const double gap = before - noise.sigma_m;
    return gap > 0.25 * noise.sigma_m ? (before - after_) / gap : std::nan("");
  };
  u.gap_closed = closed(u.nominal_rmse_m, u.heldout_rmse_after_m);
  if (!std::isfinite(u.gap_closed)) u.gap_closed = 0;
  for (int a = 0; a < 3; ++a)
    u.gap_closed_axis[a] = std::isfinite(u.nominal_rmse_axis_m[a]) ? closed(u.nominal_rmse_axis_m[a], u.heldout_rmse_axis_after_m[a])
                                                                   : std::nan("");
  return u;
}

}  // namespace stiffscope::analysis
