// analysis/candidates.hpp - the candidate effects the diagnosis may attribute, as data: one table entry per candidate
// with what it means, its parameters (units, fit bounds, plausible range, sign), the twin effect it drives and how,
// and how its value reads in the device's own terms. No code parses a candidate's name: adding an effect is the
// twin's implementation (twin.hpp, EFFECTS.md) plus one entry (candidates.cc, or CandidateTable::add for a test).
#pragma once
#include <functional>
#include <limits>
#include <string>
#include <vector>

#include "stiffscope/analysis/stiffness.hpp"
#include "stiffscope/analysis/twin.hpp"

namespace stiffscope::analysis {

inline constexpr double kUnbounded = std::numeric_limits<double>::infinity();

// One fitted parameter. Values are in `unit` (the fitted number); si = the SI size of one unit.
struct CandidateParam {
  std::string name;  // "c1", "p", "half-gap"
  std::string unit;  // "0.01 mm", "mrad", "1" (dimensionless), ...
  double si = 1;
  double lower = -kUnbounded, upper = kUnbounded;  // fit bounds: outside them the effect is not what it claims
  // The range a physical device plausibly has (element accounts outside it are not offered; ranking prefers inside).
  double plausible_lower = -kUnbounded, plausible_upper = kUnbounded;
  // The prior of the accounts' evidence (diagnosis/accounts.hpp): how plausible a value is before the data.
  //   Uniform: flat over [plausible_lower, plausible_upper], with normal tails of 5 % of the width outside it;
  //   LogStiffness: p a relative compliance increase (stiffness x 1/(1+p)), the stiffness factor log-uniform over the
  //     plausible range (a joint "anywhere within decades"), the same soft tails in log(1+p);
  //   Normal: N(0, prior_sd) in fitted units (a modulus known to a few per cent).
  // A Uniform prior over an unbounded range falls back to the fit bounds, then to N(0, 10 units) (prior_text says so).
  enum class Prior { Uniform, LogStiffness, Normal };
  Prior prior = Prior::Uniform;
  double prior_sd = 0;
  std::string prior_reason;  // why that prior, one phrase ("aluminium's modulus is known to a few per cent")
};

// The log prior density of value v (fitted units) and its curvature -d2/dv2 log p at v (the prior's share of the
// Laplace Hessian); and the prior in words with its reason.
double log_prior_density(const CandidateParam& q, double v, double* curvature = nullptr);
std::string prior_text(const CandidateParam& q);

// A value stated in the device's own terms: "j6 rx stiffness (all legs) 590 +- 7 N m/rad, 5.9 x the thesis's 99.25".
struct DeviceStatement {
  std::string quantity;     // "j6 rx stiffness (all legs)"
  double value = 0, sigma = 0;
  std::string unit;         // "N m/rad", "um", "%", "mm", ...
  double nominal = std::numeric_limits<double>::quiet_NaN();  // the nominal model's value (NaN: none)
  std::string nominal_source;  // "thesis" (the thesis's joint set), "nominal" (another set), "device file"
  bool at_bound = false;       // the fitted parameter rests on a fit bound: sigma is not that of an interior estimate
  double ratio() const { return value / nominal; }
  std::string text() const;  // one phrase
};

// What a statement needs to know of the nominal model.
struct StatementContext {
  const DeviceModel* device = nullptr;
  JointSet joints{};
  bool thesis_joints = false;  // joints is the device file's "thesis" set (eq 5.1)
};

enum class CandidateRole {
  Effect,   // in the selection pool and drawn as a blind-test truth
  Element,  // a structural element property: element projections (the grouped ones also join the selection pool)
};

struct Candidate {
  std::string name;      // "j6_rx_all": a label only (never parsed)
  std::string meaning;   // what it means physically, one sentence
  std::string location;  // where on the device: "all legs j6 rx", "camera rig", ...
  std::string effect;    // the twin effect it drives (an Effects field / YAML key of EFFECTS.md)
  std::string drives;    // how: "joint_stiffness j6 rx of every leg x 1/(1+p)"
  CandidateRole role = CandidateRole::Effect;
  bool in_selection = true;  // offered to the forward selection
  std::vector<CandidateParam> params;
  bool structural = false;   // changes the model's compliance or pose: the model is re-evaluated
  bool needs_time = false;   // offered only where the campaign carries real time stamps
  bool needs_per_leg_model = false;  // not expressible in the thesis's reduced VJM
  // Mimics a curvature of the displacement with the load level (a softening with the load): the design help's
  // linearity check compares the load-level probe with these.
  bool mimics_load_curvature = false;
  // Blind-test truths draw each parameter positive (|N(0,1)| + 0.2, in units) or of either sign, capped at `draw_cap`.
  bool draw_positive = false;
  double draw_cap = kUnbounded;
  std::string separation;  // what measurement separates it from look-alikes (the audit's advice)
  // Adds the candidate with parameters p (fitted units) to e.
  std::function<void(const double* p, Effects& e)> apply;
  // Its value in device terms (p, sigma in fitted units; at_bound per parameter).
  std::function<std::vector<DeviceStatement>(const double* p, const double* sigma, const std::vector<bool>& at_bound,
                                             const StatementContext& s)>
      state;
  // For element candidates: which structural element (used to group the evidence by leg and element).
  int leg = -1;           // 0..2, -1 all legs
  std::string element;    // "j6 rx", "l3 GJ"
  int nparams() const { return static_cast<int>(params.size()); }
};

// A table of candidates. candidate_library() is the shipped one; a test may copy it and add an entry.
class CandidateTable {
 public:
  std::vector<Candidate> entries;
  int find(const std::string& name) const;  // -1 if unknown
  const Candidate& operator[](int i) const { return entries[static_cast<size_t>(i)]; }
  size_t size() const { return entries.size(); }
  int add(Candidate c);  // returns its index; throws if the name exists or the entry is incomplete
  // Indices of the candidates in the selection pool (role, in_selection), in table order.
  std::vector<int> selection_pool() const;
  std::vector<int> elements() const;  // role Element, in table order
};

const CandidateTable& candidate_library();
int find_candidate(const std::string& name);  // in candidate_library(); -1 if unknown
// Parses a comma list of names ("a,b,c") into indices of `table`; throws std::invalid_argument naming the first
// unknown name and listing the known ones.
std::vector<int> parse_candidate_list(const CandidateTable& table, const std::string& list);
// Refuses (std::invalid_argument naming `where`) a candidate list with an index outside `table`, a repeated
// candidate, or no candidate at all unless allow_empty. fit_candidates and audit_identifiability need at least one;
// predict_with, design_plan and diagnose (DiagnoseOptions::library) take an empty list as "none" / "all".
void check_candidate_set(const CandidateTable& table, const std::vector<int>& set, const char* where, bool allow_empty);
inline void check_candidate_set(const std::vector<int>& set, const char* where, bool allow_empty) {
  check_candidate_set(candidate_library(), set, where, allow_empty);
}

// Builders for entries of the shipped table's families (a test uses them to add one entry of its own).
// Relative compliance increase p of joint DoFs (stiffness x 1/(1+p)), one leg (0..2) or all (-1).
Candidate joint_stiffness_candidate(const std::string& name, int joint, std::vector<int> dofs, int leg,
                                    CandidateRole role = CandidateRole::Effect);

}  // namespace stiffscope::analysis
