// calibration/verify.hpp - the core of an acceptance test of the measuring system in the spirit of VDI/VDE 2634
// part 1 (issue 22, `stiffscope verify`; a START: the figures from a set of moves, not yet the command, the twin's
// drive or the plate-circle artefact). Each move is a rigid translation of the plate whose length is known (the
// device's encoders predict it) and which the stereo rig measured. From them: the length measurement error
// E = |measured| - |predicted| (max and RMS), the scale error (the least-squares slope of measured against predicted
// length, minus 1, in ppm), and the rigid-motion check (a pure translation must read back with no rotation, and its
// error must not grow with the length moved). Pass/fail against limits, failures named by their cause.
#pragma once
#include <Eigen/Core>
#include <string>
#include <vector>

namespace stiffscope::calibration {

struct VerifyMove {
  Eigen::Vector3d predicted_m = Eigen::Vector3d::Zero();  // the encoders' move of the plate (rig frame)
  Eigen::Vector3d measured_m = Eigen::Vector3d::Zero();   // the stereo-measured move (rig frame)
  Eigen::Vector3d rotation_rad = Eigen::Vector3d::Zero(); // the measured rotation (rotation vector; 0 for a translation)
};

struct VerifyLimits {
  double max_length_error_m = 5e-6;  // |E| of any move (the standard's length measurement error limit)
  double max_scale_error_ppm = 500;  // |scale error|
  double max_rotation_rad = 2e-4;    // the rotation a pure translation may read back
  // Empty when usable, else one sentence naming the field.
  std::string check() const;
};

struct VerifyResult {
  int moves = 0;
  double max_length_error_m = 0, rms_length_error_m = 0;  // over the moves: E = |measured| - |predicted|
  double scale_error_ppm = 0;       // least-squares slope of |measured| on |predicted|, minus 1
  double scale_sigma_ppm = 0;       // its standard error from the scatter of the moves (0 with fewer than 3)
  double max_rotation_rad = 0;      // the largest rotation read back
  double direction_error_rad = 0;   // the largest angle between a measured and a predicted move
  bool pass = false;
  std::vector<std::string> causes;  // one sentence per limit exceeded (empty when it passes)
};

// Throws std::invalid_argument naming the field when the limits are unusable or a move has zero predicted length.
VerifyResult verify_moves(const std::vector<VerifyMove>& moves, const VerifyLimits& limits);

}  // namespace stiffscope::calibration
