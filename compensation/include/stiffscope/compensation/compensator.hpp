// compensation/compensator.hpp - online compliant error compensation (thesis §1 objective 3, §2.2): from the crank
// angles and the wrench at the handle, where the handle really is. Built once; every call is real-time safe.
//
// Real-time rules of every compensate*() call (tests/compensation/realtime_test.cc holds them): after construction no
// heap allocation, no exception, no lock, no I/O; the same inputs give bit-identical outputs; the work done does not
// depend on the force (fixed-size Eigen, closed-form kinematics, one fixed-size Cholesky solve, no iteration).
#pragma once
#include <array>
#include <cstdint>
#include <memory>
#include <optional>
#include <string>

#include "stiffscope/analysis/stiffness.hpp"

namespace stiffscope::compensation {

using analysis::Mat3;
using analysis::Mat6;
using analysis::Vec3;
using analysis::Vec6;

// Validity flags of one call (a bitmask; 0 = valid). A flagged result is still filled as far as it can be.
enum Validity : std::uint32_t {
  kValid = 0,
  kOutsideWorkspace = 1u << 0,   // W_r outside the workspace box [workspace_min, workspace_max]^3 (still computed)
  kUnreachable = 1u << 1,        // the crank angles give no pose the model accepts: displacement zero
  kNearSingularity = 1u << 2,    // an elbow within near_singularity_rad of straight or folded
  kForceBeyondRange = 1u << 3,   // |F| beyond the range the model was identified on (max_identified_force_n)
  kInvalidInput = 1u << 4,       // a non-finite angle, wrench or torque: nothing computed
  kOutsideMap = 1u << 5,         // map path: W_r outside the map's box; the nearest box point's compliance is used
};
// The flags as words ("outside workspace, near singularity"), for messages and CSV (allocates: not for the loop).
std::string validity_text(std::uint32_t flags);

struct CompensatorOptions {
  analysis::ModelKind model = analysis::ModelKind::Vjm;  // Vjm (default) or Sma
  // The joint set of the device file; empty: "identified" when the file has it (diagnose --device-out), else "thesis".
  std::string joints;
  // Add the device's own weight (the SMA's wrist-equivalent gravity wrench, eq 2.25 F_E) to the wrench.
  bool include_gravity = false;
  // The largest |F| the model was identified on (N); not given: the device file's load (6.867 N in the thesis).
  std::optional<double> max_identified_force_n;
  // An elbow closer than this to straight or folded is flagged (the device file's refusal margin is inside it).
  double near_singularity_rad = 10.0 * 3.14159265358979323846 / 180.0;
  // Dead-band treatment of the lumped wrist clearance (not a device-file effect; from the diagnosis's "clearance"):
  // per base axis the handle moves c_a tanh(F_a / F0) more, the twin's gap law (analysis/EFFECTS.md). Zero: off.
  Vec3 clearance_m = Vec3::Zero();
  double clearance_breakaway_n = 0.05;  // F0
  void check() const;  // throws std::invalid_argument, one sentence naming the field
};

// The result of one call. Twists are [translation of W_r (m); rotation of the platform (rad)], base axes.
struct Compensation {
  Vec3 wrist_m = Vec3::Zero();            // W_r by direct kinematics (eq 3.1): where the encoders say it is
  Vec6 displacement = Vec6::Zero();       // compliant twist of W_r under the wrench (+ gravity, + clearance)
  Vec3 corrected_wrist_m = Vec3::Zero();  // wrist_m + displacement translation: where the handle is
  Vec6 wrench = Vec6::Zero();             // the handle wrench used [F (N); M (N m)], gravity not included
  std::uint32_t flags = kValid;
  bool gravity_included = false;
  bool from_map = false;
  // Which stages ran, one bit each (inputs, kinematics, model or map, solve, gravity, clearance): for a valid pose it is
  // the same set whatever the force (the cost-independence test reads it).
  std::uint32_t stages = 0;
};

class ComplianceMap;
class VjmEvaluator;
struct LegAngles;

// Everything a call needs, precomputed at construction.
class Compensator {
 public:
  // From a device model (its `source` file is hashed for map checks). Throws one sentence on a bad option, an unknown
  // joint set, or a model that is not positive definite at the home pose.
  Compensator(const analysis::DeviceModel& device, const CompensatorOptions& options = {});
  // From a device file path (load_device's refusals, then as above).
  static Compensator from_file(const std::string& device_path, const CompensatorOptions& options = {});
  Compensator(Compensator&&) noexcept;
  Compensator& operator=(Compensator&&) noexcept;
  ~Compensator();

  // Uses a workspace map for compensate(); throws std::runtime_error (one sentence) if the map was built from another
  // device file (SHA-256), another model, joint set or gravity option.
  void use_map(std::shared_ptr<const ComplianceMap> map);
  bool has_map() const { return map_ != nullptr; }

  // The map if one is in use, else the exact model. `wrench`: the load on the handle (what the hand applies).
  Compensation compensate(const std::array<double, 3>& crank_rad, const Vec6& wrench) const noexcept;
  // The motors' torques tau (N m) instead: the handle load is the hand's reaction, F = -J^-T tau with
  // J = dW_r/dtheta = diag(l cos theta_i) (eq 3.1), M = 0.
  Compensation compensate_torques(const std::array<double, 3>& crank_rad, const Vec3& torque_nm) const noexcept;
  // Always the exact model / always the map (kOutsideMap | kUnreachable without one).
  Compensation compensate_exact(const std::array<double, 3>& crank_rad, const Vec6& wrench) const noexcept;
  Compensation compensate_map(const std::array<double, 3>& crank_rad, const Vec6& wrench) const noexcept;

  // The exact 6x6 compliance at W_r and the gravity twist C w_g there (for the map's builder). Returns the flags.
  std::uint32_t exact_compliance(const Vec3& wrist_m, Mat6& compliance, Vec6& gravity_twist) const noexcept;
  // W_r from the crank angles (eq 3.1), and the handle force a torque set implies (-J^-T tau).
  Vec3 wrist_from_cranks(const std::array<double, 3>& crank_rad) const noexcept;
  Vec3 force_from_torques(const std::array<double, 3>& crank_rad, const Vec3& torque_nm) const noexcept;

  const analysis::DeviceModel& device() const { return *device_; }
  const CompensatorOptions& options() const { return options_; }
  const std::string& joints_name() const { return joints_name_; }
  const std::string& device_sha256() const { return device_sha256_; }  // empty if the source file cannot be read
  double max_identified_force_n() const { return max_force_n_; }

 private:
  std::uint32_t pose_flags(const Vec3& wrist, std::array<LegAngles, 3>* angles) const noexcept;
  void finish(Compensation& r, const Mat6& c, const Vec6& gravity_twist) const noexcept;
  Compensation start(const std::array<double, 3>& crank_rad, const Vec6& wrench) const noexcept;

  std::unique_ptr<analysis::DeviceModel> device_;  // stable address for the map and the C interface
  CompensatorOptions options_;
  std::string joints_name_;
  analysis::JointSet joints_{};
  std::string device_sha256_;
  double max_force_n_ = 0;
  double sin_limit_ = 1, cos_refuse_ = 1, cos_warn_ = 1;  // the crank limit's sine, the elbow margins' cosines
  std::shared_ptr<const ComplianceMap> map_;
  std::unique_ptr<VjmEvaluator> vjm_;  // the VJM's hot path (vjm_evaluator.hpp)
};

// Stage bits of Compensation::stages.
enum Stage : std::uint32_t {
  kStageInputs = 1u << 0,
  kStageKinematics = 1u << 1,
  kStageModel = 1u << 2,
  kStageMap = 1u << 3,
  kStageSolve = 1u << 4,
  kStageGravity = 1u << 5,
  kStageClearance = 1u << 6,
};

// SHA-256 of a file's bytes / of a buffer as 64 lowercase hex digits (OpenSSL); empty if the file cannot be read.
std::string file_sha256(const std::string& path);
std::string sha256_hex(const void* data, std::size_t n);

}  // namespace stiffscope::compensation
