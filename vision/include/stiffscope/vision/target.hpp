// vision/target.hpp - a planar target: circles (centre on the plate, diameter), SI units.
#pragma once
#include <Eigen/Core>
#include <filesystem>
#include <string>
#include <vector>

namespace stiffscope::vision {

struct TargetCircle {
  int id = 0;                   // 0..n-1; for the four-circle plate: rank by diameter
  Eigen::Vector2d center_m{0, 0};  // on the plate: x right, y down as the camera sees the printed side
  double diameter_m = 0;
};

struct Target {
  std::string name;
  std::vector<TargetCircle> circles;  // sorted by id; circles[i].id == i
};

// Reads a target file (YAML: name, circles: [{id, x_mm, y_mm, diameter_mm}]).
// Throws std::runtime_error with one sentence naming the file and the field at fault.
Target load_target(const std::filesystem::path& path);

// Checks a target (ids 0..n-1, positive finite diameters, no overlapping circles); throws naming `where`.
void validate_target(const Target& t, const std::string& where);

// The built-in HIPHAD plate, identical to config/four_circle.yaml (used by tests and the simulator).
Target hiphad_four_circle_target();

}  // namespace stiffscope::vision
