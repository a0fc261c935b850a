// analysis/diagnosis/json.cc - the diagnosis as JSON, in the order of its stages (diagnosis.hpp).
#include <cmath>
#include <nlohmann/json.hpp>

#include "stiffscope/analysis/diagnosis.hpp"

namespace stiffscope::analysis {
namespace {

using nlohmann::json;

json num(double v) { return std::isfinite(v) ? json(v) : json(nullptr); }
json mm3(const Vec3& v) { return {num(v.x() * 1e3), num(v.y() * 1e3), num(v.z() * 1e3)}; }

json statement_json(const DeviceStatement& s) {
  json x{{"quantity", s.quantity}, {"value", num(s.value)}, {"unit", s.unit}, {"at_bound", s.at_bound}, {"text", s.text()}};
  x["sigma"] = s.at_bound ? json(nullptr) : num(s.sigma);
  if (std::isfinite(s.nominal)) {
    x["nominal"] = s.nominal;
    x["nominal_source"] = s.nominal_source;
    x["ratio_to_nominal"] = num(s.ratio());
  }
  return x;
}

json table_json(const std::vector<PlaneAxisRmse>& t) {
  json a = json::array();
  for (const auto& r : t) a.push_back({{"direction", r.direction}, {"plane", r.plane}, {"rmse_mm", r.rmse_m * 1e3}, {"n", r.n}});
  return a;
}

// A residual test (stage 6 whiteness, stage 6b load linearity, stage 6c workspace trend).
json test_json(const WhitenessTest& t) {
  json e{{"test", t.test}, {"where", t.where}, {"n", t.n}, {"statistic", t.statistic}, {"expected", t.expected},
         {"z", t.z}, {"p_value", t.p_value}, {"passed", t.passed}};
  if (t.durbin_watson >= 0) e["durbin_watson"] = t.durbin_watson;
  return e;
}
}  // namespace

static json accounts_json(const CandidateTable& table, const Accounts& a) {
  json j{{"rule", "every set fitted (selection, look-ahead, backward elimination, a search over the structural elements) "
                  "weighed by ln Z = -chi2/2 + sum ln prior(theta) + k/2 ln 2pi - 1/2 ln det(J^T J + P) + (number of effects) "
                  "ln(1/pool), priors from the candidate table; accounts the plan cannot tell apart (every principal "
                  "cosine > 0.999, chi2 within 1) are one; reported: within report_ln of the best, and up to max_unresolved more "
                  "that this plan does not resolve from it (below it by less than 2 noise_ln, the standard deviation "
                  "noise alone gives that difference: the whitened distance between the two accounts' predictions)"},
         {"max_unresolved", a.max_unresolved},
         {"report_ln", a.report_ln}, {"weighed", a.weighed}, {"log_odds_per_effect", a.log_odds_per_effect},
         {"probability_reported", a.probability_reported}, {"reported", json::array()}, {"pairs", json::array()},
         {"forward_selection", {{"account", a.selection_account}, {"probability", a.selection_probability},
                                {"most_probable", a.selection_is_best}}}};
  for (const Account& x : a.reported) {
    json e{{"effects", json::array()}, {"probability", x.probability}, {"ln_evidence", x.log_evidence}, {"chi2", x.chi2},
           {"parameters", x.n_params}, {"ln_prior", x.log_prior}, {"ln_occam", x.log_occam},
           {"heldout_whitened_rms", x.heldout_rms}, {"selected", x.selected}, {"equivalents", json::array()},
           {"noise_ln", x.noise_ln}, {"unresolved", x.unresolved}};
    for (const auto& set : x.equivalent_sets) {
      json names = json::array();
      for (int c : set) names.push_back(table[c].name);
      e["equivalents"].push_back(names);
    }
    size_t o = 0;
    for (const NamedEffect& ne : x.effects) {
      json ej{{"name", ne.name}, {"params", json::array()}, {"device_terms", json::array()}};
      const Candidate& c = table[ne.candidate];
      for (size_t q = 0; q < ne.params.size(); ++q, ++o)
        ej["params"].push_back({{"name", c.params[q].name}, {"value", ne.params[q]}, {"unit", c.params[q].unit},
                                {"sigma", num(ne.sigma[q])}, {"prior", prior_text(c.params[q])}});
      for (const auto& st : ne.statements) ej["device_terms"].push_back(statement_json(st));
      e["effects"].push_back(ej);
    }
    j["reported"].push_back(e);
  }
  for (const AccountPair& p : a.pairs)
    j["pairs"].push_back({{"a", p.a}, {"b", p.b}, {"largest_principal_cos", p.max_cos}, {"smallest_principal_cos", p.min_cos},
                          {"delta_chi2", p.delta_chi2}, {"delta_ln_evidence", p.delta_ln}, {"separable_by_this_plan", p.separable}});
  return j;
}

namespace {

// 9 the verdict.
json verdict_json(const Verdict& v) {
  json vj{{"state", verdict_state_name(v.state)}, {"text", v.text}, {"element_account", v.element_account},
          {"warnings", v.warnings}, {"next_measurements", v.next_measurements}};
  vj["effects"] = json::array();
  for (const NamedEffect& e : v.effects) {
    json x{{"name", e.name}, {"meaning", e.meaning}, {"location", e.location}, {"device_terms", json::array()}};
    for (const auto& s : e.statements) x["device_terms"].push_back(statement_json(s));
    vj["effects"].push_back(x);
  }
  vj["confounded"] = json::array();
  for (const auto& x : v.confounded) vj["confounded"].push_back({{"a", x.a}, {"b", x.b}, {"principal_cos", x.cos}, {"what_separates", x.what_separates}});
  vj["accounts"] = v.accounts;
  vj["equally_good"] = json::array();
  for (const auto& [n, dl] : v.equally_good) vj["equally_good"].push_back({{"account", n}, {"ln_evidence_below_best", dl}});
  return vj;
}

// 2 where.
json where_json(const std::vector<Measurement>& ms, const Where& where) {
  json w;
  w["rmse_nominal_per_plane_direction"] = table_json(where.rmse_nominal);
  w["rmse_nominal_per_axis_mm"] = mm3(where.rmse_axis_nominal);
  w["residuals"] = json::array();
  for (size_t i = 0; i < ms.size(); ++i) {
    const auto& x = ms[i];
    w["residuals"].push_back({{"node_mm", mm3(x.node_m)}, {"direction", x.direction}, {"load_level_n", x.load_level_n},
                              {"residual_mm", mm3(where.residual_nominal[i])}});
  }
  w["load_dimension"] = json::array();
  for (const auto& ls : where.load_series) {
    json e{{"node_mm", mm3(ls.node_m)}, {"axis", "u" + std::to_string(ls.axis + 1)}, {"n", ls.n},
           {"model", "residual along the axis = intercept + slope F + step sign(F) + curvature F^2 + hysteresis sign(F) [unloading branch] (SI)"}};
    for (size_t t = 0; t < ls.terms.size(); ++t) e["terms"][ls.terms[t]] = {{"value", ls.value[t]}, {"sigma", ls.sigma[t]}};
    w["load_dimension"].push_back(e);
  }
  const char* cols[7] = {"u1", "u2", "u3", "seconds_since_reference", "theta1_leg1", "theta1_leg2", "theta1_leg3"};
  const char* rows[3] = {"x", "y", "z"};
  for (int a = 0; a < 3; ++a)
    for (int b = 0; b < 7; ++b) w["residual_correlation"][rows[a]][cols[b]] = where.residual_correlation(a, b);
  return w;
}

// 3 identifiability.
json identifiability_json(const Identifiability& audit) {
  json au;
  au["candidates"] = audit.names;
  au["condition_number"] = std::isfinite(audit.condition_number) ? json(audit.condition_number) : json("infinite");
  au["condition_number_explained"] = audit.condition_explained;
  au["not_separable_with_this_plan"] = json::array();
  for (const auto& p : audit.not_separable)
    au["not_separable_with_this_plan"].push_back({{"a", p.a}, {"b", p.b}, {"principal_cos", p.cos}, {"add", p.advice}});
  au["closest_separable_pairs"] = json::array();
  for (const auto& p : audit.closest) au["closest_separable_pairs"].push_back({{"a", p.a}, {"b", p.b}, {"principal_cos", p.cos}});
  au["insensitive"] = audit.insensitive;
  return au;
}

// 4 selection, its steps and its rule.
void selection_json(const Selection& sel, json& j) {
  j["selection"] = json::array();
  for (const auto& s : sel.steps)
    j["selection"].push_back({{"added", s.added}, {"bic", s.bic}, {"lono_whitened_rms", s.cv_rms}, {"lopo_whitened_rms", s.cv_plane_rms},
                              {"refused_by_held_out_tests", s.refused}});
  const std::string pool = std::to_string(sel.threshold_pool);
  j["selection_rule"] = "screen every candidate by its bounded Gauss-Newton step on the current fit, fit the best few in full, "
                        "accept the best by BIC if BIC drops by more than the threshold (bic_threshold, raised by 2 ln(pool / " +
                        pool + ") for a pool of more than " + pool +
                        " candidates: the look-elsewhere effect) and both the leave-one-node-out and the leave-one-plane-out "
                        "(u2 planes, when there are two or more) whitened rms fall; an implausible best gives way to a "
                        "plausible fit within 10 in BIC, and a choice the held-out tests refuse to the next plausible one "
                        "that passes them";
  j["bic_threshold"] = sel.bic_threshold;
  j["candidate_pool"] = sel.pool.size();
}

// 5 how far the gap shrinks.
json how_far_json(const Uncertainty& u) {
  return {{"nominal_rmse_mm", u.nominal_rmse_m * 1e3},
          {"nominal_rmse_per_axis_mm", mm3(u.nominal_rmse_axis_m)},
          {"nominal_note", "the nominal model fits nothing, so its in-sample and held-out RMSE are the same"},
          {"insample_rmse_after_mm", u.insample_rmse_after_m * 1e3},
          {"heldout_rmse_after_mm", u.heldout_rmse_after_m * 1e3},
          {"heldout_rmse_after_per_axis_mm", mm3(u.heldout_rmse_axis_after_m)},
          {"heldout_method", "leave one node out: each node predicted by the fit without it (one Gauss-Newton step from the full fit)"},
          {"heldout_plane_rmse_after_mm", u.heldout_plane_rmse_after_m * 1e3},
          {"gap_closed", u.gap_closed},
          {"gap_closed_per_axis", {num(u.gap_closed_axis[0]), num(u.gap_closed_axis[1]), num(u.gap_closed_axis[2])}},
          {"heldout_rmse_after_per_plane_direction", table_json(u.rmse_heldout_after)}};
}

// 6 whiteness, 6b load linearity, 6c workspace trend.
void residual_tests_json(const Diagnosis& d, json& j) {
  json wj{{"state", whiteness_state_name(d.whiteness.state)}, {"explanation", d.whiteness.explanation},
          {"alpha_family", d.whiteness.alpha_family}, {"alpha_each", d.whiteness.alpha_each}, {"tests", json::array()}};
  for (const auto& t : d.whiteness.tests) wj["tests"].push_back(test_json(t));
  j["residual_whiteness"] = wj;
  const LoadLinearity& l = d.linearity;
  json lj{{"state", linearity_state_name(l.state)}, {"explanation", l.explanation}, {"series", l.series},
          {"alpha_family", l.alpha_family}, {"alpha_each", l.alpha_each},
          {"model", "per node, direction, branch and repetition: final residual along the load = beta f + gamma f (f / f_top)^2; "
                    "gamma > 0 softening, < 0 stiffening or a dead zone; a failed test makes the verdict 'not explained'"},
          {"pooled_gamma_um_per_n", l.pooled_gamma_m_per_n * 1e6}, {"pooled_sigma_um_per_n", l.pooled_sigma_m_per_n * 1e6},
          {"tests", json::array()}};
  for (const auto& t : l.tests) lj["tests"].push_back(test_json(t));
  j["load_linearity"] = lj;
  const WorkspaceTrend& t = d.trend;
  json tj{{"state", trend_state_name(t.state)}, {"explanation", t.explanation}, {"classes", t.classes}, {"alpha", t.alpha},
          {"model", "per load direction, level, branch and repetition at " + std::to_string(kTrendMinNodes) +
                        " or more nodes and per axis: offset + linear trend in the node coordinates, the fitted "
                        "parameters' directions taken out; chi2 of the whitened residual on what is left; a failed "
                        "test makes the verdict 'not explained'"}};
  if (t.state != TrendState::NotTested) {
    tj["test"] = test_json(t.test);
    tj["largest"] = {{"where", t.largest.where}, {"nodes", t.largest.nodes}, {"chi2", t.largest.chi2}, {"span_um", t.largest.span_m * 1e6}};
  }
  j["workspace_trend"] = tj;
}

// 7 element projections.
json elements_json(const ElementEvidence& ev) {
  json ej{{"model_too_soft", ev.model_too_soft}, {"ranked_by", "share of the whitened nominal residual explained with a plausible value"},
          {"elements", json::array()}};
  ej["not_seen_by_this_plan"] = ev.unseen;
  ej["best_offered"] = ev.best_offered >= 0 ? json(ev.ranked[ev.best_offered].name) : json(nullptr);
  for (const auto& e : ev.ranked)
    ej["elements"].push_back({{"name", e.name}, {"kind", e.kind}, {"element", e.element}, {"location", e.location},
                              {"leg", e.leg < 0 ? json("all") : json(e.leg + 1)}, {"cos2", e.cos2},
                              {"relative_compliance_increase", e.magnitude}, {"sigma", num(e.sigma)},
                              {"plausible_range", {num(e.plausible_lower), num(e.plausible_upper)}},
                              {"plausible_share", e.plausible_share}, {"offered", e.offered},
                              {"physically_possible", e.physically_possible}, {"device_terms", statement_json(e.statement)}});
  return ej;
}

}  // namespace

std::string diagnosis_to_json(const CampaignModel& model, const Diagnosis& d) {
  const Campaign& c = model.campaign();
  json j;
  j["model"] = model_name(model.context().kind);
  j["measurements"] = model.measurements().size();
  j["campaign"] = {{"source", portable_path(c.source)}, {"has_time_order", c.has_time()},
                   {"provenance", {{"device", c.provenance.device}, {"produced_by", c.provenance.produced_by}}}};
  j["verdict"] = verdict_json(d.verdict);  // 9 the verdict first: what a reader needs
  j["accounts"] = accounts_json(model.table(), d.accounts);
  j["explained"] = d.explained();
  j["chi2_consistent"] = d.result.chi2_consistent;
  j["reduced_chi2"] = d.result.reduced_chi2;
  j["noise_floor_mm"] = {{"from_covariances", d.noise.sigma_m * 1e3},  // 1 noise floor
                         {"from_repetitions", d.noise.sigma_repeat_m < 0 ? json(nullptr) : json(d.noise.sigma_repeat_m * 1e3)}};
  j["where"] = where_json(model.measurements(), d.where);
  j["identifiability"] = identifiability_json(d.audit);
  selection_json(d.selection, j);
  j["fit"] = json::parse(fit_to_json(model.table(), model.statement_context(), d.result.fit));
  j["how_far"] = how_far_json(d.result);
  residual_tests_json(d, j);
  j["element_projections"] = elements_json(d.elements);
  if (d.has_design) j["design"] = json::parse(design_to_json(d.design));  // 8 design
  return j.dump(1) + "\n";
}

std::string diagnosis_to_json(const DiagnosisContext& ctx, const Diagnosis& d) {
  const CampaignModel model(ctx);
  return diagnosis_to_json(model, d);
}

}  // namespace stiffscope::analysis
