// Stage 6c, workspace trend of the final residual: the statistic and the span against a residual built to be a known
// trend, the fitted directions taken out, its level on noise alone against the chi2 distribution, the "not tested"
// state, and what it is for - on the thesis plan a displacement growing with the cube of the load, which the chi2 and
// the one load series cannot tell from base compliance + a per-leg stiffness slope, leaves a trend across the
// workspace, so the verdict is "not explained".
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <random>

#include "fixtures.hpp"
#include "stiffscope/analysis/blindtest.hpp"
#include "stiffscope/analysis/diagnosis.hpp"
#include "stiffscope/analysis/hiphad.hpp"

#include <nlohmann/json.hpp>

using namespace stiffscope::analysis;

namespace {
using stiffscope_test::ctx;
using stiffscope_test::sim;
using stiffscope_test::candidate_indices;
using stiffscope_test::noise_free_campaign;
using stiffscope_test::with_sigma_10um;
using stiffscope_test::noisy_cubic_campaign;
using stiffscope_test::with_cubic_response;
}  // namespace

// The thesis plan's 27-node classes are +u1, +u2 and -u3 at 6.867 N (the centre's other levels are one node each).
// A residual that is exactly an offset + gradient in one class and component, with nothing fitted, lies wholly in
// the basis: T is its whole chi2, sum (r / sigma)^2, and the span is the gradient times the class's extent.
TEST(DiagnosisTrend, AKnownTrendGivesItsChi2AndItsSpan) {
  Campaign c = noise_free_campaign("thesis");
  const CampaignModel model0(ctx(c));
  const double g = 500e-6;  // m per m of u3: 60 um across the grid's 120 mm
  double chi2 = 0, lo = 1e9, hi = -1e9;
  for (size_t i = 0; i < c.measurements.size(); ++i) {
    Measurement& x = c.measurements[i];
    if (x.direction != "+u2" || std::abs(x.load_level_n - 6.867) > 1e-6) continue;
    const double r = 5e-6 + g * (x.node_m.z() - 0.22);
    x.displacement_m.y() += r;
    chi2 += r * r / 1e-10;
    lo = std::min(lo, r), hi = std::max(hi, r);
  }
  const CampaignModel model(ctx(c));
  const WorkspaceTrend t = workspace_trend(model, {}, {}, 0.001);
  EXPECT_EQ(t.classes, 3);
  EXPECT_EQ(t.test.n, 36);  // 3 classes x 3 axes x 4 directions
  EXPECT_NEAR(t.test.statistic, chi2, 1e-9 * chi2);
  EXPECT_EQ(t.state, TrendState::TrendLeft) << t.explanation;  // chi2 169 on 36 dof
  EXPECT_EQ(t.largest.where, "u2 displacement, load +u2 6.867 N");
  EXPECT_EQ(t.largest.nodes, 27);
  EXPECT_NEAR(t.largest.span_m, hi - lo, 1e-12);
  EXPECT_NEAR(t.largest.span_m, g * 0.12, 1e-12);
  EXPECT_NE(t.finding.find("60 um across its 27 nodes"), std::string::npos) << t.finding;
}

// Whatever the fitted effects can produce is not a trend left: a base spring and a joint 20 % softer from the twin,
// fitted as base compliance and that joint's stiffness, leave T at rounding level. The basis loses the two fitted
// directions that lie in it (base compliance along u1 and u2 is an offset of the +u1 and +u2 classes; along u3 it
// also moves the centre series, outside the basis, and the joint's pattern is not linear over the workspace).
TEST(DiagnosisTrend, TheFittedDirectionsAreTakenOut) {
  Effects e;
  e.noise_sigma_m = 0;
  e.base_compliance.diagonal().head<3>() = Vec3(3e-6, 1e-6, 2e-6);
  e.joint_scales.push_back({5, 0, -1, 0.8});  // j6 rx on every leg
  const Campaign c = with_sigma_10um(sim(e, "thesis", 0));
  const CampaignModel model(ctx(c));
  const WorkspaceTrend before = workspace_trend(model, {}, {}, 0.001);
  EXPECT_EQ(before.state, TrendState::TrendLeft);
  const std::vector<int> set = candidate_indices({"base_compliance", "j6_rx_all"});
  const FitResult f = fit_candidates(model, set, {}, {}, false);
  ASSERT_LT(f.chi2, 1e-6);
  const WorkspaceTrend after = workspace_trend(model, f.candidates, f.params, 0.001);
  EXPECT_EQ(after.test.n, 34);
  EXPECT_LT(after.test.statistic, 1e-6);
  EXPECT_EQ(after.state, TrendState::NoTrend);
  std::printf("nominal trend chi2 %.1f on %d dof; after the fit %.2e on %d\n", before.test.statistic, before.test.n,
              after.test.statistic, after.test.n);
}

// Noise alone, with and without a fitted effect: T / dof has mean 1 and variance 2 / dof (chi2 with rank-many dof),
// and the test fails at its level, over 300 draws on the thesis plan and 100 on the extended one.
TEST(DiagnosisTrend, OnNoiseAloneTheTestIsAtItsLevel) {
  for (const std::string plan_name : {"thesis", "extended"}) {
    const Campaign base = noise_free_campaign(plan_name);
    const CampaignModel model0(ctx(base));
    const int draws = plan_name == "thesis" ? 300 : 100;
    std::mt19937_64 rng(23);
    double mean = 0;
    int failed = 0, dof = 0;
    const std::vector<int> set = candidate_indices({"base_compliance"});
    for (int t = 0; t < draws; ++t) {
      const Campaign c = noisy_campaign(base, model0.nominal(), 10e-6, rng);
      const CampaignModel m(ctx(c));
      const bool fit = t % 2 == 1;
      const FitResult f = fit ? fit_candidates(m, set, {}, {}, false) : FitResult{};
      const WorkspaceTrend w = workspace_trend(m, fit ? f.candidates : std::vector<int>{}, fit ? f.params : std::vector<double>{}, 0.01);
      if (!fit) dof = w.test.n;
      mean += w.test.statistic / w.test.n;
      failed += w.failed();
    }
    mean /= draws;
    std::printf("%s plan, noise alone: mean T/dof %.4f (%d dof), failed at 1 %%: %d of %d\n", plan_name.c_str(), mean, dof, failed, draws);
    EXPECT_NEAR(mean, 1, 4 * std::sqrt(2.0 / dof / draws));
    EXPECT_LE(failed, draws == 300 ? 9 : 5);  // 1 %: 3 and 1 expected
  }
}

// Fewer than eight nodes per load direction and level (the thesis's centre series alone): nothing to test, and a
// diagnosis of such a campaign does not fail on it.
TEST(DiagnosisTrend, FewerThanEightNodesPerClassIsNotTested) {
  Campaign c = noise_free_campaign("thesis");
  std::erase_if(c.measurements, [](const Measurement& x) { return (x.node_m - Vec3(0.22, 0.22, 0.22)).norm() > 1e-9; });
  ASSERT_EQ(c.measurements.size(), 6u);
  const CampaignModel model(ctx(c));
  const WorkspaceTrend t = workspace_trend(model, {}, {}, 0.001);
  EXPECT_EQ(t.state, TrendState::NotTested);
  EXPECT_EQ(t.classes, 0);
  EXPECT_NE(t.explanation.find("not tested"), std::string::npos);
}

// What it is for (blind test seed 7, thesis plan, trials 39, 154 and 194): a displacement growing with the cube of the
// load, 1.5-2.3 sigma rms, that base compliance + leg 1's j6 stiffness slope absorb with chi2/dof 1.03-1.32, inside
// the chi2 margin, and whose curvature the plan's one load series sees at z ~ 1. Noise-free at 2 sigma, what that
// account leaves lies wholly in the trend basis (34 dof), so the trend test sees it with a power near 1, while the
// chi2 over 248 dof mostly does not. Diagnosed on 4 noise draws: not explained, by the trend, with the verdict saying so
// and, with the design help, asking first for more load levels.
TEST(DiagnosisTrend, ACubicResponseThesisPlanAccountsAbsorbLeavesATrend) {
  const Campaign base = noise_free_campaign("thesis");
  const std::vector<Vec3> nominal = CampaignModel(ctx(base)).nominal();
  {
    const Campaign c = with_cubic_response(base, 2.0);
    const CampaignModel model(ctx(c));
    const FitResult f = fit_candidates(model, candidate_indices({"base_compliance", "j6_tilt_slope_leg1"}), {}, {}, false);
    const WorkspaceTrend t = workspace_trend(model, f.candidates, f.params, 0.001);
    std::printf("noise-free cubic 2 sigma: chi2 %.1f of the fit, trend %.1f on %d dof\n", f.chi2, t.test.statistic, t.test.n);
    EXPECT_NEAR(t.test.statistic, f.chi2, 0.01 * f.chi2);  // all of it is a trend
    EXPECT_EQ(t.test.n, 34);
    EXPECT_GT(t.test.statistic, 60);  // non-centrality: power > 0.95 at 0.001 on 34 dof
  }
  int chi2_alone_explained = 0;
  for (const uint64_t seed : {39u, 154u, 194u, 7u}) {
    const Campaign c = noisy_cubic_campaign(base, nominal, 2.0, seed);
    const Diagnosis d = diagnose(ctx(c));
    std::printf("cubic 2 sigma, seed %d: chi2/dof %.3f (%s by chi2), %s\n", static_cast<int>(seed), d.result.reduced_chi2,
                d.result.chi2_consistent ? "explained" : "not explained", d.trend.finding.c_str());
    chi2_alone_explained += d.result.chi2_consistent && !d.linearity.failed();
    EXPECT_TRUE(d.trend.failed()) << d.trend.explanation;
    EXPECT_FALSE(d.explained()) << d.verdict.text;
    EXPECT_EQ(d.verdict.state, VerdictState::NotExplained);
    EXPECT_NE(d.verdict.text.find("changes across the workspace"), std::string::npos) << d.verdict.text;
    const nlohmann::json j = nlohmann::json::parse(diagnosis_to_json(CampaignModel(ctx(c)), d));
    EXPECT_EQ(j.at("workspace_trend").at("state"), "trend left");
    EXPECT_NEAR(j.at("workspace_trend").at("test").at("statistic").get<double>(), d.trend.test.statistic, 1e-9);
    EXPECT_EQ(j.at("explained"), false);
  }
  EXPECT_GE(chi2_alone_explained, 2);  // without this stage, most of them would have been "explained"
  // With the design help, the first thing to measure is what would tell a load non-linearity from an effect varying
  // across the workspace: more load levels (this plan cannot see a curvature).
  const Campaign c = noisy_cubic_campaign(base, nominal, 2.0, 39);
  DiagnoseOptions opt;
  opt.design = true;
  const Diagnosis d = diagnose(ctx(c), opt);
  ASSERT_TRUE(d.trend.failed());
  ASSERT_FALSE(d.verdict.next_measurements.empty());
  EXPECT_NE(d.verdict.next_measurements[0].find("not linear in the load"), std::string::npos) << d.verdict.next_measurements[0];
}
