// analysis/stiffness.hpp - HIPHAD Cartesian stiffness at the wrist point: VJM (thesis 2.3.3, 3.7), SMA
// (2.3.1, 3.6) and the thesis's reduced VJM (Table 3.8), plus the literal full-system references.
#pragma once
#include <array>
#include <string>
#include <vector>

#include "stiffscope/analysis/kinematics.hpp"
#include "stiffscope/analysis/structure.hpp"

namespace stiffscope::analysis {

using JointSet = std::array<JointStiffness, kJointsPerLeg>;

enum class ModelKind {
  Vjm,        // 6-DoF virtual springs for every link segment, joint springs, passive joints (eq 2.35)
  Sma,        // 12x12 beam elements, joints as constraints/springs, chain condensation (eqs 2.10-2.30)
  VjmThesis,  // the thesis's reduced VJM: rigid links, the Table 3.8 joint springs, legs summed at W_r (3.77)
};
ModelKind parse_model_kind(const std::string& name);  // "vjm", "sma", "vjm-thesis"; throws naming it
const char* model_name(ModelKind k);

// One step of a leg's topology (shared by every solver so they walk the same structure).
struct LegStep {
  enum Kind { kBeam, kJoint } kind;
  int index;  // Link or joint index (0..6)
  int a, b;   // leg node indices 0..16, kLegGround, or kLegPlatform (T_i on the platform)
};
inline constexpr int kLegGround = -1;
inline constexpr int kLegPlatform = 17;
struct LegTopology {
  std::vector<LegStep> branch_a;  // ground -> Wb1 -> j1 -> l11 -> j3 -> l21 -> N8
  std::vector<LegStep> branch_b;  // ground -> Wb2 -> j2 -> l12 -> j4 -> N8
  std::vector<LegStep> chain;     // N8 -> l22 -> j5 -> l31, l32 -> j6 -> l41..l44 -> j7 -> platform
  int merge_node = 7;             // N8, where the parallelogram loop closes
};
const LegTopology& leg_topology();

// 6x6 Cartesian stiffness at the wrist point W_r (base frame, twist order [dP; delta]).
Mat6 wrist_stiffness(ModelKind kind, const DeviceModel& m, const DevicePose& pose, const JointSet& joints);
Mat6 vjm_stiffness(const DeviceModel& m, const DevicePose& pose, const JointSet& joints);
Mat6 sma_stiffness(const DeviceModel& m, const DevicePose& pose, const JointSet& joints);
Mat6 vjm_thesis_stiffness(const DeviceModel& m, const DevicePose& pose, const JointSet& joints);

// The stiffness of each leg at its platform joint T_i (before the platform sum), SMA or VJM.
std::array<Mat6, 3> leg_stiffness(ModelKind kind, const DeviceModel& m, const DevicePose& pose,
                                  const JointSet& joints);
// The same for one leg (0..2) only.
Mat6 leg_stiffness(ModelKind kind, const DeviceModel& m, const DevicePose& pose, const JointSet& joints, int leg);

// Gravity: the wrench at W_r equivalent to the links' and platform's weight (SMA condensation of the nodal
// loads, eq 2.25 F_E). With it the gravity displacement is K^-1 * gravity_wrench.
Vec6 sma_gravity_wrench(const DeviceModel& m, const DevicePose& pose, const JointSet& joints);
// The same with one joint set per leg.
Vec6 sma_gravity_wrench(const DeviceModel& m, const DevicePose& pose, const std::array<JointSet, 3>& joints);

// Compliant displacement for a wrench at W_r; throws if K is not positive definite.
Vec6 compliant_displacement(const Mat6& k, const Vec6& wrench);

// Literal references: the whole device as one structure (3 x 17 nodes + platform), solved directly.
struct DeviceStructure {
  Structure structure;
  int wrist_node = -1;
  NodalWrenches gravity;  // nodal weights (SMA structure only)
};
DeviceStructure build_sma_structure(const DeviceModel& m, const DevicePose& pose, const JointSet& joints);
// VJM as a network of rigid bodies joined by the virtual springs and joints (no Jacobians).
DeviceStructure build_vjm_network(const DeviceModel& m, const DevicePose& pose, const JointSet& joints);

}  // namespace stiffscope::analysis
