// analysis/device.hpp - the immutable HIPHAD device model (geometry, sections, material, joint stiffness),
// loaded from config/hiphad.yaml. Per-node state lives elsewhere (LegPose / DevicePose), as in Pinocchio's
// Model/Data split: one DeviceModel is shared read-only by every computation.
#pragma once
#include <array>
#include <limits>
#include <map>
#include <string>

#include "stiffscope/analysis/beam.hpp"
#include "stiffscope/analysis/lie.hpp"

namespace stiffscope::analysis {

inline constexpr double kRigid = std::numeric_limits<double>::infinity();
inline constexpr double kFree = 0.0;

// Stiffness of one joint in its joint frame (z = joint axis, x = along the outgoing link, y = z cross x),
// order [t_x, t_y, t_z (N/m), r_x, r_y (tilt), r_z (about the axis) (N m/rad)].
// kRigid = a perfect constraint (Lagrange multiplier in SMA), kFree = a passive direction, else a spring.
using JointStiffness = Vec6;

// The seven revolute joints of a leg (thesis Fig 3.7 node numbering):
//  j1 nodes 1-3   driving crank pivot (actuator, braked during stiffness tests)
//  j2 nodes 2-5   second crank pivot of the parallelogram
//  j3 nodes 4-7   driving crank tip / coupler
//  j4 nodes 6-8   second crank tip / coupler
//  j5 nodes 9-10  parallelogram tip W_p / link 3 (theta_i3)
//  j6 nodes 12-13 elbow, link 3 / link 4 (theta_i4)
//  j7 node 17-T_i leg tip / mobile platform
inline constexpr int kJointsPerLeg = 7;

// The twelve elements of a leg, in the order of Table 3.7 (l11 and l12 share a section).
enum class Link { Wb1, Wb2, l11, l12, l21, l22, l31, l32, l41, l42, l43, l44 };
inline constexpr int kLinksPerLeg = 12;
const char* link_name(Link l);

struct DeviceGeometry {
  double crank_length_m = 0.065;          // l_i1 (Table 3.7, Table 3.5)
  double platform_offset_e_m = 0.0;       // E, eq 3.1: leg i attaches at T_i = W_r + E u_i
  std::array<double, 3> s_m{};            // S_i, eq 3.1
  std::array<double, 3> p_m{};            // P_i, eq 3.7: offset of the parallelogram plane
  double pivot_separation_m = 0.076;      // distance between the two crank pivots (= l21)
  double coupler_extension_m = 0.076;     // l22: coupler extension up to W_p
  int elbow_sign = +1;                    // branch of eq 3.19
  double crank_limit_rad = 0;             // |theta_i1| limit
  double singularity_margin_rad = 0;      // minimum distance of the elbow angle from 0 and pi
  double workspace_min_m = 0.160, workspace_max_m = 0.280, home_m = 0.220;
};

struct DeviceModel {
  std::string name;
  std::string source;  // the file it came from
  DeviceGeometry geometry;
  Material material;
  std::array<Section, kLinksPerLeg> sections{};  // indexed by Link
  std::array<JointStiffness, kJointsPerLeg> joints_rigid{};  // links-only model
  std::map<std::string, std::array<JointStiffness, kJointsPerLeg>> joint_sets;  // "thesis", ...
  Vec3 gravity_m_s2{0, 0, -9.81};
  double platform_mass_kg = 0;
  double default_force_n = 6.867;

  const Section& section(Link l) const { return sections[static_cast<int>(l)]; }
  double link3_length() const;  // l31 + l32
  double link4_length() const;  // l41 + ... + l44
  // The joint stiffness set by name ("rigid" or a key of joint_sets); throws naming the set if unknown.
  const std::array<JointStiffness, kJointsPerLeg>& joint_set(const std::string& name) const;
};

// Loads and checks a device file. Every failure is a std::runtime_error naming the file and the field,
// including values whose units cannot be right (a modulus in MPa, a length in mm).
DeviceModel load_device(const std::string& path);

// The file shipped with the sources (config/hiphad.yaml).
std::string default_device_path();

}  // namespace stiffscope::analysis
