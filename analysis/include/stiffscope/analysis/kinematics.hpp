// analysis/kinematics.hpp - HIPHAD forward and inverse kinematics of all three legs, passive joints included
// (thesis eqs 3.1-3.22). Leg 1 is computed in its own frame; legs 2 and 3 are the same leg turned by the cyclic
// rotations of eqs 3.75-3.76 (see MODEL.md for why eq 3.76 is used as R2^2).
#pragma once
#include <array>
#include <stdexcept>

#include "stiffscope/analysis/device.hpp"

namespace stiffscope::analysis {

// An unreachable or singular pose, or a non-finite input: the message says which leg and why.
struct KinematicsError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

inline constexpr int kNodesPerLeg = 17;  // thesis Fig 3.7: N1..N17 (index 0..16)

// Per-node state of one leg (the mutable "Data" next to the immutable DeviceModel).
struct LegPose {
  int leg = 0;                 // 0, 1, 2
  Mat3 leg_rotation;           // leg frame -> base frame (R2^(leg))
  double theta1 = 0;           // theta_i1, actuated crank angle (eq 3.5); theta_i2 = -theta_i1 (eq 3.6)
  double theta3 = 0;           // theta_i3, W_p joint (eq 3.22)
  double theta4 = 0;           // theta_i4, elbow (eq 3.20)
  double theta5 = 0;           // platform joint, keeps the platform orientation: -(theta3 + theta4)
  std::array<Vec3, kNodesPerLeg> node{};     // base-frame positions of N1..N17
  Vec3 ground_wb1, ground_wb2;               // clamped ends of the base brackets
  std::array<Mat3, kLinksPerLeg> link_frame{};    // local axes (columns) of each element, base frame
  std::array<Mat3, kJointsPerLeg> joint_frame{};  // z = joint axis, base frame
  Vec3 tip() const { return node[16]; }      // T_i: where the leg meets the platform
};

struct DevicePose {
  Vec3 wrist;                  // W_r, base frame
  std::array<LegPose, 3> legs;
};

// Cyclic leg rotation (eq 3.75 for leg 2, its square for leg 3): u1 -> u2 -> u3 -> u1.
Mat3 leg_rotation(int leg);

// Inverse kinematics for a wrist position (m). Throws KinematicsError for an unreachable or singular pose.
DevicePose inverse_kinematics(const DeviceModel& model, const Vec3& wrist);

// Forward kinematics from the actuated joints only (eq 3.1).
Vec3 wrist_from_actuators(const DeviceModel& model, const std::array<double, 3>& theta1);

// Forward kinematics along one leg's chain from its joint angles (crank, W_p joint, elbow): returns W_r as
// that leg sees it (T_i - E u_i). All three legs agree for a consistent set of angles.
Vec3 wrist_from_leg_joints(const DeviceModel& model, int leg, double theta1, double theta3, double theta4);

// The 27 measurement nodes of the thesis (160/220/280 mm on each axis), u1 fastest.
std::array<Vec3, 27> thesis_grid(const DeviceModel& model);

}  // namespace stiffscope::analysis
