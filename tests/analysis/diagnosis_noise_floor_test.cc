// Stage 1, the noise floor: from the covariances and from repetitions, against the simulated sigma.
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

TEST(DiagnosisNoiseFloor, NoiseFloorFromRepetitionsMatchesTheSimulatedSigma) {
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
  EXPECT_NEAR(d.noise.sigma_repeat_m, 15e-6, 4 * 15e-6 / std::sqrt(2.0 * 252));
}
