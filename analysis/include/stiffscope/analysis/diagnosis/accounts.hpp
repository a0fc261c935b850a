// analysis/diagnosis/accounts.hpp - stage 4b (EFFECTS.md): the accounts the data allow, weighed by physics. Every set
// of effects the selection fitted, and a search over the library's structural elements (per leg and grouped, one
// effect more than the selection may take), is an account. Each is weighed by an approximate marginal likelihood
// (Laplace at the fit) in which every parameter's prior comes from the candidate table (log_prior_density: plausible
// ranges, log-uniform stiffness factors, a modulus known to a few per cent), and every effect present costs the prior
// odds of one candidate of the pool being at work:
//   ln Z(A) = -chi2_A / 2 + sum_i ln p(theta_i) + k/2 ln(2 pi) - 1/2 ln det(J^T J + P) + |A| ln(odds),
// J the whitened Jacobian in fitted units at the fit, P the priors' curvatures; the nominal account (no effect) is
// ln Z = -chi2_0 / 2. Probabilities are exp(ln Z) normalised over every account weighed. Accounts that this plan
// cannot tell apart at all (every principal angle between their whitened sensitivity subspaces below 2.6 degrees,
// cos > 0.999, and chi2 within 1) are one account in different guises: the most probable is reported, the others as its
// equivalents. Reported: the accounts within `report_ln` of the best in ln Z, and those the plan does not resolve
// from the best (below it by less than twice the noise of the difference), most probable first; for each pair of
// them the principal cosines of their subspaces and the chi2 difference say whether the plan can tell them apart.
#pragma once
#include <string>
#include <vector>

#include "stiffscope/analysis/diagnosis/selection.hpp"
#include "stiffscope/analysis/diagnosis/uncertainty.hpp"

namespace stiffscope::analysis {

struct AccountsOptions {
  double report_ln = 3;          // report accounts within this of the best ln Z (an evidence ratio of e^3 ~ 20)
  // ... and, beyond it, up to this many accounts this plan does not resolve from the best: below it by less than twice
  // the noise of that difference (Account::noise_ln). Their evidence ratio is what this campaign's noise happened to
  // give; another campaign of the same plan would often reverse it (an independent structural reality,
  // tests/analysis/fe_reality_test.cc, gave a wrong account 98 % that way).
  int max_unresolved = 4;
  // Also fit the most probable account's neighbours (each member swapped for the additions the linear screen cannot
  // tell from the best replacement), so that a look-alike the beam search passed over is weighed.
  bool swap_neighbours = true;
  int search_depth = 4;  // the beam search over the pool and the structural elements adds up to this many effects
  int search_width = 3;  // ... continuing the best few (BIC) of every step, each by its best few additions
  // Throws std::invalid_argument naming the field when a value cannot be used.
  void check() const;
};

struct Account {
  std::vector<int> candidates;              // table indices, in the order fitted
  FitResult fit;                            // with sigmas from the Laplace Hessian
  std::vector<NamedEffect> effects;         // in the device's terms
  double chi2 = 0;
  int n_params = 0;
  double log_prior = 0;                     // sum of ln p(theta_i) at the fit, and |A| ln(odds)
  double log_occam = 0;                     // k/2 ln(2 pi) - 1/2 ln det(J^T J + P)
  double log_evidence = 0;                  // ln Z, relative to nothing (the nominal account: -chi2_0/2)
  double probability = 0;                   // among every account weighed, its equivalents' share included
  double heldout_rms = 0;                   // whitened leave-one-node-out rms
  bool selected = false;                    // the selection's account (the verdict's named effects)
  // The standard deviation of ln Z_best - ln Z of this account that the campaign's noise alone gives: the whitened
  // distance between the two accounts' fitted predictions (0 for the best).
  double noise_ln = 0;
  bool unresolved = false;                  // reported because it is below the best by less than 2 noise_ln
  std::vector<std::string> equivalents;     // accounts this plan cannot tell from it ("a + b")
  std::vector<std::vector<int>> equivalent_sets;  // the same, as table indices
  std::string names() const;                // "j1_rz_all + j6_tilt_all", "(no effect)"
};

struct AccountPair {
  int a = 0, b = 0;        // indices into Accounts::reported
  double max_cos = 0;      // cosine of the smallest principal angle between their sensitivity subspaces
  double min_cos = 0;      // ... of the largest (1: one subspace holds the other)
  double delta_chi2 = 0;   // chi2_b - chi2_a
  double delta_ln = 0;     // ln Z_a - ln Z_b (>= 0: a is the more probable)
  bool separable = true;   // the plan can tell them apart (min_cos <= 0.999 or |delta chi2| > 1)
};

struct Accounts {
  std::vector<Account> reported;   // most probable first
  std::vector<AccountPair> pairs;  // every pair of reported accounts
  int weighed = 0;                 // distinct accounts weighed
  double log_odds_per_effect = 0;  // ln(1 / pool size)
  double report_ln = 0;
  int max_unresolved = 0;
  double probability_reported = 0;  // the reported accounts' total probability
  // The forward selection's account (BIC, held-out checks) as weighed here: its probability, and whether it is the
  // most probable account (when it is not, the verdict names the most probable one, DiagnoseOptions::name_most_probable).
  std::string selection_account;
  double selection_probability = 0;
  bool selection_is_best = true;
  const Account* best() const { return reported.empty() ? nullptr : &reported.front(); }
};

// A beam search over `candidates` (the selection pool and every structural element, grouped and per leg): from the
// nominal model, each of the best `width` sets of a step (by ln Z) is continued by its best `width` additions (by the
// linear screen's chi2 and the new parameters' prior at the linear step), each fitted in full, up to `depth` effects.
// Returns every set it fitted.
std::vector<FitResult> search_accounts(const CampaignModel& model, const Identifiability& audit, const std::vector<int>& candidates,
                                       int depth, int width, double log_odds_per_effect);

Accounts weigh_accounts(const CampaignModel& model, const Identifiability& audit, const Selection& selection,
                        const AccountsOptions& opt);

// ln Z of one fitted set (the formula above; -inf where the parameters are not determined).
double account_log_evidence(const CampaignModel& model, const FitResult& fit, double log_odds_per_effect,
                            double* log_prior = nullptr, double* log_occam = nullptr, std::vector<double>* sigma = nullptr);

}  // namespace stiffscope::analysis
