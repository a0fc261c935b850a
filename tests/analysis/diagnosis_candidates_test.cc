// The candidate table as data: every entry complete and driving the twin, values stated in the device's terms, and
// a test-only effect added to the registry (tests/common/hook_hinge_effect.hpp) found by the diagnosis.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <set>

#include "fixtures.hpp"
#include "common/hook_hinge_effect.hpp"
#include "stiffscope/analysis/blindtest.hpp"
#include "stiffscope/analysis/diagnosis.hpp"

using namespace stiffscope::analysis;

namespace {
using stiffscope_test::ctx;
using stiffscope_test::dev;
using stiffscope_test::sim;
}  // namespace

TEST(CandidateTable, EveryEntryIsCompleteAndMovesThePrediction) {
  const CandidateTable& t = candidate_library();
  Effects none;
  none.noise_sigma_m = 1e-5;
  const Campaign c = sim(none, "extended", 1);
  const CampaignModel model(ctx(c));
  std::set<std::string> names;
  std::vector<std::string> silent;
  for (size_t i = 0; i < t.size(); ++i) {
    const Candidate& k = t[static_cast<int>(i)];
    EXPECT_TRUE(names.insert(k.name).second) << k.name;
    EXPECT_FALSE(k.meaning.empty()) << k.name;
    EXPECT_FALSE(k.location.empty()) << k.name;
    EXPECT_FALSE(k.effect.empty()) << k.name;
    EXPECT_FALSE(k.drives.empty()) << k.name;
    EXPECT_FALSE(k.separation.empty()) << k.name;
    ASSERT_GE(k.nparams(), 1) << k.name;
    for (const CandidateParam& p : k.params) {
      EXPECT_FALSE(p.unit.empty()) << k.name;
      EXPECT_LE(p.lower, 0) << k.name;  // 0 (no effect) is always inside the fit bounds
      EXPECT_GE(p.upper, 0) << k.name;
      EXPECT_LE(p.plausible_lower, p.plausible_upper) << k.name;
    }
    // a small value moves the predicted campaign (or the plan cannot see it at all: counted)
    std::vector<double> p(k.nparams(), 0.05);
    const auto moved = model.predict({static_cast<int>(i)}, p.data());
    double d = 0;
    for (size_t m = 0; m < moved.size(); ++m) d = std::max(d, (moved[m] - model.nominal()[m]).norm());
    if (!(d > 1e-12)) silent.push_back(k.name);
    // its statements carry a unit and are finite at that value
    std::vector<double> s(k.nparams(), 0.01);
    for (const DeviceStatement& x : k.state(p.data(), s.data(), std::vector<bool>(k.nparams(), false), model.statement_context())) {
      EXPECT_FALSE(x.unit.empty()) << k.name;
      EXPECT_TRUE(std::isfinite(x.value)) << k.name;
    }
  }
  // What moves nothing is a section property the ideal mechanism does not load (link 3 and 4 bending in their plane,
  // which the passive joints undo; axial stiffness of some links; the second crank bracket's torsion, its pivot being
  // passive) - never an effect - and the audit calls exactly those insensitive, so the selection never offers them.
  const Identifiability a = audit_identifiability(model, [&] {
    std::vector<int> all(t.size());
    for (size_t i = 0; i < all.size(); ++i) all[i] = static_cast<int>(i);
    return all;
  }());
  for (const std::string& n : silent) {
    EXPECT_EQ(t[t.find(n)].role, CandidateRole::Element) << n;
    EXPECT_TRUE(a.is_insensitive(n)) << n;
  }
  for (const std::string& n : a.insensitive) EXPECT_NE(std::find(silent.begin(), silent.end(), n), silent.end()) << n;
  std::printf("%zu of %zu table entries move nothing on the extended plan (unloaded section properties)\n", silent.size(), t.size());
  EXPECT_GT(t.size(), 150u);  // 58 effects and 128 link elements
}

TEST(CandidateTable, ValuesReadInTheDevicesTerms) {
  const Campaign c = sim(Effects{}, "thesis", 1);
  const CampaignModel model(ctx(c));
  const Candidate& j6 = candidate_library()[find_candidate("j6_tilt_all")];
  const double p = 1.0 / 6 - 1, s = 0.002;  // 6 x stiffer
  const auto st = j6.state(&p, &s, {false}, model.statement_context());
  ASSERT_EQ(st.size(), 1u);
  EXPECT_NEAR(st[0].value, 6 * 99.25, 1e-9);               // N m/rad
  EXPECT_NEAR(st[0].sigma, 99.25 * s / ((1 + p) * (1 + p)), 1e-9);
  EXPECT_EQ(st[0].unit, "N m/rad");
  EXPECT_EQ(st[0].nominal_source, "thesis");
  EXPECT_NEAR(st[0].ratio(), 6, 1e-12);
  EXPECT_NE(st[0].text().find("595.5 \u00b1 7.1 N m/rad, 6 \u00d7 the thesis value 99.25"), std::string::npos) << st[0].text();
  const Candidate& cl = candidate_library()[find_candidate("clearance")];
  const double q[3] = {2.5, 0, 3}, qs[3] = {0.1, 0.1, 0.1};
  const auto sc = cl.state(q, qs, {false, true, false}, model.statement_context());
  EXPECT_NEAR(sc[0].value, 25, 1e-12);  // um
  EXPECT_TRUE(sc[1].at_bound);
  EXPECT_NE(sc[1].text().find("at its fit bound"), std::string::npos) << sc[1].text();
  EXPECT_EQ(sc[1].text().find("\u00b1"), std::string::npos) << sc[1].text();  // no sigma as if interior
}

TEST(CandidateTable, ATestOnlyEffectAddedByOneEntryIsFound) {
  // The test's effect (tests/common/hook_hinge_effect.hpp), registered for this test only: its candidate joins the
  // library and its capture hook moves the twin.
  const ScopedEffect scope(stiffscope_test::hook_hinge_effect());
  const CandidateTable& table = candidate_library();
  const int idx = table.find("hook_hinge");
  ASSERT_GE(idx, 0);
  Effects truth;
  truth.extra["hook_hinge"] = {10e-6};  // 10 um/N: 69 um at 6.867 N
  truth.noise_sigma_m = 1e-5;
  const Campaign camp = sim(truth, "extended", 12);
  DiagnosisContext cx = ctx(camp);
  cx.candidates = &table;
  const Diagnosis d = diagnose(cx);
  ASSERT_EQ(d.final_fit().candidates.size(), 1u) << d.verdict.text;
  EXPECT_EQ(d.final_fit().candidates[0], idx) << d.verdict.text;
  EXPECT_NEAR(d.final_fit().params[0], 10.0, 4 * d.final_fit().sigma[0]);
  EXPECT_TRUE(d.explained()) << d.verdict.text;
  EXPECT_NE(d.verdict.text.find("hook coupling"), std::string::npos) << d.verdict.text;
  // without the entry the library cannot explain it
  CandidateTable shipped;
  for (const Candidate& c : table.entries)
    if (c.name != "hook_hinge") shipped.add(c);
  DiagnosisContext wx = ctx(camp);
  wx.candidates = &shipped;
  const Diagnosis without = diagnose(wx);
  EXPECT_FALSE(without.explained()) << without.verdict.text;
}

TEST(TestOnlyEffect, TheBlindTestDrawsItAndTheDiagnosisAttributesIt) {
  // The blind test's half: with the effect registered, the truth generator draws it from the library like any
  // shipped effect, the twin moves by it, and the diagnosis of the noisy campaign is scored as attributed.
  const ScopedEffect scope(stiffscope_test::hook_hinge_effect());
  const int idx = candidate_library().find("hook_hinge");
  ASSERT_GE(idx, 0);
  Effects none;
  none.noise_sigma_m = 1e-5;
  const Campaign base = sim(none, "extended", 0);
  const CampaignModel model(ctx(base));
  const Identifiability audit = audit_identifiability(model);
  ASSERT_GE(audit.index_of(idx), 0) << "the audit does not see the registered effect";
  TruthOptions o;
  o.p_null = 0, o.p_one = 1, o.p_two = 0;
  std::mt19937_64 rng(7);
  std::vector<Vec3> clean;
  const BlindTruth tr = draw_truth(model, audit, {idx}, o, rng, &clean);
  ASSERT_EQ(tr.set, std::vector<int>{idx});
  const Campaign noisy = noisy_campaign(base, clean, 1e-5, rng);
  const Diagnosis d = diagnose(ctx(noisy));
  const BlindVerdict v = read_verdict(nlohmann::json::parse(diagnosis_to_json(ctx(noisy), d)));
  const nlohmann::json s = score_trial(model, EquivalenceClasses(audit), tr, clean, v, 1e-5);
  EXPECT_TRUE(s["attributed"].get<bool>()) << d.verdict.text;
  ASSERT_EQ(s["params"].size(), 1u) << s.dump();
  EXPECT_NEAR(s["params"][0]["estimate"].get<double>(), s["params"][0]["truth"].get<double>(), 4 * s["params"][0]["sigma"].get<double>()) << s.dump();
}
