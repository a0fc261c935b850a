// analysis/diagnosis/selection.cc - stage 4: forward selection with a linear screen, look-ahead, held-out checks and
// backward elimination (diagnosis/selection.hpp).
#include "stiffscope/analysis/diagnosis/selection.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <set>
#include <stdexcept>

namespace stiffscope::analysis {
namespace {

// Full fits of the best `n` of a screen (each with the set `cur` + the candidate), best BIC first.
std::vector<FitResult> fit_best(const CampaignModel& model, const FitResult& cur, const std::vector<RankedAddition>& screened,
                                int n, std::vector<FitResult>* fitted) {
  std::vector<FitResult> fits;
  for (size_t t = 0; t < screened.size() && static_cast<int>(t) < n; ++t) {
    std::vector<int> s = cur.candidates;
    s.push_back(screened[t].candidate);
    fits.push_back(fit_candidates(model, s, {}, screened[t].warm, false));
    if (fitted) fitted->push_back(fits.back());
  }
  std::sort(fits.begin(), fits.end(), [](const FitResult& a, const FitResult& b) { return a.bic < b.bic; });
  return fits;
}

// How much an account is to be preferred among exact equivalents (lower first): its new candidate's values within
// their plausible ranges, then an effect before a structural element, then the table's order.
int preference(const CandidateTable& table, const FitResult& f) {
  const int c = f.candidates.back();
  const Candidate& k = table[c];
  bool plausible = true;
  for (int q = 0; q < k.nparams(); ++q) {
    const double v = f.params[f.params.size() - k.nparams() + q];
    plausible = plausible && v >= k.params[q].plausible_lower && v <= k.params[q].plausible_upper;
  }
  return (plausible ? 0 : 2) + (k.role == CandidateRole::Element ? 1 : 0);
}

// Among the full fits within 2 of the best BIC that the plan cannot tell from it, the most plausible first. Then, if
// the best still needs a value outside its candidate's plausible range (a link's axial stiffness 19 times too low),
// the best plausible fit within kPlausibleMargin of it goes first: the table says no device has that value, and only
// very strong evidence (a BIC difference above 10) should override it.
constexpr double kPlausibleMargin = 10;
void prefer_plausible(const CandidateTable& table, const Identifiability& audit, std::vector<FitResult>& fits) {
  size_t pick = 0;
  for (size_t t = 1; t < fits.size(); ++t) {
    if (fits[t].bic > fits[0].bic + 2) break;
    if (audit.cos(fits[t].candidates.back(), fits[0].candidates.back()) <= kNotSeparableCos) continue;
    if (preference(table, fits[t]) < preference(table, fits[pick])) pick = t;
  }
  if (pick) std::swap(fits[0], fits[pick]);
  if (preference(table, fits[0]) < 2) return;  // plausible
  for (size_t t = 1; t < fits.size(); ++t)
    if (fits[t].bic <= fits[0].bic + kPlausibleMargin && preference(table, fits[t]) < 2) {
      std::rotate(fits.begin(), fits.begin() + static_cast<std::ptrdiff_t>(t), fits.begin() + static_cast<std::ptrdiff_t>(t) + 1);
      return;
    }
}

// The fitted parameters are determined by the data: the whitened Jacobian at the fit has full column rank.
bool parameters_identifiable(const CampaignModel& model, const FitResult& f) {
  if (f.params.empty()) return true;
  const Eigen::MatrixXd j = model.jacobian(f.candidates, f.params);
  const Eigen::JacobiSVD<Eigen::MatrixXd> svd(j.transpose() * j);
  const auto& sv = svd.singularValues();
  return sv(0) > 0 && sv(sv.size() - 1) > 1e-12 * sv(0);
}

}  // namespace

std::vector<RankedAddition> rank_additions(const CampaignModel& model, const Identifiability& audit, const FitResult& cur,
                           const std::vector<int>& candidates) {
  const CandidateTable& table = model.table();
  const Eigen::MatrixXd jc = cur.candidates.empty() ? Eigen::MatrixXd(3 * model.size(), 0)
                                                    : model.jacobian(cur.candidates, cur.params);
  const Eigen::VectorXd r = model.whitened_residual(model.predict(cur.candidates, cur.params.data()));
  const double chi2 = r.squaredNorm(), ln = std::log(static_cast<double>(std::max(1, model.known_components())));
  std::vector<RankedAddition> out;
  for (int c : candidates) {
    const int k = table[c].nparams();
    Eigen::MatrixXd ext;
    const int ia = audit.index_of(c);
    if (cur.candidates.empty() && ia >= 0) ext = audit.jacobian.middleCols(audit.first_column[ia], k);
    else ext = model.extension_jacobian(cur.candidates, cur.params, c);
    Eigen::MatrixXd j(jc.rows(), jc.cols() + k);
    j << jc, ext;
    std::vector<double> base = cur.params, lo = cur.lower, hi = cur.upper;
    for (const CandidateParam& q : table[c].params) base.push_back(0), lo.push_back(q.lower), hi.push_back(q.upper);
    for (size_t q = cur.params.size(); q < base.size(); ++q) base[q] = std::clamp(0.0, lo[q], hi[q]);
    const LinearStep s = bounded_linear_step(j, r, base, lo, hi);
    RankedAddition x{c, chi2 - s.chi2_drop + (cur.params.size() + k) * ln, base};
    for (size_t q = 0; q < base.size(); ++q) x.warm[q] = std::clamp(base[q] + s.delta[q], lo[q], hi[q]);
    out.push_back(x);
  }
  std::sort(out.begin(), out.end(), [](const RankedAddition& a, const RankedAddition& b) { return a.bic < b.bic; });
  return out;
}

void SelectionOptions::check() const {
  if (max_effects < 0 || max_effects > 10) throw std::invalid_argument("max_effects must be 0-10");
  if (!(bic_threshold >= 0)) throw std::invalid_argument("bic_threshold must be a BIC drop >= 0");
  if (threshold_pool < 0) throw std::invalid_argument("threshold_pool must be a pool size >= 0 (0: no correction)");
  if (lookahead < 1) throw std::invalid_argument("lookahead must be >= 1 (1 = greedy)");
  if (!(lookahead_chi2 >= 0)) throw std::invalid_argument("lookahead_chi2 must be a reduced chi2 >= 0");
  if (lookahead_depth < 1 || lookahead_depth > 10) throw std::invalid_argument("lookahead_depth must be 1-10 (1 = one step)");
  if (full_fits < 1) throw std::invalid_argument("full_fits must be >= 1");
}

double bic_threshold_for_pool(const SelectionOptions& opt, size_t pool) {
  if (opt.threshold_pool <= 0 || pool <= static_cast<size_t>(opt.threshold_pool)) return opt.bic_threshold;
  return opt.bic_threshold + 2 * std::log(static_cast<double>(pool) / opt.threshold_pool);
}

double held_out_rms(const CampaignModel& model, const FitResult& fit, const std::vector<int>& group, int n_groups, bool exact) {
  return (exact ? held_out_refit(model, fit, group, n_groups) : held_out_linear(model, fit, group, n_groups)).whitened_rms;
}

namespace {

// The pool's candidates not yet in f's set.
std::vector<int> outside(const std::vector<int>& pool, const FitResult& f) {
  std::vector<int> out;
  for (int c : pool)
    if (std::find(f.candidates.begin(), f.candidates.end(), c) == f.candidates.end()) out.push_back(c);
  return out;
}

// What every step of one selection shares: the model, the audit, the options, the threshold and the held-out groups.
struct SelectionRun {
  const CampaignModel& model;
  const Identifiability& audit;
  const SelectionOptions& opt;
  Selection& sel;
  double threshold = 0;
  int n_nodes = 0, n_planes = 0;
  std::vector<int> by_node, by_plane;
  bool planes = false;
};

// One step of look-ahead: greedy selection can lock in an effect that mimics a combination (a global scale picked
// first where two joint stiffnesses are the truth). Among the best few distinct first choices, take the one whose best
// continuation by one more effect has the lowest BIC - only while the best single choice leaves much unexplained
// (reduced chi2 above lookahead_chi2), where greedy goes wrong. Returns where the best single choice is after the
// look-ahead's reordering.
size_t look_ahead(SelectionRun& run, const FitResult& cur, std::vector<FitResult>& trials, int step) {
  const SelectionOptions& opt = run.opt;
  if (opt.lookahead <= 1 || step + 1 >= opt.max_effects || trials[0].reduced_chi2() <= opt.lookahead_chi2) return 0;
  std::vector<size_t> heads;
  for (size_t t = 0; t < trials.size() && static_cast<int>(heads.size()) < opt.lookahead; ++t) {
    if (trials[t].bic > cur.bic - run.threshold) break;
    bool twin = false;
    for (size_t h : heads) twin = twin || run.audit.cos(trials[t].candidates.back(), trials[h].candidates.back()) > kNotSeparableCos;
    if (!twin) heads.push_back(t);
  }
  double best_score = std::numeric_limits<double>::infinity();
  size_t pick = 0;
  for (size_t h : heads) {
    const FitResult& head = trials[h];
    // Its greedy continuation, up to lookahead_depth more effects (or the depth left), each the best of two
    // full fits that lowers the BIC by the threshold: four effects of which a global scale mimics two joints
    // need more than one step to tell the scale's account from the joints'.
    double score = head.bic;
    FitResult at = head;
    const int depth = std::min(opt.lookahead_depth, opt.max_effects - step - 1);
    for (int d = 0; d < depth; ++d) {
      const std::vector<int> next = outside(run.sel.pool, at);
      if (next.empty()) break;
      const std::vector<FitResult> cont = fit_best(run.model, at, rank_additions(run.model, run.audit, at, next), 2, &run.sel.fitted);
      if (cont.empty() || cont[0].bic > at.bic - run.threshold) break;
      at = cont[0];
      score = std::min(score, at.bic);
    }
    if (score < best_score) best_score = score, pick = h;
  }
  if (pick == 0) return 0;
  std::swap(trials[0], trials[pick]);
  return pick;
}

// The choice of one step: the look-ahead's pick, then the best single choice, then the other plausible full fits in
// BIC order: a choice that the threshold or the held-out tests refuse does not end the selection while another one
// passes them (a joint stiffness that fits best but fails leave-one-plane-out, where the dead zone just behind it is
// the truth). Returns trials.size() when none passes; `cv` and `cv_plane` are the chosen one's held-out rms.
size_t choose(const SelectionRun& run, const FitResult& cur, const std::vector<FitResult>& trials, size_t greedy, double cur_cv,
              double cur_cv_plane, double* cv, double* cv_plane, std::set<int>* refused) {
  const SelectionOptions& opt = run.opt;
  std::vector<size_t> order{0};
  if (greedy != 0) order.push_back(greedy);
  for (size_t t = 1; t < trials.size(); ++t)
    if (t != greedy) order.push_back(t);
  *cv = cur_cv, *cv_plane = cur_cv_plane;
  for (size_t t : order) {
    if (trials[t].bic > cur.bic - run.threshold) continue;
    // past the look-ahead's pick and the best single choice, only a plausible account: not the least bad fit
    if (t != 0 && t != greedy && preference(run.model.table(), trials[t]) >= 2) continue;
    refused->insert(trials[t].candidates.back());
    if (opt.cross_validate) {
      *cv = held_out_rms(run.model, trials[t], run.by_node, run.n_nodes, opt.exact_held_out);
      if (*cv >= cur_cv) continue;
      *cv_plane = run.planes ? held_out_rms(run.model, trials[t], run.by_plane, run.n_planes, opt.exact_held_out) : *cv;
      if (*cv_plane >= cur_cv_plane) continue;
    }
    refused->erase(trials[t].candidates.back());
    return t;
  }
  return trials.size();
}

// Backward elimination: an effect whose removal costs less than the threshold in BIC was only riding along
// (it absorbed what a later effect explains, or a slightly better converged refit).
void eliminate_backward(SelectionRun& run, FitResult& cur, double cur_cv, double cur_cv_plane) {
  const CandidateTable& table = run.model.table();
  Selection& sel = run.sel;
  for (bool changed = true; changed && cur.candidates.size() > 1;) {
    changed = false;
    double best_loss = run.threshold;
    FitResult best_without;
    int drop = -1;
    for (size_t k = 0; k < cur.candidates.size(); ++k) {
      const Reduced r = without_member(table, cur, k);
      FitResult f = fit_candidates(run.model, r.set, {}, r.warm, false);
      sel.fitted.push_back(f);
      const double loss = f.bic - cur.bic;
      if (loss < best_loss) best_loss = loss, best_without = f, drop = static_cast<int>(k);
    }
    if (drop >= 0) {
      sel.steps.push_back({"(removed " + table[cur.candidates[drop]].name + ")", best_without.bic, cur_cv, cur_cv_plane, {}});
      sel.runners_up.erase(sel.runners_up.begin() + std::min<size_t>(drop, sel.runners_up.size() - 1));
      cur = best_without;
      changed = true;
    }
  }
}

}  // namespace

Selection select_effects(const CampaignModel& model, const Identifiability& audit, const std::vector<int>& pool_in,
                         const SelectionOptions& opt) {
  opt.check();
  const CandidateTable& table = model.table();
  Selection sel;
  for (int c : pool_in)
    if (model.applicable(c) && !audit.is_insensitive(table[c].name)) sel.pool.push_back(c);
  SelectionRun run{model, audit, opt, sel, 0, 0, 0, {}, {}, false};
  run.threshold = sel.bic_threshold = bic_threshold_for_pool(opt, sel.pool.size());
  sel.threshold_pool = opt.threshold_pool;
  run.by_node = node_groups(model, &run.n_nodes);
  run.by_plane = plane_groups(model, &run.n_planes);
  const std::set<int> planes_present(run.by_plane.begin(), run.by_plane.end());
  run.planes = opt.cross_validate && opt.hold_out_planes && planes_present.size() >= 2;

  FitResult cur = fit_candidates(model, {}, {}, {}, false);
  double cur_cv = std::sqrt(cur.chi2 / std::max(1, model.known_components())), cur_cv_plane = cur_cv;
  sel.steps.push_back({"(nominal model)", cur.bic, cur_cv, cur_cv_plane, {}});
  for (int step = 0; step < opt.max_effects; ++step) {
    const std::vector<int> remaining = outside(sel.pool, cur);
    if (remaining.empty()) break;
    const std::vector<RankedAddition> screened = rank_additions(model, audit, cur, remaining);
    std::vector<FitResult> trials = fit_best(model, cur, screened, std::max(1, opt.full_fits), &sel.fitted);
    // A set whose parameters the data cannot determine (singular normal matrix: every sigma infinite) explains
    // nothing, however low its chi2: such trials are not candidates for selection.
    trials.erase(std::remove_if(trials.begin(), trials.end(),
                                [&](const FitResult& f) { return !parameters_identifiable(model, f); }),
                 trials.end());
    if (trials.empty()) break;
    prefer_plausible(table, audit, trials);
    const size_t greedy = look_ahead(run, cur, trials, step);
    double cv = cur_cv, cv_plane = cur_cv_plane;
    std::set<int> refused;  // refused choices are no runners-up of the one taken
    const size_t chosen = choose(run, cur, trials, greedy, cur_cv, cur_cv_plane, &cv, &cv_plane, &refused);
    if (chosen == trials.size()) break;
    std::swap(trials[0], trials[chosen]);
    const FitResult& best = trials[0];
    std::vector<std::pair<int, double>> close;
    for (size_t t = 1; t < trials.size(); ++t)
      if (trials[t].bic <= best.bic + 2 && !refused.count(trials[t].candidates.back())) close.push_back({trials[t].candidates.back(), trials[t].bic - best.bic});
    sel.runners_up.push_back(close);
    cur = best;
    cur_cv = cv;
    cur_cv_plane = cv_plane;
    SelectionStep taken{table[cur.candidates.back()].name, cur.bic, cur_cv, cur_cv_plane, {}};
    for (int c : refused) taken.refused.push_back(table[c].name);
    sel.steps.push_back(taken);
  }
  eliminate_backward(run, cur, cur_cv, cur_cv_plane);
  sel.fit = cur;
  return sel;
}

}  // namespace stiffscope::analysis
