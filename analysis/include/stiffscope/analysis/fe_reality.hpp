// analysis/fe_reality.hpp - a structural reality of HIPHAD built differently from the models under test. It shares
// only the device's geometry (the device file's lengths and the kinematics' node positions and frames) and
// connectivity (thesis Fig 3.7); the structure is its own:
//  - every link is cut into `segments_per_link` Timoshenko beam elements (shear deformation, shear area 5/6 A of a
//    solid rectangle), where the models under test use one Euler-Bernoulli element (SMA) or the cantilever spring (VJM);
//  - sections may follow another model: the torsion constant of a solid rectangle (Saint-Venant's series) where the
//    device file's Table 3.7 writes the polar moment Iy + Iz;
//  - joints are connectors between the nodes they join (penalty springs for the rigid directions);
//  - the platform is a stiff frame joined to each leg's tip; constraints are penalty springs, not multipliers;
//  - assembled sparse and solved by a sparse LDL^T (Eigen's SimplicialLDLT), not the KKT system of structure.cc.
// Its differences from the thesis device are data (FeReality), chosen by a test; the diagnosis is never told them.
#pragma once
#include <array>
#include <string>
#include <vector>

#include "stiffscope/analysis/campaign.hpp"
#include "stiffscope/analysis/kinematics.hpp"

namespace stiffscope::analysis {

struct FeReality {
  std::string name;
  int segments_per_link = 6;
  bool shear = true;                 // Timoshenko elements (false: Euler-Bernoulli segments)
  bool saint_venant_torsion = false; // solid-rectangle torsion constant where the section is one (A = b h within 2 %)
  // Per leg and link: factors on E*I_y, E*I_z (bending), G*J (torsion) and E*A; 1 = the device file's section.
  std::array<std::array<double, kLinksPerLeg>, 3> eiy{}, eiz{}, gj{}, ea{};
  // Per leg: each joint's stiffness in its frame (tx ty tz rx ry rz; kRigid, kFree or a spring).
  std::array<std::array<JointStiffness, kJointsPerLeg>, 3> joints{};
  // Throws std::invalid_argument naming the field when a value cannot be used.
  void check() const;
};

// The thesis device as this reality sees it: every factor 1, every leg with `joints`.
FeReality fe_reality_of(const std::array<JointStiffness, kJointsPerLeg>& joints, const std::string& name);

// The compliant displacement of W_r (dx dy dz in m, rx ry rz in rad, base frame) under each wrench at W_r
// (force N, moment N m), at the pose of wrist position `wrist_m`. One factorisation for all wrenches.
std::vector<Vec6> fe_displacements(const DeviceModel& m, const FeReality& r, const Vec3& wrist_m,
                                   const std::vector<Vec6>& wrenches);

// The noise-free translations of W_r for every measurement of campaign `c` (its nodes and loads).
std::vector<Vec3> fe_campaign_displacements(const DeviceModel& m, const FeReality& r, const Campaign& c);

// The torsion constant of a solid b x h rectangle (Saint-Venant's series; Timoshenko & Goodier, Theory of Elasticity, 109).
double rectangle_torsion_constant(double b_m, double h_m);

}  // namespace stiffscope::analysis
