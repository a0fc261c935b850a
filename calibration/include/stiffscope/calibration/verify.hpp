// calibration/verify.hpp - the acceptance test of the measuring system as the lab has set it up, in the spirit of
// VDI/VDE 2634 part 1 (`stiffscope verify`). Two artefacts, both from what the lab has:
//   with the device: the unloaded plate moved by the encoders to positions spread over the measuring volume; each
//     move's length and direction as the stereo rig measures it (plate_pose.hpp) against the encoders' prediction
//     (the kinematics, calibration/encoder.hpp, eq 3.1);
//   without the device: the plate's own circles, each centre triangulated one by one (vision::triangulate), their six
//     distances against the target file's, at every position the plate was seen.
// Every figure carries its stated standard uncertainty (u): from the detector's covariance through the pose fit or the
// triangulation, and, for the moves, the encoders' resolution (a uniform quantisation of one count step, sd step /
// sqrt(12), through the kinematics' Jacobian). A figure fails when it exceeds its limit; a limit not given (rig file or
// command line) is k_sigma times the figure's own u, i.e. by default the rig fails when it does not measure as it
// states. The causes are told apart by physics, not by thresholds:
//   - a baseline (or any stereo scale) error is a similarity about camera 0: moves and circle spacing read long by the
//     same ppm, isotropically, and the rays still meet;
//   - a camera turned out of the plane of the baseline makes the two cameras' rays miss each other (the ray residual of
//     the one-by-one triangulation); turned in that plane (the convergence), the rays still meet but it is a disparity
//     offset: depth z reads z / (1 + z eps / b), a scale error that grows with depth (the circles' scale against depth),
//     and depth moves read twice the scale of moves across the view;
//   - a target file's wrong spacing shows only in the circle artefact: the moves, which do not use the spacing's scale,
//     read true;
//   - the encoders (gains, crank lengths) show only in the moves;
//   - the cameras turned against the device axes turn every move's direction.
#pragma once
#include <Eigen/Core>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "stiffscope/calibration/plate_pose.hpp"
#include "stiffscope/vision/detector.hpp"
#include "stiffscope/vision/rig.hpp"
#include "stiffscope/vision/target.hpp"

namespace stiffscope::calibration {

// One position of the plate (rig frame): where the encoders put the plate origin, where the rig measured it, and the
// plate's measured orientation. Errors of different positions are independent (the pixels of one capture, the
// quantisation of one encoder reading).
struct VerifyPosition {
  Eigen::Vector3d predicted_m = Eigen::Vector3d::Zero();   // the encoders' plate origin (rig frame, via the device axes)
  Eigen::Matrix3d predicted_cov_m2 = Eigen::Matrix3d::Zero();
  Eigen::Vector3d measured_m = Eigen::Vector3d::Zero();    // the stereo-measured plate origin
  Eigen::Matrix3d measured_cov_m2 = Eigen::Matrix3d::Zero();
  Eigen::Matrix3d measured_R = Eigen::Matrix3d::Identity();  // rig_from_plate's rotation
  Eigen::Matrix3d rotation_cov_rad2 = Eigen::Matrix3d::Zero();  // its covariance (rotation about the rig's axes)
  // d measured_m / d rig parameters (3 x rig.parameter_count(); empty: the rig's calibration is not propagated). The
  // calibration is shared by every position, so its part enters the figures through these, not measured_cov_m2.
  Eigen::MatrixXd measured_jacobian_rig;
  Eigen::MatrixXd rotation_jacobian_rig;  // the same for the plate's rotation (3 x parameters)
};

// One distance between two circle centres triangulated one by one, against the target file's.
struct VerifyDistance {
  int position = 0, circle_a = 0, circle_b = 0;
  double measured_m = 0, nominal_m = 0, sigma_m = 0;
  Eigen::Vector3d midpoint_rig_m = Eigen::Vector3d::Zero();  // where it was measured (rig frame)
};

// Limits: nullopt = k_sigma times the figure's own stated uncertainty.
struct VerifyLimits {
  std::optional<double> max_length_error_m;     // |E| = | |measured| - |predicted| | of any move
  std::optional<double> max_scale_error_ppm;    // the moves' scale and the circle artefact's scale
  std::optional<double> max_direction_error_rad;  // the rotation between the measured and the predicted moves
  std::optional<double> max_rotation_rad;       // the rotation a pure translation reads back
  std::optional<double> max_ray_residual_px;    // RMS of the one-by-one triangulations' reprojection residuals
  std::optional<double> max_artefact_error_m;   // |measured - nominal| of any circle distance
  double k_sigma = 4;                           // how many u a figure may be from 0 when no limit is given
  // Empty when usable, else one sentence naming the field.
  std::string check() const;
};

// The limits a test is judged by: each one given (the command line) if set, else the rig file's (its `verify:`
// block, vision::RigVerifyLimits), else none (k_sigma x the figure's u).
VerifyLimits verify_limits_of(const vision::StereoRig& rig, const VerifyLimits& given);

// A figure, its stated standard uncertainty and the limit it was judged against (same unit).
struct VerifyFigure {
  double value = 0, sigma = 0, limit = 0;
  bool exceeded = false;
};

struct VerifyResult {
  int positions = 0, moves = 0, distances = 0;
  std::vector<std::pair<int, int>> move_pairs;                  // per move: the positions it joins (from, to)
  std::vector<double> length_error_m, length_sigma_m, length_m;  // per move: E, u(E), |predicted|
  VerifyFigure max_length_error_m;   // max |E| (its u: that move's), limit max_length_error_m
  double rms_length_error_m = 0;     // RMS of E
  // The positions' generalised least squares (independent positions): measured - predicted = c + s d + D v (v . d)
  // + omega x d, d = predicted - predicted of position 0, v the rig's viewing direction: s the scale across the view
  // (the moves' scale error), D the scale along it minus across, omega the direction error.
  VerifyFigure scale_error_ppm;
  VerifyFigure along_minus_across_ppm;
  VerifyFigure direction_error_rad;  // |omega| (its u: along omega)
  Eigen::Vector3d direction_rotation_rad = Eigen::Vector3d::Zero();
  double positions_chi2 = 0;         // of that fit, 3 positions - 8 dof
  int positions_dof = 0;
  VerifyFigure max_rotation_rad;     // the largest rotation a move reads back (its u: that move's)
  VerifyFigure ray_residual_px;      // RMS; sigma = the RMS the detector's covariance expects
  VerifyFigure artefact_scale_ppm;   // weighted mean of measured / nominal - 1 over the circle distances
  VerifyFigure max_artefact_error_m; // max |measured - nominal| (its u: that distance's)
  // How the circles' scale changes with depth (along the rig's viewing direction), ppm per 100 mm: a camera turned in
  // the baseline's plane (a disparity offset) reads depth z as z / (1 + z delta / (f b)), a scale error growing with
  // z; a baseline or a target spacing error scales alike at every depth. Its limit is always k_sigma x its u.
  VerifyFigure artefact_depth_slope_ppm;
  std::vector<VerifyDistance> artefact;
  bool pass = false;
  std::vector<std::string> causes;   // one sentence each, the physical cause first (empty when it passes)
};

// Which moves are judged: each position against position 0, and, when the others come in opposite pairs (k and
// k + h, h = (positions - 1) / 2), each pair's move through the centre.
std::vector<std::pair<int, int>> verify_move_pairs(int positions);

// The figures from the positions alone (lengths, scale, anisotropy, direction, rotation) and the causes they show;
// the artefact and ray figures are left at 0 and not judged. Throws std::invalid_argument naming the field for
// unusable limits, fewer than 4 positions, a move with no predicted length, or covariances that leave the fit singular.
// `rig_covariance` (the rig's, in the order of its parameters; empty: none) adds the calibration's part to the u of
// the lengths and of the fit, through the positions' measured_jacobian_rig.
VerifyResult verify_positions(const std::vector<VerifyPosition>& positions, const VerifyLimits& limits,
                              const Eigen::Vector3d& viewing_direction, const Eigen::MatrixXd& rig_covariance = {});

// One position of the plate: what each camera of the rig saw and where the encoders put the wrist.
struct VerifyCapture {
  std::vector<vision::Detection> detections;  // per camera, the rig's order
  Eigen::Vector3d encoder_wrist_m = Eigen::Vector3d::Zero();  // W_r from the encoders (device frame)
  Eigen::Matrix3d encoder_cov_m2 = Eigen::Matrix3d::Zero();   // its covariance (the counts' resolution)
};

// The whole test: the plate's pose at every capture (estimate_plate_pose with the target file), its origin against the
// encoders' (W_r minus the plate mount, device axes mapped into the rig), the circle
// artefact and the ray residual, then the causes. The rig's calibration covariance, when it has one, is in the u of
// every scale and length figure (through the poses' Jacobians, and by re-triangulating the circles with each
// parameter moved). The rig must know its device axes and plate mount. Throws
// std::invalid_argument with one sentence (a capture whose plate is not seen by two cameras, fewer than 4 captures,
// a rig without axes).
VerifyResult verify_captures(const vision::StereoRig& rig, const vision::Target& target, const std::vector<VerifyCapture>& captures,
                             const VerifyLimits& limits);

// The causes of a result whose figures are all set (the physics of the header's comment), one sentence each, the most
// specific first; empty when no figure exceeds its limit. verify_positions and verify_captures call it.
std::vector<std::string> verify_causes(const VerifyResult& r, double k_sigma);

// The record (format stiffscope-verify-1, calibration/README.md): every figure with its u and limit in the units of
// its name (um, ppm, mrad, px), the moves, the circle distances, pass and the causes.
nlohmann::json verify_to_json(const VerifyResult& r);

// The circle artefact of one capture: each circle's ellipse centre corrected by the ellipse-centre offset the fitted
// pose predicts (predicted_ellipse_center_px minus the centre's projection, ~0.02 px: second order in the target's
// scale), triangulated one by one (pixel covariances only); the six distances against the target file's; and the
// triangulations' reprojection residuals (the rays' misfit: 2 x cameras - 3 dof per circle).
struct CircleArtefact {
  std::vector<VerifyDistance> distances;
  double chi2 = 0;          // sum of the squared normalised residuals
  int dof = 0;
  double sum_px2 = 0;       // sum of the squared residual lengths
  double expected_px2 = 0;  // what the detector's covariances expect of that sum
  int residuals = 0;        // circle x camera residuals
};
CircleArtefact circle_artefact(const vision::StereoRig& rig, const vision::Target& target, const PlatePose& pose,
                               const std::vector<vision::Detection>& detections, int position);

}  // namespace stiffscope::calibration
