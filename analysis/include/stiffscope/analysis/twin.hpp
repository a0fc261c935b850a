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

// A joint DoF whose compliance varies with the crank angle of its leg (a brake or bearing whose stiffness depends
// on where the crank stands, thesis ch. 6): compliance x exp(at_edge s), s = (theta_i1 - theta_home) /
// (theta_edge - theta_home) with theta_home, theta_edge the leg's crank angle at the home node and at the node
// workspace_max_m on every axis (s = -1..1 over the workspace). To first order the factor is 1 + at_edge s (the
// gradient); the exponential keeps it positive for any at_edge. The stiffness is divided by the factor (after any
// JointScale); rigid and free DoFs are unchanged.
struct JointSlope {
  int joint = 0;
  int dof = 5;
  int leg = -1;
  double at_edge = 0;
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
  double camera_scale = 1;                   // measured = s R_cam d
  Vec3 camera_rotation_rad = Vec3::Zero();   // rotation vector of the camera-rig axis error
  Vec3 load_tilt_rad = Vec3::Zero();         // rotation vector applied to the applied load direction
  Vec3 clearance_m = Vec3::Zero();           // dead-zone half-width per base axis (a gap element in series at W_r)
  double clearance_breakaway_n = 0.05;       // force over which the gap closes (tanh law, see EFFECTS.md)
  double clearance_contact_n_per_m = 1e300;  // contact stiffness once the gap is closed (default: rigid contact)
  Vec3 encoder_rad = Vec3::Zero();           // crank encoder offset per leg: true theta1 = believed + offset
  Vec3 drift_m_per_capture = Vec3::Zero();   // camera drift with capture order
  double noise_sigma_m = 1e-5;               // isotropic measurement noise (the recorded covariance)
  // Linear effects of issue 3 section 1 (EFFECTS.md): position-dependent joints, load offset, 6x6 base spring.
  std::vector<JointSlope> joint_slopes;      // joint compliance exp(q s), s linear in the leg's crank angle
  Vec3 load_offset_m = Vec3::Zero();         // the load acts at W_r + r (base axes): it adds the moment r x F
  Mat6 base_compliance = Mat6::Zero();       // base/fixture spring at base_reference_point(), [m; rad] per [N; N m]
  // Hysteresis: joint friction lumped at W_r, a Coulomb slider per base axis in parallel with the device's elastic
  // compliance (EFFECTS.md); history-dependent, evaluated along the load path (friction_forces).
  Vec3 friction_n = Vec3::Zero();            // friction force limit f_a per base axis, N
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

// The joint set of one leg at a crank angle theta1: scaled_joints plus the joint slopes.
JointSet posed_joints(const DeviceModel& m, const JointSet& base, const Effects& e, int leg, double theta1);

// The normalised crank angle s of leg `leg` (JointSlope): 0 at the home node, 1 at workspace_max_m on every axis.
double crank_position(const DeviceModel& m, int leg, double theta1);
// Where the base spring acts: the centroid of the six clamped bracket ends (Wb1, Wb2 of every leg), base frame.
Vec3 base_reference_point(const DeviceModel& m);

// Wrist stiffness with per-leg joint sets (legs assembled at W_r exactly as wrist_stiffness does).
Mat6 wrist_stiffness_per_leg(ModelKind kind, const DeviceModel& m, const DevicePose& pose,
                             const std::array<JointSet, 3>& joints);

// Where the node really is when the device believes it is at `believed` (encoder error).
Vec3 true_node(const DeviceModel& m, const Vec3& believed, const Effects& e);

// The twin's noise-free measured displacement of W_r for one measurement (what the cameras would see).
// `m` must already carry the modulus effect (apply_modulus).
Vec3 twin_displacement(ModelKind kind, const DeviceModel& m, const JointSet& joints, const Effects& e,
                       const Vec3& believed_node, const Vec3& load_n, int capture_index);
// The same for a precomputed 6x6 compliance at W_r (with_base_spring(device_compliance6(...))): the wrench at W_r
// is [F - friction_force; r x F] with F the tilted load and r the load offset. `friction_force` (N, base axes, from
// friction_forces) is the part of the load the friction slider at W_r carries. `nl`: node_response at that node
// (needed when e has joint gaps or gravity preload).
Vec3 twin_displacement_from_compliance(const Mat6& c_wrist, const Effects& e, const Vec3& load_n, int capture_index,
                                       const Vec3& friction_force = Vec3::Zero(), const NodeResponse* nl = nullptr);

// The 6x6 compliance K^-1 of the model at W_r at the true node (joint scales, joint slopes, compliance scale).
Mat6 device_compliance6(ModelKind kind, const DeviceModel& m, const JointSet& joints, const Effects& e,
                        const Vec3& believed_node);
// Its translational 3x3 block.
Mat3 device_compliance(ModelKind kind, const DeviceModel& m, const JointSet& joints, const Effects& e,
                       const Vec3& believed_node);
// c_device in series with the base spring, transported from the base reference point to W_r:
// c + T C_b T^T with T = twist_transport(wrist_minus_base) (the wrist moves by the base's translation plus its
// rotation x (W_r - base point)).
Mat6 with_base_spring(const Mat6& c_device, const Effects& e, const Vec3& wrist_minus_base);

DeviceModel apply_modulus(const DeviceModel& m, double scale);

// Hysteresis (joint friction, EFFECTS.md). One quasi-static change of the true load to `load_n` from the elastic
// translation `d_prev` of the device: the new translation d minimises 1/2 d^T C^-1 d - F.d + sum_a f_a |d_a - d_prev_a|,
// i.e. F = C^-1 d + phi with |phi_a| <= f_a, and phi_a = f_a sign(d_a - d_prev_a) on every axis that moves (Coulomb).
// Solved exactly over the 27 stick/slip patterns. A negative f_a acts as the mirror image (phi_a of |f_a| with its
// sign flipped): not physical, only so that central differences at the bound f = 0 see the first-order effect.
Vec3 friction_step(const Mat3& c_device, const Vec3& friction_n, const Vec3& d_prev, const Vec3& load_n);
// One capture of a load path: where, along which direction label, the nominal load, its capture index and the device
// compliance there (3x3 translational block at the true node, as twin_displacement_from_compliance takes it).
struct LoadStep {
  Vec3 node_m;
  std::string direction;
  Vec3 load_n;
  int capture_index = 0;
  Mat3 c_device;
};
// The friction force phi per step along the load path of campaign.hpp: in capture order; arriving at another node
// starts from rest (d = 0, the reference capture); a change of direction first removes the load; the same direction
// changes the load directly. The true load R(load_tilt) F is used. All zero (and nothing solved) if friction_n is zero.
std::vector<Vec3> friction_forces(const std::vector<LoadStep>& steps, const Effects& e);

// Simulates a campaign: the plan's measurements on the twin, noise drawn with `seed`.
Campaign simulate(ModelKind kind, const DeviceModel& m, const JointSet& joints, const Effects& e, const Plan& plan,
                  std::uint64_t seed);

}  // namespace stiffscope::analysis
