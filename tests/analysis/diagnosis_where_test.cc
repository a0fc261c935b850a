// Stage 2, where the gap is: the load dimension separates a step from a slope, and the residual correlates with the
// time since the reference under drift (closed forms).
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
}  // namespace

TEST(DiagnosisWhere, LoadDimensionSeparatesAStepFromASlope) {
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
  for (const auto& ls : d.where.load_series) {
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
  for (const auto& ls : d2.where.load_series) {
    const auto at = [&](const std::string& t) { return std::find(ls.terms.begin(), ls.terms.end(), t) - ls.terms.begin(); };
    if (ls.terms.size() < 2) continue;
    EXPECT_NEAR(ls.value[at("step_m")], 0, 4.5 * ls.sigma[at("step_m")]);
    slopes += std::abs(ls.value[at("slope_m_per_n")]) > 5 * ls.sigma[at("slope_m_per_n")];
  }
  EXPECT_GT(slopes, 27);  // most of the 81 node/axis series show the softening as a slope
}

TEST(DiagnosisWhere, ResidualCorrelatesWithTheTimeSinceTheReferenceUnderDrift) {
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
  EXPECT_NEAR(d.where.residual_correlation(2, 3), rho, 3 * (1 - rho * rho) / std::sqrt(n));  // 3 sd of a sample correlation
  EXPECT_LT(std::abs(d.where.residual_correlation(0, 3)), 0.2);
  // and the selection names drift (um/min)
  const Diagnosis full = diagnose(ctx(c));
  ASSERT_EQ(full.final_fit().candidates.size(), 1u) << full.verdict.text;
  EXPECT_EQ(candidate_library()[full.final_fit().candidates[0]].name, "drift");
  EXPECT_NEAR(full.final_fit().params[2], 9.0, 4 * full.final_fit().sigma[2]);
}
