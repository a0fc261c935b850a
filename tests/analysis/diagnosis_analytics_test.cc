// The diagnosis analytics against independent truth: leave-one-plane-out in the selection rule, whiteness of the
// final residual (false alarms over many null campaigns, power on a structure the library cannot absorb), the
// projection of the residual on each structural element (Euler's identity for the sensitivities, a single injected
// joint, a camera scale), and design help (closed forms for clearance against base compliance).
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>

#include "stiffscope/analysis/diagnosis.hpp"
#include "stiffscope/analysis/hiphad.hpp"
#include "fixtures.hpp"

using namespace stiffscope::analysis;

namespace {
using stiffscope_test::dev;
using stiffscope_test::plan;
using stiffscope_test::sim;
using stiffscope_test::ctx;
std::vector<Vec3> nominal_residual(const Campaign& c) {
  const std::vector<Vec3> nom = predict_with(ctx(c), {}, {});
  std::vector<Vec3> r;
  for (size_t i = 0; i < c.measurements.size(); ++i) r.push_back(c.measurements[i].displacement_m - nom[i]);
  return r;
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
  ASSERT_EQ(a.final_fit.candidates.size(), 1u) << a.verdict;
  const Diagnosis b = diagnose(ctx(c));
  // with a whole plane held out the same effect predicts the other planes worse than the nominal model
  EXPECT_TRUE(b.final_fit.candidates.empty()) << b.verdict;
  EXPECT_FALSE(b.explained);
  EXPECT_NE(b.verdict.find("Not explained by any candidate"), std::string::npos) << b.verdict;
  EXPECT_FALSE(b.whiteness.white);
  EXPECT_NE(b.verdict.find("plane u2 = 280 mm"), std::string::npos) << b.verdict;  // where the structure is left
}

TEST(DiagnosisWhiteness, NullCampaignsAreFlaggedAtMostAtTheStatedLevel) {
  Effects e;
  e.noise_sigma_m = 10e-6;
  int flagged = 0, n_z = 0;
  double z2 = 0;
  for (int s = 0; s < 50; ++s) {
    const Campaign c = sim(e, "thesis", 1000 + s);
    const Diagnosis d = diagnose(ctx(c));
    EXPECT_EQ(d.whiteness.alpha_family, 0.01);
    flagged += !d.whiteness.white;
    for (const auto& t : d.whiteness.tests)
      if (t.test.rfind("lag1", 0) == 0) z2 += t.z * t.z, ++n_z;
  }
  // family-wise level 1 %: 50 campaigns flag 0.5 on average; P(more than 5) < 2e-4 for a test at its level
  std::printf("null campaigns flagged: %d of 50; mean lag-1 z^2 %.3f\n", flagged, z2 / std::max(1, n_z));
  EXPECT_LE(flagged, 5);
  // the lag-1 statistics are standard normal for a white residual: mean z^2 = 1 +- 4 sqrt(2 / n)
  ASSERT_EQ(n_z, 300);
  EXPECT_NEAR(z2 / n_z, 1.0, 4 * std::sqrt(2.0 / n_z));
}

TEST(DiagnosisWhiteness, StructureTheLibraryCannotAbsorbIsFlaggedEvenWhenChi2Passes) {
  // A smooth load-independent bowl (rms 0.94 sigma) along u3 on the plane u2 = 280 mm only: small against the global
  // chi2 (109 of 981 components carry it), plain in that plane's u3 chi2 and between neighbouring nodes.
  Effects e;
  e.noise_sigma_m = 10e-6;
  int flagged = 0, chi2_passed_but_flagged = 0;
  const int n = 12;
  for (int s = 0; s < n; ++s) {
    Campaign c = sim(e, "extended", 300 + s);
    for (auto& x : c.measurements) {
      if (std::abs(x.node_m.y() - 0.280) > 1e-9) continue;
      const double u = (x.node_m.x() - 0.22) / 0.06, w = (x.node_m.z() - 0.22) / 0.06;
      x.displacement_m.z() += 10e-6 * (u * u - w * w + u * w);
    }
    const Diagnosis d = diagnose(ctx(c));
    flagged += !d.whiteness.white;
    if (d.explained && !d.whiteness.white) {
      ++chi2_passed_but_flagged;
      EXPECT_NE(d.verdict.find("Residual not white: structure left at"), std::string::npos) << d.verdict;
      // it names u3, the axis the bowl lives on, and no other axis
      EXPECT_NE(d.verdict.find(", u3 ("), std::string::npos) << d.verdict;
      EXPECT_EQ(d.verdict.find(", u1 ("), std::string::npos) << d.verdict;
      EXPECT_EQ(d.verdict.find(", u2 ("), std::string::npos) << d.verdict;
    }
  }
  std::printf("bowl flagged in %d of %d campaigns, %d of them with chi2 passing\n", flagged, n, chi2_passed_but_flagged);
  EXPECT_GE(flagged, n - 2);  // power >= 5/6 at this size
  EXPECT_GE(chi2_passed_but_flagged, n / 2);
}

TEST(DiagnosisElements, SensitivitiesSumToTheNominalDisplacement) {
  // Euler: the compliance is homogeneous of degree -1 in all spring stiffnesses together, so softening every finite
  // joint DoF and every link by 1/(1+p) gives (1+p) C, i.e. the sensitivities sum to C F, the nominal displacement.
  Effects none;
  none.noise_sigma_m = 0;
  const Campaign c = sim(none, "thesis", 1);
  std::vector<ElementProjection> el;
  const auto s = element_sensitivities(ctx(c), &el);
  int finite = 0;
  for (const auto& j : dev().joint_set("thesis"))
    for (int q = 0; q < 6; ++q) finite += std::isfinite(j[q]) && j[q] > 0;
  ASSERT_EQ(el.size(), static_cast<size_t>(3 * (finite + kLinksPerLeg)));
  for (size_t i = 0; i < c.measurements.size(); ++i) {
    Vec3 sum = Vec3::Zero();
    for (const auto& x : s) sum += x[i];
    EXPECT_LT((sum - c.measurements[i].displacement_m).norm(), 1e-5 * c.measurements[i].displacement_m.norm()) << i;
  }
}

TEST(DiagnosisElements, ASingleSoftenedJointRanksFirst) {
  Effects e;
  e.noise_sigma_m = 5e-6;
  e.joint_scales.push_back({0, 5, 1, 0.9});  // j1 rz of leg 2 at 90 %: p = 1/0.9 - 1
  const Campaign c = sim(e, "thesis", 4);
  const auto el = element_projections(ctx(c), nominal_residual(c));
  ASSERT_FALSE(el.empty());
  EXPECT_EQ(el[0].name, "leg2_j1_rz");
  EXPECT_GT(el[0].cos2, 0.95);
  EXPECT_LT(el[1].cos2, 0.6);  // the next one explains far less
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
  const auto el = element_projections(ctx(c), nominal_residual(c));
  ASSERT_GT(el.size(), 10u);
  EXPECT_LT(el[0].cos2, 0.8);
  int broad = 0;
  for (const auto& x : el) broad += x.cos2 > 0.3;
  EXPECT_GE(broad, 10);
}

TEST(DesignHelp, ThesisPlanNeedsASecondLoadLevelForClearanceAndNothingSeparatesTheScales) {
  const Plan p = plan("thesis");
  const DesignReport r = design_plan(ModelKind::Vjm, dev(), dev().joint_set("thesis"), p);
  const int seen = static_cast<int>(candidate_library().size() - r.insensitive.size());
  EXPECT_EQ(r.n_pairs, seen * (seen - 1) / 2);
  auto add = [&](const std::string& n) {
    for (size_t k = 0; k < r.additions.size(); ++k)
      if (r.additions[k].name == n) return static_cast<int>(k);
    return -1;
  };
  const int sign_c = add("opposite_sign_centre"), sign_all = add("opposite_sign_all"), lvl_c = add("second_level_centre"),
            lvl_all = add("second_level_all");
  ASSERT_TRUE(sign_c >= 0 && sign_all >= 0 && lvl_c >= 0 && lvl_all >= 0);
  // counted from the plan file: the centre node holds +u1, +u2, -u3 at 6.867 N and -u3 at three more levels
  EXPECT_EQ(r.additions[sign_c].extra_measurements, 6);
  EXPECT_EQ(r.additions[lvl_c].extra_measurements, 3);
  EXPECT_EQ(r.additions[sign_all].extra_measurements, static_cast<int>(p.items.size()));
  const DesignReport::PairHelp *gap = nullptr, *scale = nullptr;
  for (const auto& h : r.confounded) {
    if ((h.a == "clearance" && h.b == "base_compliance") || (h.a == "base_compliance" && h.b == "clearance")) gap = &h;
    if ((h.a == "camera_scale" && h.b == "compliance_scale") || (h.a == "compliance_scale" && h.b == "camera_scale")) scale = &h;
  }
  ASSERT_NE(gap, nullptr);
  ASSERT_NE(scale, nullptr);
  // Both a gap (c sign F, F >> breakaway) and a series spring (b F) are odd in F: at one |F| their sensitivities
  // stay parallel when the opposite sign is added. A second level F/2 on every measurement makes them, per axis,
  // (1, 1) against (F, F/2): cos = 1.5 / sqrt(2 x 1.25) = 3 / sqrt(10).
  EXPECT_GT(gap->cos_after[sign_all], 0.999);
  EXPECT_NEAR(gap->cos_after[lvl_all], 3 / std::sqrt(10.0), 1e-6);
  ASSERT_GE(gap->cheapest, 0);
  EXPECT_EQ(r.additions[gap->cheapest].name, "second_level_centre");
  // no load plan separates a camera scale from a compliance scale
  EXPECT_EQ(scale->cheapest, -1);
  for (double c : scale->cos_after) EXPECT_GT(c, 0.999);
}
