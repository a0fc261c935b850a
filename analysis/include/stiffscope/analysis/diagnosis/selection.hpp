// analysis/diagnosis/selection.hpp - stage 4 (EFFECTS.md): which effects. Forward selection by BIC with a linear
// screen (every candidate's best bounded Gauss-Newton step on top of the current fit ranks them; the best few are
// fitted in full), accepted only if the leave-one-node-out and leave-one-plane-out whitened rms both fall; a one-step
// look-ahead while much is left unexplained; backward elimination at the end.
#pragma once
#include <string>
#include <vector>

#include "stiffscope/analysis/diagnosis/fit.hpp"
#include "stiffscope/analysis/diagnosis/identifiability.hpp"

namespace stiffscope::analysis {

struct SelectionOptions {
  int max_effects = 3;
  double bic_threshold = 10;    // minimum BIC drop to accept an effect, for a pool of threshold_pool candidates
  // The look-elsewhere effect: each step accepts the best of the pool, and the largest of N noise-only chi2 drops
  // grows like 2 ln N (a chi2 tail falls as exp(-x/2)). So that a larger library does not accept more noise, the
  // threshold grows by 2 ln(pool / threshold_pool) for a pool larger than threshold_pool (the first edition's 31
  // candidates, on which the blind test's null trials set bic_threshold). 0: no correction.
  int threshold_pool = 31;
  bool cross_validate = true;   // leave-one-node-out (and leave-one-plane-out) must fall to accept an effect
  bool hold_out_planes = true;  // with cross_validate: also the leave-one-plane-out whitened rms (when >= 2 planes)
  int lookahead = 12;           // distinct first choices whose best continuation is compared (1 = greedy)
  double lookahead_chi2 = 2;    // ... when the best single choice leaves a reduced chi2 above this
  int lookahead_depth = 3;      // ... continued greedily by up to this many more effects (within max_effects; 1 = one step)
  int full_fits = 12;           // candidates fitted in full per step, the best of the linear screen
  bool exact_held_out = false;  // refit per held-out group (the literal reference) instead of one Gauss-Newton step
  // Throws std::invalid_argument naming the field when a value cannot be used.
  void check() const;
};

struct SelectionStep {
  std::string added;        // candidate name, "(nominal model)" or "(removed X)"
  double bic = 0;
  double cv_rms = 0;        // whitened leave-one-node-out rms
  double cv_plane_rms = 0;  // whitened leave-one-plane-out rms (= cv_rms when the campaign has one plane)
  std::vector<std::string> refused;  // better-BIC choices passed over because a held-out test refused them
};

struct Selection {
  std::vector<int> pool;   // the candidates offered (applicable, seen by the plan)
  double bic_threshold = 0;  // the threshold the selection used (SelectionOptions::bic_threshold for this pool)
  int threshold_pool = 0;    // the pool size above which that threshold grows (SelectionOptions::threshold_pool)
  FitResult fit;           // of the chosen set (parameters only; sigmas come in the uncertainty stage)
  std::vector<SelectionStep> steps;
  // Per accepted effect: the other candidates whose full fit in that step came within 2 of its BIC.
  std::vector<std::vector<std::pair<int, double>>> runners_up;
  // Every set fitted in full on the way (first choices, look-ahead continuations, backward elimination), each once:
  // the accounts stage (accounts.hpp) weighs them all.
  std::vector<FitResult> fitted;
};
Selection select_effects(const CampaignModel& model, const Identifiability& audit, const std::vector<int>& pool,
                         const SelectionOptions& opt);

// Every candidate of `candidates` added to `cur` by its best bounded linear step, ranked by the BIC it would reach:
// (candidate, linear BIC estimate, warm start for the full fit of cur + candidate).
struct RankedAddition {
  int candidate;
  double bic;
  std::vector<double> warm;
};
std::vector<RankedAddition> rank_additions(const CampaignModel& model, const Identifiability& audit, const FitResult& cur,
                                           const std::vector<int>& candidates);

// SelectionOptions::bic_threshold for a pool of `pool` candidates (the look-elsewhere correction, threshold_pool).
double bic_threshold_for_pool(const SelectionOptions& opt, size_t pool);

// The whitened held-out rms of a fit (leave one group out, linearised or refitted as opt says).
double held_out_rms(const CampaignModel& model, const FitResult& fit, const std::vector<int>& group, int n_groups,
                    bool exact);

}  // namespace stiffscope::analysis
