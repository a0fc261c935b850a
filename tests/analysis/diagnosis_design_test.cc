// Stage 8, design help: closed forms for clearance against base compliance, the scales no plan separates, and the
// curvature in the load a plan can or cannot see.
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

TEST(DesignHelp, ThesisPlanNeedsASecondLoadLevelForClearanceAndNothingSeparatesTheScales) {
  const Plan p = plan("thesis");
  const DesignReport r = design_plan(ModelKind::Vjm, dev(), dev().joint_set("thesis"), p);
  const int seen = static_cast<int>(candidate_library().selection_pool().size() - r.insensitive.size());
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
