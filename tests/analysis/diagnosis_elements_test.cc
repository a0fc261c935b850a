// Stage 7, element projections: Euler's identity for the sensitivities, a single softened joint, a camera scale,
// a link's torsion on every leg, and the too-soft model.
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
std::vector<Vec3> nominal_residual(const Campaign& c) {
  const std::vector<Vec3> nom = predict_with(ctx(c), {}, {});
  std::vector<Vec3> r;
  for (size_t i = 0; i < c.measurements.size(); ++i) r.push_back(c.measurements[i].displacement_m - nom[i]);
  return r;
}
}  // namespace

TEST(DiagnosisElements, SensitivitiesSumToTheNominalDisplacement) {
  // Euler: the compliance is homogeneous of degree -1 in all spring stiffnesses together, so softening every finite
  // joint DoF and every link by 1/(1+p) gives (1+p) C, i.e. the sensitivities sum to C F, the nominal displacement.
  // The links' shear (the device file's Timoshenko shear_coefficient) is no element candidate, so the identity is
  // checked on Euler-Bernoulli links.
  DeviceModel eb = dev();
  for (Section& x : eb.sections) x.shear_area_m2 = 0;
  Effects none;
  none.noise_sigma_m = 0;
  const Campaign c = simulate(ModelKind::Vjm, eb, stiffscope_test::thesis(), none, stiffscope_test::plan("thesis"), 1);
  const DiagnosisContext cx{ModelKind::Vjm, &eb, stiffscope_test::thesis(), &c};
  const CampaignModel model(cx);
  std::vector<int> el;
  const auto s = element_sensitivities(model, &el);
  int finite = 0, per_leg = 0;
  for (const auto& j : dev().joint_set("thesis"))
    for (int q = 0; q < 6; ++q) finite += std::isfinite(j[q]) && j[q] > 0;
  for (int i : el) per_leg += candidate_library()[i].leg >= 0;
  // every finite joint DoF and every link's four section properties (8 links: l3 and l4 group their segments), per leg
  ASSERT_EQ(per_leg, 3 * (finite + 8 * 4));
  for (size_t i = 0; i < c.measurements.size(); ++i) {
    Vec3 sum = Vec3::Zero();
    for (size_t x = 0; x < el.size(); ++x)
      if (candidate_library()[el[x]].leg >= 0) sum += s[x][i];
    EXPECT_LT((sum - c.measurements[i].displacement_m).norm(), 1e-5 * c.measurements[i].displacement_m.norm()) << i;
  }
  // the grouped element is the sum of its three legs
  const int g = find_candidate("l4_EIy_all");
  for (size_t i = 0; i < c.measurements.size(); i += 7) {
    Vec3 legs = Vec3::Zero(), all = Vec3::Zero();
    for (size_t x = 0; x < el.size(); ++x) {
      const Candidate& k = candidate_library()[el[x]];
      if (k.element == "l4 EIy" && k.leg >= 0) legs += s[x][i];
      if (el[x] == g) all = s[x][i];
    }
    EXPECT_LT((legs - all).norm(), 1e-6 * all.norm() + 1e-13) << i;
  }
}

TEST(DiagnosisElements, ASingleSoftenedJointRanksFirst) {
  Effects e;
  e.noise_sigma_m = 5e-6;
  e.joint_scales.push_back({0, 5, 1, 0.9});  // j1 rz of leg 2 at 90 %: p = 1/0.9 - 1
  const Campaign c = sim(e, "thesis", 4);
  const DiagnosisContext cx = ctx(c);
  const CampaignModel model(cx);
  const auto el = element_projections(model, nominal_residual(c)).ranked;
  ASSERT_FALSE(el.empty());
  EXPECT_EQ(el[0].name, "j1_rz_leg2");
  EXPECT_GT(el[0].cos2, 0.95);
  EXPECT_TRUE(el[0].offered);
  for (size_t i = 1; i < el.size(); ++i) EXPECT_LT(el[i].plausible_share, 0.6) << el[i].name;  // the others explain far less
  // linear in p: the softening is 11 %, so the second-order term is a few per cent of it
  EXPECT_NEAR(el[0].magnitude, 1 / 0.9 - 1, 0.05 * (1 / 0.9 - 1));
}

TEST(DiagnosisElements, ACameraScaleProjectsBroadly) {
  // A camera scale is a uniform (1 + s) on every displacement = every element softened by s together (Euler), so no
  // single element's sensitivity carries it.
  Effects e;
  e.noise_sigma_m = 5e-6;
  e.camera_scale = 1.01;
  const Campaign c = sim(e, "thesis", 4);
  const DiagnosisContext cx = ctx(c);
  const CampaignModel model(cx);
  const auto el = element_projections(model, nominal_residual(c)).ranked;
  ASSERT_GT(el.size(), 10u);
  int broad = 0;
  for (const auto& x : el) {
    if (x.leg >= 0) EXPECT_LT(x.cos2, 0.8) << x.name;  // no element of one leg carries it
    broad += x.cos2 > 0.3;
  }
  EXPECT_GE(broad, 10);
}
