// analysis/twin.hpp - the "real" HIPHAD: the nominal model plus effects it lacks (analysis/EFFECTS.md), and the
// simulator that turns a plan into a measured campaign. Every parameter at its default means "no effect".
#pragma once
#include <cstdint>
#include <functional>
#include <map>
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

// Multiplies one section property of one link (Link index 0..11) of one leg (0..2) or of all legs (-1):
// property 0 = E A (axial), 1 = E I_y, 2 = E I_z (bending about the section's local y / z), 3 = G J (torsion).
enum class SectionProperty { Axial = 0, BendingY = 1, BendingZ = 2, Torsion = 3 };
struct LinkScale {
  int link = 0;
  SectionProperty property = SectionProperty::Torsion;
  int leg = -1;
  double scale = 1;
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
  // Camera drift: the cameras (or the base) move slowly, so a displacement measured between a node's unloaded
  // reference capture and its loaded capture carries drift x (time_s - reference_time_s).
  Vec3 drift_m_per_s = Vec3::Zero();
  // Measurement noise of one displacement (reference to loaded capture): translation sigma per axis, rotation sigma
  // per axis (chosen: 10 um over a ~50 mm plate radius ~ 0.2 mrad), and the share of its variance that comes from
  // the reference capture. That share is common to every measurement with the same reference (their cross
  // covariance); 0 = independent displacements.
  double noise_sigma_m = 1e-5;
  double noise_sigma_rad = 2e-4;
  double reference_noise_share = 0;
  // Linear effects (EFFECTS.md): position-dependent joints, load offset, 6x6 base spring.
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
  // Link stiffness by section property (EA, EI about each axis, GJ) per link and leg (the twin's element effects).
  std::vector<LinkScale> link_scales;
  // The state of effects added to the registry (effect.hpp) by a program: their numbers, by effect name.
  std::map<std::string, std::vector<double>> extra;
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
// The wrist twist (translation, rotation) the gap adds to the linear model's under the wrist force f, from the
// reference state (gravity alone with preload, else the centred joint at zero load).
Vec6 joint_gap_twist(const JointGapResponse& r, double c, const Vec3& f);
inline Vec3 joint_gap_displacement(const JointGapResponse& r, double c, const Vec3& f) { return joint_gap_twist(r, c, f).head<3>(); }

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

// The device model each leg sees: `m` with the effects' link scales of that leg applied to its sections.
std::array<DeviceModel, 3> leg_models(const DeviceModel& m, const Effects& e);

// Wrist stiffness with per-leg joint sets (legs assembled at W_r exactly as wrist_stiffness does).
Mat6 wrist_stiffness_per_leg(ModelKind kind, const DeviceModel& m, const DevicePose& pose,
                             const std::array<JointSet, 3>& joints);

// Where the node really is when the device believes it is at `believed` (encoder error).
Vec3 true_node(const DeviceModel& m, const Vec3& believed, const Effects& e);

// The twin's full 6-DoF displacement for one capture, from its node's unloaded reference capture, in the device axes:
// a twist [translation of W_r (m); rotation vector of the platform (rad)], every effect of `e` included.
//   physical: what the platform does - the 6x6 compliance at the true node (joint scales and slopes, links, modulus,
//             compliance scale, base spring) under the wrench [F - friction; r x F] of the tilted load F, plus the
//             lumped clearance (translation only), the joint dead zones (their full twist) and any custom motion.
//             An image simulator moves the plate by this (and models its own camera errors).
//   measured: physical as the cameras report it: translation x camera_scale, both parts turned by camera_rotation,
//             plus drift x seconds_since_reference (noise not included).
struct WristMotion {
  Vec6 physical = Vec6::Zero();
  Vec6 measured = Vec6::Zero();
};
// From the model (`m` must already carry the modulus effect: apply_modulus; friction is history-dependent and not
// included here: pass its force to twin_wrist_motion_from_compliance, from friction_forces over the load path).
WristMotion twin_wrist_motion(ModelKind kind, const DeviceModel& m, const JointSet& joints, const Effects& e,
                              const Vec3& believed_node, const Vec3& load_n, double seconds_since_reference = 0);
// The same for a precomputed 6x6 compliance at W_r (with_base_spring(device_compliance6(...))). `friction_force` (N,
// base axes, from friction_forces) is the part of the load the friction slider at W_r carries. `nl`: node_response
// at that node (needed when e has joint gaps or gravity preload). `node_m`: the believed node (for custom motion).
WristMotion twin_wrist_motion_from_compliance(const Mat6& c_wrist, const Effects& e, const Vec3& load_n,
                                              double seconds_since_reference, const Vec3& friction_force = Vec3::Zero(),
                                              const NodeResponse* nl = nullptr, const Vec3& node_m = Vec3::Zero());
// Their measured translation only (what the diagnosis compares with a campaign's displacement_mm).
Vec3 twin_displacement(ModelKind kind, const DeviceModel& m, const JointSet& joints, const Effects& e,
                       const Vec3& believed_node, const Vec3& load_n, double seconds_since_reference = 0);
Vec3 twin_displacement_from_compliance(const Mat6& c_wrist, const Effects& e, const Vec3& load_n,
                                       double seconds_since_reference, const Vec3& friction_force = Vec3::Zero(),
                                       const NodeResponse* nl = nullptr, const Vec3& node_m = Vec3::Zero());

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
  int reference_capture = -1;  // a new reference capture (another arrival at the node) also starts from rest
};
// The friction force phi per step along the load path of campaign.hpp: in capture order; arriving at another node
// (or a step with another reference capture) starts from rest (d = 0, the reference capture); a change of direction first removes the load; the same direction
// changes the load directly. The true load R(load_tilt) F is used. All zero (and nothing solved) if friction_n is zero.
std::vector<Vec3> friction_forces(const std::vector<LoadStep>& steps, const Effects& e);

// The twin's noise-free 6-DoF motion (physical and measured, twin_wrist_motion_from_compliance) of every item of a
// numbered plan (number_captures), from its reference capture, with the friction along the plan's load path. An image
// simulator renders the plate by these; simulate() adds the noise.
std::vector<WristMotion> twin_plan_motions(ModelKind kind, const DeviceModel& m, const JointSet& joints, const Effects& e,
                                           const Plan& plan);

// Simulates a campaign (version 2): the plan's measurements on the twin with their references and time stamps, the
// measured translation and rotation (twin_wrist_motion_from_compliance, friction along the load path), noise drawn
// with `seed` (translation, rotation and the reference share of Effects), the 6x6 covariances and the cross
// covariances of measurements that share a reference (when reference_noise_share > 0). Provenance: the device file
// as portable_path gives it, produced_by "simulate".
Campaign simulate(ModelKind kind, const DeviceModel& m, const JointSet& joints, const Effects& e, const Plan& plan,
                  std::uint64_t seed);

}  // namespace stiffscope::analysis
