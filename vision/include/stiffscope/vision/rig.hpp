// vision/rig.hpp - the stereo rig: the cameras (how to reach them, their calibrated models, their poses in the rig
// frame), the covariance of the calibrated parameters, and, once measured, the device axes and the plate-to-wrist
// offset. Read from and written to the rig file (rig.yaml, format stiffscope-rig-1, documented in vision/README.md).
// Also: triangulation of a point seen by several cameras, with its covariance.
#pragma once
#include <Eigen/Core>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include "stiffscope/vision/camera.hpp"

namespace stiffscope::vision {

// How acquisition reaches a camera. A GigE camera is named by its IPv4 address or its serial number (or both).
struct CameraConnection {
  enum class Kind { Simulated, GigE };
  Kind kind = Kind::Simulated;
  std::string ip;
  std::string serial;
};

struct RigCamera {
  std::string name;  // "left", "right", ...: unique within the rig
  CameraConnection connection;
  CameraModel model;
  Rigid3 cam_from_rig;  // identity for cameras[0], which defines the rig frame
};

// The device's axes seen from the rig (calibration's device-axes fit from a commanded sweep).
struct DeviceAxes {
  Rigid3 device_from_rig;  // orthonormal: p_device = R p_rig + t (device = the base frame of analysis/, u1 u2 u3)
  Eigen::Matrix3d measured_axes_in_rig = Eigen::Matrix3d::Identity();  // columns: unit directions of u1 u2 u3 as swept
  double fit_rms_m = 0;  // RMS residual of the sweep fit
  // Covariance of [rotation vector (rad); translation (m)] of device_from_rig; zero when unknown.
  Eigen::Matrix<double, 6, 6> covariance = Eigen::Matrix<double, 6, 6>::Zero();
};

// Where the tracking plate sits on the mobile platform. The platform only translates, so both are constant.
struct PlateMount {
  Eigen::Vector3d wrist_from_plate_m = Eigen::Vector3d::Zero();  // W_r minus the plate origin (circle 0), device axes
  std::optional<Eigen::Matrix3d> device_from_plate_R;           // the plate's axes in the device (the twin's truth)
  std::string note;                                             // e.g. "chosen: ..." until measured
};

// The lab's limits for the rig's acceptance test (`stiffscope verify`, calibration/verify.hpp), the rig file's
// optional `verify:` block, in the units of their names; one not given: 4 x that figure's own stated uncertainty.
struct RigVerifyLimits {
  std::optional<double> max_length_error_um, max_scale_error_ppm, max_direction_error_mrad, max_rotation_mrad, max_ray_residual_px,
      max_artefact_error_um;
};

struct StereoRig {
  std::string name;
  std::string source;  // the file it was read from (messages only)
  std::vector<RigCamera> cameras;
  // Covariance of the calibrated parameters in the order of parameter_names(), SI units (px, 1, rad, m).
  // Empty (0 x 0) when unknown.
  Eigen::MatrixXd covariance;
  std::optional<DeviceAxes> device;
  std::optional<PlateMount> plate;
  std::optional<RigVerifyLimits> verify_limits;

  // The calibrated parameters: each camera's 9 intrinsics (BrownConrady order), then for cameras 1.. the 6 pose
  // parameters of cam_from_rig (rotation vector rad, translation m). Names as "left.fx_px", "right.rx_rad", "right.tx_m".
  int parameter_count() const;
  std::vector<std::string> parameter_names() const;
  int intrinsics_offset(int camera) const { return camera * BrownConrady::kNumParams; }
  int pose_offset(int camera) const;  // -1 for camera 0
  Eigen::VectorXd parameter_vector() const;
  void set_parameter_vector(const Eigen::VectorXd& v);
  int camera_index(const std::string& name) const;  // -1 when there is none
  std::vector<std::string> camera_names() const;     // in the rig's order

  // Empty when usable; else one sentence naming the camera and field ("camera 'right': fx_px must be positive").
  std::string check() const;
};

// Reads a rig file. Throws std::runtime_error with one sentence naming the file and the field at fault: missing
// fields, unknown format version, numbers that are not finite, unit slips (a focal length in mm, a translation in m
// where mm are asked, a rotation vector beyond pi), a covariance that is not symmetric positive semi-definite or does
// not match the parameters, two cameras with the same name or the same address.
StereoRig load_rig(const std::filesystem::path& path);
StereoRig parse_rig(const std::string& yaml_text, const std::string& source);
// The rig file's text (format stiffscope-rig-1); load_rig(rig_to_yaml(r)) gives r back to printing precision (17 digits).
std::string rig_to_yaml(const StereoRig& rig);

// The simulated pair at the thesis's geometry, as config/rig_sim.yaml describes it (tests use this to check the file).
StereoRig load_default_sim_rig();
std::filesystem::path default_sim_rig_path();

// Where the plate is (device_from_plate) when the wrist point W_r stands at `wrist_m` (device frame) and the platform
// has turned by the small rotation vector `platform_rotation_rad` about W_r (the compliance's rotation; zero for the
// ideal translational platform): p_device = W + R(delta) (R_dp p_plate - wrist_from_plate). Needs the mount's
// device_from_plate_R (the twin knows it; a real rig measures the plate's pose instead). Throws std::invalid_argument.
Rigid3 device_from_plate(const PlateMount& mount, const Eigen::Vector3d& wrist_m,
                         const Eigen::Vector3d& platform_rotation_rad = Eigen::Vector3d::Zero());
// cam_from_plate for camera `camera` of a rig that knows its device axes: cam_from_rig * rig_from_device * device_from_plate.
Rigid3 cam_from_plate(const StereoRig& rig, int camera, const Rigid3& device_from_plate);

// A pixel observation of a point by one camera of a rig.
struct PixelObservation {
  int camera = 0;
  Eigen::Vector2d uv_px = Eigen::Vector2d::Zero();
  Eigen::Matrix2d cov_px2 = Eigen::Matrix2d::Identity();
};

struct TriangulatedPoint {
  Eigen::Vector3d p_rig_m = Eigen::Vector3d::Zero();
  Eigen::Matrix3d cov_m2 = Eigen::Matrix3d::Zero();              // from the pixels' covariances alone
  Eigen::Matrix3d cov_with_rig_m2 = Eigen::Matrix3d::Zero();     // plus the rig's calibration covariance (if known)
  double rms_px = 0;                                             // reprojection RMS
};

// The point that minimises the covariance-weighted reprojection error over >= 2 cameras (linear start, then Gauss-
// Newton). The covariance is (J^T W J)^-1; with the rig's covariance, the calibration's part dp/dtheta Sigma dp/dtheta^T
// is added (dp/dtheta = -(J^T W J)^-1 J^T W J_theta, with J_theta auto-differentiated through BrownConrady).
// Throws std::invalid_argument with one sentence when fewer than two cameras see the point or it lies behind one.
TriangulatedPoint triangulate(const StereoRig& rig, const std::vector<PixelObservation>& observations);

// A point in the rig frame seen by camera `camera`, in pixels.
Eigen::Vector2d project_in_rig(const StereoRig& rig, int camera, const Eigen::Vector3d& p_rig_m);

}  // namespace stiffscope::vision
