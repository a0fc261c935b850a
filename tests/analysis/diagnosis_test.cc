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
bool has_pair_d(const Identifiability& a, const std::string& x, const std::string& y) {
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
  EXPECT_TRUE(d.final_fit().candidates.empty()) << d.verdict.text;
  EXPECT_TRUE(d.explained());
  EXPECT_NEAR(d.noise.sigma_m, 10e-6, 1e-12);
  EXPECT_NEAR(d.result.nominal_rmse_m / 10e-6, 1.0, 0.1);
  EXPECT_NE(d.verdict.text.find("No effect detected"), std::string::npos);
}

TEST(Diagnosis, FindsJointStiffnessClearanceAndScaleOnTheExtendedPlan) {
  Effects e;
  e.joint_scales.push_back({0, 5, -1, 0.6});  // j1 rz at 60 % on all legs: p = 1/0.6 - 1
  e.clearance_m = Vec3(50e-6, 30e-6, 40e-6);
  e.camera_scale = 1.01;
  e.noise_sigma_m = 10e-6;
  const Campaign c = sim(e, "extended", 5);
  const Diagnosis d = diagnose(ctx(c));
  const FitResult& f = d.final_fit();
  const int j = pos(f, "j1_rz_all"), cl = pos(f, "clearance");
  ASSERT_GE(j, 0) << d.verdict.text;
  ASSERT_GE(cl, 0) << d.verdict.text;
  EXPECT_NEAR(f.params[j], 1 / 0.6 - 1, 4 * f.sigma[j]);
  for (int a = 0; a < 3; ++a) EXPECT_NEAR(f.params[cl + a] * 1e-5, e.clearance_m[a], 4 * f.sigma[cl + a] * 1e-5) << a;
  // the scale is attributed to camera_scale or, equivalently here, compliance_scale; either way 1 %
  int s = pos(f, "camera_scale");
  if (s < 0) s = pos(f, "compliance_scale");
  ASSERT_GE(s, 0) << d.verdict.text;
  EXPECT_NEAR(f.params[s], 0.01, std::max(4 * f.sigma[s], 0.002));
  EXPECT_TRUE(d.explained()) << d.verdict.text;
  EXPECT_LT(d.result.heldout_rmse_after_m / 10e-6, 1.1);
  EXPECT_GT(d.result.gap_closed, 0.97);
  EXPECT_LT(d.result.heldout_plane_rmse_after_m / 10e-6, 1.2);  // a whole u2 plane held out
  EXPECT_TRUE(has_pair_d(d.audit, "compliance_scale", "camera_scale"));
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
  EXPECT_FALSE(d.explained()) << d.verdict.text;
  EXPECT_NE(d.verdict.text.find("Not explained by any candidate"), std::string::npos) << d.verdict.text;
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

