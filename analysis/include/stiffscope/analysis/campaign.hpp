// analysis/campaign.hpp - a measured stiffness campaign (what `stiffscope simulate` writes and `diagnose` reads,
// and what `stiffscope process` will produce from recorded images) and a measurement plan (config/plans/*.yaml).
//
// Campaign file (JSON, mm at the edge, SI inside):
// {
//   "format": "stiffscope-campaign-1",
//   "device": "config/hiphad.yaml",          // informative
//   "directions": ["+u1", "+u2", "-u3"],     // optional: the directions the plan promised; each must be measured
//   "measurements": [
//     { "node_mm": [220, 220, 220],          // where the node is believed to be (base frame)
//       "load_n": [0, 0, -6.867],            // the load vector applied at W_r, N
//       "load_level_n": 6.867,               // its nominal magnitude, N (must equal |load_n| within 1 %)
//       "direction": "-u3",                  // sign and axis; the load vector must point that way
//       "repetition": 0, "capture_index": 17,
//       "branch": "loading",                 // optional, "loading" (default) or "unloading" (see below)
//       "displacement_mm": [dx, dy, dz],     // measured translation of W_r
//       "rotation_mrad": [rx, ry, rz],       // optional
//       "covariance_mm2": [9 numbers, row-major 3x3, symmetric positive definite] } ] }
// Validation (load_campaign): every failure is one std::runtime_error sentence naming the file, the entry index and
// the field: non-finite numbers, a node outside [workspace_min, workspace_max] or unreachable, an unknown direction or
// one whose load points elsewhere, zero load, a declared direction with no measurements, duplicate entries (same node,
// direction, load level, repetition and branch), |displacement| > 50 mm ("units cannot be right"), a bad covariance,
// a branch other than "loading"/"unloading", an unloading entry whose previous capture (capture order) is not at the
// same node and direction with a larger load.
// Load path (what the twin and the diagnosis assume, analysis/EFFECTS.md): in capture order, the device arrives at a
// node unloaded (the reference); consecutive captures at the same node and direction change the load directly (weights
// added or removed); a change of direction removes the load first. "unloading" marks a capture reached by removing load.
#pragma once
#include <array>
#include <string>
#include <vector>

#include "stiffscope/analysis/device.hpp"

namespace stiffscope::analysis {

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
  Mat3 covariance_m2 = Mat3::Identity() * 1e-12;
  // Components that were not measured at all (the thesis's tabulated values give only the one along the load): their
  // displacement and covariance entries are placeholders that carry no information, and the diagnosis leaves them
  // out. This is its own state, not a large sigma. Not written to campaign files (campaign_to_json refuses it).
  std::array<bool, 3> unknown_axis{false, false, false};
};

struct Campaign {
  std::string source;  // file name (for messages)
  std::string device;
  std::vector<std::string> directions;
  std::vector<Measurement> measurements;
};

// Axis (0..2) and sign of a direction label; throws std::invalid_argument if it is not [+-]u[123].
std::pair<int, double> parse_direction(const std::string& label);

// Parses and validates campaign JSON text; `source` names it in messages.
Campaign parse_campaign(const std::string& json_text, const std::string& source, const DeviceModel& m);
Campaign load_campaign(const std::string& path, const DeviceModel& m);
// Validates an in-memory campaign (the same checks as parse_campaign).
void validate_campaign(const Campaign& c, const DeviceModel& m);
// Measurement indices sorted by capture_index (stable).
std::vector<size_t> capture_order(const Campaign& c);
std::string campaign_to_json(const Campaign& c);

// A plan (config/plans/*.yaml):
//   name: thesis
//   repetitions: 1
//   series:
//     - nodes: grid                    # the 27 thesis nodes, or a list of [u1, u2, u3] in mm
//       directions: [+u1, +u2, -u3]
//       loads_n: [6.867]
//       unloading: true                # optional: per node and direction the levels go up, then back down
// Measurements are expanded series by series, repetition outermost, then node, direction, load; duplicates of an
// earlier series are dropped; capture_index is the order of expansion. With `unloading: true` the loads are applied in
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
  Vec3 load_n() const;
};
struct Plan {
  std::string name, source;
  std::vector<PlannedMeasurement> items;
  std::vector<std::string> directions;
};
Plan load_plan(const std::string& path, const DeviceModel& m);

}  // namespace stiffscope::analysis
