// analysis/diagnosis.hpp - where / which / how far: residuals against the nominal model, a library of candidate
// effects (the twin's effects with their parameters free) fitted with Ceres, an identifiability audit of the plan,
// forward selection by BIC and leave-one-node-out error, and the verdict. See analysis/EFFECTS.md.
#pragma once
#include <string>
#include <vector>

#include "stiffscope/analysis/campaign.hpp"
#include "stiffscope/analysis/twin.hpp"

namespace stiffscope::analysis {

// One candidate effect: its parameters (in the units named) map onto Effects.
struct Candidate {
  std::string name;      // e.g. "j1_rz_leg2", "clearance", "camera_scale"
  std::string effect;    // the EFFECTS.md effect it belongs to
  std::string location;  // "leg 2 j1 rz", "wrist (base axes)", "camera rig", ...
  std::vector<std::string> params;  // parameter names with units
  std::vector<double> unit;         // SI size of one parameter unit (for reporting)
  bool lower_zero = false;          // parameters bounded below by 0 (clearance)
  bool touches_stiffness = false;   // needs the model re-evaluated
};
// The library (every candidate the diagnosis may attribute).
const std::vector<Candidate>& candidate_library();
int find_candidate(const std::string& name);  // -1 if unknown
// Applies candidate `c` with parameters p (in its units) to e.
void apply_candidate(const Candidate& c, const double* p, Effects& e);

struct DiagnosisContext {
  ModelKind kind = ModelKind::Vjm;
  const DeviceModel* device = nullptr;
  JointSet joints{};
  const Campaign* campaign = nullptr;
};

struct FitResult {
  std::vector<int> candidates;   // indices into candidate_library()
  std::vector<double> params;    // stacked, candidate units
  std::vector<double> sigma;     // 1-sigma, candidate units (from the Gauss-Newton covariance)
  Eigen::MatrixXd correlation;   // of the parameters
  double chi2 = 0;               // whitened sum of squares on the fitted data
  int n_residuals = 0;
  double bic = 0;
  bool converged = false;
};

// Weighted least-squares fit of a candidate set on the measurements whose mask is true (all if empty).
FitResult fit_candidates(const DiagnosisContext& ctx, const std::vector<int>& set, const std::vector<bool>& mask = {});
// Predicted displacements (m) for every measurement under a fitted set.
std::vector<Vec3> predict_with(const DiagnosisContext& ctx, const std::vector<int>& set, const std::vector<double>& params);

struct Identifiability {
  std::vector<std::string> names;  // candidate names audited
  double condition_number = 0;     // of the column-normalised stacked sensitivities
  Eigen::MatrixXd principal_cos;   // per candidate pair: cosine of the smallest principal angle between sensitivities
  struct Pair {
    std::string a, b;
    double cos;
    std::string advice;
  };
  std::vector<Pair> not_separable;      // cos > 0.999
  std::vector<std::string> insensitive;  // candidates this plan cannot see at all
};
Identifiability audit_identifiability(const DiagnosisContext& ctx, const std::vector<int>& set);

struct PlaneAxisRmse {
  std::string direction;  // load direction label
  int plane = 0;          // 1, 2, 3 = u2 160 / 220 / 280 mm (0: another u2)
  double rmse_m = 0;      // of the displacement component along the load axis
  int n = 0;
};

// The load dimension at one node and axis: the nominal residual along the axis against the signed force F, fitted
// as r = intercept + slope F + step sign(F) + curvature F^2 with whichever terms the levels there can support
// (step needs both signs, curvature three distinct |F| on one side). A clearance shows as a step, a compliance
// error as a slope, a drift or zero shift as an intercept. Where both branches hold a common level, a term
// "hysteresis_m" (the unloading branch minus the loading branch along the load, i.e. times sign(F)) is fitted with
// them; joint friction shows as a positive hysteresis.
struct LoadSeries {
  Vec3 node_m;
  int axis = 0;
  int n = 0;
  std::vector<std::string> terms;  // "intercept_m", "slope_m_per_n", "step_m", "curvature_m_per_n2", "hysteresis_m"
  std::vector<double> value, sigma;
};

struct Diagnosis {
  std::vector<LoadSeries> load_series;  // every node/axis with at least two load levels
  // Pearson correlation of the nominal residual (rows: displacement axes x, y, z) with, in columns, the node
  // coordinates u1, u2, u3, the capture index and the crank angles theta1 of legs 1-3.
  Eigen::Matrix<double, 3, 7> residual_correlation = Eigen::Matrix<double, 3, 7>::Zero();
  double noise_sigma_m = 0;            // from the covariances (rms of each one's smallest diagonal element)
  double noise_sigma_repeat_m = -1;    // from repetitions (-1: none)
  std::vector<Vec3> residual_nominal;  // measured - nominal model, per measurement
  std::vector<PlaneAxisRmse> rmse_nominal;
  Vec3 rmse_axis_nominal = Vec3::Zero();  // per displacement axis
  Identifiability audit;
  struct Step {
    std::string added;
    double bic, cv_rms;  // cv_rms: whitened leave-one-node-out rms
  };
  std::vector<Step> steps;
  FitResult final_fit;
  std::vector<std::string> confounded_alternatives;  // equally good, not separable with this plan
  bool explained = false;
  double reduced_chi2_final = 0;
  std::string verdict;  // one paragraph
  double heldout_rmse_before_m = 0, heldout_rmse_after_m = 0, gap_closed = 0;  // after: leave-one-node-out
  double heldout_plane_rmse_after_m = 0;  // leave-one-plane-out (u2 planes)
  std::vector<PlaneAxisRmse> rmse_heldout_after;
};

struct DiagnoseOptions {
  std::vector<int> library;  // candidate indices; empty = the whole library
  int max_effects = 3;
  double bic_threshold = 10;  // minimum BIC drop to accept an effect
  bool cross_validate = true;
};
Diagnosis diagnose(const DiagnosisContext& ctx, const DiagnoseOptions& opt = {});

// Leave-one-node-out predictions for a set (each node predicted by a fit without it).
std::vector<Vec3> leave_one_node_out(const DiagnosisContext& ctx, const std::vector<int>& set,
                                     const std::vector<double>& warm);

std::string diagnosis_to_json(const DiagnosisContext& ctx, const Diagnosis& d);
std::string fit_to_json(const FitResult& f);

}  // namespace stiffscope::analysis
