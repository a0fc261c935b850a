// Stage 4, selection: look-ahead against two joint errors that greedy selection mistakes for a scale, the
// leave-one-plane-out rule, and the linear screen and held-out step against their literal references.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>

#include "fixtures.hpp"
#include "stiffscope/analysis/diagnosis.hpp"
#include "stiffscope/analysis/hiphad.hpp"

using namespace stiffscope::analysis;

namespace {
using stiffscope_test::ctx;
using stiffscope_test::dev;
using stiffscope_test::plan;
using stiffscope_test::sim;
std::vector<std::string> names(const FitResult& f) {
  std::vector<std::string> n;
  for (int c : f.candidates) n.push_back(candidate_library()[c].name);
  std::sort(n.begin(), n.end());
  return n;
}
// Adds (s - 1) x the noise-free nominal displacement on the plane u2 = 280 mm only: a compliance error that no
// library effect has (they all act on every plane).
void soften_one_plane(Campaign& c, const std::string& p, double s) {
  Effects none;
  none.noise_sigma_m = 0;
  const Campaign clean = sim(none, p, 1);
  for (size_t i = 0; i < c.measurements.size(); ++i)
    if (std::abs(c.measurements[i].node_m.y() - 0.280) < 1e-9) c.measurements[i].displacement_m += (s - 1) * clean.measurements[i].displacement_m;
}
}  // namespace

TEST(Selection, LookAheadFindsTwoJointErrorsThatGreedyMistakesForAScale) {
  const DeviceModel m = load_device(default_device_path());
  Effects e;
  e.joint_scales.push_back({0, 5, -1, 5.0});  // j1 rz x5
  e.joint_scales.push_back({5, 3, -1, 6.0});  // j6 rx x6
  e.joint_scales.push_back({5, 4, -1, 6.0});  // j6 ry x6
  e.noise_sigma_m = 10e-6;
  const Plan plan = load_plan(std::string(STIFFSCOPE_SOURCE_DIR) + "/config/plans/thesis.yaml", m);
  const Campaign c = simulate(ModelKind::Vjm, m, m.joint_set("thesis"), e, plan, 3);
  const DiagnosisContext ctx{ModelKind::Vjm, &m, m.joint_set("thesis"), &c};

  DiagnoseOptions greedy;
  greedy.lookahead = 1;
  const Diagnosis g = diagnose(ctx, greedy);
  const auto gn = names(g.final_fit());
  EXPECT_TRUE(std::find(gn.begin(), gn.end(), "compliance_scale") != gn.end() ||
              std::find(gn.begin(), gn.end(), "camera_scale") != gn.end())
      << g.verdict.text;

  const Diagnosis d = diagnose(ctx);
  EXPECT_EQ(names(d.final_fit()), (std::vector<std::string>{"j1_rz_all", "j6_tilt_all"})) << d.verdict.text;
  EXPECT_TRUE(d.explained()) << d.verdict.text;
  // p = 1/scale - 1: -0.8 for x5, -0.833 for x6
  for (size_t k = 0; k < d.final_fit().candidates.size(); ++k) {
    const double truth = candidate_library()[d.final_fit().candidates[k]].name == "j1_rz_all" ? -0.8 : 1.0 / 6 - 1;
    EXPECT_NEAR(d.final_fit().params[k], truth, 4 * d.final_fit().sigma[k]) << d.verdict.text;
  }
  EXPECT_LT(d.final_fit().chi2, g.final_fit().chi2);
}

TEST(DiagnosisSelection, LeaveOnePlaneOutRejectsWhatOnlyOnePlaneShows) {
  Effects e;
  e.noise_sigma_m = 10e-6;
  Campaign c = sim(e, "extended", 40);
  soften_one_plane(c, "extended", 1.04);
  DiagnoseOptions nodes_only;
  nodes_only.hold_out_planes = false;
  nodes_only.max_effects = 1;
  const Diagnosis a = diagnose(ctx(c), nodes_only);
  // leave-one-node-out alone accepts a global effect: the other nodes of the soft plane vouch for it
  ASSERT_EQ(a.final_fit().candidates.size(), 1u) << a.verdict.text;
  const Diagnosis b = diagnose(ctx(c));
  // with a whole plane held out the same effect predicts the other planes worse than the nominal model
  EXPECT_TRUE(b.final_fit().candidates.empty()) << b.verdict.text;
  EXPECT_FALSE(b.explained());
  EXPECT_NE(b.verdict.text.find("Not explained by any candidate"), std::string::npos) << b.verdict.text;
  EXPECT_FALSE(b.whiteness.white());
  EXPECT_NE(b.verdict.text.find("plane u2 = 280 mm"), std::string::npos) << b.verdict.text;  // where the structure is left
}

TEST(DiagnosisSelection, OneGaussNewtonStepHoldsOutLikeTheRefit) {
  // The selection's held-out predictions come from one bounded Gauss-Newton step from the full fit; the literal
  // reference refits without each node. Exact for a candidate linear in its parameters, and within a small fraction
  // of sigma for a stiffness (twice as soft: p = 1).
  Effects e;
  e.noise_sigma_m = 10e-6;
  e.joint_scales.push_back({0, 5, -1, 0.5});
  e.base_compliance.diagonal().head<3>() = Vec3(3e-6, 1e-6, 2e-6);
  const Campaign c = sim(e, "thesis", 41);
  const CampaignModel model(ctx(c));
  int n = 0;
  const std::vector<int> nodes = node_groups(model, &n);
  for (const char* name : {"base_compliance", "j1_rz_all"}) {
    std::vector<int> set = {find_candidate(name)};
    if (std::string(name) == "j1_rz_all") set.push_back(find_candidate("base_compliance"));
    const FitResult f = fit_candidates(model, set, {}, {}, false);
    const HeldOut lin = held_out_linear(model, f, nodes, n), ref = held_out_refit(model, f, nodes, n);
    double worst = 0;
    for (size_t i = 0; i < c.measurements.size(); ++i) worst = std::max(worst, (lin.prediction[i] - ref.prediction[i]).norm());
    if (std::string(name) == "base_compliance") {
      EXPECT_LT(worst, 1e-3 * 10e-6) << name;  // exact up to the refit's convergence
    } else {
      EXPECT_LT(worst, 0.05 * 10e-6) << name;
    }
    EXPECT_NEAR(lin.whitened_rms, ref.whitened_rms, 0.01 * ref.whitened_rms) << name;
  }
}

TEST(DiagnosisSelection, TheLinearScreenRanksTheTruthFirst) {
  // On a campaign with one library effect the bounded linear step of every candidate on the nominal model ranks the
  // truth's candidate first, so the few full fits per step include it.
  Effects e;
  e.noise_sigma_m = 10e-6;
  e.joint_scales.push_back({4, 3, 1, 0.9});  // j5 rx of leg 2
  const Campaign c = sim(e, "extended", 42);
  const CampaignModel model(ctx(c));
  const Identifiability a = audit_identifiability(model);
  DiagnoseOptions o;
  o.max_effects = 1;
  o.full_fits = 1;  // only the screen's first choice is fitted in full
  const Diagnosis d = diagnose(model, o);
  ASSERT_EQ(d.final_fit().candidates.size(), 1u) << d.verdict.text;
  EXPECT_EQ(candidate_library()[d.final_fit().candidates[0]].name, "j5_rx_leg2") << d.verdict.text;
}
