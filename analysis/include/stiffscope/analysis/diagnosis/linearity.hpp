// analysis/diagnosis/linearity.hpp - stage 6b (EFFECTS.md): is the response to the load what the selected effects
// say it is? Every series of one node, load direction, branch and repetition measured at two or more load levels
// gives its final residual along the load, r_j = beta f_j + gamma f_j (f_j / f_top)^2 + noise (f the load level, N;
// f_top the series' largest). Any linear compliance, fitted or not, lies in the beta term (a displacement measured
// from the node's own unloaded capture is zero at zero load), so gamma is the load dependence the model leaves:
// > 0 softening (the larger load gives proportionally more), < 0 stiffening or a dead zone nobody accounted for. Two
// tests, each at alpha_family / 2: the series' gammas pooled by inverse variance (one sign everywhere, the powerful
// one), and chi2 of gamma / sigma over the series (signs that differ). A fitted non-linear effect (clearance,
// friction, backlash) absorbs part of gamma, so both are conservative. A failed test means the verdict is "not
// explained": an account that gets the load dependence wrong does not explain the campaign, however low its chi2.
#pragma once
#include <string>
#include <vector>

#include "stiffscope/analysis/diagnosis/model.hpp"
#include "stiffscope/analysis/diagnosis/whiteness.hpp"

namespace stiffscope::analysis {

enum class LinearityState { AsModelled, NotAsModelled, NotTested };
const char* linearity_state_name(LinearityState s);  // "as modelled", "not as modelled", "not tested"
struct LoadLinearity {
  double alpha_family = 0.001, alpha_each = 0.001;
  int series = 0;                  // series with two or more load levels along the load
  double pooled_gamma_m_per_n = 0;  // > 0 softening; its sigma below
  double pooled_sigma_m_per_n = 0;
  std::vector<WhitenessTest> tests;  // test "pooled_curvature" (statistic: gamma, m/N) | "chi2_curvature" (chi2)
  LinearityState state = LinearityState::NotTested;
  bool failed() const { return state == LinearityState::NotAsModelled; }
  std::string finding;      // "pooled curvature z = 6.86, softening: ..." (empty when not tested)
  std::string explanation;  // one sentence, ending in the finding in brackets
};
LoadLinearity load_linearity(const CampaignModel& model, const std::vector<Vec3>& prediction, double alpha_family = 0.001);

}  // namespace stiffscope::analysis
