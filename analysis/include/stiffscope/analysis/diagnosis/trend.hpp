// analysis/diagnosis/trend.hpp - stage 6c (EFFECTS.md): does the final residual still change across the workspace?
// An effect the library lacks is, over the workspace, a smooth function of where the node is; what the selected
// effects leave of it is too. So the final residual is tested against the one smooth pattern every such effect has
// to first order: per class of measurements that share a load direction, load level, branch and repetition at eight
// or more nodes, and per displacement component, an offset plus a linear trend in the node coordinates (1, u1, u2,
// u3). The columns of that basis are whitened like the residual, the directions of the fitted parameters (their
// whitened Jacobian) are taken out of them, and T = |U^T w|^2 with U an orthonormal basis of what is left and w the
// whitened residual. With the selected effects the truth, T is chi2 with rank(U) degrees of freedom (the score test
// for an omitted regressor block); a missing effect adds its trend's non-centrality there, concentrated in a few
// dozen degrees of freedom rather than spread over every residual as in the chi2 of the fit. A failed test (p below
// alpha) means the verdict is "not explained". The class and component where the trend is largest, and how many
// micrometres it changes by across that class's nodes, say where to look.
#pragma once
#include <string>
#include <vector>

#include "stiffscope/analysis/diagnosis/model.hpp"
#include "stiffscope/analysis/diagnosis/whiteness.hpp"

namespace stiffscope::analysis {

enum class TrendState { NoTrend, TrendLeft, NotTested };
const char* trend_state_name(TrendState s);  // "no trend", "trend left", "not tested"

// The trend of one class and component alone (before the fitted directions are taken out): where, its chi2 on
// the class's four basis directions, and the change of the fitted plane over the class's nodes (max - min, m).
struct TrendBlock {
  std::string where;  // "u1 displacement, load +u1 6.867 N"
  int nodes = 0;
  double chi2 = 0;
  double span_m = 0;
};

struct WorkspaceTrend {
  double alpha = 0.001;
  int classes = 0;  // classes with eight or more nodes
  WhitenessTest test;  // test "workspace_trend": n = degrees of freedom, statistic = T, expected = dof
  TrendBlock largest;  // the block with the largest chi2 (empty where when not tested)
  TrendState state = TrendState::NotTested;
  bool failed() const { return state == TrendState::TrendLeft; }
  std::string finding;      // "trend chi2 73.6 on 34 dof (p 1e-04); largest in the u1 displacement ..." (empty when not tested)
  std::string explanation;  // one sentence
};
// Minimum distinct nodes per class (four basis directions per component; fewer nodes cannot show a trend apart from
// the noise).
inline constexpr int kTrendMinNodes = 8;
WorkspaceTrend workspace_trend(const CampaignModel& model, const std::vector<int>& set, const std::vector<double>& params,
                               double alpha = 0.001);

}  // namespace stiffscope::analysis
