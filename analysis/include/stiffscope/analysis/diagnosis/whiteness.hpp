// analysis/diagnosis/whiteness.hpp - stage 6 (EFFECTS.md): is what the final fit leaves white? Tests on its whitened
// residual e = L^-1 (measured - predicted) (components not measured, Measurement::unknown_axis, left out): per axis, lag-1
// autocorrelation and a runs test in capture order, lag-1 correlation between neighbouring nodes, and chi2 per u2
// plane and axis. Each test at alpha / m (Bonferroni), so a white residual is flagged at most at alpha_family.
// Tests with too few terms are skipped; with none left the state is "not tested" (neither white nor not).
#pragma once
#include <string>
#include <vector>

#include "stiffscope/analysis/diagnosis/model.hpp"

namespace stiffscope::analysis {

struct WhitenessTest {
  std::string test;   // "lag1_capture_order", "runs_capture_order", "lag1_neighbouring_nodes", "chi2_plane_axis"
                      // (stage 6b, linearity.hpp: "pooled_curvature", "chi2_curvature")
  std::string where;  // "capture order, u3", "neighbouring nodes, u1", "plane u2 = 220 mm, u2"
  int n = 0;          // residual components (chi2) or pairs (lag-1) or signs (runs)
  double statistic = 0;  // lag-1 autocorrelation, runs count, or chi2
  double expected = 0;   // under a white residual: 0, the mean run count, or the dof
  double durbin_watson = -1;  // capture order only: sum (e_t - e_t-1)^2 / sum e_t^2 (2 = white)
  double z = 0, p_value = 1;
  bool passed = true;
};
enum class WhitenessState { White, NotWhite, NotTested };
const char* whiteness_state_name(WhitenessState s);  // "white", "not white", "not tested"
struct Whiteness {
  double alpha_family = 0.01, alpha_each = 0.01;
  std::vector<WhitenessTest> tests;
  WhitenessState state = WhitenessState::NotTested;
  bool white() const { return state == WhitenessState::White; }
  bool not_white() const { return state == WhitenessState::NotWhite; }
  std::string explanation;  // one sentence on what was (not) tested
};
Whiteness residual_whiteness(const CampaignModel& model, const std::vector<Vec3>& prediction, int n_params,
                             double alpha_family = 0.01);
Whiteness residual_whiteness(const DiagnosisContext& ctx, const std::vector<int>& set, const std::vector<double>& params,
                             double alpha_family = 0.01);

}  // namespace stiffscope::analysis
