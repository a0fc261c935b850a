// compensation/contact_scenario.hpp - the proof on the twin: a haptic-contact scenario on poses and forces no
// identification saw, the twin's true motion of W_r along it, and the tracking error of W_r that a Compensator leaves.
// The handle follows random straight paths with a wiggle through the workspace at 1 kHz and meets a stiff virtual wall
// with a random normal per path (up to about twice the thesis load). Used by tests/compensation/twin_contact_test.cc
// (which asserts the targets) and by the demo's report section "Compensation".
#pragma once
#include <cstdint>
#include <vector>

#include "stiffscope/analysis/candidates.hpp"
#include "stiffscope/analysis/diagnosis/fit.hpp"
#include "stiffscope/analysis/twin.hpp"
#include "stiffscope/compensation/compensator.hpp"

namespace stiffscope::compensation {

struct ContactScenarioOptions {
  int paths = 40;
  int samples_per_path = 500;            // at 1 kHz: 0.5 s per path
  std::uint64_t seed = 23;
  double wall_stiffness_n_per_m = 3000;  // 3 N/mm
  double min_depth_m = 1e-3, max_depth_m = 5e-3;  // how deep the path's deepest point is inside its wall
  double contact_force_n = 0.05;         // samples with a smaller wall force are not in contact and are left out
  void check() const;                    // throws std::invalid_argument, one sentence naming the field
};

// One sample in contact: the crank angles the encoders read (eq 3.1 from the commanded node), the node (m) and the
// wall's force on the handle (N, base axes).
struct ContactSample {
  std::array<double, 3> crank_rad{};
  Vec3 node_m = Vec3::Zero(), load_n = Vec3::Zero();
  int path = 0;
};
std::vector<ContactSample> contact_scenario(const analysis::DeviceModel& m, const ContactScenarioOptions& o = {});

// The twin whose truth the scenario is measured against: its model, device (the modulus effect applied here), joint set
// and effects. Its truth at a sample is twin_wrist_motion's physical translation of W_r.
struct TwinTruth {
  analysis::ModelKind model = analysis::ModelKind::Vjm;
  analysis::DeviceModel device;  // with apply_modulus(effects.modulus_scale)
  analysis::JointSet joints{};
  analysis::Effects effects;
  TwinTruth(analysis::ModelKind kind, const analysis::DeviceModel& nominal, const analysis::JointSet& joint_set,
            const analysis::Effects& e);
  std::vector<Vec3> translations_m(const std::vector<ContactSample>& samples) const;
};

// Per base axis, um.
struct AxisError {
  Vec3 rms_um = Vec3::Zero(), max_um = Vec3::Zero();
};
AxisError axis_error(const std::vector<Vec3>& error_m);

struct ContactResult {
  std::size_t samples = 0;
  double max_force_n = 0;
  AxisError uncompensated, compensated;  // W_r's tracking error: none (the truth itself) / the compensator's
  int flagged = 0;                       // calls flagged unreachable, invalid or outside the map (left at zero shift)
  // The error's magnitude (um) at each contact sample (1 ms apart) of the path longest in contact, before and after
  // compensation: the report's plot.
  int plotted_path = 0;
  std::vector<double> path_before_um, path_after_um;
};

// The tracking error that `c` leaves on the scenario (exact path, or the map if `use_map` and c has one), against the
// twin's truth (`truth` = twin.translations_m(samples), computed once for several compensators).
ContactResult tracking_error(const Compensator& c, const std::vector<ContactSample>& samples, const std::vector<Vec3>& truth,
                             bool use_map = false);
// The whole held-out scenario in one call: the samples, the twin's truth and `c`'s tracking error.
ContactResult run_contact_scenario(const Compensator& c, const TwinTruth& twin, const ContactScenarioOptions& o = {},
                                   bool use_map = false);

// Several compensators on one scenario (the samples and the twin's truth computed once), in the order given.
std::vector<ContactResult> compare_on_contact_scenario(const TwinTruth& twin, const std::vector<const Compensator*>& compensators,
                                                       const ContactScenarioOptions& o = {});

// The half-gaps (m) of a fit's "clearance" candidate, zero if the fit has none: the dead band's c_a
// (CompensatorOptions::clearance_m) from the diagnosis of the same campaign as the device file.
Vec3 fitted_clearance_m(const analysis::CandidateTable& table, const analysis::FitResult& fit);

}  // namespace stiffscope::compensation
