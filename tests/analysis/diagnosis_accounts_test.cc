// Stage 4b, the accounts (analysis/diagnosis/accounts.hpp): the priors integrate to one, the Laplace evidence is exact
// for a model linear in its parameter under a normal prior (the closed form) and close to a numerical integral for a
// non-linear stiffness, a whole-device scale plus a joint that mimics three joint changes does not become the verdict,
// an element without sensitivity at the wrist is not ranked, and the equally-good list holds each account once.
#include <gtest/gtest.h>

#include <cmath>
#include <set>

#include "fixtures.hpp"

namespace {

using namespace stiffscope::analysis;
using namespace stiffscope_test;
using stiffscope_test::has;

std::vector<std::string> account_names(const Account& a) {
  std::vector<std::string> n;
  for (const NamedEffect& e : a.effects) n.push_back(e.name);
  std::sort(n.begin(), n.end());
  return n;
}

TEST(AccountPriors, EveryPriorShapeIntegratesToOneAndItsCurvatureIsTheSecondDerivative) {
  const CandidateTable& t = candidate_library();
  // one of each shape: log-uniform stiffness (a joint), normal (the modulus), uniform (clearance)
  for (const std::string name : {"j1_rz_all", "modulus", "clearance", "compliance_scale", "l3_GJ_all"}) {
    const int c = t.find(name);
    ASSERT_GE(c, 0) << name;
    const CandidateParam& q = t[c].params[0];
    // the whole support, tails included: in u = log(1 + p) for a log-uniform stiffness factor, in p otherwise
    const bool log_shape = q.prior == CandidateParam::Prior::LogStiffness;
    const double a = log_shape ? std::log1p(q.plausible_lower) : q.plausible_lower;
    const double b = log_shape ? std::log1p(q.plausible_upper) : q.plausible_upper;
    const double sd = q.prior == CandidateParam::Prior::Normal ? q.prior_sd : 0.05 * (b - a);
    const double lo = q.prior == CandidateParam::Prior::Normal ? -10 * sd : a - 8 * sd;
    const double hi = q.prior == CandidateParam::Prior::Normal ? 10 * sd : b + 8 * sd;
    const int n = 200000;
    double sum = 0;
    for (int k = 0; k <= n; ++k) {
      const double u = lo + (hi - lo) * k / n;
      const double v = log_shape ? std::expm1(u) : u, dv = log_shape ? std::exp(u) : 1.0;
      sum += (k == 0 || k == n ? 0.5 : 1.0) * std::exp(log_prior_density(q, v)) * dv;
    }
    sum *= (hi - lo) / n;
    EXPECT_NEAR(sum, 1.0, 1e-4) << name << " " << prior_text(q);
    // the curvature against central differences of the log density, inside and in a tail
    for (double v : {0.5 * (q.plausible_lower + q.plausible_upper), q.plausible_upper + 0.02 * (q.plausible_upper - q.plausible_lower)}) {
      if (!std::isfinite(v)) continue;
      double curv = 0;
      log_prior_density(q, v, &curv);
      const double h = 1e-4 * std::max(1.0, std::abs(v));
      const double d2 = (log_prior_density(q, v + h) - 2 * log_prior_density(q, v) + log_prior_density(q, v - h)) / (h * h);
      if (curv > 0 || -d2 > 1e-6) EXPECT_NEAR(curv, std::max(0.0, -d2), 1e-3 * std::max(1.0, std::abs(d2))) << name << " at " << v;
    }
  }
}

// ln of the integral of exp(-chi2(theta)/2) p(theta) over theta by the trapezoid rule (one parameter).
double numeric_log_evidence(const CampaignModel& m, int c, double centre, double half_width) {
  const CandidateParam& q = m.table()[c].params[0];
  const int n = 4000;
  std::vector<double> l(n + 1);
  double top = -1e300;
  for (int k = 0; k <= n; ++k) {
    const double v = centre - half_width + 2 * half_width * k / n;
    l[k] = -0.5 * m.chi2(m.predict({c}, &v)) + log_prior_density(q, v);
    top = std::max(top, l[k]);
  }
  double s = 0;
  for (int k = 0; k <= n; ++k) s += (k == 0 || k == n ? 0.5 : 1.0) * std::exp(l[k] - top);
  return top + std::log(s * 2 * half_width / n);
}

TEST(AccountEvidence, LaplaceMatchesTheIntegralForALinearScaleAndANonLinearStiffness) {
  // a whole-device scale of -0.2 % (within its prior, where the Laplace value at the fit is near exact) and a joint
  // 25 % stiffer (a stiffness is not linear in its relative compliance change)
  for (const std::string name : {"compliance_scale", "j1_rz_all"}) {
    Effects e;
    if (name == "compliance_scale") e.compliance_scale = 0.998;
    else e.joint_scales.push_back({0, 5, -1, 1.25});
    e.noise_sigma_m = 10e-6;
    const Campaign c = sim(e, "thesis", 3);
    const CampaignModel m(ctx(c));
    const int ci = find_candidate(name);
    const FitResult f = fit_candidates(m, {ci}, {}, {}, false);
    std::vector<double> sigma;
    const double lz = account_log_evidence(m, f, 0.0, nullptr, nullptr, &sigma);
    const double numeric = numeric_log_evidence(m, ci, f.params[0], 12 * sigma[0]);
    std::printf("[ evidence ] %s at %.5f +- %.5f: Laplace %.4f, integral %.4f\n", name.c_str(), f.params[0], sigma[0], lz, numeric);
    EXPECT_NEAR(lz, numeric, 0.05) << name;
  }
}

// The thesis plan with j1 rz 30 % stiffer and the wrist and elbow tilts changed by `tilt_p` (relative compliance),
// 10 um of noise (seed 1).
Campaign three_joint_campaign(double tilt_p) {
  Effects none;
  none.noise_sigma_m = 0;
  const Campaign base = with_sigma_10um(sim(none, "thesis", 0));
  const CampaignModel bm(ctx(base));
  const std::vector<int> truth = candidate_indices({"j1_rz_all", "j5_tilt_all", "j6_tilt_all"});
  const std::vector<double> p{-0.3, tilt_p, tilt_p};
  std::mt19937_64 rng(1);
  return noisy_campaign(base, bm.predict(truth, p.data()), 10e-6, rng);
}

// Three joints change (j1 rz 30 % stiffer, the wrist and elbow tilts 1.6 % stiffer): a whole-device or camera scale
// of about -1.3 % plus j1 fits as well with one parameter less, and BIC takes it; the rig's scale prior (calibrated to
// ~0.1 %) makes it improbable, so the accounts stage reports the three joints as the most probable account, the
// verdict says so beside the selection's account, and with name_most_probable names them.
TEST(DiagnosisAccounts, AScalePlusAJointThatMimicsThreeJointChangesIsWeighedAndNotNamed) {
  const Campaign c = three_joint_campaign(-0.016);
  const CampaignModel m(ctx(c));
  const Diagnosis g = diagnose(m, DiagnoseOptions{});  // the default names the forward selection's account
  std::vector<std::string> picked;
  for (int ci : g.final_fit().candidates) picked.push_back(candidate_library()[ci].name);
  const bool mimic = has(picked, "camera_scale") || has(picked, "compliance_scale");
  EXPECT_TRUE(mimic) << "the forward selection no longer takes the scale: " << g.verdict.text;
  const std::vector<std::string> want{"j1_rz_all", "j5_tilt_all", "j6_tilt_all"};
  ASSERT_FALSE(g.accounts.reported.empty());
  EXPECT_EQ(account_names(g.accounts.reported.front()), want) << g.verdict.text;
  EXPECT_GT(g.accounts.reported.front().probability, 0.5);
  EXPECT_FALSE(g.accounts.selection_is_best);
  EXPECT_LT(g.accounts.selection_probability, 0.05);  // the mimic, weighed: its probability is stated
  EXPECT_NE(g.verdict.text.find("the most probable account is j1_rz_all + j5_tilt_all + j6_tilt_all"), std::string::npos)
      << g.verdict.text;
  EXPECT_NE(g.verdict.text.find("The accounts the data allow"), std::string::npos) << g.verdict.text;

  DiagnoseOptions most_probable;
  most_probable.name_most_probable = true;
  const Diagnosis d = diagnose(m, most_probable);
  std::vector<std::string> named;
  for (const NamedEffect& ne : d.verdict.effects) named.push_back(ne.name);
  std::sort(named.begin(), named.end());
  EXPECT_EQ(named, want) << d.verdict.text;
  EXPECT_TRUE(d.explained()) << d.verdict.text;
  EXPECT_NE(d.verdict.text.find("forward selection (BIC) would have named"), std::string::npos) << d.verdict.text;
  for (const Account& a : d.accounts.reported)
    std::printf("[ accounts ] %s: p = %.3f, ln Z %.2f, chi2 %.1f\n", a.names().c_str(), a.probability, a.log_evidence, a.chi2);
  std::printf("[ accounts ] forward selection: %s, p = %.2e\n", d.accounts.selection_account.c_str(), d.accounts.selection_probability);
}

TEST(DiagnosisAccounts, AnElementWithNoSensitivityAtTheWristIsNotRanked) {
  CandidateTable t = candidate_library();
  // j2 rz is a free revolute axis of every leg: its spring is zero however it is scaled, so nothing reaches the wrist
  const int free_joint = t.add(joint_stiffness_candidate("j2_rz_free_all", 1, {5}, -1, CandidateRole::Element));
  Effects e;
  e.joint_scales.push_back({0, 5, -1, 1.3});
  const Campaign c = sim(e, "thesis", 5);
  DiagnosisContext cx = ctx(c);
  cx.candidates = &t;
  const CampaignModel m(cx);
  // a second method: the prediction with the element's compliance ten times larger is the nominal one
  const double p = 9;
  const std::vector<Vec3> moved = m.predict({free_joint}, &p);
  double most = 0;
  for (size_t i = 0; i < moved.size(); ++i) most = std::max(most, (moved[i] - m.nominal()[i]).norm());
  EXPECT_LT(most, 1e-12);
  const ElementEvidence ev = element_projections(m, m.residual(m.nominal()));
  for (const ElementProjection& x : ev.ranked) EXPECT_NE(x.name, "j2_rz_free_all") << "ranked with cos2 " << x.cos2;
  EXPECT_NE(std::find(ev.unseen.begin(), ev.unseen.end(), "j2_rz_free_all"), ev.unseen.end());
  // every element it ranks moves the whitened predictions by at least one sigma over its plausible range
  for (const ElementProjection& x : ev.ranked) {
    const CandidateParam& q = t[x.candidate].params[0];
    const double reach = std::max(std::abs(q.plausible_lower), std::abs(q.plausible_upper));
    EXPECT_GE(reach / x.sigma, 1.0) << x.name;
  }
}

TEST(DiagnosisAccounts, EquallyGoodHoldsEachAccountOnceBelowTheBest) {
  const Campaign c = three_joint_campaign(-0.014);
  const Diagnosis d = diagnose(ctx(c), DiagnoseOptions{});
  ASSERT_GE(d.accounts.reported.size(), 2u) << d.verdict.text;  // this campaign leaves several accounts
  std::set<std::string> seen;
  for (const auto& [name, below] : d.verdict.equally_good) {
    EXPECT_TRUE(seen.insert(name).second) << name << " twice";
    EXPECT_GE(below, 0) << name;
  }
  for (size_t k = 1; k < d.accounts.reported.size(); ++k) {  // within report_ln, or not resolved from the best
    const Account& a = d.accounts.reported[k];
    const double below = d.accounts.reported[0].log_evidence - a.log_evidence;
    if (a.unresolved) {
      EXPECT_GT(below, d.accounts.report_ln) << a.names();
      EXPECT_LE(below, 2 * a.noise_ln) << a.names();
    } else {
      EXPECT_LE(below, d.accounts.report_ln) << a.names();
    }
  }
  EXPECT_EQ(d.verdict.equally_good.size() + 1, d.accounts.reported.size());
  double total = 0;
  for (const Account& a : d.accounts.reported) total += a.probability;
  EXPECT_NEAR(total, d.accounts.probability_reported, 1e-12);
  EXPECT_LE(total, 1 + 1e-12);
  for (size_t k = 1; k < d.accounts.reported.size(); ++k)
    EXPECT_GE(d.accounts.reported[k - 1].log_evidence, d.accounts.reported[k].log_evidence);
}

}  // namespace

namespace {

// The design help between the two most probable accounts: its linearised chi2 between them on the plan as it is
// against a second method (the second account fitted in full to the first's noise-free predictions), and the next
// measurement it names.
TEST(DiagnosisAccounts, TheDesignHelpSaysWhatSeparatesTheTwoMostProbableAccounts) {
  const Campaign c = three_joint_campaign(-0.014);
  const CampaignModel m(ctx(c));
  DiagnoseOptions opt;
  opt.design = true;
  const Diagnosis d = diagnose(m, opt);
  ASSERT_GE(d.accounts.reported.size(), 2u) << d.verdict.text;
  ASSERT_TRUE(d.design.has_accounts);
  const Account& a = d.accounts.reported[0];
  const Account& b = d.accounts.reported[1];
  EXPECT_EQ(d.design.accounts.a, a.names());
  // each fitted in full to the other's noise-free predictions; the larger chi2
  double full = 0;
  for (auto [x, y] : {std::pair{&a, &b}, {&b, &a}}) {
    Campaign exact = c;
    const std::vector<Vec3> px = m.predict(x->fit.candidates, x->fit.params.data());
    for (size_t i = 0; i < px.size(); ++i) exact.measurements[i].displacement_m = px[i];
    const CampaignModel me(ctx(exact));
    full = std::max(full, fit_candidates(me, y->fit.candidates, {}, y->fit.params, false).chi2);
  }
  std::printf("[ accounts ] %s vs %s: linearised chi2 %.2f, full fit %.2f\n", a.names().c_str(), b.names().c_str(),
              d.design.accounts.delta_chi2_now, full);
  EXPECT_GT(full, 1);  // two accounts this campaign tells apart a little
  EXPECT_NEAR(d.design.accounts.delta_chi2_now, full, 0.1 * full + 0.5);
  ASSERT_EQ(d.design.accounts.delta_chi2_after.size(), d.design.additions.size());
  for (size_t k = 0; k < d.design.additions.size(); ++k)  // an addition adds measurements: it cannot separate less
    EXPECT_GE(d.design.accounts.delta_chi2_after[k], d.design.accounts.delta_chi2_now - 0.5) << d.design.additions[k].name;
  ASSERT_FALSE(d.verdict.next_measurements.empty());
  EXPECT_NE(d.verdict.next_measurements.front().find("to tell " + a.names() + " from " + b.names()), std::string::npos)
      << d.verdict.next_measurements.front();
  if (d.design.accounts.cheapest >= 0)
    EXPECT_GE(d.design.accounts.delta_chi2_after[d.design.accounts.cheapest], kSeparatingChi2);
  std::printf("[ accounts ] next: %s\n", d.verdict.next_measurements.front().c_str());
}

}  // namespace
