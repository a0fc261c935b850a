// Diagnosis against the twin's ground truth: null data, a known combination, what the thesis plan cannot
// separate, an out-of-library perturbation, joint-stiffness identification, and the repetition noise floor.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>

#include "stiffscope/analysis/diagnosis.hpp"
#include "stiffscope/analysis/hiphad.hpp"
#include "fixtures.hpp"

using namespace stiffscope::analysis;

namespace {
using stiffscope_test::dev;
using stiffscope_test::plan;
using stiffscope_test::sim;
using stiffscope_test::ctx;
int pos(const FitResult& f, const std::string& name) {
  int o = 0;
  for (int c : f.candidates) {
    if (candidate_library()[c].name == name) return o;
    o += static_cast<int>(candidate_library()[c].params.size());
  }
  return -1;
}
bool has_pair(const Identifiability& a, const std::string& x, const std::string& y) {
  for (const auto& p : a.not_separable)
    if ((p.a == x && p.b == y) || (p.a == y && p.b == x)) return true;
  return false;
}
}  // namespace

TEST(Diagnosis, NullCampaignIsConsistentWithNoise) {
  Effects e;
  e.noise_sigma_m = 10e-6;
  const Campaign c = sim(e, "extended", 11);
  const Diagnosis d = diagnose(ctx(c));
  EXPECT_TRUE(d.final_fit.candidates.empty()) << d.verdict;
  EXPECT_TRUE(d.explained);
  EXPECT_NEAR(d.noise_sigma_m, 10e-6, 1e-12);
  EXPECT_NEAR(d.heldout_rmse_before_m / 10e-6, 1.0, 0.1);
  EXPECT_NE(d.verdict.find("No effect detected"), std::string::npos);
}

TEST(Diagnosis, FindsJointStiffnessClearanceAndScaleOnTheExtendedPlan) {
  Effects e;
  e.joint_scales.push_back({0, 5, -1, 0.6});  // j1 rz at 60 % on all legs: p = 1/0.6 - 1
  e.clearance_m = Vec3(50e-6, 30e-6, 40e-6);
  e.camera_scale = 1.01;
  e.noise_sigma_m = 10e-6;
  const Campaign c = sim(e, "extended", 5);
  const Diagnosis d = diagnose(ctx(c));
  const FitResult& f = d.final_fit;
  const int j = pos(f, "j1_rz_all"), cl = pos(f, "clearance");
  ASSERT_GE(j, 0) << d.verdict;
  ASSERT_GE(cl, 0) << d.verdict;
  EXPECT_NEAR(f.params[j], 1 / 0.6 - 1, 4 * f.sigma[j]);
  for (int a = 0; a < 3; ++a) EXPECT_NEAR(f.params[cl + a] * 1e-5, e.clearance_m[a], 4 * f.sigma[cl + a] * 1e-5) << a;
  // the scale is attributed to camera_scale or, equivalently here, compliance_scale; either way 1 %
  int s = pos(f, "camera_scale");
  if (s < 0) s = pos(f, "compliance_scale");
  ASSERT_GE(s, 0) << d.verdict;
  EXPECT_NEAR(f.params[s], 0.01, std::max(4 * f.sigma[s], 0.002));
  EXPECT_TRUE(d.explained) << d.verdict;
  EXPECT_LT(d.heldout_rmse_after_m / 10e-6, 1.1);
  EXPECT_GT(d.gap_closed, 0.97);
  EXPECT_LT(d.heldout_plane_rmse_after_m / 10e-6, 1.2);  // a whole u2 plane held out
  EXPECT_TRUE(has_pair(d.audit, "compliance_scale", "camera_scale"));
}

TEST(Diagnosis, ThesisPlanCannotSeparateClearanceFromBaseCompliance) {
  Effects e;
  e.noise_sigma_m = 10e-6;
  const Campaign thesis = sim(e, "thesis", 2), ext = sim(e, "extended", 2);
  std::vector<int> set = {find_candidate("base_compliance"), find_candidate("clearance"), find_candidate("camera_scale"),
                          find_candidate("compliance_scale"), find_candidate("j1_rz_all")};
  const Identifiability a = audit_identifiability(ctx(thesis), set);
  EXPECT_TRUE(has_pair(a, "base_compliance", "clearance"));
  EXPECT_TRUE(has_pair(a, "camera_scale", "compliance_scale"));
  const Identifiability b = audit_identifiability(ctx(ext), set);
  EXPECT_FALSE(has_pair(b, "base_compliance", "clearance"));  // both signs and two levels separate them
  EXPECT_TRUE(has_pair(b, "camera_scale", "compliance_scale"));  // no load plan does
  EXPECT_LT(b.principal_cos(0, 1), 0.99);
}

TEST(Diagnosis, OutOfLibraryPerturbationIsLeftUnexplained) {
  // A node-dependent, load-independent offset bowl (no library effect has this shape).
  Effects e;
  e.noise_sigma_m = 10e-6;
  Campaign c = sim(e, "extended", 9);
  for (auto& x : c.measurements) {
    const double u = (x.node_m.x() - 0.22) / 0.06, w = (x.node_m.z() - 0.22) / 0.06;
    x.displacement_m.z() += 80e-6 * (u * u - w * w + u * w);
  }
  const Diagnosis d = diagnose(ctx(c));
  EXPECT_FALSE(d.explained) << d.verdict;
  EXPECT_NE(d.verdict.find("Not explained by any candidate"), std::string::npos) << d.verdict;
}

TEST(Diagnosis, IdentifiesJointStiffnessOverAllNodesWithHonestSigmas) {
  // Truth: j5 tilts at 50 %, j6 tilts at 80 %, j1 nominal. Fit all three shared, on the thesis plan.
  Effects e;
  for (int q : {3, 4}) {
    e.joint_scales.push_back({4, q, -1, 0.5});
    e.joint_scales.push_back({5, q, -1, 0.8});
  }
  e.noise_sigma_m = 20e-6;
  const Campaign c = sim(e, "thesis", 21);
  const std::vector<int> set = {find_candidate("j1_rz_all"), find_candidate("j5_tilt_all"), find_candidate("j6_tilt_all")};
  const FitResult f = fit_candidates(ctx(c), set);
  ASSERT_TRUE(f.converged);
  const double truth[3] = {0.0, 1 / 0.5 - 1, 1 / 0.8 - 1};
  for (int k = 0; k < 3; ++k) {
    ASSERT_TRUE(std::isfinite(f.sigma[k]));
    EXPECT_NEAR(f.params[k], truth[k], 4 * f.sigma[k]) << k;
    EXPECT_LT(f.sigma[k], 0.05) << k;  // all nodes and directions pin each joint to a few per cent
  }
  EXPECT_NEAR(f.chi2 / (f.n_residuals - 3), 1.0, 0.35);
}

TEST(Diagnosis, NoiseFloorFromRepetitionsMatchesTheSimulatedSigma) {
  Plan p = plan("thesis");
  const size_t n = p.items.size();
  for (size_t i = 0; i < n; ++i) {
    PlannedMeasurement r = p.items[i];
    r.repetition = 1;
    r.capture_index = static_cast<int>(n + i);
    p.items.push_back(r);
  }
  Effects e;
  e.noise_sigma_m = 15e-6;
  const Campaign c = simulate(ModelKind::Vjm, dev(), dev().joint_set("thesis"), e, p, 3);
  DiagnoseOptions o;
  o.cross_validate = false;
  o.max_effects = 0;
  const Diagnosis d = diagnose(ctx(c), o);
  // pooled sd over 84 pairs x 3 axes: relative standard error 1/sqrt(2 * 252)
  EXPECT_NEAR(d.noise_sigma_repeat_m, 15e-6, 4 * 15e-6 / std::sqrt(2.0 * 252));
}

TEST(Diagnosis, LoadDimensionSeparatesAStepFromASlope) {
  // Clearance on u1 only: at every node the u1 series (both signs, two levels) shows a step of c and no slope;
  // the j1 softening shows a slope and no step.
  Effects e;
  e.clearance_m = Vec3(40e-6, 0, 0);
  e.noise_sigma_m = 5e-6;
  const Campaign c = sim(e, "extended", 13);
  DiagnoseOptions o;
  o.max_effects = 0;
  o.cross_validate = false;
  const Diagnosis d = diagnose(ctx(c), o);
  int checked = 0;
  for (const auto& ls : d.load_series) {
    if (ls.axis != 0) continue;
    const auto at = [&](const std::string& t) { return std::find(ls.terms.begin(), ls.terms.end(), t) - ls.terms.begin(); };
    ASSERT_LT(at("step_m"), static_cast<long>(ls.terms.size()));
    EXPECT_NEAR(ls.value[at("step_m")], 40e-6, 4 * ls.sigma[at("step_m")]);
    EXPECT_NEAR(ls.value[at("slope_m_per_n")], 0, 4 * ls.sigma[at("slope_m_per_n")]);
    ++checked;
  }
  EXPECT_EQ(checked, 27);
  Effects soft;
  soft.joint_scales.push_back({0, 5, -1, 0.8});
  soft.noise_sigma_m = 5e-6;
  const Campaign c2 = sim(soft, "extended", 14);
  const Diagnosis d2 = diagnose(ctx(c2), o);
  int slopes = 0;
  for (const auto& ls : d2.load_series) {
    const auto at = [&](const std::string& t) { return std::find(ls.terms.begin(), ls.terms.end(), t) - ls.terms.begin(); };
    if (ls.terms.size() < 2) continue;
    EXPECT_NEAR(ls.value[at("step_m")], 0, 4.5 * ls.sigma[at("step_m")]);
    slopes += std::abs(ls.value[at("slope_m_per_n")]) > 5 * ls.sigma[at("slope_m_per_n")];
  }
  EXPECT_GT(slopes, 27);  // most of the 81 node/axis series show the softening as a slope
}

TEST(Diagnosis, ResidualCorrelatesWithTheTimeSinceTheReferenceUnderDrift) {
  Effects e;
  e.drift_m_per_s = Vec3(0, 0, 0.15e-6);  // 9 um/min: up to ~60 um between a node's reference and its last capture
  e.noise_sigma_m = 10e-6;
  const Campaign c = sim(e, "extended", 17);
  DiagnoseOptions o;
  o.max_effects = 0;
  o.cross_validate = false;
  const Diagnosis d = diagnose(ctx(c), o);
  // closed form: corr = s_drift / sqrt(s_drift^2 + sigma^2) with s_drift = drift x sd(time since the reference)
  double m1 = 0, m2 = 0;
  for (const auto& x : c.measurements) m1 += x.seconds_since_reference(), m2 += std::pow(x.seconds_since_reference(), 2);
  const double n = static_cast<double>(c.measurements.size());
  const double s = 0.15e-6 * std::sqrt(m2 / n - std::pow(m1 / n, 2)), rho = s / std::hypot(s, 10e-6);
  EXPECT_NEAR(d.residual_correlation(2, 3), rho, 3 * (1 - rho * rho) / std::sqrt(n));  // 3 sd of a sample correlation
  EXPECT_LT(std::abs(d.residual_correlation(0, 3)), 0.2);
  // and the selection names drift (um/min)
  const Diagnosis full = diagnose(ctx(c));
  ASSERT_EQ(full.final_fit.candidates.size(), 1u) << full.verdict;
  EXPECT_EQ(candidate_library()[full.final_fit.candidates[0]].name, "drift");
  EXPECT_NEAR(full.final_fit.params[2], 9.0, 4 * full.final_fit.sigma[2]);
}
