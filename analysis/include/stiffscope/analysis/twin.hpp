// analysis/twin.hpp - the "real" HIPHAD: the nominal model plus effects it lacks (analysis/EFFECTS.md), and the
// simulator that turns a plan into a measured campaign. Every parameter at its default means "no effect".
#pragma once
#include <cstdint>
#include <string>
#include <vector>

#include "stiffscope/analysis/campaign.hpp"
#include "stiffscope/analysis/stiffness.hpp"

namespace stiffscope::analysis {

// Multiplies the stiffness of one joint DoF (joint 0..6 = j1..j7, dof 0..5 = tx ty tz rx ry rz) of one leg
// (0..2) or of all legs (-1). Rigid (inf) and free (0) DoFs are unchanged by any scale.
struct JointScale {
  int joint = 0;
  int dof = 5;
  int leg = -1;
  double scale = 1;
};

// A dead zone (backlash) in one joint DoF of one leg: the joint law is tau(phi) = 0 for |phi| < c and
// k0 (|phi| - c) sign(phi) beyond, k0 = that DoF's spring in the twin's joint set (the contact stiffness).
struct JointGap {
  int joint = 0;  // 0..6 = j1..j7
  int dof = 5;    // 0..5 = tx ty tz rx ry rz
  int leg = 0;    // 0..2
  double half_gap = 0;  // c, rad (m for a translational DoF)
  bool preloaded = false;  // measured from the state under gravity even without Effects::gravity_preload
};

struct Effects {
  std::vector<JointScale> joint_scales;
  double modulus_scale = 1;                  // link Young's and shear modulus multiplier
  double compliance_scale = 1;               // global multiplier of the model's compliance K^-1
  Vec3 base_compliance_m_per_n = Vec3::Zero();  // diagonal translational compliance in series at W_r (base axes)
  double camera_scale = 1;                   // measured = s R_cam d
  Vec3 camera_rotation_rad = Vec3::Zero();   // rotation vector of the camera-rig axis error
  Vec3 load_tilt_rad = Vec3::Zero();         // rotation vector applied to the applied load direction
  Vec3 clearance_m = Vec3::Zero();           // dead-zone half-width per base axis (a gap element in series at W_r)
  double clearance_breakaway_n = 0.05;       // force over which the gap closes (tanh law, see EFFECTS.md)
  double clearance_contact_n_per_m = 1e300;  // contact stiffness once the gap is closed (default: rigid contact)
  Vec3 encoder_rad = Vec3::Zero();           // crank encoder offset per leg: true theta1 = believed + offset
  Vec3 drift_m_per_capture = Vec3::Zero();   // camera drift with capture order
  double noise_sigma_m = 1e-5;               // isotropic measurement noise (the recorded covariance)
  // Non-linear effects (EFFECTS.md): joint dead zones solved exactly, and the gravity preload that decides on
  // which side of each gap (joint dead zones and the lumped clearance) the device rests before the test load.
  std::vector<JointGap> joint_gaps;
  bool gravity_preload = false;              // displacements are measured from the state under gravity
  double preload_mass_scale = 1;             // multiplies every mass of the device file (links, platform)
};

// What the exact dead-zone solve needs of the linear model (SMA, at one node) for one joint DoF. With a pair
// torque r across the joint the linear model (spring k0) turns the joint by g0 r and the wrist by g0 r u; a wrist
// force f turns it by a = g0 u_t . f (reciprocity). Then the joint rotation phi solves phi - beta sat_c(phi) = a
// with beta = g0 k0 (1: nothing but the joint's spring holds that DoF, as for the braked actuator).
struct JointGapResponse {
  Vec6 twist_per_rad = Vec6::Zero();  // u
  double beta = 0;                    // g0 k0 in [0, 1]
  double k0 = 0;                      // N m/rad (or N/m for a translational DoF)
  double preload_rad = 0;             // the linear model's joint rotation under gravity (0 without preload)
  double load_rad(const Vec3& f) const { return beta / k0 * twist_per_rad.head<3>().dot(f); }
};
// Per-node data of the non-linear effects (empty when there are none).
struct NodeResponse {
  Vec3 gravity_force_n = Vec3::Zero();  // wrist-equivalent weight (with gravity_preload): the lumped gap's preload
  std::vector<JointGapResponse> gaps;   // one per Effects::joint_gaps, same order
};
// Computes it at the true node. Throws one sentence if a gap's DoF has no finite spring or the model is vjm-thesis.
NodeResponse node_response(ModelKind kind, const DeviceModel& m, const JointSet& joints, const Effects& e,
                           const Vec3& believed_node);
// The exact solution phi of phi - beta sat_c(phi) = a (the dead-zone joint in the linear structure).
double joint_gap_rotation(double a, double beta, double c);
// The wrist displacement the gap adds to the linear model's under the wrist force f, from the reference state
// (gravity alone with preload, else the centred joint at zero load).
Vec3 joint_gap_displacement(const JointGapResponse& r, double c, const Vec3& f);

// Reads config/effects/*.yaml (mm / mrad / mm per N at the edge; documented in EFFECTS.md). Throws one sentence
// naming the file and field.
Effects load_effects(const std::string& path);

// The joint set with the effects' joint scales applied for one leg.
JointSet scaled_joints(const JointSet& base, const Effects& e, int leg);

// Wrist stiffness with per-leg joint sets (legs assembled at W_r exactly as wrist_stiffness does).
Mat6 wrist_stiffness_per_leg(ModelKind kind, const DeviceModel& m, const DevicePose& pose,
                             const std::array<JointSet, 3>& joints);

// Where the node really is when the device believes it is at `believed` (encoder error).
Vec3 true_node(const DeviceModel& m, const Vec3& believed, const Effects& e);

// The twin's noise-free measured displacement for one measurement (what the cameras would see).
// `m` must already carry the modulus effect (apply_modulus).
Vec3 twin_displacement(ModelKind kind, const DeviceModel& m, const JointSet& joints, const Effects& e,
                       const Vec3& believed_node, const Vec3& load_n, int capture_index);
// The same for a precomputed compliance (3x3 force->translation block at the true node).
// `nl`: node_response at that node (needed when e has joint gaps or gravity preload).
Vec3 twin_displacement_from_compliance(const Mat3& c_device, const Effects& e, const Vec3& load_n, int capture_index,
                                       const NodeResponse* nl = nullptr);

// The translational 3x3 compliance of the model at the true node (with joint scales and compliance scale).
Mat3 device_compliance(ModelKind kind, const DeviceModel& m, const JointSet& joints, const Effects& e,
                       const Vec3& believed_node);

DeviceModel apply_modulus(const DeviceModel& m, double scale);

// Simulates a campaign: the plan's measurements on the twin, noise drawn with `seed`.
Campaign simulate(ModelKind kind, const DeviceModel& m, const JointSet& joints, const Effects& e, const Plan& plan,
                  std::uint64_t seed);

}  // namespace stiffscope::analysis
