// Stage 5, uncertainty and how far: sigmas that cover the truth, held-out RMSE per axis against the nominal model's
// (named for what they hold), and the share of the gap closed per axis against its closed form.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <random>

#include "fixtures.hpp"
#include "stiffscope/analysis/blindtest.hpp"
#include "stiffscope/analysis/diagnosis.hpp"

using namespace stiffscope::analysis;

namespace {
using stiffscope_test::ctx;
using stiffscope_test::sim;
}  // namespace

TEST(DiagnosisUncertainty, HowFarPerAxisIsTheNominalAgainstTheHeldOutRmse) {
  Effects e;
  e.noise_sigma_m = 10e-6;
  e.joint_scales.push_back({0, 5, -1, 0.7});
  const Campaign c = sim(e, "extended", 51);
  const CampaignModel model(ctx(c));
  const Diagnosis d = diagnose(model);
  const Uncertainty& u = d.result;
  ASSERT_EQ(u.effects.size(), 1u) << d.verdict.text;
  // the nominal model's RMSE is its residual's, per axis (it fits nothing: there is nothing to hold out)
  const Vec3 nominal = rmse_per_axis(c, model.residual(model.nominal()));
  for (int a = 0; a < 3; ++a) EXPECT_NEAR(u.nominal_rmse_axis_m[a], nominal[a], 1e-15);
  // held out: each node predicted without itself is worse than in-sample, and near sigma when explained
  EXPECT_GE(u.heldout_rmse_after_m, u.insample_rmse_after_m);
  EXPECT_LT(u.heldout_rmse_after_m, 1.1 * 10e-6);
  for (int a = 0; a < 3; ++a)
    EXPECT_NEAR(u.gap_closed_axis[a], (u.nominal_rmse_axis_m[a] - u.heldout_rmse_axis_after_m[a]) / (u.nominal_rmse_axis_m[a] - 10e-6), 1e-12);
  // the stiffness in N m/rad with its ratio to the thesis's 11.0974, within 4 sigma of 0.7 x
  const DeviceStatement& s = u.effects[0].statements[0];
  EXPECT_EQ(s.unit, "N m/rad");
  EXPECT_NEAR(s.value, 0.7 * 11.0974, 4 * s.sigma);
  EXPECT_NEAR(s.nominal, 11.0974, 1e-9);
  // the JSON names them for what they hold
  const std::string j = diagnosis_to_json(model, d);
  EXPECT_NE(j.find("\"nominal_rmse_mm\""), std::string::npos);
  EXPECT_NE(j.find("\"heldout_rmse_after_per_axis_mm\""), std::string::npos);
  EXPECT_EQ(j.find("rmse_before_mm"), std::string::npos);
}

// The 90 % intervals are what they say: for linear candidates (a compliance scale, the base spring's three
// compliances) and non-linear ones (an actuator dead zone, the wrist clearance's three half-widths), each at 2 sigma
// rms on the extended plan, 400 noise draws of a campaign the candidate itself predicts give estimate +- 1.645 sigma
// around the truth at 90 % within 3.3 binomial standard deviations, and the errors over sigma an RMS of 1 within 3.3
// of its standard error. So the blind test's coverage (0.891 extended, 0.934 thesis, seed 7, about 200 parameters
// each, sd 0.021) differs from 0.90 by its noise, not by the intervals.
TEST(DiagnosisUncertainty, NinetyPercentIntervalsCoverTheTruthAtTheirLevel) {
  const Campaign base = stiffscope_test::noise_free_campaign("extended");
  const CampaignModel model0(ctx(base));
  std::mt19937_64 rng(5);
  for (const char* name : {"compliance_scale", "base_compliance", "backlash_j1_leg2", "clearance"}) {
    const int c = find_candidate(name);
    ASSERT_GE(c, 0) << name;
    const Candidate& cand = model0.table()[c];
    std::vector<double> p(cand.params.size());
    for (size_t q = 0; q < p.size(); ++q) p[q] = 1.0 + 0.3 * static_cast<double>(q);
    for (int it = 0; it < 2; ++it) {  // to 2 sigma rms over the campaign
      const std::vector<Vec3> pr = model0.predict({c}, p.data());
      double ss = 0;
      for (size_t i = 0; i < pr.size(); ++i) ss += (pr[i] - model0.nominal()[i]).squaredNorm();
      for (double& x : p) x *= 2 * 10e-6 / std::sqrt(ss / (3.0 * static_cast<double>(pr.size())));
    }
    const std::vector<Vec3> clean = model0.predict({c}, p.data());
    int inside = 0, n = 0;
    double z2 = 0;
    for (int t = 0; t < 400; ++t) {
      const Campaign cn = noisy_campaign(base, clean, 10e-6, rng);
      const CampaignModel m(ctx(cn));
      const FitResult f = fit_candidates(m, {c}, {}, p, true);
      for (size_t q = 0; q < p.size(); ++q) {
        ASSERT_TRUE(std::isfinite(f.sigma[q])) << name;
        const double z = (f.params[q] - p[q]) / f.sigma[q];
        z2 += z * z;
        inside += std::abs(z) <= 1.645;
        ++n;
      }
    }
    const double coverage = static_cast<double>(inside) / n, rms = std::sqrt(z2 / n);
    std::printf("%s (%zu parameters): coverage %.3f of %d, RMS error/sigma %.3f\n", name, p.size(), coverage, n, rms);
    EXPECT_NEAR(coverage, 0.90, 3.3 * std::sqrt(0.09 / n)) << name;
    EXPECT_NEAR(rms, 1.0, 3.3 / std::sqrt(2.0 * n)) << name;
  }
}
