// analysis/diagnosis/diagnose.cc - the diagnosis as its stages (diagnosis.hpp, analysis/EFFECTS.md).
#include <stdexcept>

#include "stiffscope/analysis/diagnosis.hpp"

namespace stiffscope::analysis {

void DiagnoseOptions::check() const {
  selection().check();  // the selection's fields, named as here
  if (!(whiteness_alpha > 0 && whiteness_alpha < 1)) throw std::invalid_argument("whiteness_alpha must lie strictly between 0 and 1");
  if (!(linearity_alpha > 0 && linearity_alpha < 1)) throw std::invalid_argument("linearity_alpha must lie strictly between 0 and 1");
  if (!(trend_alpha > 0 && trend_alpha < 1)) throw std::invalid_argument("trend_alpha must lie strictly between 0 and 1");
  accounts.check();
}

SelectionOptions DiagnoseOptions::selection() const {
  SelectionOptions s;
  s.max_effects = max_effects;
  s.bic_threshold = bic_threshold;
  s.cross_validate = cross_validate;
  s.hold_out_planes = hold_out_planes;
  s.lookahead = lookahead;
  s.lookahead_chi2 = lookahead_chi2;
  s.lookahead_depth = lookahead_depth;
  s.full_fits = full_fits;
  s.exact_held_out = exact_held_out;
  return s;
}

Diagnosis diagnose(const CampaignModel& model, const DiagnoseOptions& opt) {
  opt.check();
  check_candidate_set(model.table(), opt.library, "diagnose", true);
  const std::vector<int> pool = model.applicable_of(opt.library);
  Diagnosis d;
  d.noise = noise_floor(model);                                   // 1 the noise floor
  d.where = where_is_the_gap(model);                              // 2 where: maps, planes, load dimension
  d.audit = audit_identifiability(model, pool);                   // 3 what this plan can tell apart
  d.selection = select_effects(model, d.audit, pool, opt.selection());  // 4 which effects
  d.accounts = weigh_accounts(model, d.audit, d.selection, opt.accounts);  // 4b every account the data allow
  if (opt.name_most_probable && !d.accounts.selection_is_best && d.accounts.best()) {
    // The most probable account is the one the verdict names; the selection's stays in d.selection.steps.
    d.selection.fit = d.accounts.best()->fit;
    for (Account& a : d.accounts.reported) a.selected = false;
    d.accounts.reported.front().selected = true;
  }
  d.result = quantify(model, d.selection, d.noise, d.where, opt.cross_validate, opt.exact_held_out);  // 5 how sure, how far
  const std::vector<Vec3> fitted = model.predict(d.result.fit.candidates, d.result.fit.params.data());
  d.whiteness = residual_whiteness(model, fitted, static_cast<int>(d.result.fit.params.size()), opt.whiteness_alpha);  // 6 what is left
  d.linearity = load_linearity(model, fitted, opt.linearity_alpha);  // 6b the load dependence that is left
  d.trend = workspace_trend(model, d.result.fit.candidates, d.result.fit.params, opt.trend_alpha);  // 6c the trend that is left
  d.elements = element_projections(model, d.where.residual_nominal);  // 7 which elements could carry it
  if (opt.design) {                                                   // 8 what the plan needs
    d.design = design_for_campaign(model, d.audit, d.noise.sigma_m, &d.accounts);
    d.has_design = true;
  }
  d.verdict = make_verdict(model, d);  // 9 the verdict
  return d;
}

Diagnosis diagnose(const DiagnosisContext& ctx, const DiagnoseOptions& opt) {
  const CampaignModel model(ctx);
  return diagnose(model, opt);
}

}  // namespace stiffscope::analysis
