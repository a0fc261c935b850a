// Stage 4, selection: look-ahead against two joint errors that greedy selection mistakes for a scale, the
// leave-one-plane-out rule, and the linear screen and held-out step against their literal references.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <random>
#include <stdexcept>
#include <string>

#include "fixtures.hpp"
#include "stiffscope/analysis/blindtest.hpp"
#include "stiffscope/analysis/diagnosis.hpp"
#include "stiffscope/analysis/hiphad.hpp"

using namespace stiffscope::analysis;

namespace {
using stiffscope_test::ctx;
using stiffscope_test::has;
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

namespace {
// A campaign of the extended plan whose truth is `set` with `params` (the candidates' own parameters, predicted by the
// campaign model on the nominal plan) plus 10 um of noise.
Campaign campaign_of(const std::vector<std::string>& set, const std::vector<double>& params, uint64_t seed,
                     const std::string& plan_name = "extended") {
  Effects none;
  none.noise_sigma_m = 10e-6;
  const Campaign base = sim(none, plan_name, 0);
  const CampaignModel model(ctx(base));
  std::mt19937_64 rng(seed);
  return noisy_campaign(base, model.predict(stiffscope_test::candidate_indices(set), params.data()), 10e-6, rng);
}
}  // namespace

// Two effects of ~3.8 sigma each, a whole-device compliance change and j5 ry on every leg: the best single choice is
// j5 rx+ry, the pair's first member comes tenth of twelve full fits. With the look-ahead over the best three only
// (the setting before), the selection locked in the base rotation and a link's bending and left the campaign
// unexplained (blind test seed 7, trial 120); every fully fitted first choice is a head now.
TEST(DiagnosisSelection, LookAheadOverEveryFullyFittedFirstChoiceFindsAScaleAndOneJointAxis) {
  const Campaign c = campaign_of({"compliance_scale", "j5_ry_all"}, {0.0193, 0.0752}, 120);
  const Diagnosis d = diagnose(ctx(c));
  const auto n = names(d.final_fit());
  ASSERT_EQ(n.size(), 2u) << d.verdict.text;
  EXPECT_TRUE(has(n, "j5_ry_all")) << d.verdict.text;
  EXPECT_TRUE(has(n, "compliance_scale") || has(n, "camera_scale")) << d.verdict.text;  // exact equivalents on every plan
  EXPECT_TRUE(d.explained()) << d.verdict.text;
}

// The look-ahead's pick is refused by a held-out test while the best single choice passes them: the selection goes on
// with the best single choice instead of stopping with nothing (blind test seed 7, trials 14 and 32, where the
// larger look-ahead had picked a head that the leave-one-out tests refused).
TEST(DiagnosisSelection, AHeadTheHeldOutTestsRefuseDoesNotEndTheSelection) {
  struct Case {
    std::vector<std::string> set;
    std::vector<double> params;
    uint64_t seed;
  };
  const std::vector<Case> cases = {{{"j1_rz_slope_all", "clearance"}, {-0.223, 1.788, 1.726, 1.950}, 14},
                                   {{"j6_tilt_all", "j6_tilt_slope_leg2"}, {0.0344, -0.191}, 32}};
  for (const Case& k : cases) {
    const Diagnosis d = diagnose(ctx(campaign_of(k.set, k.params, k.seed)));
    std::vector<std::string> truth = k.set;
    std::sort(truth.begin(), truth.end());
    EXPECT_EQ(names(d.final_fit()), truth) << d.verdict.text;
    EXPECT_TRUE(d.explained()) << d.verdict.text;
  }
}

// The best full fit is refused by leave-one-plane-out; the next one passes every test and is the truth: the selection
// takes it instead of stopping (blind test seed 7, trial 159: a camera scale of 0.5 % and the dead zone of leg 2's
// braked actuator, where after the wrist clearance the best next choice was leg 2's j1 stiffness, which only fits
// two of the three u2 planes).
TEST(DiagnosisSelection, AChoiceTheHeldOutTestsRefuseGivesWayToTheNextThatPasses) {
  int found = 0, refused_then_found = 0;
  const int draws = 12;
  for (uint64_t seed = 13; seed < 13 + draws; ++seed) {
    const Diagnosis d = diagnose(ctx(campaign_of({"camera_scale", "backlash_j1_leg2"}, {0.00512, 0.998}, seed)));
    const auto n = names(d.final_fit());
    const bool ok = n.size() == 2 && has(n, "backlash_j1_leg2") && (has(n, "camera_scale") || has(n, "compliance_scale")) &&
                    d.explained();
    found += ok;
    std::string refusals;
    for (const auto& s : d.selection.steps) {
      for (const auto& r : s.refused) refusals += " " + r;
      if (!s.refused.empty()) refusals += " refused, then " + s.added + ";";
      refused_then_found += ok && !s.refused.empty();
    }
    std::printf("seed %2d: %s%s\n", static_cast<int>(seed), ok ? "found" : "missed", refusals.c_str());
  }
  std::printf("found in %d of %d noise draws\n", found, draws);
  EXPECT_GE(found, draws - 2);       // a 1.05 sigma truth: the odd draw is missed (11 of 12 here, 10 before the rule)
  EXPECT_GT(refused_then_found, 0);  // the case the rule is for occurred; before it, the selection stopped there
}

// A near twin (principal cosine 0.996 on the thesis plan) fits 4.5 better in BIC with a link's axial stiffness at 0.053
// of its device-file value, which no aluminium link has (plausible: 0.8 to 1.25); the truth, the base bracket's
// bending stiffness at 0.42 (plausible 0.2 to 5: a clamp), is taken instead (blind test seed 7, thesis plan, trial 5).
TEST(DiagnosisSelection, APlausibleAccountWithinTenInBicGoesBeforeAnImplausibleOne) {
  int data_prefer_the_twin = 0;
  for (uint64_t seed = 1; seed <= 12; ++seed) {
    const Campaign c = campaign_of({"Wb1_EIy_all"}, {1.3906}, seed, "thesis");
    const CampaignModel model(ctx(c));
    const FitResult twin = fit_candidates(model, {find_candidate("l11_EA_all")}, {}, {}, false);
    const FitResult truth = fit_candidates(model, {find_candidate("Wb1_EIy_all")}, {}, {}, false);
    EXPECT_GT(twin.params[0], 1);  // stiffness x 1/(1+p) < 0.5: far outside its plausible range
    if (!(twin.bic < truth.bic)) continue;  // the data themselves prefer the truth: nothing to show
    ++data_prefer_the_twin;
    std::printf("seed %d: BIC l11_EA_all %.2f (p = %.2f) against Wb1_EIy_all %.2f (p = %.3f)\n", static_cast<int>(seed), twin.bic,
                twin.params[0], truth.bic, truth.params[0]);
    ASSERT_LT(truth.bic - twin.bic, 10);
    const Diagnosis d = diagnose(model);
    EXPECT_EQ(names(d.final_fit()), (std::vector<std::string>{"Wb1_EIy_all"})) << d.verdict.text;
    EXPECT_TRUE(d.explained()) << d.verdict.text;
  }
  EXPECT_GT(data_prefer_the_twin, 0);  // the case the rule is for occurred
}

// The look-elsewhere correction of the threshold (SelectionOptions::threshold_pool): 2 ln(pool / 31) on top of the
// threshold for pools over 31 candidates, none below; and what it is for: over N noise-only candidates the largest
// chi2 drop grows like 2 ln N, so the same threshold on a 3x larger pool accepts noise about 3x as often.
TEST(DiagnosisSelection, TheThresholdGrowsWithThePoolAsTheLargestNoiseDropDoes) {
  SelectionOptions o;
  EXPECT_DOUBLE_EQ(bic_threshold_for_pool(o, 10), 10);
  EXPECT_DOUBLE_EQ(bic_threshold_for_pool(o, 31), 10);
  EXPECT_NEAR(bic_threshold_for_pool(o, 93), 10 + 2 * std::log(3.0), 1e-12);
  o.threshold_pool = 0;
  EXPECT_DOUBLE_EQ(bic_threshold_for_pool(o, 93), 10);
  {  // the diagnosis JSON states the pool the selection used, not a number of its own
    Effects e;
    e.noise_sigma_m = 10e-6;
    const Campaign c = sim(e, "thesis", 3);
    Diagnosis d = diagnose(ctx(c));
    EXPECT_EQ(d.selection.threshold_pool, SelectionOptions{}.threshold_pool);
    d.selection.threshold_pool = 50;
    const std::string j = diagnosis_to_json(ctx(c), d);
    EXPECT_NE(j.find("2 ln(pool / 50) for a pool of more than 50 candidates"), std::string::npos);
  }
  // The tail it compensates: P(max of N chi2_1 draws > 16.9 + 2 ln(N / 31)) stays near N x P(chi2_1 > x) for
  // N = 31 and 93, counted over Monte Carlo draws.
  std::mt19937_64 rng(5);
  std::normal_distribution<double> n01(0, 1);
  auto rate = [&](int N, double x) {
    int hits = 0;
    const int trials = 40000;
    for (int t = 0; t < trials; ++t) {
      double mx = 0;
      for (int k = 0; k < N; ++k) mx = std::max(mx, std::pow(n01(rng), 2));
      hits += mx > x;
    }
    return static_cast<double>(hits) / trials;
  };
  const double x31 = 9.0, x93 = 9.0 + 2 * std::log(3.0);
  const double r31 = rate(31, x31), r93_same = rate(93, x31), r93 = rate(93, x93);
  std::printf("P(max chi2 drop > threshold): 31 candidates %.4f; 93 candidates, same threshold %.4f, raised %.4f\n", r31, r93_same, r93);
  EXPECT_GT(r93_same, 2.2 * r31);         // a 3x larger pool, the same threshold: about 3x the false acceptances
  EXPECT_NEAR(r93, r31, 0.35 * r31);     // raised by 2 ln 3: about the same again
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

// Four effects, the demo's three (j1 rz x5 and the j6 tilts x6 on every leg, a 30 um clearance) and a 0.3 N joint
// friction, on a short plan with loading/unloading series and the camera chain's 1 um noise: a global compliance
// scale then fits best alone and, with j5's tilts to undo it, also best of all pairs, so a one-step look-ahead locks
// it in (chi2 about 10,000 on 252 residuals; the same on the demo's images: `stiffscope demo --quick` with these effects and
// plan). Continuing each first choice greedily to the depth left finds the four.
TEST(DiagnosisSelection, ADeeperLookAheadFindsFourEffectsWhereAScaleMimicsTwoJoints) {
  const DeviceModel& m = dev();
  const std::string plan_file = testing::TempDir() + "stiffscope_quick_hysteresis.yaml";
  {
    std::FILE* f = std::fopen(plan_file.c_str(), "w");
    ASSERT_NE(f, nullptr);
    std::fputs("name: quick-hysteresis\nrepetitions: 1\nseries:\n"
               "  - nodes: [[200, 200, 200], [240, 200, 200], [200, 240, 200], [200, 200, 240], [240, 240, 240],\n"
               "            [220, 220, 220], [220, 200, 240], [200, 240, 240]]\n"
               "    directions: [+u1, +u2, -u3]\n    loads_n: [6.867]\n"
               "  - nodes: [[200, 200, 200], [240, 240, 240], [200, 240, 220], [240, 200, 220]]\n"
               "    directions: [+u1, +u2, -u3]\n    loads_n: [2.453, 4.905, 7.358]\n    unloading: true\n",
               f);
    std::fclose(f);
  }
  const Plan plan = load_plan(plan_file, m);
  Effects e;
  e.joint_scales.push_back({0, 5, -1, 5.0});  // j1 rz x5
  e.joint_scales.push_back({5, 3, -1, 6.0});  // j6 rx x6
  e.joint_scales.push_back({5, 4, -1, 6.0});  // j6 ry x6
  e.clearance_m = Vec3::Constant(30e-6);
  e.friction_n = Vec3::Constant(0.3);
  e.noise_sigma_m = 1e-6;
  const Campaign c = simulate(ModelKind::Vjm, m, m.joint_set("thesis"), e, plan, 11);
  const DiagnosisContext cx{ModelKind::Vjm, &m, m.joint_set("thesis"), &c};

  DiagnoseOptions one_step;
  one_step.max_effects = 4;
  one_step.lookahead_depth = 1;
  const Diagnosis g = diagnose(cx, one_step);
  EXPECT_TRUE(has(names(g.final_fit()), "compliance_scale") || has(names(g.final_fit()), "camera_scale")) << g.verdict.text;
  EXPECT_FALSE(g.explained()) << g.verdict.text;

  DiagnoseOptions o;
  o.max_effects = 4;
  const Diagnosis d = diagnose(cx, o);
  EXPECT_EQ(names(d.final_fit()), (std::vector<std::string>{"clearance", "friction", "j1_rz_all", "j6_tilt_all"})) << d.verdict.text;
  EXPECT_TRUE(d.explained()) << d.verdict.text;
  // The truth in the candidates' own parameters: p = 1/scale - 1 for the joints, the friction in N.
  int o0 = 0;
  for (int ci : d.final_fit().candidates) {
    const Candidate& cand = candidate_library()[ci];
    std::vector<double> truth;
    if (cand.name == "j1_rz_all") truth = {1.0 / 5 - 1};
    if (cand.name == "j6_tilt_all") truth = {1.0 / 6 - 1};
    if (cand.name == "friction") truth = {30, 30, 30};  // in units of 0.01 N
    for (size_t k = 0; k < truth.size(); ++k)
      EXPECT_NEAR(d.final_fit().params[o0 + k], truth[k], 4 * d.final_fit().sigma[o0 + k]) << cand.name << " " << d.verdict.text;
    o0 += cand.nparams();
  }
  EXPECT_LT(10 * d.final_fit().chi2, g.final_fit().chi2);  // 246 against 10,191 (seed 11)
}

TEST(DiagnoseOptions, CheckNamesTheFieldItRefuses) {
  EXPECT_NO_THROW(DiagnoseOptions{}.check());
  auto refused = [](auto set, const std::string& field) {
    DiagnoseOptions o;
    set(o);
    try {
      o.check();
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find(field), std::string::npos) << e.what();
      return;
    }
    ADD_FAILURE() << field << " was not refused";
  };
  refused([](DiagnoseOptions& o) { o.lookahead_depth = 0; }, "lookahead_depth");
  refused([](DiagnoseOptions& o) { o.lookahead_depth = 11; }, "lookahead_depth");
  refused([](DiagnoseOptions& o) { o.lookahead = 0; }, "lookahead");
  refused([](DiagnoseOptions& o) { o.max_effects = 11; }, "max_effects");
  refused([](DiagnoseOptions& o) { o.trend_alpha = 1; }, "trend_alpha");
  refused([](DiagnoseOptions& o) { o.linearity_alpha = 0; }, "linearity_alpha");
  refused([](DiagnoseOptions& o) { o.bic_threshold = std::nan(""); }, "bic_threshold");
}

TEST(SelectionOptions, CheckNamesTheFieldItRefusesAndTheSelectionChecksFirst) {
  EXPECT_NO_THROW(SelectionOptions{}.check());
  Effects e;
  e.noise_sigma_m = 10e-6;
  const Campaign c = sim(e, "thesis", 3);
  const DiagnosisContext x = ctx(c);
  const CampaignModel model(x);
  auto refused = [&](auto set, const std::string& field) {
    SelectionOptions o;
    set(o);
    for (int via_selection = 0; via_selection < 2; ++via_selection) {
      try {
        if (via_selection) select_effects(model, Identifiability{}, {}, o);
        else o.check();
      } catch (const std::invalid_argument& err) {
        const std::string w = err.what();
        EXPECT_EQ(w.find(field), 0u) << w;  // one sentence that starts with the field's name
        EXPECT_EQ(w.find(". "), std::string::npos) << w;
        continue;
      }
      ADD_FAILURE() << field << " was not refused" << (via_selection ? " by select_effects" : "");
    }
  };
  refused([](SelectionOptions& o) { o.max_effects = -1; }, "max_effects");
  refused([](SelectionOptions& o) { o.max_effects = 11; }, "max_effects");
  refused([](SelectionOptions& o) { o.bic_threshold = -1; }, "bic_threshold");
  refused([](SelectionOptions& o) { o.bic_threshold = std::nan(""); }, "bic_threshold");
  refused([](SelectionOptions& o) { o.threshold_pool = -1; }, "threshold_pool");
  refused([](SelectionOptions& o) { o.lookahead = 0; }, "lookahead");
  refused([](SelectionOptions& o) { o.lookahead_chi2 = std::nan(""); }, "lookahead_chi2");
  refused([](SelectionOptions& o) { o.lookahead_chi2 = -1; }, "lookahead_chi2");
  refused([](SelectionOptions& o) { o.lookahead_depth = 0; }, "lookahead_depth");
  refused([](SelectionOptions& o) { o.full_fits = 0; }, "full_fits");
  // DiagnoseOptions refuses the same fields with the same sentence (its check is the selection's).
  DiagnoseOptions d;
  d.lookahead_chi2 = -1;
  EXPECT_THROW(d.check(), std::invalid_argument);
}
