// Stage 6, whiteness of the final residual: false alarms over many null campaigns, power on a structure the library
// cannot absorb, and the "not tested" state.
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
}  // namespace

TEST(DiagnosisWhiteness, NullCampaignsAreFlaggedAtMostAtTheStatedLevel) {
  Effects e;
  e.noise_sigma_m = 10e-6;
  int flagged = 0, n_z = 0;
  double z2 = 0;
  for (int s = 0; s < 50; ++s) {
    const Campaign c = sim(e, "thesis", 1000 + s);
    const Diagnosis d = diagnose(ctx(c));
    EXPECT_EQ(d.whiteness.alpha_family, 0.01);
    flagged += !d.whiteness.white();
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
    flagged += !d.whiteness.white();
    if (d.explained() && !d.whiteness.white()) {
      ++chi2_passed_but_flagged;
      EXPECT_NE(d.verdict.text.find("Residual not white: structure left at"), std::string::npos) << d.verdict.text;
      // it names u3, the axis the bowl lives on, and no other axis
      EXPECT_NE(d.verdict.text.find(", u3 ("), std::string::npos) << d.verdict.text;
      EXPECT_EQ(d.verdict.text.find(", u1 ("), std::string::npos) << d.verdict.text;
      EXPECT_EQ(d.verdict.text.find(", u2 ("), std::string::npos) << d.verdict.text;
    }
  }
  std::printf("bowl flagged in %d of %d campaigns, %d of them with chi2 passing\n", flagged, n, chi2_passed_but_flagged);
  EXPECT_GE(flagged, n - 2);  // power >= 5/6 at this size
  EXPECT_GE(chi2_passed_but_flagged, n / 2);
}

TEST(DiagnosisWhiteness, TooFewComponentsIsNotTestedNotWhite) {
  // Two nodes, one direction: no test has the terms it needs, which is its own state (the JSON says so too).
  Effects e;
  e.noise_sigma_m = 10e-6;
  Campaign c = sim(e, "thesis", 7);
  c.measurements.resize(2);
  c.directions.clear();
  const CampaignModel model(ctx(c));
  const Whiteness w = residual_whiteness(model, model.nominal(), 0);
  EXPECT_TRUE(w.tests.empty());
  EXPECT_EQ(w.state, WhitenessState::NotTested);
  EXPECT_FALSE(w.white());
  EXPECT_FALSE(w.not_white());
  const Diagnosis d = diagnose(model);
  EXPECT_NE(diagnosis_to_json(model, d).find("\"state\": \"not tested\""), std::string::npos);
}
