#include "stiffscope/calibration/encoder_sim.hpp"

#include <cmath>
#include <random>
#include <sstream>
#include <stdexcept>

#include "stiffscope/analysis/kinematics.hpp"

namespace stiffscope::calibration {

namespace {

Eigen::Matrix3d shear_matrix(const Eigen::Vector3d& k) {
  Eigen::Matrix3d M = Eigen::Matrix3d::Identity();
  M(0, 1) = M(1, 0) = k[0];
  M(0, 2) = M(2, 0) = k[1];
  M(1, 2) = M(2, 1) = k[2];
  for (int i = 0; i < 3; ++i) M.col(i).normalize();
  return M;
}

}  // namespace

SimulatedSweep simulate_sweep(const analysis::DeviceModel& device, const vision::StereoRig& rig,
                              const EncoderSweepSpec& spec) {
  if (!rig.device) throw std::invalid_argument("simulate_sweep: the rig " + rig.source + " has no device axes (its truth).");
  if (!rig.plate || !rig.plate->device_from_plate_R)
    throw std::invalid_argument("simulate_sweep: the rig " + rig.source + " has no plate mount with the plate's axes.");
  if (rig.cameras.size() < 2) throw std::invalid_argument("simulate_sweep: the rig needs two cameras.");
  SimulatedSweep sim;
  const auto& geo = device.geometry;
  Eigen::Vector3d d_nominal;
  for (int i = 0; i < 3; ++i) d_nominal[i] = geo.s_m[i] - geo.platform_offset_e_m;
  sim.believed = nominal_calibration(device, spec.believed_zero_counts);
  sim.true_calibration.method = "truth";
  // The twin's legs with the true crank length and S_i (analysis' eq 3.1 per axis).
  std::array<analysis::DeviceModel, 3> leg_model = {device, device, device};
  for (int i = 0; i < 3; ++i) {
    auto& a = sim.true_calibration.axes[i];
    a.gain_rad_per_count = kNominalGainRadPerCount * (1 + spec.gain_error[i]);
    a.offset_rad = spec.offset_error_rad[i] - a.gain_rad_per_count * spec.believed_zero_counts[i];
    a.crank_length_m = spec.crank_length_m[i];
    a.s_minus_e_m = d_nominal[i] + spec.s_minus_e_error_m[i];
    leg_model[i].geometry.crank_length_m = spec.crank_length_m[i];
    leg_model[i].geometry.s_m[i] += spec.s_minus_e_error_m[i];
  }
  if (const std::string c = sim.true_calibration.check(); !c.empty())
    throw std::invalid_argument("simulate_sweep: the true encoders are not usable: " + c + ".");
  const Eigen::Matrix3d shear = shear_matrix(spec.axis_shear_rad);
  const Eigen::Vector3d d_true = [&] {
    Eigen::Vector3d v;
    for (int i = 0; i < 3; ++i) v[i] = sim.true_calibration.axes[i].s_minus_e_m;
    return v;
  }();
  sim.true_calibration.axes_in_device = shear;
  const vision::Rigid3 rig_from_device = rig.device->device_from_rig.inverse();
  sim.true_axes = *rig.device;
  sim.true_axes.measured_axes_in_rig = rig_from_device.R * shear;
  sim.true_axes.fit_rms_m = 0;

  std::mt19937_64 gen(spec.seed);
  std::normal_distribution<double> noise(0.0, spec.pixel_sigma_px);
  std::uniform_real_distribution<double> within_count(-0.5, 0.5);

  // One row from true crank angles: the counts the encoders read there, the plate seen by the cameras.
  auto add = [&](RunRole role, const Eigen::Vector3d& theta_in) {
    Eigen::Vector3d theta = theta_in, counts;
    for (int i = 0; i < 3; ++i) {
      theta[i] = std::clamp(theta[i], -spec.stop_minus_rad[i], spec.stop_plus_rad[i]);  // the crank rests on its stop
      counts[i] = std::round(sim.true_calibration.axes[i].counts_at(theta[i]));
    }
    SweepTruth t;
    t.theta_rad = theta;
    const std::array<double, 3> th = {theta[0], theta[1], theta[2]};
    for (int i = 0; i < 3; ++i) t.wrist_m[i] = analysis::wrist_from_actuators(leg_model[i], th)[i];
    // The platform moves along the device's (sheared) axes from its theta = 0 position.
    const Eigen::Vector3d w_moved = d_true + shear * (t.wrist_m - d_true);
    t.wrist_m = w_moved;
    const vision::Rigid3 dfp = vision::device_from_plate(*rig.plate, w_moved);
    t.plate_rig_m = rig_from_device * dfp.t_m;
    std::vector<vision::PixelObservation> obs;
    for (int c = 0; c < static_cast<int>(rig.cameras.size()); ++c) {
      const Eigen::Vector3d pc = vision::cam_from_plate(rig, c, dfp).t_m;
      const Eigen::Vector2d uv = rig.cameras[c].model.project(pc);
      if (!(pc.z() > 0) || !rig.cameras[c].model.in_image(uv)) {
        std::ostringstream o;
        o << "simulate_sweep: camera '" << rig.cameras[c].name << "' does not see the plate at W = ("
          << t.wrist_m.transpose() * 1e3 << ") mm.";
        throw std::invalid_argument(o.str());
      }
      vision::PixelObservation ob;
      ob.camera = c;
      ob.uv_px = uv + Eigen::Vector2d(noise(gen), noise(gen));
      ob.cov_px2 = Eigen::Matrix2d::Identity() * spec.pixel_sigma_px * spec.pixel_sigma_px;
      obs.push_back(ob);
    }
    const vision::TriangulatedPoint tp = vision::triangulate(rig, obs);
    RunRow row;
    row.role = role;
    row.counts = counts;
    row.p_rig_m = tp.p_rig_m;
    row.cov_m2 = tp.cov_m2;
    sim.run.rows.push_back(row);
    sim.truth.push_back(t);
  };
  // A commanded wrist position: the controller turns each crank until its encoder reads the count it believes is the
  // commanded angle (IK of the nominal device); the crank then stands anywhere within that count.
  auto command = [&](const Eigen::Vector3d& w_cmd) {
    const analysis::DevicePose pose = analysis::inverse_kinematics(device, w_cmd);
    Eigen::Vector3d theta;
    for (int i = 0; i < 3; ++i) {
      const double c = std::round(sim.believed.axes[i].counts_at(pose.legs[i].theta1));
      theta[i] = sim.true_calibration.axes[i].angle_rad(c + within_count(gen));
    }
    add(RunRole{}, theta);
  };

  if (spec.thesis_rows) {
    add(RunRole{RunRole::Kind::Mid, 0, 0}, spec.set_square_error_rad);
    for (int i = 0; i < 3; ++i)
      for (int s : {+1, -1}) {
        Eigen::Vector3d theta = spec.set_square_error_rad;
        theta[i] = s > 0 ? spec.stop_plus_rad[i] : -spec.stop_minus_rad[i];
        add(RunRole{RunRole::Kind::Limit, i, s}, theta);
      }
  }
  const Eigen::Vector3d home = Eigen::Vector3d::Constant(geo.home_m);
  for (int i = 0; i < 3; ++i)
    for (int k = 0; k < spec.points_per_axis; ++k) {
      Eigen::Vector3d w = home;
      w[i] = geo.workspace_min_m + (geo.workspace_max_m - geo.workspace_min_m) * k / std::max(1, spec.points_per_axis - 1);
      command(w);
    }
  std::uniform_real_distribution<double> in_cube(geo.workspace_min_m, geo.workspace_max_m);
  for (int k = 0; k < spec.random_points; ++k) command(Eigen::Vector3d(in_cube(gen), in_cube(gen), in_cube(gen)));

  std::ostringstream note;
  note.precision(6);
  note << "simulated on the twin: gain errors " << spec.gain_error.transpose() << ", offset errors (mrad) "
       << spec.offset_error_rad.transpose() * 1e3 << ", crank lengths (mm) " << spec.crank_length_m.transpose() * 1e3
       << ", axis shear (mrad) " << spec.axis_shear_rad.transpose() * 1e3 << ", " << spec.pixel_sigma_px
       << " px image noise, seed " << spec.seed;
  sim.run.note = note.str();
  sim.run.source = "(simulated)";
  return sim;
}

}  // namespace stiffscope::calibration
