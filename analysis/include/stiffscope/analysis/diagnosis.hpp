// analysis/diagnosis.hpp - where / which / how far: the diagnosis of a measured campaign against the nominal model,
// as the stages of analysis/EFFECTS.md, each in its own header under diagnosis/:
//   1 noise floor (noise_floor.hpp)            2 where: maps, planes, load dimension (where.hpp)
//   3 identifiability audit (identifiability.hpp)   4 selection: BIC, held-out checks, look-ahead (selection.hpp)
//   4b the accounts the data allow, weighed by evidence with physical priors (accounts.hpp)
//   5 uncertainty and how far (uncertainty.hpp)     6 whiteness (whiteness.hpp), load linearity (linearity.hpp),
//                                                     workspace trend (trend.hpp)
//   7 element projections (elements.hpp)            8 design help (design.hpp)
//   9 verdict (verdict.hpp)
// The candidates are data (candidates.hpp); the per-campaign precomputation is diagnosis/model.hpp.
#pragma once
#include <string>
#include <vector>

#include "stiffscope/analysis/campaign.hpp"
#include "stiffscope/analysis/candidates.hpp"
#include "stiffscope/analysis/diagnosis/accounts.hpp"
#include "stiffscope/analysis/diagnosis/design.hpp"
#include "stiffscope/analysis/diagnosis/elements.hpp"
#include "stiffscope/analysis/diagnosis/fit.hpp"
#include "stiffscope/analysis/diagnosis/identifiability.hpp"
#include "stiffscope/analysis/diagnosis/linearity.hpp"
#include "stiffscope/analysis/diagnosis/model.hpp"
#include "stiffscope/analysis/diagnosis/noise_floor.hpp"
#include "stiffscope/analysis/diagnosis/selection.hpp"
#include "stiffscope/analysis/diagnosis/trend.hpp"
#include "stiffscope/analysis/diagnosis/uncertainty.hpp"
#include "stiffscope/analysis/diagnosis/verdict.hpp"
#include "stiffscope/analysis/diagnosis/where.hpp"
#include "stiffscope/analysis/diagnosis/whiteness.hpp"
#include "stiffscope/analysis/twin.hpp"

namespace stiffscope::analysis {

struct DiagnoseOptions {
  std::vector<int> library;   // the candidates offered (table indices); empty = the table's selection pool
  int max_effects = 3;
  double bic_threshold = 10;  // minimum BIC drop to accept an effect (pools over 31 candidates raise it: SelectionOptions)
  bool cross_validate = true;   // leave-one-node-out (and leave-one-plane-out) must fall to accept an effect
  bool hold_out_planes = true;  // with cross_validate: also require the leave-one-plane-out whitened rms to fall
  int lookahead = 12;           // distinct first choices whose best one-effect continuation is compared (1 = greedy);
                                //   12 = every full fit (3 missed a pair whose first member fitted tenth alone)
  double lookahead_chi2 = 2;    // ... when the best single choice leaves a reduced chi2 above this
  int lookahead_depth = 3;      // ... each continued greedily by up to this many effects (within max_effects; 1 = one
                                //   step, which locked a global scale in where it mimics two of four true effects)
  int full_fits = 12;           // candidates fitted in full per selection step (the best of the linear screen; was 6)
  bool exact_held_out = false;  // refit per held-out group instead of one Gauss-Newton step (slower, the reference)
  double whiteness_alpha = 0.01;  // family-wise false-alarm level of the residual whiteness tests
  double linearity_alpha = 0.001; // family-wise false-alarm level of the load-linearity tests (a failure: not explained)
  double trend_alpha = 0.001;     // false-alarm level of the workspace-trend test (a failure: not explained)
  bool design = false;            // also run the design help on the campaign's plan
  AccountsOptions accounts;       // stage 4b: which accounts are weighed and reported
  // The verdict names the forward selection's account (BIC, held-out checks) and reports every account with its
  // probability; true: it names the most probable account instead (blind test, thesis plan, seed 7: attribution 0.936
  // against 0.982 and one false alarm in 41 null trials, so not the default until the priors are calibrated).
  bool name_most_probable = false;
  // Throws std::invalid_argument naming the field when a value cannot be used.
  void check() const;
  SelectionOptions selection() const;
};

// The stages' results, in the order they run.
struct DiagnosisStages {
  NoiseFloor noise;
  Where where;
  Identifiability audit;
  Selection selection;
  Accounts accounts;
  Uncertainty result;
  Whiteness whiteness;
  LoadLinearity linearity;
  WorkspaceTrend trend;
  ElementEvidence elements;
  bool has_design = false;
  DesignReport design;
  // The final fit accounts for the campaign: its chi2 is consistent with the noise, and so are the load dependence
  // (stage 6b) and the trend across the workspace (stage 6c) it leaves.
  bool explained() const { return result.chi2_consistent && !linearity.failed() && !trend.failed(); }
};
struct Diagnosis : DiagnosisStages {
  Verdict verdict;
  const FitResult& final_fit() const { return result.fit; }
};

Diagnosis diagnose(const CampaignModel& model, const DiagnoseOptions& opt = {});
Diagnosis diagnose(const DiagnosisContext& ctx, const DiagnoseOptions& opt = {});

std::string diagnosis_to_json(const CampaignModel& model, const Diagnosis& d);
std::string diagnosis_to_json(const DiagnosisContext& ctx, const Diagnosis& d);  // builds the model again

}  // namespace stiffscope::analysis
