// stiffscope encoders-sim: a simulated encoder calibration run of the twin (twin/encoder_sim.hpp) with chosen
// encoder errors, written as a run file; optionally the truth (the twin's encoders and device axes) as JSON.
#include <iostream>
#include <nlohmann/json.hpp>

#include "command.hpp"
#include "options.hpp"
#include "stiffscope/calibration/encoder_report.hpp"
#include "stiffscope/recordings/atomic_file.hpp"
#include "stiffscope/twin/encoder_sim.hpp"

namespace {

namespace cal = stiffscope::calibration;
namespace twin = stiffscope::twin;
using V3 = std::array<double, 3>;
Eigen::Vector3d vec(const V3& v) { return {v[0], v[1], v[2]}; }

struct Options {
  std::string csv, truth, device, rig = stiffscope::app::config_path("rig_sim.yaml");
  V3 gain_percent = {0.5, -0.8, 0.3}, offset_mrad = {12, -20, 8}, crank_mm = {65.08, 64.91, 65.05};
  V3 shear_mrad = {0, 0, 0}, s_minus_e_error_mm = {0, 0, 0}, set_square_mrad = {1.5, -1, 2};
  int points_per_axis = 25, random_points = 60;
  double pixel_sigma_px = 0.01;
  std::uint64_t seed = 1;
  bool no_thesis_rows = false;
};

int run(const Options& o, bool quiet) {
  const auto device = stiffscope::app::load_device_option(o.device);
  const auto rig = stiffscope::vision::load_rig(o.rig);
  twin::EncoderSweepSpec spec;
  spec.gain_error = vec(o.gain_percent) * 1e-2;
  spec.offset_error_rad = vec(o.offset_mrad) * 1e-3;
  spec.crank_length_m = vec(o.crank_mm) * 1e-3;
  spec.axis_shear_rad = vec(o.shear_mrad) * 1e-3;
  spec.s_minus_e_error_m = vec(o.s_minus_e_error_mm) * 1e-3;
  spec.set_square_error_rad = vec(o.set_square_mrad) * 1e-3;
  spec.points_per_axis = o.points_per_axis;
  spec.random_points = o.random_points;
  spec.thesis_rows = !o.no_thesis_rows;
  spec.pixel_sigma_px = o.pixel_sigma_px;
  spec.seed = o.seed;
  twin::SimulatedSweep s;
  try {
    s = twin::simulate_sweep(device, rig, spec);
  } catch (const std::invalid_argument& e) {
    throw stiffscope::app::RunError(e.what());
  }
  stiffscope::recordings::write_file_atomically(o.csv, cal::encoder_run_to_csv(s.run));
  if (!o.truth.empty()) {
    nlohmann::json j = {{"format", "stiffscope-encoder-truth-1"},
                        {"note", s.run.note},
                        {"calibration", cal::to_json(s.true_calibration)},
                        {"believed", cal::to_json(s.believed)}};
    cal::DeviceAxesResult axes;
    axes.axes = s.true_axes;
    j["device_axes"] = cal::to_json(axes, false);
    stiffscope::recordings::write_file_atomically(o.truth, j.dump(2) + "\n");
  }
  if (!quiet)
    std::cout << "simulated run of " << s.run.rows.size() << " rows (" << s.run.note << ") -> " << o.csv << "\n";
  return 0;
}

stiffscope::app::Register reg(
    "encoders-sim", "Simulate an encoder calibration run of the twin with chosen encoder errors (a run file)",
    [](CLI::App& app, stiffscope::app::Files& io) {
      namespace a = stiffscope::app;
      auto o = std::make_shared<Options>();
      a::add_output(app, io, "--csv", o->csv, "run file to write (CSV; '-' = standard output)", true)->required();
      a::add_output(app, io, "--truth", o->truth, "also write the twin's truth (encoders, device axes) as JSON");
      a::add_device(app, io, o->device);
      a::add_input(app, io, "--rig", o->rig, "rig file", "the true rig: cameras, device axes and plate mount (default config/rig_sim.yaml)");
      a::add_triple(app, "--gain-error-percent", o->gain_percent, {-20, 20, false, false, "%"}, "true gain / nominal - 1 per axis");
      a::add_triple(app, "--offset-mrad", o->offset_mrad, {-200, 200, false, false, "mrad"}, "true crank angle at the believed zero count per axis");
      a::add_triple(app, "--crank-mm", o->crank_mm, {50, 80, false, false, "mm"}, "true crank lengths");
      a::add_triple(app, "--shear-mrad", o->shear_mrad, {-20, 20, false, false, "mrad"}, "axis shear k12,k13,k23 (each pair 2k from orthogonal)");
      a::add_triple(app, "--s-minus-e-error-mm", o->s_minus_e_error_mm, {-10, 10, false, false, "mm"}, "true S_i - E minus the device file's");
      a::add_triple(app, "--set-square-mrad", o->set_square_mrad, {-50, 50, false, false, "mrad"}, "the set-square's error at the mid row per axis");
      a::add_integer(app, "--points-per-axis", o->points_per_axis, 0, 10000, "commanded positions along each axis (default 25)");
      a::add_integer(app, "--random-points", o->random_points, 0, 100000, "commanded positions drawn in the workspace cube (default 60)");
      a::add_real(app, "--pixel-sigma-px", o->pixel_sigma_px, {0, 10, true, false, "px"}, "image noise of the plate origin per camera (default 0.01)");
      a::add_seed(app, o->seed, "noise seed");
      app.add_flag("--no-thesis-rows", o->no_thesis_rows, "leave out the mid and limit rows of the thesis's method");
      app.footer(a::examples({"stiffscope encoders-sim --csv run.csv",
                              "stiffscope encoders-sim --csv run.csv --truth truth.json --gain-error-percent 1,-1,0.5 --seed 3"}));
      return [o, &io] { return run(*o, io.stdout_taken()); };
    });

}  // namespace
