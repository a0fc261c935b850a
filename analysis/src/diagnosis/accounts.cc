// analysis/diagnosis/accounts.cc - stage 4b: the accounts the data allow, weighed by physics (diagnosis/accounts.hpp).
#include "stiffscope/analysis/diagnosis/accounts.hpp"

#include <Eigen/Eigenvalues>
#include <Eigen/SVD>

#include <algorithm>
#include <cmath>
#include <limits>
#include <map>
#include <set>
#include <stdexcept>

namespace stiffscope::analysis {
namespace {

constexpr double kSameAccountCos = kNotSeparableCos;  // every principal angle below 2.6 degrees
constexpr double kSameAccountChi2 = 1;

std::vector<int> sorted(std::vector<int> v) {
  std::sort(v.begin(), v.end());
  return v;
}

// Orthonormal basis of the whitened sensitivity subspace of a fitted account.
Eigen::MatrixXd subspace(const CampaignModel& model, const FitResult& f) {
  if (f.params.empty()) return Eigen::MatrixXd(3 * model.size(), 0);
  Eigen::MatrixXd j;
  try {
    j = model.jacobian(f.candidates, f.params);
  } catch (const std::exception&) {
    return Eigen::MatrixXd(3 * model.size(), 0);
  }
  Eigen::JacobiSVD<Eigen::MatrixXd> svd(j, Eigen::ComputeThinU);
  const auto& s = svd.singularValues();
  int rank = 0;
  for (int r = 0; r < s.size(); ++r)
    if (s(r) > 1e-6 * s(0) && s(r) > 1e-9) ++rank;
  return svd.matrixU().leftCols(rank);
}

// Cosines of the smallest and of the largest principal angle between two subspaces.
std::pair<double, double> principal_cosines(const Eigen::MatrixXd& qa, const Eigen::MatrixXd& qb) {
  if (qa.cols() == 0 || qb.cols() == 0) return {0, 0};
  Eigen::JacobiSVD<Eigen::MatrixXd> s(qa.transpose() * qb);
  const auto& v = s.singularValues();
  return {std::min(1.0, v(0)), std::min(1.0, v(v.size() - 1))};
}

// Every distinct set fitted, each with its best fit (the lowest chi2), the nominal account first.
std::vector<FitResult> distinct_fits(const CampaignModel& model, const Selection& sel, const std::vector<FitResult>& more) {
  std::map<std::vector<int>, FitResult> by_set;
  auto offer = [&](const FitResult& f) {
    if (!f.converged) return;
    const auto key = sorted(f.candidates);
    const auto it = by_set.find(key);
    if (it == by_set.end() || f.chi2 < it->second.chi2) by_set[key] = f;
  };
  offer(fit_candidates(model, {}, {}, {}, false));
  offer(sel.fit);
  for (const FitResult& f : sel.fitted) offer(f);
  for (const FitResult& f : more) offer(f);
  std::vector<FitResult> out;
  for (auto& [k, f] : by_set) out.push_back(std::move(f));
  return out;
}

// The additions in the order of their linear evidence (-ln, best first): the screen's chi2 and the new parameters'
// prior at the linear step (a camera scale of 2 % that the rig's scale check rules out comes last, not first).
std::vector<std::pair<double, size_t>> screen_order(const CampaignModel& model, const std::vector<RankedAddition>& ranked) {
  const CandidateTable& table = model.table();
  const double ln_n = std::log(static_cast<double>(std::max(1, model.known_components())));
  std::vector<std::pair<double, size_t>> order;
  for (size_t t = 0; t < ranked.size(); ++t) {
    const Candidate& c = table[ranked[t].candidate];
    const size_t first = ranked[t].warm.size() - static_cast<size_t>(c.nparams());
    double score = -0.5 * (ranked[t].bic - static_cast<double>(ranked[t].warm.size()) * ln_n);
    for (int q = 0; q < c.nparams(); ++q) score += log_prior_density(c.params[q], ranked[t].warm[first + q]);
    order.push_back({-score, t});
  }
  std::sort(order.begin(), order.end());
  return order;
}

// The neighbours of the most probable account that the beam search may not have fitted: each member replaced by every
// addition whose linear evidence on the rest lies within kSwapScreenLn of the best replacement's (up to kSwapMax per
// member). On a reality outside the library a dozen elements mimic the true one within a few sigma, and the noise
// orders them: the true one must be fitted to be weighed, and then reported when the plan does not resolve it
// (fe_reality_test.cc: it ranked 20th of 177 in one draw).
constexpr double kSwapScreenLn = 10;
constexpr int kSwapMax = 24;
std::vector<FitResult> swap_neighbours(const CampaignModel& model, const Identifiability& audit, const FitResult& best,
                                       const std::vector<int>& candidates, const std::set<std::vector<int>>& fitted) {
  std::vector<FitResult> out;
  std::set<std::vector<int>> seen = fitted;
  const CandidateTable& table = model.table();
  for (size_t m = 0; m < best.candidates.size(); ++m) {
    const Reduced rest = without_member(table, best, m);
    const std::vector<int>& rest_set = rest.set;
    std::vector<int> others;
    for (int c : candidates)
      if (std::find(best.candidates.begin(), best.candidates.end(), c) == best.candidates.end()) others.push_back(c);
    try {
      const FitResult parent = fit_candidates(model, rest_set, {}, rest.warm, false);
      const std::vector<RankedAddition> ranked = rank_additions(model, audit, parent, others);
      const auto order = screen_order(model, ranked);
      int taken = 0;
      for (size_t k = 0; k < order.size() && taken < kSwapMax && order[k].first - order.front().first <= kSwapScreenLn; ++k) {
        const RankedAddition& r = ranked[order[k].second];
        std::vector<int> s = rest_set;
        s.push_back(r.candidate);
        if (!seen.insert(sorted(s)).second) continue;
        ++taken;
        try {
          out.push_back(fit_candidates(model, s, {}, r.warm, false));
        } catch (const std::exception&) {
        }
      }
    } catch (const std::exception&) {
    }
  }
  return out;
}

}  // namespace

void AccountsOptions::check() const {
  if (!(report_ln > 0)) throw std::invalid_argument("accounts.report_ln must be a positive difference in ln evidence");
  if (max_unresolved < 0 || max_unresolved > 20) throw std::invalid_argument("accounts.max_unresolved must be 0..20");
  if (search_depth < 0 || search_depth > 10) throw std::invalid_argument("accounts.search_depth must be 0-10");
  if (search_width < 1 || search_width > 20) throw std::invalid_argument("accounts.search_width must be 1-20");
}

std::string Account::names() const {
  if (effects.empty()) return "(no effect)";
  std::string s;
  for (const NamedEffect& e : effects) s += (s.empty() ? "" : " + ") + e.name;
  return s;
}

double account_log_evidence(const CampaignModel& model, const FitResult& fit, double log_odds_per_effect, double* log_prior,
                            double* log_occam, std::vector<double>* sigma) {
  const CandidateTable& table = model.table();
  const int k = static_cast<int>(fit.params.size());
  double lp = log_odds_per_effect * static_cast<double>(fit.candidates.size()), occam = 0;
  if (sigma) sigma->assign(k, std::numeric_limits<double>::quiet_NaN());
  if (k > 0) {
    Eigen::MatrixXd j;
    try {
      j = model.jacobian(fit.candidates, fit.params);
    } catch (const std::exception&) {  // a step of the differences leaves no model (a stiffness near zero)
      return -std::numeric_limits<double>::infinity();
    }
    Eigen::MatrixXd h = j.transpose() * j;
    int o = 0;
    for (int c : fit.candidates)
      for (const CandidateParam& q : table[c].params) {
        double curv = 0;
        lp += log_prior_density(q, fit.params[o], &curv);
        h(o, o) += curv;
        ++o;
      }
    const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> es(h);
    const auto& ev = es.eigenvalues();
    if (!(ev.minCoeff() > 1e-12 * std::max(1.0, ev.maxCoeff()))) {
      if (log_prior) *log_prior = lp;
      if (log_occam) *log_occam = -std::numeric_limits<double>::infinity();
      return -std::numeric_limits<double>::infinity();  // a direction the data and the priors leave free
    }
    occam = 0.5 * k * std::log(2 * M_PI) - 0.5 * ev.array().log().sum();
    if (sigma) {
      const Eigen::MatrixXd cov = es.eigenvectors() * ev.cwiseInverse().asDiagonal() * es.eigenvectors().transpose();
      for (int a = 0; a < k; ++a) (*sigma)[a] = std::sqrt(cov(a, a));
    }
  }
  if (log_prior) *log_prior = lp;
  if (log_occam) *log_occam = occam;
  return -0.5 * fit.chi2 + lp + occam;
}

std::vector<FitResult> search_accounts(const CampaignModel& model, const Identifiability& audit, const std::vector<int>& candidates,
                                       int depth, int width, double log_odds_per_effect) {
  std::vector<FitResult> all, beam{fit_candidates(model, {}, {}, {}, false)};
  if (candidates.empty()) return all;
  for (int d = 0; d < depth; ++d) {
    std::map<std::vector<int>, std::pair<double, FitResult>> next;  // by set: ln Z and the fit
    for (const FitResult& at : beam) {
      std::vector<int> rest;
      for (int c : candidates)
        if (std::find(at.candidates.begin(), at.candidates.end(), c) == at.candidates.end()) rest.push_back(c);
      std::vector<RankedAddition> ranked;
      try {
        ranked = rank_additions(model, audit, at, rest);
      } catch (const std::exception&) {
        continue;  // the account leaves no model to differentiate (its fit rests where the chain is singular)
      }
      const std::vector<std::pair<double, size_t>> order = screen_order(model, ranked);
      for (size_t o = 0, taken = 0; o < order.size() && static_cast<int>(taken) < width; ++o) {
        const RankedAddition& r = ranked[order[o].second];
        std::vector<int> s = at.candidates;
        s.push_back(r.candidate);
        if (next.count(sorted(s))) continue;
        try {
          FitResult f = fit_candidates(model, s, {}, r.warm, false);
          const double lz = account_log_evidence(model, f, log_odds_per_effect);
          all.push_back(f);
          next[sorted(s)] = {lz, f};
          ++taken;
        } catch (const std::exception&) {
        }
      }
    }
    std::vector<std::pair<double, FitResult>> ranked_next;
    for (auto& [k, v] : next) ranked_next.push_back(v);
    std::sort(ranked_next.begin(), ranked_next.end(), [](const auto& a, const auto& b) { return a.first > b.first; });
    beam.clear();
    for (size_t t = 0; t < ranked_next.size() && static_cast<int>(t) < width; ++t) beam.push_back(ranked_next[t].second);
    if (beam.empty()) break;
  }
  return all;
}

namespace {

std::string account_names(const CandidateTable& table, const std::vector<int>& candidates) {
  std::string n;
  for (int c : candidates) n += (n.empty() ? "" : " + ") + table[c].name;
  return n;
}

// Every fitted set (the search's, the selection's, and the best one's neighbour swaps) weighed once: its evidence, the
// evidence's parts and the Laplace sigmas; those whose chi2 exceeds the best by more than any prior and Occam factor
// can make up are left out.
std::vector<Account> weigh_fits(const CampaignModel& model, const Identifiability& audit, const Selection& sel,
                                const AccountsOptions& opt, const std::vector<int>& offered, double log_odds_per_effect) {
  std::vector<FitResult> fits = distinct_fits(
      model, sel, search_accounts(model, audit, offered, opt.search_depth, opt.search_width, log_odds_per_effect));
  std::vector<Account> all;
  const std::vector<int> selected = sorted(sel.fit.candidates);
  auto weigh = [&](const FitResult& f) {
    Account a;
    a.candidates = f.candidates;
    a.fit = f;
    a.chi2 = f.chi2;
    a.n_params = static_cast<int>(f.params.size());
    std::vector<double> sigma;
    a.log_evidence = account_log_evidence(model, f, log_odds_per_effect, &a.log_prior, &a.log_occam, &sigma);
    if (!std::isfinite(a.log_evidence)) return;
    a.fit.sigma = sigma;
    a.selected = sorted(f.candidates) == selected;
    all.push_back(std::move(a));
  };
  for (const FitResult& f : fits) weigh(f);
  if (opt.swap_neighbours && !all.empty()) {
    std::set<std::vector<int>> fitted;
    for (const FitResult& f : fits) fitted.insert(sorted(f.candidates));
    const auto best = std::max_element(all.begin(), all.end(), [](const Account& x, const Account& y) {
      return x.log_evidence < y.log_evidence;
    });
    for (FitResult& f : swap_neighbours(model, audit, best->fit, offered, fitted))
      if (f.converged) {
        weigh(f);
        fits.push_back(std::move(f));
      }
  }
  double chi2_min = std::numeric_limits<double>::infinity();
  for (const FitResult& f : fits) chi2_min = std::min(chi2_min, f.chi2);
  const double chi2_cut = chi2_min + 2 * (opt.report_ln + 15.0 * (opt.search_depth + 2));
  all.erase(std::remove_if(all.begin(), all.end(), [&](const Account& x) { return x.chi2 > chi2_cut; }), all.end());
  return all;
}

// One account in different guises: the plan sees the same subspace and the same fit. `all` sorted by evidence, best
// first; `bases` gets each kept account's subspace.
std::vector<Account> merge_guises(const CampaignModel& model, std::vector<Account>& all, double top, double report_ln,
                                  std::vector<Eigen::MatrixXd>* bases) {
  std::vector<Account> kept;
  for (Account& a : all) {
    if (a.log_evidence < top - report_ln - 10) break;  // too improbable to matter as anyone's equivalent
    const Eigen::MatrixXd q = subspace(model, a.fit);
    bool merged = false;
    for (size_t k = 0; k < kept.size() && !merged; ++k) {
      if (kept[k].n_params != a.n_params || std::abs(kept[k].chi2 - a.chi2) > kSameAccountChi2) continue;
      if (principal_cosines((*bases)[k], q).second <= kSameAccountCos) continue;
      kept[k].equivalents.push_back(account_names(model.table(), a.candidates));
      kept[k].equivalent_sets.push_back(a.candidates);
      kept[k].probability += a.probability;
      merged = true;
    }
    if (merged) continue;
    kept.push_back(std::move(a));
    bases->push_back(q);
  }
  return kept;
}

// The accounts reported: within report_ln of the best, and beyond it those below the best by less than twice their
// noise, the least resolved first (the fewest noise standard deviations below), up to max_unresolved of them. The
// noise in an evidence difference: between two accounts whose fitted predictions differ by delta (whitened), the
// data's noise moves chi2_b - chi2_a by 2 delta.n, so ln Z_a - ln Z_b has a standard deviation |delta| whichever of
// them (if either) is true. Below the best by less than twice that, an account is not resolved by this plan.
void report_accounts(const CampaignModel& model, std::vector<Account>& kept, const std::vector<Eigen::MatrixXd>& bases,
                     double top, const AccountsOptions& opt, Accounts& out, std::vector<Eigen::MatrixXd>* reported_bases) {
  int n_nodes = 0;
  const std::vector<int> by_node = node_groups(model, &n_nodes);
  const Eigen::VectorXd best_residual =
      kept.empty() ? Eigen::VectorXd() : model.whitened_residual(model.predict(kept[0].fit.candidates, kept[0].fit.params.data()));
  std::vector<std::pair<double, size_t>> unresolved;
  for (size_t k = 1; k < kept.size(); ++k) {
    Account& a = kept[k];
    a.noise_ln = (model.whitened_residual(model.predict(a.fit.candidates, a.fit.params.data())) - best_residual).norm();
    const double below = top - a.log_evidence;
    if (below > opt.report_ln && below <= 2 * a.noise_ln) unresolved.push_back({below / a.noise_ln, k});
  }
  std::sort(unresolved.begin(), unresolved.end());
  std::set<size_t> shown;
  for (size_t u = 0; u < unresolved.size() && static_cast<int>(u) < opt.max_unresolved; ++u) shown.insert(unresolved[u].second);
  for (size_t k = 0; k < kept.size(); ++k) {
    Account& a = kept[k];
    if (top - a.log_evidence > opt.report_ln) {
      if (!shown.count(k)) continue;
      a.unresolved = true;
    }
    a.effects = named_effects(model, a.fit);
    try {
      a.heldout_rms = held_out_rms(model, a.fit, by_node, n_nodes, false);
    } catch (const std::exception&) {
      a.heldout_rms = std::numeric_limits<double>::quiet_NaN();
    }
    out.probability_reported += a.probability;
    out.reported.push_back(a);
    reported_bases->push_back(bases[k]);
  }
}

// Every pair of reported accounts: their principal cosines and differences, and whether this plan separates them.
void pair_accounts(const std::vector<Eigen::MatrixXd>& reported_bases, Accounts& out) {
  for (size_t x = 0; x < out.reported.size(); ++x)
    for (size_t y = x + 1; y < out.reported.size(); ++y) {
      AccountPair p;
      p.a = static_cast<int>(x);
      p.b = static_cast<int>(y);
      std::tie(p.max_cos, p.min_cos) = principal_cosines(reported_bases[x], reported_bases[y]);
      p.delta_chi2 = out.reported[y].chi2 - out.reported[x].chi2;
      p.delta_ln = out.reported[x].log_evidence - out.reported[y].log_evidence;
      p.separable = !(p.min_cos > kSameAccountCos && std::abs(p.delta_chi2) <= kSameAccountChi2);
      out.pairs.push_back(p);
    }
}

}  // namespace

Accounts weigh_accounts(const CampaignModel& model, const Identifiability& audit, const Selection& sel,
                        const AccountsOptions& opt) {
  opt.check();
  const CandidateTable& table = model.table();
  Accounts out;
  out.report_ln = opt.report_ln;
  out.max_unresolved = opt.max_unresolved;
  std::set<int> offered(sel.pool.begin(), sel.pool.end());
  for (int c : table.elements())
    if (model.applicable(c) && !audit.is_insensitive(table[c].name)) offered.insert(c);
  out.log_odds_per_effect = -std::log(static_cast<double>(std::max<size_t>(1, offered.size())));
  std::vector<Account> all = weigh_fits(model, audit, sel, opt, {offered.begin(), offered.end()}, out.log_odds_per_effect);
  out.weighed = static_cast<int>(all.size());
  if (all.empty()) return out;
  std::sort(all.begin(), all.end(), [](const Account& a, const Account& b) { return a.log_evidence > b.log_evidence; });
  const double top = all.front().log_evidence;
  double z = 0;
  for (const Account& a : all) z += std::exp(a.log_evidence - top);
  for (Account& a : all) a.probability = std::exp(a.log_evidence - top) / z;
  for (const Account& a : all)
    if (a.selected) {
      out.selection_probability = a.probability;
      const std::string n = account_names(table, a.candidates);
      out.selection_account = n.empty() ? "(no effect)" : n;
    }
  std::vector<Eigen::MatrixXd> bases, reported_bases;
  std::vector<Account> kept = merge_guises(model, all, top, opt.report_ln, &bases);
  report_accounts(model, kept, bases, top, opt, out, &reported_bases);
  out.selection_is_best = !out.reported.empty() && out.reported.front().selected;
  pair_accounts(reported_bases, out);
  return out;
}

}  // namespace stiffscope::analysis
