// analysis/diagnosis/verdict.cc - stage 9: the verdict in the device's terms (diagnosis/verdict.hpp).
#include "stiffscope/analysis/diagnosis/verdict.hpp"

#include <algorithm>
#include <cmath>
#include <set>
#include <sstream>

#include "stiffscope/analysis/diagnosis.hpp"
#include "stiffscope/core/text.hpp"

namespace stiffscope::analysis {
namespace {

using core::general;

std::string mm3(const Vec3& v) {
  std::string s;
  for (int a = 0; a < 3; ++a) s += (a ? "/" : "") + (std::isfinite(v[a]) ? general(v[a] * 1e3, 3) : std::string("-"));
  return s;
}

std::string pct3(const Vec3& v) {
  std::string s;
  for (int a = 0; a < 3; ++a) s += (a ? "/" : "") + (std::isfinite(v[a]) ? general(100 * v[a], 3) : std::string("-"));
  return s + " %";
}

std::string statements_text(const NamedEffect& e) {
  std::string s;
  for (const DeviceStatement& x : e.statements) s += (s.empty() ? "" : "; ") + x.text();
  return s;
}

// What separates a pair: the design help's cheapest addition when it ran and found one, else the audit's advice.
std::string separates(const DiagnosisStages& d, const std::string& a, const std::string& b, const std::string& advice) {
  if (d.has_design)
    for (const auto& h : d.design.confounded)
      if ((h.a == a && h.b == b) || (h.a == b && h.b == a)) {
        if (h.cheapest >= 0)
          return "add " + d.design.additions[h.cheapest].description + " (+" +
                 std::to_string(d.design.additions[h.cheapest].extra_measurements) + " measurements)";
        return "no load addition tried separates them (on this plan they move the wrist alike): only an independent "
               "measurement of one of them can - " + h.advice;
      }
  return advice;
}

// One account in one line: "j1_rz_all + j6_tilt_all: 71 % (chi2 240 on 252; held out 1.01; j1 rz ... N m/rad)".
std::string account_line(const Account& a, const Account& best, int n_residuals) {
  std::string s = a.names() + ": " + general(100 * a.probability, 2) + " % (chi2 " + general(a.chi2, 4) + " on " +
                  std::to_string(n_residuals) + ", held-out whitened rms " + general(a.heldout_rms, 3);
  if (a.unresolved)
    s += "; not resolved by this plan: its ln evidence is " + general(best.log_evidence - a.log_evidence, 2) +
         " below the best's, less than twice the " + general(a.noise_ln, 2) + " that noise alone moves it by";
  for (const NamedEffect& e : a.effects) s += "; " + statements_text(e);
  if (!a.equivalents.empty()) {
    s += "; the plan cannot tell it from ";
    for (size_t k = 0; k < a.equivalents.size() && k < 3; ++k) s += (k ? ", " : "") + a.equivalents[k];
    if (a.equivalents.size() > 3) s += " and " + std::to_string(a.equivalents.size() - 3) + " more";
  }
  return s + ")";
}

// Every candidate the plan cannot tell from a named effect, whatever the BIC said; with nothing named and the gap
// unexplained, every confounded pair of the plan (they bound what any account can say).
void add_confounded(const CandidateTable& table, const DiagnosisStages& d, bool named, Verdict& v) {
  for (const NamedEffect& e : v.effects)
    for (size_t k = 0; k < d.audit.candidates.size(); ++k) {
      const int c = d.audit.candidates[k];
      if (c == e.candidate) continue;
      const double cs = d.audit.cos(e.candidate, c);
      if (cs <= kNotSeparableCos) continue;
      std::string advice;
      for (const auto& p : d.audit.not_separable)
        if ((p.a == e.name && p.b == table[c].name) || (p.b == e.name && p.a == table[c].name)) advice = p.advice;
      v.confounded.push_back({e.name, table[c].name, cs, separates(d, e.name, table[c].name, advice)});
    }
  if (!named && v.state == VerdictState::NotExplained)
    for (const auto& p : d.audit.not_separable) v.confounded.push_back({p.a, p.b, p.cos, separates(d, p.a, p.b, p.advice)});
}

// The named effects' warnings: a parameter at its fit bound or outside its plausible range.
void add_parameter_warnings(const CandidateTable& table, Verdict& v) {
  for (const NamedEffect& e : v.effects) {
    for (size_t q = 0; q < e.at_bound.size(); ++q)
      if (e.at_bound[q]) {
        const CandidateParam& p = table[e.candidate].params[q];
        v.warnings.push_back(e.name + " rests on its fit bound (" + p.name + " = " + general(e.params[q], 4) + " " + p.unit +
                             "): the bound, not the data, holds it there, so it has no interior uncertainty; an effect "
                             "outside the library may be pushing it");
      }
    for (size_t q = 0; q < e.params.size(); ++q) {
      const CandidateParam& p = table[e.candidate].params[q];
      if (e.params[q] < p.plausible_lower || e.params[q] > p.plausible_upper)
        v.warnings.push_back(e.name + " needs " + p.name + " = " + general(e.params[q], 3) + " " + p.unit +
                             ", outside the range a device plausibly has (" + general(p.plausible_lower, 3) + " to " +
                             general(p.plausible_upper, 3) + "): read it as where the gap is, not as a measured value");
    }
  }
}

// When the forward selection and the most probable account differ: which one the verdict names, and why.
void add_selection_warning(const Accounts& acc, Verdict& v) {
  if (acc.selection_is_best || acc.reported.empty()) return;
  const bool renamed = acc.reported[0].selected;  // DiagnoseOptions::name_most_probable moved the named effects
  if (renamed)
    v.warnings.push_back("the forward selection (BIC) would have named " + acc.selection_account + ", which given the "
                         "candidate table's priors has probability " + general(100 * acc.selection_probability, 2) +
                         " %; the verdict names the most probable account, " + acc.reported[0].names());
  else
    v.warnings.push_back("the named effects are the forward selection's (BIC) account, which given the candidate table's "
                         "priors has probability " + general(100 * acc.selection_probability, 2) + " %; the most probable account is " +
                         acc.reported[0].names() + " (" + general(100 * acc.reported[0].probability, 2) +
                         " %): the data do not decide between them, the priors favour the latter");
}

// The warnings of the checks: whiteness, drift without time stamps, the element projections left out.
void add_check_warnings(const CampaignModel& model, const DiagnosisStages& d, Verdict& v) {
  if (d.whiteness.state == WhitenessState::NotTested)
    v.warnings.push_back("Residual whiteness not tested: " + d.whiteness.explanation.substr(d.whiteness.explanation.find(':') + 2) +
                         ", so structure left in the residual could go unnoticed");
  if (d.whiteness.state == WhitenessState::NotWhite) {
    std::string where;
    for (const auto& t : d.whiteness.tests)
      if (!t.passed) where += (where.empty() ? "" : "; ") + t.where + " (" + t.test + ", p = " + general(t.p_value, 2) + ")";
    v.warnings.push_back("Residual not white: structure left at " + where + " - something the named effects do not absorb (each test at " +
                         general(d.whiteness.alpha_each, 2) + ", family-wise false-alarm level " + general(d.whiteness.alpha_family, 2) + ")");
  }
  bool time_candidate = false;
  for (const Candidate& c : model.table().entries) time_candidate = time_candidate || (c.needs_time && c.in_selection);
  if (time_candidate && !model.campaign().has_time())
    v.warnings.push_back("Drift is not offered: the campaign carries no time stamps, so it has no real time order (the row "
                         "order is not one) and a drift cannot be told from anything else");
  int implausible = 0;
  for (const auto& e : d.elements.ranked) implausible += !e.offered;
  if (implausible > 0)
    v.warnings.push_back(std::to_string(implausible) + " of " + std::to_string(d.elements.ranked.size()) +
                         " element projections would need an implausible value (a negative compliance, or a stiffness outside "
                         "its plausible range in the candidate table) and are not offered as accounts");

  if (!d.elements.unseen.empty())
    v.warnings.push_back(std::to_string(d.elements.unseen.size()) + " structural elements are not ranked: over their whole "
                         "plausible range they move the wrist by less than the noise on this plan (for example " +
                         d.elements.unseen.front() + "), so the data say nothing about them");
}

// The element account: the single element that best explains the nominal residual, or what to stiffen.
std::string element_account(const ElementEvidence& ev) {
  if (ev.best_offered >= 0) {
    const ElementProjection& e = ev.ranked[ev.best_offered];
    std::string s = "The element whose stiffness change alone best explains the nominal residual with a plausible value: " +
                    e.location + " - " + e.statement.text() + " (explains " + general(100 * e.plausible_share, 3) +
                    " % of the whitened nominal residual)";
    if (!e.equivalents.empty()) {
      std::string eq;
      for (size_t k = 0; k < e.equivalents.size() && k < 3; ++k) eq += (k ? ", " : "") + e.equivalents[k];
      s += "; this plan cannot tell it from " + eq + (e.equivalents.size() > 3 ? " and others" : "");
    }
    return s;
  }
  if (ev.model_too_soft) {
    std::string list;
    for (int i : ev.stiffen) {
      const ElementProjection& e = ev.ranked[i];
      list += (list.empty() ? "" : "; ") + e.location + " stiffer x" + general(1 / (1 + e.plausible_magnitude), 3) + " (closes " +
              general(100 * e.plausible_share, 3) + " %)";
    }
    return "The nominal model is too soft where it matters and no single element explains the gap with a "
           "plausible value; stiffening these within their plausible ranges closes the most: " + list;
  }
  if (!ev.ranked.empty()) return "No single element explains the nominal residual with a plausible value";
  return "";
}

// What to measure next: the confounded pairs' separations, the two most probable accounts' first, then the load
// dependence the plan cannot see.
void add_next_measurements(const DiagnosisStages& d, Verdict& v) {
  std::set<std::string> seen;
  for (const auto& c : v.confounded) {
    const std::string m = "to tell " + c.a + " from " + c.b + ": " + c.what_separates;
    if (seen.insert(c.what_separates).second) v.next_measurements.push_back(m);
  }
  if (d.has_design && d.design.has_accounts) {  // the two most probable accounts first: the verdict's own doubt
    const auto& h = d.design.accounts;
    std::string m = "to tell " + h.a + " from " + h.b + " (now a chi2 of " + general(h.delta_chi2_now, 2) + " between them): ";
    if (h.cheapest >= 0)
      m += "add " + d.design.additions[h.cheapest].description + " (+" +
           std::to_string(d.design.additions[h.cheapest].extra_measurements) + " measurements; chi2 " +
           general(h.delta_chi2_after[h.cheapest], 2) + " between them then)";
    else
      m += "no load addition tried reaches a chi2 of 25 between them; an independent measurement of one of their effects can";
    v.next_measurements.insert(v.next_measurements.begin(), m);
  }
  if (d.has_design && !d.design.curvature_observable) {
    const std::string how = d.design.curvature_cheapest >= 0
                                ? "add " + d.design.additions[d.design.curvature_cheapest].description
                                : "measure three or more load levels on one side at several nodes";
    const std::string m = "to see a response not linear in the load (this plan absorbs it as compliance and clearance): " + how;
    // A trend left across the workspace at one load level per node is what such a response looks like: ask for that first.
    if (d.trend.failed()) v.next_measurements.insert(v.next_measurements.begin(), m);
    else v.next_measurements.push_back(m);
  }
  if (d.linearity.failed())
    v.next_measurements.insert(v.next_measurements.begin(),
                               "to tell what the load dependence is (a contact that stiffens, a softening, a dead zone): measure "
                               "four or more load levels on each side at several nodes");
  if (v.state == VerdictState::NotExplained && v.next_measurements.empty())
    v.next_measurements.push_back("repeat the campaign with both load signs and three load levels at every node: the library's "
                                  "effects and this plan cannot account for the gap");
}

// The paragraph's opening: what the state is, and for an effect named, how far the gap shrinks.
void write_opening(const DiagnosisStages& d, const Verdict& v, std::ostringstream& t) {
  const Uncertainty& u = d.result;
  const std::string how_far = "Held-out RMSE per axis u1/u2/u3 (leave one node out) " + mm3(u.nominal_rmse_axis_m) + " -> " +
                              mm3(u.heldout_rmse_axis_after_m) + " mm (sigma " + general(d.noise.sigma_m * 1e3, 3) +
                              " mm), share of the gap closed " + pct3(u.gap_closed_axis) + "; leave one plane out " +
                              general(u.heldout_plane_rmse_after_m * 1e3, 3) + " mm; chi2/dof " + general(u.reduced_chi2, 3) + ".";
  if (v.state == VerdictState::NoEffect) {
    t << "No effect detected: the residual against the nominal model (rms " << general(u.nominal_rmse_m * 1e3, 3)
      << " mm) is consistent with the noise floor (sigma " << general(d.noise.sigma_m * 1e3, 3) << " mm, chi2/dof "
      << general(u.reduced_chi2, 3) << ").";
    return;
  }
  if (v.state == VerdictState::Explained) {
    t << "Explained by ";
    for (size_t s = 0; s < v.effects.size(); ++s)
      t << (s ? "; and " : "") << v.effects[s].name << " (" << v.effects[s].meaning << ": " << statements_text(v.effects[s]) << ")";
    t << ". " << how_far;
    return;
  }
  const std::string small = ": what is left is small (chi2/dof " + general(u.reduced_chi2, 3) + ") but";
  t << "Not explained by any candidate: the residual (rms " << general(u.nominal_rmse_m * 1e3, 3) << " mm against sigma "
    << general(d.noise.sigma_m * 1e3, 3) << " mm) is not accounted for by the library";
  if (d.linearity.failed())
    t << (u.chi2_consistent ? small : ", and") << " the response is not linear in the load the way the selected effects are ("
      << d.linearity.finding << ")";
  if (d.trend.failed())
    t << (d.linearity.failed() ? "; and" : u.chi2_consistent ? small : ", and")
      << " it still changes across the workspace the way an effect outside the library would (" << d.trend.finding << ")";
  if (!v.next_measurements.empty()) t << ". The data cannot decide; measure next: " << v.next_measurements[0];
  t << ".";
  if (!v.effects.empty()) {
    t << " The best partial account is ";
    for (size_t s = 0; s < v.effects.size(); ++s) t << (s ? "; and " : "") << v.effects[s].name << " (" << statements_text(v.effects[s]) << ")";
    t << ". " << how_far;
  } else {
    t << " No library effect lowers BIC and both held-out errors (leave one node out, leave one plane out).";
  }
}

// The paragraph: the opening, the confounded pairs, the near accounts, the warnings, the element account and what next;
// with more than one account, their list after the first sentence.
std::string verdict_text(const DiagnosisStages& d, const Verdict& v) {
  std::ostringstream t;
  write_opening(d, v, t);
  for (const auto& c : v.confounded)
    t << " With this plan " << c.a << " cannot be told from " << c.b << " (principal cosine " << general(c.cos, 6) << "; "
      << c.what_separates << ").";
  for (const auto& [n, dl] : v.equally_good) t << " Nearly as probable: " << n << " (ln evidence " << general(dl, 2) << " below the best).";
  for (const auto& w : v.warnings) t << " " << w << ".";
  if (!v.element_account.empty()) t << " " << v.element_account << ".";
  if (v.state != VerdictState::NotExplained)
    for (const auto& m : v.next_measurements) t << " Next: " << m << ".";
  std::string text = t.str();
  if (v.accounts.size() > 1) {
    std::string list;
    for (size_t k = 0; k < v.accounts.size(); ++k) list += (k ? "; " : "") + v.accounts[k];
    const size_t end = text.find(". ");
    const std::string sentence = " The accounts the data allow, with their probability given the candidate table's priors: " + list + ".";
    text.insert(end == std::string::npos ? text.size() : end + 1, sentence);
  }
  return text;
}

}  // namespace

const char* verdict_state_name(VerdictState s) {
  return s == VerdictState::NoEffect ? "no effect" : s == VerdictState::Explained ? "explained" : "not explained";
}

Verdict make_verdict(const CampaignModel& model, const DiagnosisStages& d) {
  const CandidateTable& table = model.table();
  Verdict v;
  v.effects = d.result.effects;
  const bool named = !v.effects.empty();
  v.state = !named ? (d.explained() ? VerdictState::NoEffect : VerdictState::NotExplained)
                   : (d.explained() ? VerdictState::Explained : VerdictState::NotExplained);
  add_confounded(table, d, named, v);
  const Accounts& acc = d.accounts;
  for (const Account& a : acc.reported) v.accounts.push_back(account_line(a, acc.reported.front(), model.known_components()));
  for (size_t k = 1; k < acc.reported.size(); ++k)
    v.equally_good.push_back({acc.reported[k].names(), acc.reported[0].log_evidence - acc.reported[k].log_evidence});
  add_parameter_warnings(table, v);
  add_selection_warning(acc, v);
  add_check_warnings(model, d, v);
  v.element_account = element_account(d.elements);
  add_next_measurements(d, v);
  v.text = verdict_text(d, v);
  return v;
}

}  // namespace stiffscope::analysis
