// Forward selection with look-ahead against the twin's ground truth: two large joint-stiffness errors that a single
// global scale mimics at first sight. Greedy selection takes the scale and never recovers; the look-ahead finds the
// truth. Truth: braked actuators 5x and elbow tilts 6x stiffer (the demo's set, config/effects/realistic.yaml).
#include <gtest/gtest.h>

#include <algorithm>

#include "stiffscope/analysis/diagnosis.hpp"
#include "stiffscope/analysis/hiphad.hpp"

using namespace stiffscope::analysis;

namespace {
std::vector<std::string> names(const FitResult& f) {
  std::vector<std::string> n;
  for (int c : f.candidates) n.push_back(candidate_library()[c].name);
  std::sort(n.begin(), n.end());
  return n;
}
}  // namespace

TEST(Selection, LookAheadFindsTwoJointErrorsThatGreedyMistakesForAScale) {
  const DeviceModel m = load_device(default_device_path());
  Effects e;
  e.joint_scales.push_back({0, 5, -1, 5.0});  // j1 rz x5
  e.joint_scales.push_back({5, 3, -1, 6.0});  // j6 rx x6
  e.joint_scales.push_back({5, 4, -1, 6.0});  // j6 ry x6
  e.noise_sigma_m = 10e-6;
  const Plan plan = load_plan(std::string(STIFFSCOPE_SOURCE_DIR) + "/config/plans/thesis.yaml", m);
  const Campaign c = simulate(ModelKind::Vjm, m, m.joint_set("thesis"), e, plan, 3);
  const DiagnosisContext ctx{ModelKind::Vjm, &m, m.joint_set("thesis"), &c};

  DiagnoseOptions greedy;
  greedy.lookahead = 1;
  const Diagnosis g = diagnose(ctx, greedy);
  const auto gn = names(g.final_fit);
  EXPECT_TRUE(std::find(gn.begin(), gn.end(), "compliance_scale") != gn.end() ||
              std::find(gn.begin(), gn.end(), "camera_scale") != gn.end())
      << g.verdict;

  const Diagnosis d = diagnose(ctx);
  EXPECT_EQ(names(d.final_fit), (std::vector<std::string>{"j1_rz_all", "j6_tilt_all"})) << d.verdict;
  EXPECT_TRUE(d.explained) << d.verdict;
  // p = 1/scale - 1: -0.8 for x5, -0.833 for x6
  for (size_t k = 0; k < d.final_fit.candidates.size(); ++k) {
    const double truth = candidate_library()[d.final_fit.candidates[k]].name == "j1_rz_all" ? -0.8 : 1.0 / 6 - 1;
    EXPECT_NEAR(d.final_fit.params[k], truth, 4 * d.final_fit.sigma[k]) << d.verdict;
  }
  EXPECT_LT(d.final_fit.chi2, g.final_fit.chi2);
}
