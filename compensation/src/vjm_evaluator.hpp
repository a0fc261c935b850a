// compensation/vjm_evaluator.hpp - the VJM stiffness at W_r (thesis eq 2.35 / 3.74, the chain of analysis/stiffness.cc)
// for the compensator's hot path: everything that does not depend on the pose (the links' cantilever compliances, each
// joint's springs and passive directions) is computed once, each leg is evaluated in its own frame from its three joint
// angles only (no node table), and every matrix is fixed-size. For the joint sets whose free directions are the
// joints' own axes (the thesis's, the rigid set, diagnose --device-out's) the condensation of eq 2.35 takes its
// projection form K = P^T (P C P^T)^-1 P with P the wrenches that do no work on the passive twists: branch b's two
// parallel axes leave a 4x4 inverse, the chain's three parallel axes a 3x3 one on coordinates (only that block of the
// chain's compliance is carried). Other joint sets take the general form. tests/compensation/exact_test.cc holds every
// form to analysis::vjm_stiffness within 1e-9.
#pragma once
#include <array>

#include "stiffscope/analysis/stiffness.hpp"

namespace stiffscope::compensation {

// A leg's joint angles as sines and cosines (no trigonometric call on the hot path): crank theta_i1 (eq 3.5), W_p
// joint theta_i3 (eq 3.22) and theta_i3 + theta_i4 (link 4's direction, eq 3.20).
struct LegAngles {
  double s1 = 0, c1 = 1, s3 = 0, c3 = 1, s34 = 0, c34 = 1;
};

class VjmEvaluator {
 public:
  // Throws std::invalid_argument if a joint of the set has more than the chain can take (six passive directions).
  VjmEvaluator(const analysis::DeviceModel& m, const analysis::JointSet& joints);
  // K at W_r (base frame, [dP; delta]). Returns false if a branch is not positive definite (a mechanism).
  bool stiffness(const analysis::Vec3& wrist, const std::array<LegAngles, 3>& legs, analysis::Mat6& k) const noexcept;
  // The inverse of a symmetric positive definite 6x6 through its 3x3 blocks; false if it is not positive definite.
  static bool invert_spd(const analysis::Mat6& c, analysis::Mat6& out) noexcept;

 private:
  struct Dof {
    int axis;      // column of the joint frame
    bool rotation;
    double compliance;  // 1/k (springs only)
  };
  struct Joint {
    std::array<Dof, 6> springs{}, passive{};
    int n_springs = 0, n_passive = 0;
  };
  struct Chain;
  struct Nodes {  // a leg's node positions (leg frame) and link directions
    analysis::Vec3 crank, d3, d4, n0, n1, n3, n7, n8, n11, n16;
  };
  void add_joint(Chain& s, int joint, const analysis::Mat3& frame) const noexcept;
  void add_joint_block(analysis::Mat3& x, int joint, const analysis::Mat3& frame) const noexcept;
  Nodes nodes(int leg, const LegAngles& a) const noexcept;
  bool parallelogram(const Nodes& n, const LegAngles& a, analysis::Mat6& k) const noexcept;
  bool general_leg(const Nodes& n, const LegAngles& a, analysis::Mat6& k) const noexcept;
  bool planar_leg(const Nodes& n, const LegAngles& a, analysis::Mat3& k) const noexcept;

  const analysis::DeviceModel* m_;
  std::array<analysis::Mat6, analysis::kLinksPerLeg> local_{};  // cantilever compliances in the links' own frames
  analysis::Mat6 link3_{}, link4_{};  // the collinear segments l31+l32 and l41..l44 summed at their far tip
  analysis::Mat6 wb1_{}, wb2_{}, l21_{}, l22_{};  // the links whose frames do not move, in the leg frame
  analysis::Mat3 l22_block_{};                    // l22's {tx, ry, rz} block (planar_leg)
  std::array<Joint, analysis::kJointsPerLeg> joints_{};
  std::array<std::array<int, 3>, 3> axis_of_{};
  bool pair_form_ = false, planar_form_ = false;  // the projection forms of branch b and of the chain (vjm_evaluator.cc)  // leg frame axis a is base axis axis_of_[leg][a] (eq 3.75: a permutation)
};

}  // namespace stiffscope::compensation
