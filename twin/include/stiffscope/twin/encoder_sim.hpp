// twin/encoder_sim.hpp - a simulated encoder calibration run on the twin (tests and the demo): the device is
// commanded through a sweep with what it believes of its encoders (the nominal 4096 counts per turn and zero counts),
// the cranks really stand where the twin's true encoders say (chosen gain and offset errors, counts quantised), the
// wrist follows analysis' kinematics (eq 3.1) with the true crank lengths, and the cameras of a rig (config/rig_sim.yaml:
// its device axes and plate mount) see the plate origin with pixel noise, triangulated with its covariance.
#pragma once
#include <Eigen/Core>
#include <cstdint>
#include <vector>

#include "stiffscope/analysis/device.hpp"
#include "stiffscope/calibration/encoder.hpp"
#include "stiffscope/calibration/encoder_run.hpp"
#include "stiffscope/vision/rig.hpp"

namespace stiffscope::twin {

using calibration::EncoderRun;
using calibration::EncoderCalibration;

struct EncoderSweepSpec {
  // chosen: the twin's encoder errors. The true crank angle is theta = g_nom (1 + gain_error) (c - zero) + offset_error,
  // with zero the count the controller believes is theta = 0.
  Eigen::Vector3d gain_error{0.005, -0.008, 0.003};
  Eigen::Vector3d offset_error_rad{0.012, -0.020, 0.008};
  // chosen: the controller's zero counts, near Table 3.6's Pmid (the Q8 counter starts at the folded stop).
  Eigen::Vector3d believed_zero_counts{795, 768, 798};
  // chosen: the true crank lengths, within a 0.1 mm machining tolerance of the 65 mm of Table 3.5 / 3.7.
  Eigen::Vector3d crank_length_m{0.06508, 0.06491, 0.06505};
  Eigen::Vector3d s_minus_e_error_m = Eigen::Vector3d::Zero();  // true S_i - E minus the device file's
  // The mechanical stops: Table 3.5's joint limits (deg), which the thesis's device reached.
  Eigen::Vector3d stop_plus_rad = Eigen::Vector3d(69.74, 67.63, 70.12) * (3.14159265358979323846 / 180);
  Eigen::Vector3d stop_minus_rad = Eigen::Vector3d(69.82, 68.41, 70.33) * (3.14159265358979323846 / 180);
  // chosen: how far from theta = 0 the thesis's set-square leaves each crank (about 0.1 mm at the 65 mm crank's tip).
  Eigen::Vector3d set_square_error_rad{0.0015, -0.0010, 0.0020};
  // The true axes' shear: the device moves along the columns of (I + K) normalised, K symmetric with these
  // off-diagonal terms for (u1,u2), (u1,u3), (u2,u3); each pair is then 2 k (rad) from orthogonal. 0: orthogonal.
  Eigen::Vector3d axis_shear_rad = Eigen::Vector3d::Zero();
  int points_per_axis = 25;  // commanded along each axis from workspace_min to workspace_max, the others at home
  int random_points = 60;    // commanded uniformly in the workspace cube
  bool thesis_rows = true;   // a mid row (the set-square) and each axis's two stops (u1+ .. u3-)
  double pixel_sigma_px = 0.01;  // chosen: the plate origin's image noise per camera (about 1.5 um across the view)
  std::uint64_t seed = 1;
};

// The twin's truth of one row.
struct SweepTruth {
  Eigen::Vector3d theta_rad;   // true crank angles
  Eigen::Vector3d wrist_m;     // true W_r, device frame (orthonormal)
  Eigen::Vector3d plate_rig_m; // the plate origin in the rig, noise-free
};

struct SimulatedSweep {
  EncoderRun run;
  std::vector<SweepTruth> truth;       // one per run row
  EncoderCalibration true_calibration; // the twin's encoders and geometry (wrist_m: at the centre of each count)
  EncoderCalibration believed;         // what commanded the sweep (nominal gain, believed zero counts)
  vision::DeviceAxes true_axes;        // device_from_rig of the rig; measured_axes_in_rig with the shear
};

// Throws std::invalid_argument with one sentence when the spec cannot be simulated (a commanded position outside the
// workspace, the plate outside a camera's image, a rig without device axes or plate mount).
SimulatedSweep simulate_sweep(const analysis::DeviceModel& device, const vision::StereoRig& rig,
                              const EncoderSweepSpec& spec);

}  // namespace stiffscope::twin
