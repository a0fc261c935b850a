// Simulated stereo calibrations with the renderer's ground truth: random rigs (two 640 x 480 cameras with random
// intrinsics and lens distortion, random baseline and convergence), a donut-marked dot grid in random poses (tilted
// up to 50 degrees, turned in its plane, partly out of view), rendered by twin::render_calibration_target and
// searched by the calibration's own detector. Shared by the tests and the uncertainty benchmark. The lenses' radial
// distortion k1 is drawn from -0.25..0.02 (strong barrel to mild pincushion).
#pragma once
#include <Eigen/Cholesky>
#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <random>
#include <string>
#include <vector>

#include "stiffscope/calibration/camera_calibration.hpp"
#include "stiffscope/calibration/targets.hpp"
#include "stiffscope/twin/sim_camera.hpp"

namespace simcal {

using namespace stiffscope;
constexpr double kDeg = M_PI / 180;

// 13 x 10 dots at 20 mm, 10 mm across (holes 5 mm); the markers' L at grid (4,3)-(9,3)-(4,6) (arms of 5 and 3).
inline calibration::TargetSpec sim_target() {
  calibration::TargetSpec s;
  s.kind = calibration::TargetSpec::Kind::Dots;
  s.cols = 13, s.rows = 10;
  s.pitch_m = 0.020;
  s.donut = true;
  s.dot_diameter_m = 0.010;
  s.hole_diameter_m = 0.005;
  s.markers = calibration::MarkerLayout{{4, 3}, {9, 3}, {4, 6}};
  s.source = "simulated dots:13x10:20mm:donut";
  return s;
}

inline vision::CameraModel random_camera(std::mt19937& g, int w = 640, int h = 480) {
  std::uniform_real_distribution<double> U(0, 1);
  auto u = [&](double a, double b) { return a + (b - a) * U(g); };
  vision::CameraModel c = vision::CameraModel::pinhole(w, h, 1, w / 2.0, h / 2.0);
  const double f = u(560, 680);
  c.params = {f, f * (1 + u(-0.003, 0.003)), w / 2.0 + u(-12, 12), h / 2.0 + u(-12, 12), u(-0.25, 0.02), u(-0.02, 0.05),
              u(-1e-3, 1e-3), u(-1e-3, 1e-3), 0.0};
  return c;
}

// Two cameras: camera 1 at (b, 0, 0) of camera 0, turned to look at camera 0's axis ~0.45 m away.
inline vision::StereoRig random_rig(std::mt19937& g) {
  std::uniform_real_distribution<double> U(0, 1);
  vision::StereoRig rig;
  rig.name = "simulated";
  rig.cameras.resize(2);
  rig.cameras[0].name = "left";
  rig.cameras[1].name = "right";
  rig.cameras[0].model = random_camera(g);
  rig.cameras[1].model = random_camera(g);
  const double b = 0.08 + 0.07 * U(g), D = 0.45;
  const Eigen::Matrix3d rig_from_cam1 =
      (Eigen::AngleAxisd(-std::atan(b / D) + (U(g) - 0.5) * 4 * kDeg, Eigen::Vector3d::UnitY()) *
       Eigen::AngleAxisd((U(g) - 0.5) * 2 * kDeg, Eigen::Vector3d::UnitX()) * Eigen::AngleAxisd((U(g) - 0.5) * 2 * kDeg, Eigen::Vector3d::UnitZ()))
          .toRotationMatrix();
  vision::Rigid3 cam1_from_rig;
  cam1_from_rig.R = rig_from_cam1.transpose();
  cam1_from_rig.t_m = -(cam1_from_rig.R * Eigen::Vector3d(b, 0, 0));
  rig.cameras[1].cam_from_rig = cam1_from_rig;
  return rig;
}

// A target pose (camera 0 = rig frame): the grid's centre at 0.3-0.5 m in the region both cameras see, tilted by
// up to `max_tilt` about a random axis in its plane and turned by any angle in its plane.
inline vision::Rigid3 random_pose(std::mt19937& g, const calibration::TargetSpec& spec, double max_tilt_rad) {
  std::uniform_real_distribution<double> U(0, 1);
  const auto layout = calibration::printed_layout(spec);
  Eigen::Vector2d centre = Eigen::Vector2d::Zero();
  for (const auto& d : layout.discs) centre += d.center_m;
  centre /= layout.discs.size();
  const double z = 0.3 + 0.2 * U(g);
  const Eigen::Vector3d P((U(g) - 0.5) * 0.3 * z, (U(g) - 0.5) * 0.25 * z, z);
  const double axis = 2 * M_PI * U(g), tilt = max_tilt_rad * std::sqrt(U(g));
  const Eigen::Matrix3d R = (Eigen::AngleAxisd(tilt, Eigen::Vector3d(std::cos(axis), std::sin(axis), 0)) *
                             Eigen::AngleAxisd(2 * M_PI * U(g), Eigen::Vector3d::UnitZ()))
                                .toRotationMatrix();
  vision::Rigid3 T;
  T.R = R;
  T.t_m = P - R * Eigen::Vector3d(centre.x(), centre.y(), 0);
  return T;
}

inline twin::RenderOptions sim_optics(uint64_t seed) {
  twin::RenderOptions o;
  o.white_dn8 = 210;
  o.contrast_dn8 = 150;
  o.blur_sigma_px = 0.8;
  o.read_noise_dn8 = 3;
  o.vignetting = 0.5;
  o.supersampling = 4;
  o.seed = seed;
  return o;
}

struct SimSet {
  vision::StereoRig truth;
  std::vector<vision::Rigid3> poses;                   // cam0_from_target per view
  std::vector<calibration::CalibrationView> views;     // detections
  std::vector<std::vector<calibration::TargetDetection>> detections;  // [view][camera] (points moved into views)
};

// Renders `n_views` placements of the target for both cameras of `truth` and detects the target in each image.
// With `true_centres`, each detected dot is moved to the renderer's true centre plus Gaussian noise drawn from the
// detector's own covariance (what the calibration would see from an unbiased detector).
inline SimSet simulate(const vision::StereoRig& truth, int n_views, std::mt19937& g, double max_tilt_rad = 50 * kDeg,
                       const calibration::TargetSpec& spec = sim_target(), bool true_centres = false) {
  SimSet s;
  s.truth = truth;
  const auto target = calibration::make_target(spec);
  for (int v = 0; v < n_views; ++v) {
    const vision::Rigid3 pose = random_pose(g, spec, max_tilt_rad);
    calibration::CalibrationView view;
    view.name = "view " + std::to_string(v + 1);
    std::vector<calibration::TargetDetection> dets;
    for (size_t c = 0; c < truth.cameras.size(); ++c) {
      const auto& cam = truth.cameras[c];
      const auto r = twin::render_calibration_target(spec, cam.cam_from_rig * pose, cam.model, sim_optics(g()));
      calibration::TargetDetection d = target->detect(r.image);
      if (true_centres) {
        std::normal_distribution<double> n01(0, 1);
        for (auto& p : d.points) {
          const auto it = std::find(r.ids.begin(), r.ids.end(), p.id);
          const Eigen::LLT<Eigen::Matrix2d> L(p.cov_px2);
          const Eigen::Vector2d z(n01(g), n01(g));
          p.uv_px = r.truth[it - r.ids.begin()].ellipse_center_px + Eigen::Matrix2d(L.matrixL()) * z;
        }
      }
      view.cameras.push_back(d.found ? d.points : std::vector<calibration::PointObservation>{});
      dets.push_back(std::move(d));
    }
    s.poses.push_back(pose);
    s.views.push_back(std::move(view));
    s.detections.push_back(std::move(dets));
  }
  return s;
}

inline std::vector<vision::RigCamera> rig_cameras(const vision::StereoRig& truth) {
  std::vector<vision::RigCamera> cams = truth.cameras;
  for (auto& c : cams) {
    c.model.params = {0, 0, 0, 0, 0, 0, 0, 0, 0};
    c.cam_from_rig = vision::Rigid3{};
  }
  return cams;
}

// One simulated stereo calibration against the renderer's truth.
struct Trial {
  std::string error;                     // when the calibration failed
  Eigen::VectorXd error_vector, stddev;  // calibrated - true parameters (StereoRig::parameter_vector order), and the sd
  std::vector<double> cv_rms_px;         // per camera: the cross-validation figure (the halves' difference)
  std::vector<double> halves_true_px;    // per camera: sqrt(d(A, truth)^2 + d(B, truth)^2), the halves' true errors
  std::vector<double> full_true_px;      // per camera: d(full calibration, truth)
  int views_used = 0;
  double rms_px = 0;
};

inline Trial run_trial(uint32_t seed, int n_views, const calibration::CalibrationOptions& opt,
                       const calibration::TargetSpec& spec = sim_target(), bool true_centres = false) {
  std::mt19937 g(seed);
  const vision::StereoRig truth = random_rig(g);
  const SimSet set = simulate(truth, n_views, g, 50 * kDeg, spec, true_centres);
  const auto target = calibration::make_target(spec);
  Trial t;
  try {
    const calibration::CalibrationResult r = calibration::calibrate_cameras(set.views, *target, rig_cameras(truth), opt);
    t.rms_px = r.rms_px;
    for (const auto& v : r.views) t.views_used += v.used;
    t.error_vector = r.rig.parameter_vector() - truth.parameter_vector();
    t.stddev = r.stddev;
    if (r.stddev.size() != t.error_vector.size()) t.error = "no covariance: " + r.covariance_error;
    const auto& cv = r.cross_validation;
    if (cv.done)
      for (size_t c = 0; c < truth.cameras.size(); ++c) {
        const auto& obs = cv.observed_px[c];
        const auto& m = truth.cameras[c].model;
        const double da = calibration::compare_projections(cv.rig_a.cameras[c].model, m, 32, obs).rms_px;
        const double db = calibration::compare_projections(cv.rig_b.cameras[c].model, m, 32, obs).rms_px;
        t.cv_rms_px.push_back(cv.camera[c].rms_px);
        t.halves_true_px.push_back(std::sqrt(da * da + db * db));
        t.full_true_px.push_back(calibration::compare_projections(r.rig.cameras[c].model, m, 32, obs).rms_px);
      }
  } catch (const std::exception& e) {
    t.error = e.what();
  }
  return t;
}

}  // namespace simcal
