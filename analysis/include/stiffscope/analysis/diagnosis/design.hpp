// analysis/diagnosis/design.hpp - stage 8 (EFFECTS.md): design help. Which candidate pairs a plan can tell apart;
// for each confounded pair the cheapest addition to the plan (opposite load signs, a second or third level, more
// nodes, a reversed pass) that separates it; and whether the plan can see a response that is not linear in the load
// (curvature: a contact that stiffens with load, d ~ F^(2/3)), which a plan with fewer than three load levels
// anywhere absorbs as compliance and clearance.
#pragma once
#include <string>
#include <vector>

#include "stiffscope/analysis/diagnosis/accounts.hpp"
#include "stiffscope/analysis/diagnosis/identifiability.hpp"

namespace stiffscope::analysis {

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
  std::vector<DesignAddition> additions;    // cheapest first
  struct PairHelp {
    std::string a, b;
    double cos = 1;                 // with the plan as it is
    std::vector<double> cos_after;  // per addition
    int cheapest = -1;              // index into additions; -1: no addition separates them
    std::string advice;             // the audit's per-pair advice
  };
  std::vector<PairHelp> confounded;
  // Curvature in the load: node/axis series with enough levels for a curvature odd in the load (>= 3 |F| on a side),
  // and the principal cosine of a load-curvature probe (a contact at the wrist that stiffens with load, d ~ F^(2/3)
  // along the load) with what absorbs it (compliance_scale, base_compliance, clearance); observable when some series
  // can fit it and the cosine is <= 0.999.
  int load_series = 0, curvature_series = 0;
  double curvature_cos = 1;
  std::vector<double> curvature_cos_after;  // per addition
  int curvature_cheapest = -1;              // the cheapest addition that makes it observable
  bool curvature_observable = false;
  // The two most probable accounts (stage 4b), when two are reported: how far the plan, and each addition, separates
  // them. If one were true, the other fitted to its predictions would leave delta_chi2 (linearised at the other's
  // fit: one Gauss-Newton step from it; the larger of the two ways round); an addition separates them when that
  // reaches kSeparatingChi2.
  struct AccountHelp {
    std::string a, b;
    double delta_chi2_now = 0;
    std::vector<double> delta_chi2_after;  // per addition, the whole augmented plan
    int cheapest = -1;                     // index into additions; -1: no addition separates them
  };
  bool has_accounts = false;
  AccountHelp accounts;
};
// A chi2 of 25 between two accounts' best predictions: five sigma, an evidence ratio of e^12.5 whatever their priors.
inline constexpr double kSeparatingChi2 = 25;

// The plan a campaign was measured with (its nodes, directions, levels, repetitions and capture order).
Plan plan_of_campaign(const Campaign& c);
// Audits `plan` simulated on the nominal model with isotropic noise sigma, over `library` (empty: the selection pool
// of the table), and its augmented plans.
DesignReport design_plan(ModelKind kind, const DeviceModel& m, const JointSet& joints, const Plan& plan,
                         const std::vector<int>& library = {}, double noise_sigma_m = 1e-5,
                         const CandidateTable* table = nullptr);
// The same for a measured campaign, reusing its model and audit: the added measurements get isotropic sigma.
// With `accounts` (two or more reported), also the additions that separate the two most probable.
DesignReport design_for_campaign(const CampaignModel& model, const Identifiability& audit, double noise_sigma_m,
                                 const Accounts* accounts = nullptr);
std::string design_to_json(const DesignReport& r);

}  // namespace stiffscope::analysis
