// Stage 9, the verdict against the twin's truth: one joint axis softened on every leg is named as that axis; a link's
// torsion on every leg ranks first among the element candidates and is named (or its exact equivalent); every
// confounded pair is named whatever the BIC said; a parameter at its bound has no interior sigma; and the real thesis
// extremes get no drift, no impossible element, and what to measure next.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>

#include "fixtures.hpp"
#include "stiffscope/analysis/diagnosis.hpp"
#include "stiffscope/analysis/thesis_extremes.hpp"

using namespace stiffscope::analysis;

namespace {
using stiffscope_test::ctx;
using stiffscope_test::has;
using stiffscope_test::dev;
using stiffscope_test::sim;

std::vector<std::string> found(const Diagnosis& d) {
  std::vector<std::string> n;
  for (int c : d.final_fit().candidates) n.push_back(candidate_library()[c].name);
  return n;
}
}  // namespace

TEST(DiagnosisVerdict, OneJointAxisSoftenedOnEveryLegIsNamedAsThatAxis) {
  // j6 rx 3 % softer (stiffness x 0.97) on every leg, not its ry: extended plan, sigma 10 um.
  Effects e;
  e.joint_scales.push_back({5, 3, -1, 0.97});
  e.noise_sigma_m = 10e-6;
  const Campaign c = sim(e, "extended", 31);
  const Diagnosis d = diagnose(ctx(c));
  const auto f = found(d);
  ASSERT_EQ(f.size(), 1u) << d.verdict.text;
  EXPECT_EQ(f[0], "j6_rx_all") << d.verdict.text;
  EXPECT_FALSE(has(f, "base_compliance")) << d.verdict.text;
  EXPECT_NEAR(d.final_fit().params[0], 1 / 0.97 - 1, 4 * d.final_fit().sigma[0]);
  EXPECT_TRUE(d.explained()) << d.verdict.text;
  // stated as the axis's stiffness, 0.97 of the thesis's 99.25 N m/rad
  ASSERT_EQ(d.verdict.effects.size(), 1u);
  EXPECT_EQ(d.verdict.effects[0].statements[0].quantity, "j6 rx stiffness (all legs)");
  EXPECT_NEAR(d.verdict.effects[0].statements[0].ratio(), 0.97, 3 * d.verdict.effects[0].statements[0].sigma / 99.25);
}

TEST(DiagnosisVerdict, ALinksTorsionOnEveryLegRanksFirstAndIsNamed) {
  // Link 4's torsion constant 20 % lower on every leg (G J x 0.8: p = 0.25, inside its plausible 0.5-2 x).
  Effects e;
  for (int seg : {8, 9, 10, 11}) e.link_scales.push_back({seg, SectionProperty::Torsion, -1, 0.8});
  e.noise_sigma_m = 10e-6;
  const Campaign c = sim(e, "extended", 32);
  const CampaignModel model(ctx(c));
  const Diagnosis d = diagnose(model);
  ASSERT_FALSE(d.elements.ranked.empty());
  EXPECT_EQ(d.elements.ranked[0].name, "l4_GJ_all") << d.elements.ranked[0].name;
  EXPECT_TRUE(d.elements.ranked[0].offered);
  EXPECT_NEAR(d.elements.ranked[0].magnitude, 0.25, 0.05);  // linear in p: a few per cent of second order
  ASSERT_GE(d.elements.best_offered, 0);
  EXPECT_EQ(d.elements.ranked[d.elements.best_offered].name, "l4_GJ_all");
  // the verdict names it, or a candidate the plan cannot tell from it
  const int gj = find_candidate("l4_GJ_all");
  bool named = false;
  for (int ci : d.final_fit().candidates) named = named || ci == gj || d.audit.cos(ci, gj) > kNotSeparableCos;
  EXPECT_TRUE(named) << d.verdict.text;
  EXPECT_NE(d.verdict.element_account.find("link l4 torsion stiffness G J (all legs)"), std::string::npos) << d.verdict.element_account;
  EXPECT_TRUE(d.explained()) << d.verdict.text;
}

TEST(DiagnosisVerdict, EveryConfoundedPairIsNamedWhateverTheBic) {
  // A clearance on the thesis plan (one load sign at most nodes): base compliance fits it as well; the verdict names
  // the pair whichever of the two the BIC happened to prefer.
  Effects e;
  e.clearance_m = Vec3(30e-6, 20e-6, 25e-6);
  e.noise_sigma_m = 10e-6;
  const Campaign c = sim(e, "thesis", 33);
  DiagnoseOptions o;
  o.design = true;
  const Diagnosis d = diagnose(ctx(c), o);
  const auto f = found(d);
  ASSERT_TRUE(has(f, "clearance") || has(f, "base_compliance")) << d.verdict.text;
  bool pair = false;
  for (const auto& x : d.verdict.confounded) pair = pair || ((x.a == "clearance" && x.b == "base_compliance") || (x.a == "base_compliance" && x.b == "clearance"));
  EXPECT_TRUE(pair) << d.verdict.text;
  // with the design help, what separates them is the cheapest addition it found (a second level at the centre)
  bool level = false;
  for (const auto& x : d.verdict.confounded) level = level || x.what_separates.find("second load level") != std::string::npos;
  EXPECT_TRUE(level) << d.verdict.text;
}

TEST(DiagnosisVerdict, AParameterAtItsBoundIsFlaggedWithoutAnInteriorSigma) {
  // A "negative clearance" (a step against the load's sign, which no gap makes): the clearance fit rests at 0.
  Effects none;
  none.noise_sigma_m = 10e-6;
  Campaign c = sim(none, "extended", 34);
  for (auto& x : c.measurements) x.displacement_m.x() -= 40e-6 * (x.load_n.x() > 0 ? 1 : x.load_n.x() < 0 ? -1 : 0);
  const CampaignModel model(ctx(c));
  const FitResult f = fit_candidates(model, {find_candidate("clearance")});
  ASSERT_TRUE(f.at_bound[0]) << f.params[0];
  EXPECT_FALSE(std::isfinite(f.sigma[0]));
  EXPECT_TRUE(std::isfinite(f.sigma[1]) || f.at_bound[1]);
  const auto named = named_effects(model, f);
  EXPECT_TRUE(named[0].statements[0].at_bound);
  EXPECT_NE(named[0].statements[0].text().find("at its fit bound"), std::string::npos);
}

TEST(DiagnosisVerdict, ThesisExtremesGetNoDriftNoImpossibleElementAndWhatToMeasureNext) {
  const Campaign c = load_thesis_extremes(std::string(STIFFSCOPE_SHARED_DIR) + "/data/thesis/measured_extremes.csv", 0.05e-3, dev());
  ASSERT_EQ(c.measurements.size(), 11u);
  EXPECT_FALSE(c.has_time());
  const CampaignModel model(ctx(c));
  EXPECT_FALSE(model.applicable(find_candidate("drift")));
  DiagnoseOptions o;
  o.design = true;
  const Diagnosis d = diagnose(model, o);
  for (const std::string& n : found(d)) EXPECT_EQ(n.find("drift"), std::string::npos) << d.verdict.text;
  EXPECT_EQ(std::find(d.audit.names.begin(), d.audit.names.end(), "drift"), d.audit.names.end());
  // no element account that needs an implausible (or negative) compliance
  if (d.elements.best_offered >= 0) {
    const ElementProjection& e = d.elements.ranked[d.elements.best_offered];
    EXPECT_TRUE(e.offered);
    EXPECT_GE(e.magnitude, e.plausible_lower);
    EXPECT_LE(e.magnitude, e.plausible_upper);
  }
  for (const auto& e : d.elements.ranked)
    if (!e.physically_possible) EXPECT_FALSE(e.offered) << e.name;
  EXPECT_EQ(d.verdict.state, VerdictState::NotExplained) << d.verdict.text;
  ASSERT_FALSE(d.verdict.next_measurements.empty());
  EXPECT_NE(d.verdict.text.find("measure next"), std::string::npos) << d.verdict.text;
  EXPECT_EQ(d.whiteness.state, WhitenessState::NotTested);  // 11 along-load numbers are too few for any test
  bool drift_warning = false;
  for (const auto& w : d.verdict.warnings) drift_warning = drift_warning || w.find("Drift is not offered") != std::string::npos;
  EXPECT_TRUE(drift_warning);
}
