// analysis/diagnosis/fit.hpp - weighted least-squares fits of a candidate set (Ceres, whitened by the campaign's full
// covariance), bounded linear steps on the whitened system, and held-out predictions (leave one group out: a node or
// a u2 plane), both by refitting (the literal reference) and by one Gauss-Newton step from the full fit.
#pragma once
#include <vector>

#include "stiffscope/analysis/diagnosis/model.hpp"

namespace stiffscope::analysis {

struct FitResult {
  std::vector<int> candidates;   // indices into the context's candidate table
  std::vector<double> params;    // stacked, fitted units
  std::vector<double> sigma;     // 1-sigma, fitted units (NaN at a bound or where not identifiable)
  std::vector<bool> at_bound;    // the parameter rests on a fit bound
  std::vector<double> lower, upper;  // the fit bounds (fitted units)
  Eigen::MatrixXd correlation;   // of the parameters (free ones)
  double chi2 = 0;               // whitened sum of squares on the fitted data
  int n_residuals = 0;
  double bic = 0;
  bool converged = false;
  int dof() const { return n_residuals - static_cast<int>(params.size()); }
  double reduced_chi2() const { return chi2 / std::max(1, dof()); }
};

// Fit of `set` on the measurements whose mask is true (all if empty), from `warm` (zeros if its size differs).
// With `uncertainty`: sigmas and correlations from the whitened Jacobian at the solution (free parameters only).
FitResult fit_candidates(const CampaignModel& model, const std::vector<int>& set, const std::vector<bool>& mask = {},
                         const std::vector<double>& warm = {}, bool uncertainty = true);
// Convenience: builds the campaign model (use the CampaignModel overload when fitting more than once).
FitResult fit_candidates(const DiagnosisContext& ctx, const std::vector<int>& set, const std::vector<bool>& mask = {});
// A fit's set without its k-th member, and the remaining members' parameters (a warm start for refitting it).
struct Reduced {
  std::vector<int> set;
  std::vector<double> warm;
};
Reduced without_member(const CandidateTable& table, const FitResult& fit, size_t k);
std::vector<Vec3> predict_with(const DiagnosisContext& ctx, const std::vector<int>& set, const std::vector<double>& params);

// The bounded linear least-squares step: minimise |r - J d|^2 subject to lo <= base + d <= hi (active set; exact for
// a handful of parameters). Returns d and the drop in the sum of squares.
struct LinearStep {
  Eigen::VectorXd delta;
  double chi2_drop = 0;
};
LinearStep bounded_linear_step(const Eigen::MatrixXd& j, const Eigen::VectorXd& r, const std::vector<double>& base,
                               const std::vector<double>& lo, const std::vector<double>& hi);

// Hold-out groups: one per node, or one per u2 plane (160 / 220 / 280 mm; nodes elsewhere form one more group).
std::vector<int> node_groups(const CampaignModel& model, int* n_groups);
std::vector<int> plane_groups(const CampaignModel& model, int* n_groups);
int plane_of(const Vec3& node_m);  // 1, 2, 3 for u2 = 160 / 220 / 280 mm, else 0

// Each group's measurements predicted by a fit without that group.
struct HeldOut {
  std::vector<Vec3> prediction;  // per measurement (m)
  double whitened_rms = 0;       // over every residual component
};
// By refitting without each group (Ceres from the full fit): the literal reference.
HeldOut held_out_refit(const CampaignModel& model, const FitResult& full, const std::vector<int>& group, int n_groups);
// By one bounded Gauss-Newton step from the full fit on the remaining rows (exact for candidates linear in their
// parameters; the full fit's Jacobian is computed once).
HeldOut held_out_linear(const CampaignModel& model, const FitResult& full, const std::vector<int>& group, int n_groups);

// Leave-one-node-out predictions for a set by refitting (each node predicted by a fit without it).
std::vector<Vec3> leave_one_node_out(const DiagnosisContext& ctx, const std::vector<int>& set, const std::vector<double>& warm);

std::string fit_to_json(const CandidateTable& table, const StatementContext& s, const FitResult& f);

}  // namespace stiffscope::analysis
