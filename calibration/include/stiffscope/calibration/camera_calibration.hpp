// calibration/camera_calibration.hpp - mono and stereo camera calibration, the Ceres way: one auto-differentiated
// residual per observed target point through vision::BrownConrady, a pose per view of the target, every camera's
// intrinsics and the cameras' poses in the rig refined jointly, a robust (Huber) loss whose outliers are reported
// per view, parameter covariance from ceres::Covariance, and cross-validation on two halves of the views
// (mrcal's way). OpenCV only initialises (calibrateCamera per camera).
//
// Observation model. A dot's measured centre is the centre of the dot's image (an ellipse); with
// projected_circles it is modelled as such (projected_circle.hpp), otherwise as the image of the dot's centre.
// Each observation k is weighted by (C_k + f^2 I)^-1, C_k the detector's covariance and f an isotropic error
// estimated from the residuals (a variance component: print errors, paper texture, JPEG; all of a chessboard
// corner's error, whose detector gives no covariance). The covariance is scaled by the a-posteriori variance factor.
#pragma once
#include <Eigen/Core>
#include <functional>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include "stiffscope/calibration/targets.hpp"
#include "stiffscope/vision/rig.hpp"

namespace stiffscope::calibration {

// A calibration that cannot be done (too few views, degenerate views, ...): one sentence naming the camera or view.
struct CalibrationError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

// One placement of the target: what each camera saw of it (a stereo pair, or one image of a mono calibration).
struct CalibrationView {
  std::string name;                                    // for messages ("pair 3 (left03.jpg, right03.jpg)")
  std::vector<std::vector<PointObservation>> cameras;  // one list per camera; empty when it did not see the target
};

struct CalibrationOptions {
  bool projected_circles = true;   // dot targets: the dot centre is the centre of the projected circle (no perspective bias)
  bool refine_target = false;      // also estimate each target point's position on the plate (V-STARS style)
  bool refine_target_z = false;    // ... including its offset out of the plane
  int min_target_observations = 8; // a point is refined only when it is observed this often (others stay nominal)
  double huber_sigmas = 3;         // robust loss: Huber at this many standard deviations (0: plain least squares)
  double outlier_sigmas = 5;       // an observation beyond this many standard deviations is reported as an outlier
  double max_outlier_fraction = 0.3;  // a view with more outliers than this is not used (and says so)
  int min_views = 3;               // views per camera (and, for stereo, seen by both cameras)
  int min_points_per_view = 6;
  double min_view_spread_deg = 3;  // the target's orientations over the views must differ by this much
  bool fix_k3 = false;             // keep k3 at 0
  bool covariance = true;
  bool cross_validate = true;
  int max_iterations = 100;
  int threads = 1;
  // Throws std::invalid_argument (one sentence naming the field) when a field is out of its range.
  void check() const;
};

struct Outlier {
  int camera = 0;
  int point = 0;          // target point id (point_label)
  double residual_px = 0;
};

struct ViewResult {
  std::string name;
  // Why a view is not used: no camera saw enough of the target in it, or most of its points were outliers.
  enum class Unused { not_seen, outliers };
  bool used = false;
  Unused unused = Unused::not_seen;  // when not used: the kind of reason
  std::string reason;                // when not used: why
  std::vector<int> points;           // per camera: observations used (0: not seen)
  std::vector<double> rms_px;        // per camera; NaN when the camera did not see the target
  double rms_all_px = 0;             // over all its observations (NaN when not used)
  std::vector<Outlier> outliers;
  vision::Rigid3 cam0_from_target;   // the view's target pose in camera 0 (the rig frame)
};

// The difference of two camera models' projections across the image (mrcal's cross-validation figure): the centre
// of each cell of a grid x grid partition of the image is unprojected by model a, turned by the rotation that best
// aligns the two camera frames (fitted over the compared cells: the frames are not fixed by the intrinsics), and
// projected by model b. With `observed` pixels, the figure covers the cells that hold at least one of them (where
// the calibration had data); the whole image is reported too (extrapolated where nothing was seen).
struct ProjectionDifference {
  double rms_px = 0;          // over the observed cells (the whole image when no pixels are given)
  double worst_px = 0;
  double rms_whole_px = 0;    // over the whole image
  double worst_whole_px = 0;
  int cells = 0;              // cells compared for rms_px
  Eigen::Vector3d rotation_rad = Eigen::Vector3d::Zero();  // the fitted frame rotation
};
ProjectionDifference compare_projections(const vision::CameraModel& a, const vision::CameraModel& b, int grid = 32,
                                         const std::vector<Eigen::Vector2d>& observed = {});

struct CrossValidation {
  bool done = false;
  std::string reason;                        // when not done
  int views_a = 0, views_b = 0;
  std::vector<ProjectionDifference> camera;  // per camera, over the cells where the full calibration had observations
  // stereo: camera c's pose in camera 0 from the two halves: rotation angle between them (rad), translation (m)
  std::vector<double> extrinsic_rotation_rad, extrinsic_translation_m;
  vision::StereoRig rig_a, rig_b;            // the two halves' calibrations
  std::vector<std::vector<Eigen::Vector2d>> observed_px;  // per camera: the pixels the figure covers
};

struct TargetPointEstimate {
  int id = 0;
  Eigen::Vector3d offset_m = Eigen::Vector3d::Zero();  // estimated minus nominal position (gauge: inner constraints)
  Eigen::Vector3d sigma_m = Eigen::Vector3d::Zero();
  int observations = 0;
};

struct CalibrationResult {
  vision::StereoRig rig;              // the calibrated cameras; covariance in parameter_names() order
  double rms_px = 0;                  // RMS of the reprojection error norm over every used observation
  std::vector<double> camera_rms_px;  // per camera
  int observations = 0;
  double floor_px = 0;                // the estimated isotropic error beyond the detector's covariance
  double variance_factor = 1;         // a-posteriori variance of the weighted residuals (1 = the weights were right)
  Eigen::VectorXd stddev;             // sqrt(diag(covariance)), parameter_names() order, SI (px, 1, rad, m)
  std::string covariance_error;       // empty, or why there is no covariance (rank deficient: which parameters)
  std::vector<ViewResult> views;      // one per input view, in input order
  CrossValidation cross_validation;
  std::vector<TargetPointEstimate> target_points;  // with refine_target
  double print_error_rms_m = 0, print_error_max_m = 0;  // in-plane offsets of the refined points
  int iterations = 0;
};

// Calibrates the cameras of `cameras` (names, connections and image sizes are taken from it; camera 0 defines the
// rig frame) from the views. Throws CalibrationError with one sentence when it cannot be done: too few usable views
// for a camera (naming the views that were not usable and why), views that are all nearly parallel, a stereo rig
// with too few views seen by both cameras, an initialisation that fails.
CalibrationResult calibrate_cameras(const std::vector<CalibrationView>& views, const CalibrationTarget& target,
                                    const std::vector<vision::RigCamera>& cameras, const CalibrationOptions& options);

// Reprojection RMS of each view under a calibrated rig, the cameras held fixed and only the view's target pose
// fitted (for views not used in the calibration: held-out evaluation). With `refined`, target points use the
// result's refined positions. Returns NaN for a view without enough points.
std::vector<double> held_out_rms_px(const CalibrationResult& model, const std::vector<CalibrationView>& views,
                                    const CalibrationTarget& target, const CalibrationOptions& options, bool refined);

}  // namespace stiffscope::calibration
