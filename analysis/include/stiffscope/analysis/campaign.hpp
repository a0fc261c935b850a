// analysis/campaign.hpp - a measured stiffness campaign (what `stiffscope simulate` writes and `diagnose` reads,
// and what `stiffscope process` produces from recorded images) and a measurement plan (config/plans/*.yaml).
//
// Campaign file, version 2 (JSON, mm / mrad at the edge, SI inside; version 1 files still load, see below):
// {
//   "format": "stiffscope-campaign-2",
//   "provenance": { "device": "config/hiphad.yaml",   // as given, never an absolute path of the machine
//                   "device_sha256": "...", "rig": "...", "rig_sha256": "...", "session": "...",
//                   "software_version": "0.1.0", "produced_by": "simulate" | "process" },   // every field optional
//   "directions": ["+u1", "+u2", "-u3"],     // optional: the directions the plan promised; each must be measured
//   "measurements": [
//     { "node_mm": [220, 220, 220],          // where the node is believed to be (base frame)
//       "load_n": [0, 0, -6.867],            // the load vector applied at W_r, N
//       "load_level_n": 6.867,               // its nominal magnitude, N (must equal |load_n| within 1 %)
//       "direction": "-u3",                  // sign and axis; the load vector must point that way
//       "repetition": 0, "capture_index": 17,
//       "branch": "loading",                 // optional, "loading" (default) or "unloading" (see below)
//       "displacement_mm": [dx, dy, dz],     // translation of W_r from the reference capture, device axes (u1 u2 u3)
//       "rotation_mrad": [rx, ry, rz],       // optional: rotation vector of the platform from the reference capture
//       "covariance_mm_mrad": [36 numbers],  // row-major 6x6 over (dx dy dz in mm, rx ry rz in mrad): mm^2, mm mrad,
//                                            // mrad^2 blocks; symmetric positive definite. Needs rotation_mrad.
//       "covariance_mm2": [9 numbers],       // instead, when there is no rotation: the 3x3 translation block
//       "reference_capture": 16,             // optional: the capture index of the unloaded reference it is measured from
//       "time_s": 512.0, "reference_time_s": 480.0,  // optional (all measurements or none): seconds since the session
//                                            // start of this capture and of its reference
//       "flags": ["..."] } ],                // optional: quality flags of the processing (strings, carried through)
//   "cross_covariances": [                   // optional: covariance between two measurements i < j (indices into
//     { "a": i, "b": j, "covariance_mm_mrad": [36] } ] }  // measurements) that share a reference capture;
//                                            // row = a's component, column = b's; "covariance_mm2" [9] without rotations
// A campaign without time stamps has no time order: drift (which the cameras see as drift x (time_s -
// reference_time_s)) is not offered by the diagnosis there. Version 1 ("stiffscope-campaign-1": "device" at the top,
// covariance_mm2 only, no references, times, flags or cross covariances) loads into the same structure.
// Validation (load_campaign): every failure is one std::runtime_error sentence naming the file, the entry index and
// the field: non-finite numbers, a node outside [workspace_min, workspace_max] or unreachable, an unknown direction or
// one whose load points elsewhere, zero load, a declared direction with no measurements, duplicate entries (same node,
// direction, load level, repetition and branch), |displacement| > 50 mm or |rotation| > 500 mrad ("units cannot be
// right"), a covariance that is not symmetric positive definite or implies sigma > 10 mm / 500 mrad, a covariance_mm_mrad
// without rotation_mrad, a branch other than "loading"/"unloading", an unloading entry whose previous capture (capture
// order) is not at the same node and direction with a larger load, a reference capture that is not before its
// measurement or is itself a measurement, or is shared by measurements at different nodes, time stamps on some
// measurements only or a reference later than its capture, a cross covariance whose pair does not share a reference
// (or is out of range, repeated, or makes the joint covariance of the group not positive definite).
// Load path (what the twin and the diagnosis assume, analysis/EFFECTS.md): in capture order, the device arrives at a
// node unloaded (the reference); consecutive captures at the same node and direction change the load directly (weights
// added or removed); a change of direction removes the load first. "unloading" marks a capture reached by removing load.
#pragma once
#include <array>
#include <limits>
#include <string>
#include <vector>

#include "stiffscope/analysis/device.hpp"

namespace stiffscope::analysis {

inline constexpr double kNoTime = std::numeric_limits<double>::quiet_NaN();

struct Measurement {
  Vec3 node_m = Vec3::Zero();
  Vec3 load_n = Vec3::Zero();
  double load_level_n = 0;
  std::string direction;  // "+u1", "-u3", ...
  int repetition = 0;
  int capture_index = 0;
  std::string branch = "loading";  // "loading" | "unloading"
  Vec3 displacement_m = Vec3::Zero();
  bool has_rotation = false;
  Vec3 rotation_rad = Vec3::Zero();
  // 6x6 over [dx dy dz (m); rx ry rz (rad)] (m^2, m rad, rad^2). Without a rotation only the translation block counts.
  Mat6 covariance = Mat6::Identity() * 1e-12;
  int reference_capture = -1;            // capture index of the unloaded reference (-1: not recorded)
  double time_s = kNoTime;               // seconds since the session start (NaN: not recorded)
  double reference_time_s = kNoTime;     // of the reference capture
  std::vector<std::string> flags;        // quality flags of the processing
  // Components that were not measured at all (the thesis's tabulated values give only the one along the load): their
  // displacement and covariance entries are placeholders that carry no information, and the diagnosis leaves them
  // out. This is its own state, not a large sigma. Not written to campaign files (campaign_to_json refuses it).
  std::array<bool, 3> unknown_axis{false, false, false};
  Mat3 translation_covariance() const { return covariance.topLeftCorner<3, 3>(); }
  void set_translation_covariance(const Mat3& c) { covariance.topLeftCorner<3, 3>() = c; }
  // Seconds between the reference and this capture (0 when the campaign has no time stamps).
  double seconds_since_reference() const { return time_s == time_s ? time_s - reference_time_s : 0.0; }
};

// Where a campaign came from. Paths are as given by the user (never an absolute path of the machine).
struct Provenance {
  std::string device, device_sha256, rig, rig_sha256, session, software_version, produced_by;
};

// Covariance between the displacements of measurements a < b (indices) that share a reference capture:
// E[(d_a - mean)(d_b - mean)^T] over [dx dy dz; rx ry rz] (SI).
struct CrossCovariance {
  int a = 0, b = 0;
  Mat6 covariance = Mat6::Zero();
};

struct Campaign {
  std::string source;  // file name (for messages)
  Provenance provenance;
  std::vector<std::string> directions;
  std::vector<Measurement> measurements;
  std::vector<CrossCovariance> cross_covariances;
  // True when every measurement carries time_s and reference_time_s (a real time order: drift can be told).
  bool has_time() const;
};

// A path as it may be recorded in a campaign's provenance: relative paths unchanged; an absolute path inside a
// "config/" folder from there on, any other absolute path by its file name (no machine paths in outputs).
std::string portable_path(const std::string& path);

// Axis (0..2) and sign of a direction label; throws std::invalid_argument if it is not [+-]u[123].
std::pair<int, double> parse_direction(const std::string& label);

// Parses and validates campaign JSON text; `source` names it in messages.
Campaign parse_campaign(const std::string& json_text, const std::string& source, const DeviceModel& m);
Campaign load_campaign(const std::string& path, const DeviceModel& m);
// Validates an in-memory campaign (the same checks as parse_campaign).
void validate_campaign(const Campaign& c, const DeviceModel& m);
// Measurement indices sorted by capture_index (stable).
std::vector<size_t> capture_order(const Campaign& c);
// Version 2 JSON (atomic writing is the caller's: recordings/atomic_file.hpp).
std::string campaign_to_json(const Campaign& c);
// Groups of measurements whose displacements are correlated (connected by cross_covariances), each sorted; every
// measurement is in exactly one group (alone when it has no cross covariance).
std::vector<std::vector<int>> correlated_groups(const Campaign& c);
// The joint covariance of a group's displacements (SI), stacked in the group's order: 3 x 3 blocks of the translations,
// or 6 x 6 blocks with the rotations (every member must then have one), cross covariances off the diagonal.
Eigen::MatrixXd joint_covariance(const Campaign& c, const std::vector<int>& group, bool with_rotation);

// A plan (config/plans/*.yaml):
//   name: thesis
//   repetitions: 1
//   series:
//     - nodes: grid                    # the 27 thesis nodes, or a list of [u1, u2, u3] in mm
//       directions: [+u1, +u2, -u3]
//       loads_n: [6.867]
//       unloading: true                # optional: per node and direction the levels go up, then back down
//   capture_interval_s: 30             # optional: seconds per capture (reference or loaded), for the time stamps
// Measurements are expanded series by series, repetition outermost, then node, direction, load; duplicates of an
// earlier series are dropped. Captures are numbered in that order (number_captures): on arriving at a node (the
// first item, a node other than the previous item's, or a new repetition) an unloaded reference capture comes first,
// and every loaded capture refers to it; capture k is taken at k x capture_interval_s. With `unloading: true` the loads are applied in
// increasing order (branch "loading") and then removed in decreasing order (branch "unloading", the largest level is
// the turning point and captured once); such a series must not repeat an earlier series' entry (it would break the
// load path), which is an error.
struct PlannedMeasurement {
  Vec3 node_m;
  std::string direction;
  double load_level_n = 0;
  int repetition = 0;
  int capture_index = 0;
  std::string branch = "loading";
  int reference_capture = -1;
  double time_s = kNoTime, reference_time_s = kNoTime;
  Vec3 load_n() const;
};
struct Plan {
  std::string name, source;
  std::vector<PlannedMeasurement> items;
  std::vector<std::string> directions;
  double capture_interval_s = 30;  // chosen: the time one capture takes (weights hung, settled, imaged)
  bool timed = true;               // false: a plan reconstructed from a campaign without time stamps
};
Plan load_plan(const std::string& path, const DeviceModel& m);
// Numbers the captures of p.items in their order (reference captures at each node arrival, see above) and sets
// capture_index, reference_capture and (when p.timed) the time stamps.
void number_captures(Plan& p);

}  // namespace stiffscope::analysis
