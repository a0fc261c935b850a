// tests/calibration/plate_study.hpp - the displacement accuracy study on rendered stereo pairs (the renderer's truth),
// shared by tests/calibration/plate_displacement_test.cc (few trials) and bench/bench_calibration.cc (the README's
// numbers). Header-only; needs stiffscope_acquisition (the renderer) and stiffscope_calibration.
#pragma once
#include <Eigen/Dense>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <random>
#include <string>
#include <vector>

#include "stiffscope/calibration/plate_pose.hpp"
#include "stiffscope/twin/sim_camera.hpp"
#include "stiffscope/vision/detector.hpp"
#include "stiffscope/vision/rig.hpp"

namespace stiffscope_test {

namespace sv = stiffscope::vision;
namespace sc = stiffscope::calibration;
namespace twin = stiffscope::twin;

// The centre node of the thesis's 27 (W_r at 220, 220, 220 mm).
inline Eigen::Vector3d centre_node_m() { return {0.22, 0.22, 0.22}; }

// The twin's rig (config/rig_sim.yaml) scaled about the left camera so that the plate's centroid at the centre node is
// `distance_m` from it (same directions, convergence and lenses; the baseline scales with the distance).
inline sv::StereoRig rig_at_distance(double distance_m) {
  sv::StereoRig rig = sv::load_default_sim_rig();
  const sv::Target t = sv::hiphad_four_circle_target();
  Eigen::Vector3d centroid = Eigen::Vector3d::Zero();
  for (const auto& c : t.circles) centroid += Eigen::Vector3d(c.center_m.x(), c.center_m.y(), 0) / t.circles.size();
  const sv::Rigid3 dp = sv::device_from_plate(*rig.plate, centre_node_m());
  const Eigen::Vector3d c_dev = dp * centroid;
  const sv::Rigid3& dr = rig.device->device_from_rig;
  const Eigen::Vector3d c_rig = dr.inverse() * c_dev;
  const double s = distance_m / c_rig.norm();
  for (size_t k = 1; k < rig.cameras.size(); ++k) rig.cameras[k].cam_from_rig.t_m *= s;
  rig.device->device_from_rig.t_m = c_dev - dr.R * (s * c_rig);
  rig.name += "-at-" + std::to_string(static_cast<int>(std::round(distance_m * 1e3))) + "mm";
  return rig;
}

// The mean viewing direction of the rig's cameras (unit, rig frame) and two unit directions across it:
// columns (across 1 ~ rig x, across 2 ~ rig y, along).
inline Eigen::Matrix3d viewing_frame(const sv::StereoRig& rig) {
  Eigen::Vector3d v = Eigen::Vector3d::Zero();
  for (const auto& c : rig.cameras) v += c.cam_from_rig.R.transpose().col(2);
  v.normalize();
  const Eigen::Vector3d a1 = (Eigen::Vector3d::UnitX() - v.x() * v).normalized();
  Eigen::Matrix3d F;
  F << a1, v.cross(a1), v;
  return F;
}

// The reference image condition: contrast 200 DN, read noise 2 DN, blur 1 px, 8-bit, a light gradient.
inline twin::RenderOptions study_render_options(uint64_t seed, double full_well_e = 0) {
  twin::RenderOptions o;
  o.illumination_gradient = {0.08, -0.05};
  o.seed = seed;
  o.full_well_e = full_well_e;
  return o;
}

struct StudyOptions {
  int trials = 30;
  uint64_t seed = 1;
  double min_move_m = 0.02e-3, max_move_m = 3.5e-3;  // log-uniform magnitude, uniform direction
  double max_rotation_rad = 1e-3;                    // uniform direction, magnitude uniform in [0, max]
  double node_jitter_m = 2e-3;                       // the reference position varies by up to this per axis
  double full_well_e = 0;                            // shot noise off (0) or the full well
};

struct StudyResult {
  int trials = 0, failed = 0;
  // RMS errors of the plate origin's displacement (rig frame) in the viewing frame: across 1, across 2, along (m);
  // of the rotation: tilt 1, tilt 2 (about the across directions), about the viewing axis (rad).
  Eigen::Vector3d rms_translation_m = Eigen::Vector3d::Zero(), rms_rotation_rad = Eigen::Vector3d::Zero();
  // The floor: the RMS over trials of the standard deviations the four circle centres allow (the Cramer-Rao bound of
  // the centres' covariances, i.e. the displacement's covariance from the pixels alone), same components.
  Eigen::Vector3d floor_translation_m = Eigen::Vector3d::Zero(), floor_rotation_rad = Eigen::Vector3d::Zero();
  double normalized_sd = 0;       // sd of the whitened 6-vector errors (full covariance)
  Eigen::Vector3d thesis_rms_translation_m = Eigen::Vector3d::Zero();  // the thesis's approach, same images
  Eigen::Vector3d rms_wrist_m = Eigen::Vector3d::Zero();                // at W_r along u1 u2 u3
  double wrist_normalized_sd = 0;
  double pose_ms = 0;             // median of (two poses + displacement), after detection
  double distance_m = 0;          // camera 0 to the plate's centroid at the reference
};

inline StudyResult run_displacement_study(const sv::StereoRig& rig, const StudyOptions& o) {
  const sv::Target tgt = sv::hiphad_four_circle_target();
  const Eigen::Matrix3d F = viewing_frame(rig);
  std::mt19937_64 g(o.seed);
  std::uniform_real_distribution<double> U(0, 1);
  std::normal_distribution<double> N(0, 1);
  auto unit = [&]() {
    Eigen::Vector3d v(N(g), N(g), N(g));
    return v.normalized();
  };
  const sv::Rigid3 rig_from_device = rig.device->device_from_rig.inverse();
  auto capture = [&](const sv::Rigid3& dev_from_plate, uint64_t seed) {
    std::vector<sv::Detection> d;
    for (size_t c = 0; c < rig.cameras.size(); ++c) {
      const auto r = twin::render(tgt, sv::cam_from_plate(rig, static_cast<int>(c), dev_from_plate), rig.cameras[c].model,
                                study_render_options(seed * 7 + c, o.full_well_e));
      d.push_back(sv::detect_target(r.image, tgt));
    }
    return d;
  };
  StudyResult res;
  Eigen::Vector3d se_t = Eigen::Vector3d::Zero(), se_r = Eigen::Vector3d::Zero(), fl_t = Eigen::Vector3d::Zero(),
                  fl_r = Eigen::Vector3d::Zero(), se_th = Eigen::Vector3d::Zero(), se_w = Eigen::Vector3d::Zero();
  double zs = 0, zw = 0;
  int n = 0;
  std::vector<double> ms;
  for (int k = 0; k < o.trials; ++k) {
    const Eigen::Vector3d node = centre_node_m() + o.node_jitter_m * Eigen::Vector3d(2 * U(g) - 1, 2 * U(g) - 1, 2 * U(g) - 1);
    const double mag = o.min_move_m * std::pow(o.max_move_m / o.min_move_m, U(g));
    const Eigen::Vector3d move = mag * unit(), rot = o.max_rotation_rad * U(g) * unit();
    const sv::Rigid3 dp_b = sv::device_from_plate(*rig.plate, node), dp_a = sv::device_from_plate(*rig.plate, node + move, rot);
    const auto db = capture(dp_b, o.seed * 100000 + 2 * k), da = capture(dp_a, o.seed * 100000 + 2 * k + 1);
    bool ok = true;
    for (const auto& d : db) ok = ok && d.ok;
    for (const auto& d : da) ok = ok && d.ok;
    if (!ok) {
      ++res.failed;
      continue;
    }
    const auto t0 = std::chrono::steady_clock::now();
    sc::PlatePose pb = sc::estimate_plate_pose(rig, tgt, db), pa = sc::estimate_plate_pose(rig, tgt, da);
    pb.capture = 2 * k, pa.capture = 2 * k + 1;
    const sc::PlateDisplacement d = sc::plate_displacement(rig, pb, pa);
    ms.push_back(std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count() * 1e3);
    // Truth.
    const sv::Rigid3 Tb = rig_from_device * dp_b, Ta = rig_from_device * dp_a;
    const Eigen::Vector3d true_t = Ta.t_m - Tb.t_m;
    const Eigen::Vector3d true_r = sv::Rigid3{Ta.R * Tb.R.transpose(), Eigen::Vector3d::Zero()}.rotation_vector();
    sc::Vector6d e;
    e << d.plate.translation_m - true_t, d.plate.rotation_rad - true_r;
    se_t += (F.transpose() * e.head<3>()).cwiseAbs2();
    se_r += (F.transpose() * e.tail<3>()).cwiseAbs2();
    fl_t += (F.transpose() * d.plate.covariance_pixels.topLeftCorner<3, 3>() * F).diagonal();
    fl_r += (F.transpose() * d.plate.covariance_pixels.bottomRightCorner<3, 3>() * F).diagonal();
    const Eigen::LLT<sc::Matrix6d> llt(d.plate.covariance);
    zs += llt.matrixL().solve(e).squaredNorm();
    se_th += (F.transpose() * (sc::thesis_translation_m(rig, db, da) - true_t)).cwiseAbs2();
    if (d.wrist) {
      sc::Vector6d ew;
      ew << d.wrist->translation_m - move, d.wrist->rotation_rad - rot;
      se_w += ew.head<3>().cwiseAbs2();
      const Eigen::LLT<sc::Matrix6d> lw(d.wrist->covariance);
      zw += lw.matrixL().solve(ew).squaredNorm();
    }
    ++n;
  }
  res.trials = n;
  if (n == 0) return res;
  res.rms_translation_m = (se_t / n).cwiseSqrt();
  res.rms_rotation_rad = (se_r / n).cwiseSqrt();
  res.floor_translation_m = (fl_t / n).cwiseSqrt();
  res.floor_rotation_rad = (fl_r / n).cwiseSqrt();
  res.normalized_sd = std::sqrt(zs / (6.0 * n));
  res.thesis_rms_translation_m = (se_th / n).cwiseSqrt();
  res.rms_wrist_m = (se_w / n).cwiseSqrt();
  res.wrist_normalized_sd = std::sqrt(zw / (6.0 * n));
  std::sort(ms.begin(), ms.end());
  res.pose_ms = ms[ms.size() / 2];
  Eigen::Vector3d centroid = Eigen::Vector3d::Zero();
  for (const auto& c : tgt.circles) centroid += Eigen::Vector3d(c.center_m.x(), c.center_m.y(), 0) / tgt.circles.size();
  res.distance_m = (rig_from_device * sv::device_from_plate(*rig.plate, centre_node_m()) * centroid).norm();
  return res;
}

// The study as a table row (um, urad), with the floors in brackets.
inline void print_study(const char* label, const StudyResult& r) {
  std::printf("%s (%.0f mm, %d moves): across %.3f / %.3f um, along %.3f um [floor %.3f / %.3f / %.3f]; tilts %.1f / %.1f urad "
              "[floor %.1f / %.1f, ratio %.2f / %.2f], about the view %.1f urad [floor %.1f]; normalised sd %.3f; "
              "thesis approach across %.3f / %.3f um, along %.3f um; at W_r u1 u2 u3 %.3f / %.3f / %.3f um (sd %.3f); "
              "pose+displacement %.2f ms\n",
              label, r.distance_m * 1e3, r.trials, r.rms_translation_m[0] * 1e6, r.rms_translation_m[1] * 1e6,
              r.rms_translation_m[2] * 1e6, r.floor_translation_m[0] * 1e6, r.floor_translation_m[1] * 1e6,
              r.floor_translation_m[2] * 1e6, r.rms_rotation_rad[0] * 1e6, r.rms_rotation_rad[1] * 1e6,
              r.floor_rotation_rad[0] * 1e6, r.floor_rotation_rad[1] * 1e6, r.rms_rotation_rad[0] / r.floor_rotation_rad[0],
              r.rms_rotation_rad[1] / r.floor_rotation_rad[1], r.rms_rotation_rad[2] * 1e6, r.floor_rotation_rad[2] * 1e6,
              r.normalized_sd, r.thesis_rms_translation_m[0] * 1e6, r.thesis_rms_translation_m[1] * 1e6,
              r.thesis_rms_translation_m[2] * 1e6, r.rms_wrist_m[0] * 1e6, r.rms_wrist_m[1] * 1e6, r.rms_wrist_m[2] * 1e6,
              r.wrist_normalized_sd, r.pose_ms);
}

}  // namespace stiffscope_test
