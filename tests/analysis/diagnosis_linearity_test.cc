// Stage 6b, load linearity of the final residual: the per-series curvature against its two-level closed form, the
// invariance to any linear compliance, its level on noise alone, the "not tested" state, and what it is for - a
// response growing with the cube of the load that the library absorbs as linear effects is "not explained".
#include <gtest/gtest.h>

#include <cmath>
#include <array>
#include <cstdio>
#include <map>
#include <random>

#include "fixtures.hpp"
#include "stiffscope/analysis/blindtest.hpp"
#include "stiffscope/analysis/diagnosis.hpp"
#include "stiffscope/analysis/hiphad.hpp"
#include "stiffscope/analysis/statistics.hpp"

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

// On the extended plan every node and direction has the levels 3.434 and 6.867 N (+u1, +u2, -u3 a second 6.867 N
// capture, the centre's -u3 four more levels). A residual of exactly gamma_true f (f / f_top)^2 along the load gives gamma_true; its sigma equals
// the closed form built here from the two-level contrast, series by series, without the stage's least squares.
TEST(DiagnosisLinearity, TheCurvatureOfAKnownResidualAndItsSigmaMatchTheClosedForm) {
  const Campaign base = noise_free_campaign("extended");
  const double gamma_true = 2.5e-6;  // m/N
  Campaign c = base;
  for (auto& x : c.measurements) {
    if (x.load_level_n <= 0) continue;
    const auto [axis, sign] = parse_direction(x.direction);
    const double f = x.load_level_n, f_top = 6.867;
    // the centre series tops out at 6.867 N too, so one f_top serves every series
    x.displacement_m[axis] += sign * (gamma_true * f * (f / f_top) * (f / f_top) + 1e-6 * f);  // + a linear part
  }
  const CampaignModel model(ctx(c));
  const LoadLinearity l = load_linearity(model, model.nominal(), 0.001);
  ASSERT_EQ(l.tests.size(), 2u);
  EXPECT_NEAR(l.pooled_gamma_m_per_n, gamma_true, 1e-9 * gamma_true);
  // closed form: weighted least squares of r = beta f + gamma h is, per series, the information of gamma after beta
  // is profiled out: I = sum w h^2 - (sum w f h)^2 / sum w f^2; pooled sigma = 1 / sqrt(sum over series of I)
  std::map<std::string, std::array<double, 3>> acc;  // key: node + direction
  for (const auto& x : c.measurements) {
    if (x.load_level_n <= 0) continue;
    const int axis = parse_direction(x.direction).first;
    const double f = x.load_level_n, h = f * std::pow(f / 6.867, 2), w = 1 / x.covariance(axis, axis);
    auto& a = acc[std::to_string(x.node_m.x()) + std::to_string(x.node_m.y()) + std::to_string(x.node_m.z()) + x.direction];
    a[0] += w * f * f, a[1] += w * f * h, a[2] += w * h * h;
  }
  double info = 0;
  int series = 0;
  for (const auto& [k, a] : acc) {
    const double i = a[2] - a[1] * a[1] / a[0];
    if (i > 1e-9 * a[2]) info += i, ++series;  // one level: no information
  }
  EXPECT_EQ(l.series, series);
  EXPECT_EQ(series, 27 * 6);  // every node and direction (the centre's load series joins its node's -u3)
  EXPECT_NEAR(l.pooled_sigma_m_per_n, 1 / std::sqrt(info), 1e-9 / std::sqrt(info));
  EXPECT_TRUE(l.failed());
  EXPECT_NEAR(l.tests[0].z, gamma_true * std::sqrt(info), 1e-6);
  EXPECT_GT(l.tests[0].z, 3.5);  // 17 um more at 6.867 N than linear, against 10 um per capture
  EXPECT_NE(l.explanation.find("softening"), std::string::npos) << l.explanation;
}

// Any compliance change that is linear in the load - here a joint 30 % softer, a base spring and a camera scale, as
// the twin gives them, not as a candidate predicts them - leaves no curvature at all: it lies in the beta term.
TEST(DiagnosisLinearity, ALinearComplianceChangeLeavesNoCurvature) {
  Effects e;
  e.noise_sigma_m = 0;
  e.joint_scales.push_back({5, 3, -1, 0.7});
  e.base_compliance.diagonal().head<3>() = Vec3(3e-6, 1e-6, 2e-6);
  e.camera_scale = 1.004;
  const Campaign c = with_sigma_10um(sim(e, "extended", 0));
  const CampaignModel model(ctx(c));
  const LoadLinearity l = load_linearity(model, model.nominal(), 0.001);
  EXPECT_EQ(l.state, LinearityState::AsModelled) << l.explanation;
  EXPECT_LT(std::abs(l.pooled_gamma_m_per_n), 1e-9 * 1e-6);  // the effects are ~1e-6 m/N
}

// Noise alone: the pooled z is standard normal and the chi2 test's statistic has its dof as mean, over 300 noise
// draws (no fit needed: the residual against the nominal model of a null campaign is the noise).
TEST(DiagnosisLinearity, OnNoiseAloneTheTestsAreAtTheirLevel) {
  const Campaign base = noise_free_campaign("extended");
  const CampaignModel model0(ctx(base));
  std::mt19937_64 rng(11);
  double z2 = 0, chi2_over_dof = 0;
  int beyond = 0, failed = 0;
  const int draws = 300;
  for (int t = 0; t < draws; ++t) {
    const Campaign c = noisy_campaign(base, model0.nominal(), 10e-6, rng);
    const CampaignModel m(ctx(c));
    const LoadLinearity l = load_linearity(m, m.nominal(), 0.01);
    z2 += l.tests[0].z * l.tests[0].z;
    beyond += std::abs(l.tests[0].z) > 1.96;
    chi2_over_dof += l.tests[1].statistic / l.tests[1].expected;
    failed += l.failed();
  }
  std::printf("noise alone: mean z^2 %.3f, |z| > 1.96 in %d of %d, mean chi2/dof %.4f, failed at 1 %%: %d\n", z2 / draws, beyond,
              draws, chi2_over_dof / draws, failed);
  EXPECT_NEAR(z2 / draws, 1, 4 * std::sqrt(2.0 / draws));
  EXPECT_LE(beyond, 28);  // 5 % of 300 is 15, sd 3.8
  EXPECT_NEAR(chi2_over_dof / draws, 1, 4 * std::sqrt(2.0 / 163) / std::sqrt(draws));
  EXPECT_LE(failed, 9);  // family-wise 1 %: 3 expected
}

// One load level per node and direction (the thesis plan without its centre series): nothing to test.
TEST(DiagnosisLinearity, OneLevelPerSeriesIsNotTested) {
  Campaign c = noise_free_campaign("thesis");
  std::erase_if(c.measurements, [](const Measurement& x) { return std::abs(x.load_level_n - 6.867) > 1e-6; });
  const CampaignModel model(ctx(c));
  const LoadLinearity l = load_linearity(model, model.nominal(), 0.001);
  EXPECT_EQ(l.state, LinearityState::NotTested);
  EXPECT_EQ(l.series, 0);
  EXPECT_NE(l.explanation.find("not tested"), std::string::npos);
}

// What it is for (blind test seed 7, trials 69 and 126): a displacement growing with the cube of the load, 1.1 and 0.7
// sigma rms over the campaign, that the library absorbs as base compliance + a j6 stiffness slope with chi2/dof near 1.
// The load dependence left gives it away, so the verdict is "not explained" and says what is wrong and what to
// measure; a library effect that is not linear in the load (a clearance), fitted, leaves nothing.
TEST(DiagnosisLinearity, ACubicResponseTheLibraryAbsorbsIsNotExplained) {
  const Campaign base = noise_free_campaign("extended");
  const std::vector<Vec3> nominal = CampaignModel(ctx(base)).nominal();
  int chi2_alone_explained = 0;
  for (const double mag : {1.1, 0.7})
    for (const uint64_t seed : {69u, 126u}) {
      const Campaign c = noisy_cubic_campaign(base, nominal, mag, seed);
      const Diagnosis d = diagnose(ctx(c));
      std::printf("cubic %.1f sigma, seed %d: chi2/dof %.3f (chi2 alone: %s), pooled curvature z %.2f, found %zu effects\n", mag,
                  static_cast<int>(seed), d.result.reduced_chi2, d.result.chi2_consistent ? "explained" : "not explained",
                  d.linearity.tests.empty() ? 0.0 : d.linearity.tests[0].z, d.final_fit().candidates.size());
      chi2_alone_explained += d.result.chi2_consistent && !d.final_fit().candidates.empty();
      EXPECT_TRUE(d.linearity.failed()) << d.linearity.explanation;
      EXPECT_GT(d.linearity.tests[0].z, 4) << d.linearity.explanation;  // softening (the test needs |z| > 3.5)
      EXPECT_FALSE(d.explained()) << d.verdict.text;
      EXPECT_EQ(d.verdict.state, VerdictState::NotExplained);
      EXPECT_NE(d.verdict.text.find("not linear in the load"), std::string::npos) << d.verdict.text;
      EXPECT_NE(d.verdict.text.find("softening"), std::string::npos) << d.verdict.text;
      ASSERT_FALSE(d.verdict.next_measurements.empty());
      EXPECT_NE(d.verdict.next_measurements[0].find("load levels"), std::string::npos) << d.verdict.next_measurements[0];
      // the JSON holds the stage and both halves of "explained"
      const nlohmann::json j = nlohmann::json::parse(diagnosis_to_json(CampaignModel(ctx(c)), d));
      EXPECT_EQ(j.at("load_linearity").at("state"), "not as modelled");
      EXPECT_EQ(j.at("load_linearity").at("series"), 162);
      EXPECT_NEAR(j.at("load_linearity").at("tests")[0].at("z").get<double>(), d.linearity.tests[0].z, 1e-12);
      EXPECT_EQ(j.at("explained"), false);
      EXPECT_EQ(j.at("chi2_consistent"), d.result.chi2_consistent);
      EXPECT_EQ(j.at("verdict").at("state"), "not explained");
    }
  EXPECT_GE(chi2_alone_explained, 2);  // without this stage, library effects would have "explained" these
  Effects e;
  e.noise_sigma_m = 10e-6;
  e.clearance_m = Vec3(15e-6, 10e-6, 12e-6);
  const Diagnosis d = diagnose(ctx(sim(e, "extended", 69)));
  EXPECT_EQ(d.linearity.state, LinearityState::AsModelled) << d.linearity.explanation;
  EXPECT_TRUE(d.explained()) << d.verdict.text;
}

// Why chi2 and the load curvature alone leave many out-of-library truths of the thesis plan "explained" (0.833 against
// the first edition's 0.900, blind test seed 7, before stage 6c): at one load level a displacement growing with the
// cube of the load is a linear compliance that varies across the workspace, and the second edition's library, which
// has joint stiffness slopes per leg (issue 11), holds an account of it. Noise-free, at 2 sigma rms, base compliance
// + leg 1's j6 stiffness slope leave a non-centrality lambda (the chi2 the shape adds) inside the verdict's chi2
// margin 4 sqrt(2 dof), so most noisy campaigns pass the chi2; base compliance alone, or with a j6 slope shared by
// the legs, leaves lambda above it. The plan's one load series sees the curvature at z = 1.2 whatever is fitted. On
// the extended plan the same shape's curvature is z > 10. What tells the account apart on the thesis plan is where
// that lambda lies, a trend across the workspace (stage 6c, DiagnosisTrend.ACubicResponseThesisPlanAccountsAbsorbLeavesATrend).
TEST(DiagnosisLinearity, OnTheThesisPlanChi2AndCurvatureCannotTellACubicResponseFromAPerLegSlope) {
  for (const std::string plan_name : {"thesis", "extended"}) {
    const Campaign c = with_cubic_response(noise_free_campaign(plan_name), 2.0);
    const CampaignModel model(ctx(c));
    const int dof = model.known_components();
    const double margin = 4 * std::sqrt(2.0 * dof);
    struct Account {
      double lambda, z, p_explained;
    };
    auto account = [&](const std::vector<std::string>& set) {
      const FitResult f = fit_candidates(model, candidate_indices(set), {}, {}, false);
      const LoadLinearity l = load_linearity(model, model.predict(f.candidates, f.params.data()), 0.001);
      // P(chi2 < dof + margin) for a non-central chi2 (mean dof + lambda, variance 2 (dof + 2 lambda)), normal approximation
      const double p = normal_upper_p((f.chi2 - margin) / std::sqrt(2 * (dof + 2 * f.chi2)));
      return Account{f.chi2, l.tests.empty() ? 0.0 : l.tests[0].z, p};
    };
    const Account slope = account({"base_compliance", "j6_tilt_slope_leg1"}), alone = account({"base_compliance"}),
                  shared = account({"base_compliance", "j6_tilt_slope_all"});
    std::printf("%s plan, cubic 2 sigma (chi2 margin %.1f): lambda %.1f with base + j6 slope leg 1 (z %.2f, P(explained) %.2f), "
                "%.1f base alone (%.2f), %.1f base + shared j6 slope (%.2f)\n",
                plan_name.c_str(), margin, slope.lambda, slope.z, slope.p_explained, alone.lambda, alone.p_explained, shared.lambda,
                shared.p_explained);
    if (plan_name == "thesis") {
      EXPECT_LT(slope.lambda, margin);
      EXPECT_GT(slope.p_explained, 0.6);
      EXPECT_LT(alone.p_explained, 0.1);
      EXPECT_LT(shared.p_explained, 0.25);
      EXPECT_LT(std::abs(slope.z), 2);
      EXPECT_NEAR(alone.z, slope.z, 1e-6);  // linear accounts do not touch the curvature
    } else {
      EXPECT_GT(slope.z, 10);
      EXPECT_NEAR(alone.z, slope.z, 1e-6);
    }
  }
}
