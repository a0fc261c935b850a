// Rendered calibration views of a simulated rig (calibration_views.hpp).
#include "stiffscope/twin/calibration_views.hpp"

#include <Eigen/Geometry>
#include <cmath>
#include <random>
#include <stdexcept>

namespace stiffscope::twin {

std::string CalibrationViewOptions::Check() const {
  if (views < 1 || views > 10000) return "views must be 1 to 10000";
  if (!(max_tilt_rad >= 0 && max_tilt_rad <= 1.2)) return "max_tilt_rad must be 0 to 1.2 rad (about 70 deg)";
  if (!(distance_spread >= 0 && distance_spread < 0.5)) return "distance_spread must be at least 0 and below 0.5";
  if (!(min_visible_fraction > 0 && min_visible_fraction <= 1)) return "min_visible_fraction must be in (0, 1]";
  return "";
}

namespace {

// The point nearest (least squares) to every camera's optical axis, in the rig frame; with one camera, the point on
// its axis at which `width_m` fills 60 % of the image's width.
Eigen::Vector3d rig_focus(const vision::StereoRig& rig, double width_m) {
  Eigen::Matrix3d A = Eigen::Matrix3d::Zero();
  Eigen::Vector3d b = Eigen::Vector3d::Zero();
  for (const auto& c : rig.cameras) {
    const vision::Rigid3 rig_from_cam = c.cam_from_rig.inverse();
    const Eigen::Vector3d C = rig_from_cam.t_m, d = rig_from_cam.R.col(2);
    const Eigen::Matrix3d P = Eigen::Matrix3d::Identity() - d * d.transpose();
    A += P, b += P * C;
  }
  if (rig.cameras.size() == 1) {
    const auto& m = rig.cameras[0].model;
    const vision::Rigid3 rig_from_cam = rig.cameras[0].cam_from_rig.inverse();
    return rig_from_cam * Eigen::Vector3d(0, 0, m.fx() * width_m / (0.6 * m.width_px));
  }
  Eigen::JacobiSVD<Eigen::Matrix3d> svd(A, Eigen::ComputeFullU | Eigen::ComputeFullV);
  if (svd.singularValues()(2) < 1e-6 * svd.singularValues()(0))
    throw std::invalid_argument("simulate_calibration_views: the rig's cameras look along parallel axes (no common point to place the target at).");
  const Eigen::Vector3d f = svd.solve(b);
  for (const auto& c : rig.cameras)
    if (!((c.cam_from_rig * f).z() > 0.05))
      throw std::invalid_argument("simulate_calibration_views: camera " + c.name + " does not look towards the other cameras' common point.");
  return f;
}

}  // namespace

CalibrationViews simulate_calibration_views(const vision::StereoRig& rig, const calibration::TargetSpec& spec,
                                            const CalibrationViewOptions& opt) {
  const std::string why = opt.Check();
  if (!why.empty()) throw std::invalid_argument("calibration view options: " + why + ".");
  if (rig.cameras.empty()) throw std::invalid_argument("simulate_calibration_views: the rig has no camera.");
  if (spec.kind != calibration::TargetSpec::Kind::Dots)
    throw std::invalid_argument("simulate_calibration_views: target " + spec.source + " is a chessboard; only dot grids are rendered.");
  const calibration::PrintedLayout layout = calibration::printed_layout(spec);  // throws for a donut grid without markers
  Eigen::Vector2d lo = layout.discs[0].center_m, hi = lo, centre = Eigen::Vector2d::Zero();
  for (const auto& d : layout.discs) lo = lo.cwiseMin(d.center_m), hi = hi.cwiseMax(d.center_m), centre += d.center_m;
  centre /= static_cast<double>(layout.discs.size());

  CalibrationViews out;
  out.focus_m = rig_focus(rig, (hi - lo).x());
  // The direction the target faces: towards the cameras (mean of the unit vectors to them).
  Eigen::Vector3d n = Eigen::Vector3d::Zero();
  double range_m = 0;
  for (const auto& c : rig.cameras) {
    const Eigen::Vector3d C = c.cam_from_rig.inverse().t_m;
    n += (C - out.focus_m).normalized(), range_m += (C - out.focus_m).norm() / rig.cameras.size();
  }
  n.normalize();
  // Facing the rig: plate z away from the cameras, plate x as near camera 0's x as possible.
  Eigen::Matrix3d R0;
  const Eigen::Vector3d z0 = -n, x0 = (Eigen::Vector3d::UnitX() - z0 * z0.x()).normalized();
  R0.col(0) = x0, R0.col(1) = z0.cross(x0), R0.col(2) = z0;

  std::mt19937_64 g(opt.seed);
  std::uniform_real_distribution<double> U(0, 1);
  const double lateral_m = 0.25 * (hi - lo).norm();
  for (int v = 0; v < opt.views; ++v) {
    vision::Rigid3 pose;
    bool placed = false;
    for (int attempt = 0; attempt < 500 && !placed; ++attempt) {
      const double axis = 2 * M_PI * U(g), tilt = opt.max_tilt_rad * std::sqrt(U(g)), turn = 2 * M_PI * U(g);
      const Eigen::Vector3d tilt_axis = R0 * Eigen::Vector3d(std::cos(axis), std::sin(axis), 0);
      pose.R = Eigen::AngleAxisd(tilt, tilt_axis).toRotationMatrix() * R0 * Eigen::AngleAxisd(turn, Eigen::Vector3d::UnitZ()).toRotationMatrix();
      const Eigen::Vector3d P = out.focus_m + n * (opt.distance_spread * range_m * (2 * U(g) - 1)) +
                                R0.col(0) * (lateral_m * (2 * U(g) - 1)) + R0.col(1) * (lateral_m * (2 * U(g) - 1));
      pose.t_m = P - pose.R * Eigen::Vector3d(centre.x(), centre.y(), 0);
      placed = true;
      for (const auto& c : rig.cameras) {
        const vision::Rigid3 cam_from_target = c.cam_from_rig * pose;
        size_t inside = 0;
        for (const auto& d : layout.discs) {
          const Eigen::Vector3d p = cam_from_target * Eigen::Vector3d(d.center_m.x(), d.center_m.y(), 0);
          if (p.z() < 0.01) continue;
          const double r_px = c.model.fx() * d.diameter_m / p.z();
          inside += c.model.in_image(c.model.project(p), r_px + 2);
        }
        // the plate must face the camera
        placed = placed && cam_from_target.R.col(2).dot(cam_from_target.t_m) > 0 &&
                 inside >= opt.min_visible_fraction * static_cast<double>(layout.discs.size());
      }
    }
    if (!placed)
      throw std::invalid_argument("simulate_calibration_views: no pose of target " + spec.source + " keeps " +
                                  std::to_string(static_cast<int>(opt.min_visible_fraction * 100)) +
                                  " % of its dots in view of every camera of rig " + rig.name + " (a smaller target, or a lower min_visible_fraction).");
    std::vector<cv::Mat> images;
    for (size_t c = 0; c < rig.cameras.size(); ++c) {
      RenderOptions o = opt.optics;
      o.seed = opt.seed * 1000003ULL + static_cast<uint64_t>(v) * 101 + c + 1;
      images.push_back(render_calibration_target(spec, rig.cameras[c].cam_from_rig * pose, rig.cameras[c].model, o).image);
    }
    char name[32];
    std::snprintf(name, sizeof name, "view %02d", v + 1);
    out.names.emplace_back(name);
    out.rig_from_target.push_back(pose);
    out.images.push_back(std::move(images));
  }
  return out;
}

}  // namespace stiffscope::twin
