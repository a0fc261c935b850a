#include <gtest/gtest.h>

#include <cmath>

#include "stiffscope/analysis/hiphad.hpp"

using namespace stiffscope::analysis;

namespace {
const DeviceModel& model() {
  static const DeviceModel m = load_device(default_device_path());
  return m;
}
}  // namespace

TEST(Kinematics, InverseThenForwardRoundTripsAtAll27Nodes) {
  for (const Vec3& w : thesis_grid(model())) {
    const DevicePose p = inverse_kinematics(model(), w);
    const std::array<double, 3> th{p.legs[0].theta1, p.legs[1].theta1, p.legs[2].theta1};
    EXPECT_LT((wrist_from_actuators(model(), th) - w).norm(), 1e-12);
    for (int leg = 0; leg < 3; ++leg) {
      const LegPose& l = p.legs[leg];
      EXPECT_LT((wrist_from_leg_joints(model(), leg, l.theta1, l.theta3, l.theta4) - w).norm(), 1e-12) << leg;
      // The chain's own link lengths are kept and the platform joint undoes the planar rotation.
      EXPECT_NEAR((l.node[11] - l.node[8]).norm(), model().link3_length(), 1e-12);
      EXPECT_NEAR((l.node[16] - l.node[11]).norm(), model().link4_length(), 1e-12);
      EXPECT_NEAR(l.theta5 + l.theta3 + l.theta4, 0.0, 1e-15);
      // The parallelogram keeps the coupler parallel to the ground link (eq 3.6).
      EXPECT_NEAR(((l.node[7] - l.node[6]) - (l.node[1] - l.node[0])).norm(), 0.0, 1e-12);
    }
  }
}

TEST(Kinematics, CrankAnglesMatchTable35AndStayNearSeventyDegrees) {
  // Table 3.5: asin(60.98 / 65) = 69.74 deg.
  EXPECT_NEAR(std::asin(0.06098 / model().geometry.crank_length_m) * 180 / M_PI, 69.74, 0.01);
  const DevicePose lo = inverse_kinematics(model(), Vec3(0.16, 0.16, 0.16));
  const DevicePose hi = inverse_kinematics(model(), Vec3(0.28, 0.28, 0.28));
  for (int leg = 0; leg < 3; ++leg) {
    EXPECT_NEAR(lo.legs[leg].theta1 * 180 / M_PI, -67.38, 0.01);
    EXPECT_NEAR(hi.legs[leg].theta1 * 180 / M_PI, 67.38, 0.01);
  }
}

TEST(Kinematics, WholeWorkspaceKeepsMarginToSingularities) {
  double worst = M_PI;
  for (double x = 0.16; x <= 0.28 + 1e-9; x += 0.01)
    for (double y = 0.16; y <= 0.28 + 1e-9; y += 0.01)
      for (double z = 0.16; z <= 0.28 + 1e-9; z += 0.01) {
        const DevicePose p = inverse_kinematics(model(), Vec3(x, y, z));
        for (const auto& l : p.legs) worst = std::min({worst, std::abs(l.theta4), M_PI - std::abs(l.theta4)});
      }
  std::cout << "smallest elbow distance from a singularity over the 160-280 mm cube: " << worst * 180 / M_PI
            << " deg\n";
  EXPECT_GT(worst * 180 / M_PI, 20.0);
}

TEST(Kinematics, UnreachableSingularAndNonFinitePosesAreClearErrors) {
  try {
    inverse_kinematics(model(), Vec3(0.40, 0.22, 0.22));
    FAIL() << "a wrist beyond the crank limit was accepted";
  } catch (const KinematicsError& e) {
    EXPECT_NE(std::string(e.what()).find("leg 1"), std::string::npos) << e.what();
  }
  try {
    inverse_kinematics(model(), Vec3(0.22, 0.22, 0.60));
    FAIL();
  } catch (const KinematicsError& e) {
    EXPECT_NE(std::string(e.what()).find("cannot reach the wrist"), std::string::npos) << e.what();
  }
  EXPECT_THROW(inverse_kinematics(model(), Vec3(NAN, 0.22, 0.22)), KinematicsError);
  // A model that demands a 30 deg margin must refuse the folded corner as singular, not return NaN.
  DeviceModel strict = model();
  strict.geometry.singularity_margin_rad = 30 * M_PI / 180;
  try {
    inverse_kinematics(strict, Vec3(0.22, 0.16, 0.16));
    FAIL();
  } catch (const KinematicsError& e) {
    EXPECT_NE(std::string(e.what()).find("singular"), std::string::npos) << e.what();
  }
}

TEST(Kinematics, LegsAreCyclicRotationsOfLegOne) {
  EXPECT_NEAR(leg_rotation(1).determinant(), 1.0, 1e-15);
  EXPECT_LT((leg_rotation(1) * Vec3::UnitX() - Vec3::UnitY()).norm(), 1e-15);  // eq 3.8: leg 2 drives u2
  EXPECT_LT((leg_rotation(2) * Vec3::UnitX() - Vec3::UnitZ()).norm(), 1e-15);  // eq 3.9: leg 3 drives u3
  // By symmetry the leg-2 pose at (y, z, x) is the leg-1 pose at (x, y, z) turned.
  const DevicePose a = inverse_kinematics(model(), Vec3(0.17, 0.25, 0.21));
  const DevicePose b = inverse_kinematics(model(), Vec3(0.21, 0.17, 0.25));
  for (int n = 0; n < kNodesPerLeg; ++n)
    EXPECT_LT((leg_rotation(1) * a.legs[0].node[n] - b.legs[1].node[n]).norm(), 1e-12);
}
