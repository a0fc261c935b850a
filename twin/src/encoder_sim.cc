// twin/encoder_sim.cc - the simulated encoder calibration run (encoder_sim.hpp).
#include "stiffscope/twin/encoder_sim.hpp"

#include <algorithm>
#include <array>

#include <cmath>
#include <random>
#include <sstream>
#include <stdexcept>

#include "stiffscope/analysis/kinematics.hpp"

namespace stiffscope::twin {

using calibration::RunRole;
using calibration::RunRow;

namespace {

Eigen::Matrix3d shear_matrix(const Eigen::Vector3d& k) {
  Eigen::Matrix3d M = Eigen::Matrix3d::Identity();
  M(0, 1) = M(1, 0) = k[0];
  M(0, 2) = M(2, 0) = k[1];
  M(1, 2) = M(2, 1) = k[2];
  for (int i = 0; i < 3; ++i) M.col(i).normalize();
  return M;
}

void check_sweep_rig(const vision::StereoRig& rig) {
  if (!rig.device) throw std::invalid_argument("simulate_sweep: the rig " + rig.source + " has no device axes (its truth).");
  if (!rig.plate || !rig.plate->device_from_plate_R)
    throw std::invalid_argument("simulate_sweep: the rig " + rig.source + " has no plate mount with the plate's axes.");
  if (rig.cameras.size() < 2) throw std::invalid_argument("simulate_sweep: the rig needs two cameras.");
}

// The twin's true encoders and axes (into `sim`), and what a row needs of them.
struct TrueDevice {
  std::array<analysis::DeviceModel, 3> leg_model;  // each leg with the true crank length and S_i (eq 3.1 per axis)
  Eigen::Matrix3d shear;                           // the true axes in the device frame
  Eigen::Vector3d d_true;                          // the true S_i - E: W at theta = 0
  vision::Rigid3 rig_from_device;
};

TrueDevice true_device(const analysis::DeviceModel& device, const vision::StereoRig& rig, const EncoderSweepSpec& spec,
                       SimulatedSweep& sim) {
  const auto& geo = device.geometry;
  Eigen::Vector3d d_nominal;
  for (int i = 0; i < 3; ++i) d_nominal[i] = geo.s_m[i] - geo.platform_offset_e_m;
  sim.believed = calibration::nominal_calibration(device, spec.believed_zero_counts);
  sim.true_calibration.method = "truth";
  TrueDevice t{{device, device, device}, Eigen::Matrix3d::Identity(), Eigen::Vector3d::Zero(), {}};
  for (int i = 0; i < 3; ++i) {
    auto& a = sim.true_calibration.axes[i];
    a.gain_rad_per_count = calibration::kNominalGainRadPerCount * (1 + spec.gain_error[i]);
    a.offset_rad = spec.offset_error_rad[i] - a.gain_rad_per_count * spec.believed_zero_counts[i];
    a.crank_length_m = spec.crank_length_m[i];
    a.s_minus_e_m = d_nominal[i] + spec.s_minus_e_error_m[i];
    t.leg_model[i].geometry.crank_length_m = spec.crank_length_m[i];
    t.leg_model[i].geometry.s_m[i] += spec.s_minus_e_error_m[i];
    t.d_true[i] = a.s_minus_e_m;
  }
  if (const std::string c = sim.true_calibration.check(); !c.empty())
    throw std::invalid_argument("simulate_sweep: the true encoders are not usable: " + c + ".");
  t.shear = shear_matrix(spec.axis_shear_rad);
  sim.true_calibration.axes_in_device = t.shear;
  t.rig_from_device = rig.device->device_from_rig.inverse();
  sim.true_axes = *rig.device;
  sim.true_axes.measured_axes_in_rig = t.rig_from_device.R * t.shear;
  sim.true_axes.fit_rms_m = 0;
  return t;
}

// Adds the sweep's rows to `sim` one by one, drawing the counts' and the images' noise from one generator in row order.
class SweepRows {
 public:
  SweepRows(const analysis::DeviceModel& device, const vision::StereoRig& rig, const EncoderSweepSpec& spec,
            const TrueDevice& truth, SimulatedSweep& sim)
      : device_(device), rig_(rig), spec_(spec), truth_(truth), sim_(sim), gen_(spec.seed), noise_(0.0, spec.pixel_sigma_px) {}

  // One row from true crank angles: the counts the encoders read there, the plate seen by the cameras.
  void add(RunRole role, const Eigen::Vector3d& theta_in) {
    Eigen::Vector3d theta = theta_in, counts;
    for (int i = 0; i < 3; ++i) {
      theta[i] = std::clamp(theta[i], -spec_.stop_minus_rad[i], spec_.stop_plus_rad[i]);  // the crank rests on its stop
      counts[i] = std::round(sim_.true_calibration.axes[i].counts_at(theta[i]));
    }
    SweepTruth t;
    t.theta_rad = theta;
    const std::array<double, 3> th = {theta[0], theta[1], theta[2]};
    for (int i = 0; i < 3; ++i) t.wrist_m[i] = analysis::wrist_from_actuators(truth_.leg_model[i], th)[i];
    // The platform moves along the device's (sheared) axes from its theta = 0 position.
    t.wrist_m = truth_.d_true + truth_.shear * (t.wrist_m - truth_.d_true);
    const vision::Rigid3 dfp = vision::device_from_plate(*rig_.plate, t.wrist_m);
    t.plate_rig_m = truth_.rig_from_device * dfp.t_m;
    const vision::TriangulatedPoint tp = vision::triangulate(rig_, observe(dfp, t.wrist_m));
    RunRow row;
    row.role = role;
    row.counts = counts;
    row.p_rig_m = tp.p_rig_m;
    row.cov_m2 = tp.cov_m2;
    sim_.run.rows.push_back(row);
    sim_.truth.push_back(t);
  }

  // A commanded wrist position: the controller turns each crank until its encoder reads the count it believes is the
  // commanded angle (IK of the nominal device); the crank then stands anywhere within that count.
  void command(const Eigen::Vector3d& w_cmd) {
    const analysis::DevicePose pose = analysis::inverse_kinematics(device_, w_cmd);
    Eigen::Vector3d theta;
    for (int i = 0; i < 3; ++i) {
      const double c = std::round(sim_.believed.axes[i].counts_at(pose.legs[i].theta1));
      theta[i] = sim_.true_calibration.axes[i].angle_rad(c + within_count_(gen_));
    }
    add(RunRole{}, theta);
  }

  std::mt19937_64& generator() { return gen_; }

 private:
  // The plate origin in every camera with pixel noise; throws naming a camera that does not see it.
  std::vector<vision::PixelObservation> observe(const vision::Rigid3& dfp, const Eigen::Vector3d& wrist_m) {
    std::vector<vision::PixelObservation> obs;
    for (int c = 0; c < static_cast<int>(rig_.cameras.size()); ++c) {
      const Eigen::Vector3d pc = vision::cam_from_plate(rig_, c, dfp).t_m;
      const Eigen::Vector2d uv = rig_.cameras[c].model.project(pc);
      if (!(pc.z() > 0) || !rig_.cameras[c].model.in_image(uv)) {
        std::ostringstream o;
        o << "simulate_sweep: camera '" << rig_.cameras[c].name << "' does not see the plate at W = ("
          << wrist_m.transpose() * 1e3 << ") mm.";
        throw std::invalid_argument(o.str());
      }
      vision::PixelObservation ob;
      ob.camera = c;
      ob.uv_px = uv + Eigen::Vector2d(noise_(gen_), noise_(gen_));
      ob.cov_px2 = Eigen::Matrix2d::Identity() * spec_.pixel_sigma_px * spec_.pixel_sigma_px;
      obs.push_back(ob);
    }
    return obs;
  }

  const analysis::DeviceModel& device_;
  const vision::StereoRig& rig_;
  const EncoderSweepSpec& spec_;
  const TrueDevice& truth_;
  SimulatedSweep& sim_;
  std::mt19937_64 gen_;
  std::normal_distribution<double> noise_;
  std::uniform_real_distribution<double> within_count_{-0.5, 0.5};
};

// The thesis's rows: the set-square's mid row and each axis's two stops (u1+ .. u3-).
void add_thesis_rows(SweepRows& rows, const EncoderSweepSpec& spec) {
  rows.add(RunRole{RunRole::Kind::Mid, 0, 0}, spec.set_square_error_rad);
  for (int i = 0; i < 3; ++i)
    for (int s : {+1, -1}) {
      Eigen::Vector3d theta = spec.set_square_error_rad;
      theta[i] = s > 0 ? spec.stop_plus_rad[i] : -spec.stop_minus_rad[i];
      rows.add(RunRole{RunRole::Kind::Limit, i, s}, theta);
    }
}

// The commanded rows: along each axis through home, then uniformly in the workspace cube.
void add_commanded_rows(SweepRows& rows, const analysis::DeviceModel& device, const EncoderSweepSpec& spec) {
  const auto& geo = device.geometry;
  const Eigen::Vector3d home = Eigen::Vector3d::Constant(geo.home_m);
  for (int i = 0; i < 3; ++i)
    for (int k = 0; k < spec.points_per_axis; ++k) {
      Eigen::Vector3d w = home;
      w[i] = geo.workspace_min_m + (geo.workspace_max_m - geo.workspace_min_m) * k / std::max(1, spec.points_per_axis - 1);
      rows.command(w);
    }
  std::uniform_real_distribution<double> in_cube(geo.workspace_min_m, geo.workspace_max_m);
  std::mt19937_64& gen = rows.generator();
  for (int k = 0; k < spec.random_points; ++k) rows.command(Eigen::Vector3d(in_cube(gen), in_cube(gen), in_cube(gen)));
}

std::string sweep_note(const EncoderSweepSpec& spec) {
  std::ostringstream note;
  note.precision(6);
  note << "simulated on the twin: gain errors " << spec.gain_error.transpose() << ", offset errors (mrad) "
       << spec.offset_error_rad.transpose() * 1e3 << ", crank lengths (mm) " << spec.crank_length_m.transpose() * 1e3
       << ", axis shear (mrad) " << spec.axis_shear_rad.transpose() * 1e3 << ", " << spec.pixel_sigma_px
       << " px image noise, seed " << spec.seed;
  return note.str();
}

}  // namespace

SimulatedSweep simulate_sweep(const analysis::DeviceModel& device, const vision::StereoRig& rig,
                              const EncoderSweepSpec& spec) {
  check_sweep_rig(rig);
  SimulatedSweep sim;
  const TrueDevice truth = true_device(device, rig, spec, sim);
  SweepRows rows(device, rig, spec, truth, sim);
  if (spec.thesis_rows) add_thesis_rows(rows, spec);
  add_commanded_rows(rows, device, spec);
  sim.run.note = sweep_note(spec);
  sim.run.source = "(simulated)";
  return sim;
}

}  // namespace stiffscope::twin
