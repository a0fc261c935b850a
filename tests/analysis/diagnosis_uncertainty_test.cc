// Stage 5, uncertainty and how far: sigmas that cover the truth, held-out RMSE per axis against the nominal model's
// (named for what they hold), and the share of the gap closed per axis against its closed form.
#include <gtest/gtest.h>

#include <cmath>

#include "fixtures.hpp"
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
