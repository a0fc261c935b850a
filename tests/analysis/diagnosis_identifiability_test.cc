// Stage 3, the identifiability audit: what the thesis and extended plans cannot separate, what a plan does not see,
// and the condition number explained.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>

#include "fixtures.hpp"
#include "stiffscope/analysis/diagnosis.hpp"
#include "stiffscope/analysis/hiphad.hpp"

using namespace stiffscope::analysis;

namespace {
using stiffscope_test::ctx;
using stiffscope_test::dev;
using stiffscope_test::plan;
using stiffscope_test::sim;
bool has_pair(const Identifiability& a, const std::string& x, const std::string& y) {
  for (const auto& p : a.not_separable)
    if ((p.a == x && p.b == y) || (p.a == y && p.b == x)) return true;
  return false;
}
}  // namespace

TEST(DiagnosisIdentifiability, ThesisPlanCannotSeparateClearanceFromBaseCompliance) {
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

TEST(DiagnosisIdentifiability, ExactEquivalentsAndTheConditionNumberAreExplained) {
  // The driving crank's in-plane bending and the base bracket's torsion turn the crank like the braked actuator: with
  // the coupler free about its axis only the crank tip's sideways motion counts, so the three are exact equivalents
  // on any plan; the audit says so, and its condition number is then huge, with the reason in words.
  Effects e;
  e.noise_sigma_m = 10e-6;
  const Campaign c = sim(e, "extended", 2);
  const std::vector<int> set = {find_candidate("j1_rz_all"), find_candidate("l11_EIz_all"), find_candidate("Wb1_GJ_all"),
                                find_candidate("j6_rx_all")};
  const Identifiability a = audit_identifiability(ctx(c), set);
  EXPECT_TRUE(has_pair(a, "j1_rz_all", "l11_EIz_all"));
  EXPECT_TRUE(has_pair(a, "j1_rz_all", "Wb1_GJ_all"));
  EXPECT_FALSE(has_pair(a, "j1_rz_all", "j6_rx_all"));
  EXPECT_TRUE(!std::isfinite(a.condition_number) || a.condition_number > 1e3) << a.condition_number;
  // the words that go with the number: exact (infinite) or nearly exact equivalents
  EXPECT_NE(a.condition_explained.find(std::isfinite(a.condition_number) ? "barely changes the predictions"
                                                                         : "leaves every prediction unchanged"),
            std::string::npos)
      << a.condition_number << ": " << a.condition_explained;
  // without the equivalents, a finite number and its plain meaning
  const Identifiability b = audit_identifiability(ctx(c), {find_candidate("j1_rz_all"), find_candidate("j6_rx_all")});
  EXPECT_TRUE(std::isfinite(b.condition_number));
  EXPECT_NE(b.condition_explained.find("largest to the smallest singular value"), std::string::npos);
  ASSERT_EQ(b.closest.size(), 1u);  // the one separable pair, ranked
  EXPECT_NEAR(b.closest[0].cos, b.principal_cos(0, 1), 1e-15);
}

TEST(DiagnosisIdentifiability, WhatThePlanCannotSeeIsInsensitiveAndNotOffered) {
  // The thesis plan's only u3 loads are -u3, along gravity: the gravity-preloaded backlash of leg 3 never moves, and
  // drift needs time stamps (a campaign without them does not offer it at all).
  Effects e;
  e.noise_sigma_m = 10e-6;
  Campaign c = sim(e, "thesis", 2);
  const CampaignModel model(ctx(c));
  const Identifiability a = audit_identifiability(model);
  EXPECT_TRUE(a.is_insensitive("gravity_backlash_j1_leg3"));
  EXPECT_GE(a.index_of(find_candidate("drift")), 0);
  for (auto& x : c.measurements) x.time_s = x.reference_time_s = kNoTime;
  const CampaignModel untimed(ctx(c));
  EXPECT_LT(audit_identifiability(untimed).index_of(find_candidate("drift")), 0);
}
