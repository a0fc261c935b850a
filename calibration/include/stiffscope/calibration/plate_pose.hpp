// calibration/plate_pose.hpp - the four-circle plate's 6-DoF pose from all the rig's cameras at once, and the compliant
// displacement (translation and rotation, 6x6 covariance) between a before and an after pose, at the plate's origin
// in the rig frame and at the wrist point W_r along the device axes u1 u2 u3.
//
// The thesis (ch. 4) measured each camera's image plane separately, from the circles' ellipse centres and a mm/px
// scale, without lens distortion, and only the translation. Here the pose is one least-squares fit (Ceres) over every
// camera: each detected ellipse centre is compared with the centre of the ellipse that the printed circle's rim
// projects to through vision::BrownConrady (so the perspective offset between a circle's image centre and the image of
// its centre, ~0.02 px, is modelled, not a bias), weighted by the detector's per-circle covariance. The covariance of
// the pose has two parts: from the pixels ((J^T W J)^-1) and from the rig's calibration (J_theta Sigma_rig J_theta^T),
// and the pose keeps J_theta = d pose / d rig parameters, so a displacement between two poses of the same rig
// propagates the shared calibration error once, where it largely cancels.
//
// Local coordinates of a pose (what its covariance and Jacobians are about), order (d_rot, d_t):
//   rig_from_plate = (exp([d_rot]x) R, t + d_t): d_rot (rad) a rotation about the rig's axes, d_t (m) a shift of the
//   plate origin (circle 0 of the target, which is the plate frame's origin) in the rig frame.
// Displacement 6-vectors are ordered (translation m, rotation rad).
#pragma once
#include <Eigen/Core>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "stiffscope/vision/detector.hpp"
#include "stiffscope/vision/rig.hpp"
#include "stiffscope/vision/target.hpp"

namespace stiffscope::calibration {

using Matrix6d = Eigen::Matrix<double, 6, 6>;
using Vector6d = Eigen::Matrix<double, 6, 1>;

struct PlatePoseOptions {
  int rim_points = 12;        // points of each circle's rim projected to predict its ellipse centre (>= 6)
  int max_iterations = 50;    // Ceres iterations
  // Throws std::invalid_argument (one sentence naming the field) when a field is out of its range.
  void check() const;
};

// The fit's residual of one circle in one camera: detected minus predicted ellipse centre.
struct CircleResidual {
  int camera = 0;
  int id = 0;
  Eigen::Vector2d residual_px = Eigen::Vector2d::Zero();
  double normalized = 0;  // sqrt(r^T Sigma^-1 r): ~1 when the detector's covariance is right
};

struct PlatePose {
  vision::Rigid3 rig_from_plate;  // p_rig = R p_plate + t; t_m is the plate origin (circle 0) in the rig frame
  Matrix6d covariance_pixels = Matrix6d::Zero();  // local coordinates, from the detections' covariances
  Eigen::MatrixXd jacobian_rig;                   // 6 x rig.parameter_count(): d(local pose) / d(rig parameters)
  Matrix6d covariance = Matrix6d::Zero();         // covariance_pixels + jacobian_rig Sigma_rig jacobian_rig^T
  std::vector<int> cameras;                       // the cameras whose detections were used
  std::vector<CircleResidual> residuals;
  double rms_px = 0;           // RMS of the residuals' lengths
  double chi2 = 0;             // sum of the squared normalised residuals (2 per circle and camera, minus 6 dof)
  int dof = 0;
  int iterations = 0;
  uint64_t rig_fingerprint = 0;  // of the rig it was measured with (rig_fingerprint())
  int capture = -1;              // the caller's capture index (>= 0 lets cross_covariance() see shared captures)
};

// One detection per camera of the rig, in the rig's camera order; a detection that is not ok (or has another number of
// circles than the target) leaves that camera out. Throws std::invalid_argument with one sentence when the number of
// detections does not match the rig's cameras, fewer than two cameras see the plate, or the fit fails.
PlatePose estimate_plate_pose(const vision::StereoRig& rig, const vision::Target& target,
                              const std::vector<vision::Detection>& detections, const PlatePoseOptions& options = {});

// Where camera `camera` sees the centre of target circle `circle` when the plate is at rig_from_plate: the centre of
// the ellipse fitted to the projected rim (what the detector measures), through vision::BrownConrady.
Eigen::Vector2d predicted_ellipse_center_px(const vision::StereoRig& rig, int camera, const vision::Rigid3& rig_from_plate,
                                            const vision::TargetCircle& circle, int rim_points = 12);

// A hash of what the measurement depends on (camera names, image sizes, calibrated parameters): two poses with
// different fingerprints come from different rigs (or calibrations) and are not compared.
uint64_t rig_fingerprint(const vision::StereoRig& rig);

enum class DisplacementFrame { Rig, Device };

// A compliant displacement and its linearisation in the error sources (for cross-covariances).
struct Displacement {
  DisplacementFrame frame = DisplacementFrame::Rig;
  Eigen::Vector3d point_m = Eigen::Vector3d::Zero();        // where, before: the plate origin (rig) or W_r (device)
  Eigen::Vector3d translation_m = Eigen::Vector3d::Zero();  // the point's motion, in the frame's axes
  Eigen::Vector3d rotation_rad = Eigen::Vector3d::Zero();   // rotation vector of R_after R_before^T, frame's axes
  Matrix6d covariance = Matrix6d::Zero();                   // over (translation m, rotation rad): every source
  Matrix6d covariance_pixels = Matrix6d::Zero();            // its part from the images alone
  // d(displacement) / d(local coordinates of the before and after poses), and those poses' pixel covariances.
  Matrix6d jacobian_before = Matrix6d::Zero(), jacobian_after = Matrix6d::Zero();
  Matrix6d covariance_before_pixels = Matrix6d::Zero(), covariance_after_pixels = Matrix6d::Zero();
  Eigen::MatrixXd jacobian_rig;                 // 6 x rig parameters: through both poses (the shared calibration)
  Matrix6d jacobian_device = Matrix6d::Zero();  // w.r.t. device_from_rig (rx ry rz rad, tx ty tz m); zero in the rig frame
  int before_capture = -1, after_capture = -1;
  uint64_t rig_fingerprint = 0;

  Vector6d vector() const;                      // (translation m, rotation rad)
  Vector6d standard_deviation() const;          // sqrt of the covariance's diagonal
};

struct PlateDisplacement {
  Displacement plate;                 // of the plate origin, rig frame (camera 0: x right, y down, z along its axis)
  std::optional<Displacement> wrist;  // of W_r along u1 u2 u3, when the rig knows the device axes and the plate mount
};

// after relative to before: translation of the plate origin, rotation vector of R_after R_before^T, and, with
// rig.device and rig.plate, the wrist's d_W = d_P + (R_after R_before^T - I)(W - P) with W - P = R_dr^T wrist_from_plate.
// Covariance: the two poses' pixel parts (independent unless both name the same capture), the rig's calibration through
// both poses' Jacobians together, and the device axes' covariance (device frame). Throws std::invalid_argument with one
// sentence when the poses come from another rig than `rig` (or from two different rigs).
PlateDisplacement plate_displacement(const vision::StereoRig& rig, const PlatePose& before, const PlatePose& after);

// cov(a, b) of two displacements measured with the same rig (e.g. two loads against one reference capture): the pixel
// covariance of every capture they share (equal capture indices >= 0), the rig's calibration and the device axes.
// Throws std::invalid_argument when they are in different frames or from different rigs.
Matrix6d cross_covariance(const vision::StereoRig& rig, const Displacement& a, const Displacement& b);

// The thesis's approach (ch. 4), for comparison on the same images: per camera the mean image displacement of the
// circles' ellipse centres (no distortion model) times that image's mm/px scale from the rectangle's sides is the
// displacement in the camera's image plane (x, y of the camera); the rig-frame translation is the least-squares
// combination of the cameras' planes (one plane per camera). No rotation.
Eigen::Vector3d thesis_translation_m(const vision::StereoRig& rig, const std::vector<vision::Detection>& before,
                                     const std::vector<vision::Detection>& after);

}  // namespace stiffscope::calibration
