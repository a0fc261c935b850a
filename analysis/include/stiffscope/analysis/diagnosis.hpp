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
// Refuses (std::invalid_argument naming `where`) a candidate list with an index outside the library, a repeated
// candidate, or no candidate at all unless allow_empty. fit_candidates and audit_identifiability need at least one;
// predict_with, design_plan and diagnose (DiagnoseOptions::library) take an empty list as "none" / "all".
void check_candidate_set(const std::vector<int>& set, const char* where, bool allow_empty);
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

// Whiteness of a fit's whitened residual e_i = L_i^-1 (measured - predicted) (components not measured, Measurement::unknown_axis, are
// left out). Every test gives a z (or chi2) and a p-value; each is passed at alpha / (number of tests) (Bonferroni), so
// the whole family falsely flags a white residual at most at `alpha_family`.
struct WhitenessTest {
  std::string test;   // "lag1_capture_order", "runs_capture_order", "lag1_neighbouring_nodes", "chi2_plane_axis"
  std::string where;  // "capture order, u3", "neighbouring nodes, u1", "plane u2 = 220 mm, u2"
  int n = 0;          // residual components (chi2) or pairs (lag-1) or signs (runs)
  double statistic = 0;  // lag-1 autocorrelation, runs count, or chi2
  double expected = 0;   // under a white residual: 0, the mean run count, or the dof
  double durbin_watson = -1;  // capture order only: sum (e_t - e_t-1)^2 / sum e_t^2 (2 = white)
  double z = 0, p_value = 1;
  bool passed = true;
};
struct Whiteness {
  double alpha_family = 0.01, alpha_each = 0.01;
  std::vector<WhitenessTest> tests;
  bool white = true;
};
Whiteness residual_whiteness(const DiagnosisContext& ctx, const std::vector<int>& set, const std::vector<double>& params,
                             double alpha_family = 0.01);

// The nominal residual projected on one structural element's sensitivity: s = d(whitened prediction)/dp with
// p = relative compliance increase of the element (stiffness x 1/(1+p)); cos2 = (s.r)^2 / (|s|^2 |r|^2) is the share
// of the whitened residual r it explains alone, magnitude = s.r / s.s its least-squares p, sigma = 1 / |s|.
// A magnitude <= -1 would need a negative compliance: the element's shape fits, but it cannot be the cause.
struct ElementProjection {
  std::string name;      // "leg2_j1_rz", "leg1_l31_modulus"
  std::string kind;      // "joint" or "link"
  std::string location;  // "leg 2 j1 rz"
  int leg = 0;           // 0..2
  int index = 0;         // joint 0..6 or Link
  int dof = -1;          // joint dof 0..5 (tx..rz), -1 for a link
  double cos2 = 0, magnitude = 0, sigma = 0;
};
// Every finite joint DoF of every leg and every link's modulus per leg (VJM or SMA; empty for the thesis's reduced VJM).
std::vector<ElementProjection> element_projections(const DiagnosisContext& ctx, const std::vector<Vec3>& residual);
// The unwhitened sensitivities behind it: per element, per measurement d(predicted displacement)/dp at p = 0 (m).
std::vector<std::vector<Vec3>> element_sensitivities(const DiagnosisContext& ctx, std::vector<ElementProjection>* elements);

// Design help: which candidate pairs a plan can tell apart, and which additions to it would separate the confounded.
struct DesignAddition {
  std::string name;         // "opposite_sign_centre", ...
  std::string description;  // what is added
  int extra_measurements = 0;
};
struct DesignReport {
  std::string plan;
  int n_measurements = 0;
  int n_pairs = 0, n_separable = 0;  // among the audited candidates (insensitive ones excluded)
  std::vector<std::string> insensitive;
  std::vector<Identifiability::Pair> weak;  // separable but barely: principal cosine in (0.99, 0.999]
  std::vector<DesignAddition> additions;  // cheapest first
  struct PairHelp {
    std::string a, b;
    double cos = 1;                 // with the plan as it is
    std::vector<double> cos_after;  // per addition
    int cheapest = -1;              // index into additions; -1: no addition separates them
    std::string advice;             // the audit's per-pair advice
  };
  std::vector<PairHelp> confounded;
};
// The plan a campaign was measured with (its nodes, directions, levels, repetitions and capture order).
Plan plan_of_campaign(const Campaign& c);
// Audits `plan` and each augmented plan (simulated on the nominal model with isotropic noise sigma) over `library`
// (empty: the whole library). A pair counts as separated when its principal cosine falls to 0.999 or below.
DesignReport design_plan(ModelKind kind, const DeviceModel& m, const JointSet& joints, const Plan& plan,
                         const std::vector<int>& library = {}, double noise_sigma_m = 1e-5);
std::string design_to_json(const DesignReport& r);

struct Diagnosis {
  std::vector<LoadSeries> load_series;  // every node/axis with at least two load levels
  // Pearson correlation of the nominal residual (rows: displacement axes x, y, z) with, in columns, the node
  // coordinates u1, u2, u3, the time since the reference capture (0 without time stamps) and the crank angles theta1
  // of legs 1-3.
  Eigen::Matrix<double, 3, 7> residual_correlation = Eigen::Matrix<double, 3, 7>::Zero();
  double noise_sigma_m = 0;            // from the covariances (rms of each one's smallest diagonal element)
  double noise_sigma_repeat_m = -1;    // from repetitions (-1: none)
  std::vector<Vec3> residual_nominal;  // measured - nominal model, per measurement
  std::vector<PlaneAxisRmse> rmse_nominal;
  Vec3 rmse_axis_nominal = Vec3::Zero();  // per displacement axis
  Identifiability audit;
  struct Step {
    std::string added;
    double bic, cv_rms;   // cv_rms: whitened leave-one-node-out rms
    double cv_plane_rms;  // whitened leave-one-plane-out rms (u2 planes; = cv_rms when the campaign has one plane)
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
  Whiteness whiteness;                        // of the final fit's whitened residual
  std::vector<ElementProjection> elements;    // the nominal residual on each element's sensitivity, ranked
  bool has_design = false;                    // DiagnoseOptions::design
  DesignReport design;                        // for the campaign's own plan
};

struct DiagnoseOptions {
  std::vector<int> library;  // candidate indices; empty = the whole library
  int max_effects = 3;
  double bic_threshold = 10;  // minimum BIC drop to accept an effect
  bool cross_validate = true;  // leave-one-node-out (and leave-one-plane-out) must fall to accept an effect
  bool hold_out_planes = true;  // with cross_validate: also require the leave-one-plane-out whitened rms to fall
  double whiteness_alpha = 0.01;  // family-wise false-alarm level of the residual whiteness tests
  bool design = false;            // also run design_plan on the campaign's plan (a few seconds)
  int lookahead = 3;          // distinct choices whose best one-effect continuation is compared (1 = greedy)
  double lookahead_chi2 = 2;  // ... when the best single choice leaves a reduced chi2 above this
};
Diagnosis diagnose(const DiagnosisContext& ctx, const DiagnoseOptions& opt = {});

// Leave-one-node-out predictions for a set (each node predicted by a fit without it).
std::vector<Vec3> leave_one_node_out(const DiagnosisContext& ctx, const std::vector<int>& set,
                                     const std::vector<double>& warm);

std::string diagnosis_to_json(const DiagnosisContext& ctx, const Diagnosis& d);
std::string fit_to_json(const FitResult& f);

}  // namespace stiffscope::analysis
