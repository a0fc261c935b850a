// stiffscope encoders-sim: a simulated encoder calibration run of the twin (calibration/encoder_sim.hpp) with chosen
// encoder errors, written as a run file; optionally the truth (the twin's encoders and device axes) as JSON.
#include <iostream>
#include <nlohmann/json.hpp>

#include "command.hpp"
#include "encoder_options.hpp"
#include "options.hpp"
#include "stiffscope/calibration/encoder_report.hpp"
#include "stiffscope/calibration/encoder_sim.hpp"
#include "stiffscope/recordings/atomic_file.hpp"

namespace {

namespace cal = stiffscope::calibration;
using stiffscope::app::finite_in;
using stiffscope::app::triple;

struct Options {
  std::string csv, truth, device, rig = std::string(STIFFSCOPE_SOURCE_DIR) + "/config/rig_sim.yaml";
  std::string gain_percent = "0.5,-0.8,0.3", offset_mrad = "12,-20,8", crank_mm = "65.08,64.91,65.05";
  std::string shear_mrad = "0,0,0", s_minus_e_error_mm = "0,0,0", set_square_mrad = "1.5,-1,2";
  int points_per_axis = 25, random_points = 60;
  double pixel_sigma_px = 0.01;
  std::uint64_t seed = 1;
  bool no_thesis_rows = false;
};
auto opts = std::make_shared<Options>();

int run(const Options& o) {
  const auto device = stiffscope::app::load_device_option(o.device.empty() ? stiffscope::analysis::default_device_path() : o.device);
  const auto rig = stiffscope::vision::load_rig(o.rig);
  cal::EncoderSweepSpec spec;
  spec.gain_error = triple(o.gain_percent) * 1e-2;
  spec.offset_error_rad = triple(o.offset_mrad) * 1e-3;
  spec.crank_length_m = triple(o.crank_mm) * 1e-3;
  spec.axis_shear_rad = triple(o.shear_mrad) * 1e-3;
  spec.s_minus_e_error_m = triple(o.s_minus_e_error_mm) * 1e-3;
  spec.set_square_error_rad = triple(o.set_square_mrad) * 1e-3;
  spec.points_per_axis = o.points_per_axis;
  spec.random_points = o.random_points;
  spec.thesis_rows = !o.no_thesis_rows;
  spec.pixel_sigma_px = o.pixel_sigma_px;
  spec.seed = o.seed;
  cal::SimulatedSweep s;
  try {
    s = cal::simulate_sweep(device, rig, spec);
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
  if (o.csv != "-")
    std::cout << "simulated run of " << s.run.rows.size() << " rows (" << s.run.note << ") -> " << o.csv << "\n";
  return 0;
}

stiffscope::app::Register reg(
    "encoders-sim", "Simulate an encoder calibration run of the twin with chosen encoder errors (a run file)",
    [](CLI::App& app, stiffscope::app::Files&) {
      app.add_option("--csv", opts->csv, "run file to write ('-' = standard output)")->required();
      app.add_option("--truth", opts->truth, "also write the twin's truth (encoders, device axes) as JSON");
      app.add_option("--device", opts->device, "device file (default config/hiphad.yaml)");
      app.add_option("--rig", opts->rig, "the true rig: cameras, device axes and plate mount")->capture_default_str();
      app.add_option("--gain-error-percent", opts->gain_percent, "true gain / nominal - 1 per axis")
          ->check(finite_in(-20, 20, "%", 3))->capture_default_str();
      app.add_option("--offset-mrad", opts->offset_mrad, "true crank angle at the believed zero count per axis")
          ->check(finite_in(-200, 200, "mrad", 3))->capture_default_str();
      app.add_option("--crank-mm", opts->crank_mm, "true crank lengths")->check(finite_in(50, 80, "mm", 3))->capture_default_str();
      app.add_option("--shear-mrad", opts->shear_mrad, "axis shear k12,k13,k23 (each pair 2k from orthogonal)")
          ->check(finite_in(-20, 20, "mrad", 3))->capture_default_str();
      app.add_option("--s-minus-e-error-mm", opts->s_minus_e_error_mm, "true S_i - E minus the device file's")
          ->check(finite_in(-10, 10, "mm", 3))->capture_default_str();
      app.add_option("--set-square-mrad", opts->set_square_mrad, "the set-square's error at the mid row per axis")
          ->check(finite_in(-50, 50, "mrad", 3))->capture_default_str();
      app.add_option("--points-per-axis", opts->points_per_axis, "commanded positions along each axis")
          ->check(CLI::Range(0, 10000))->capture_default_str();
      app.add_option("--random-points", opts->random_points, "commanded positions drawn in the workspace cube")
          ->check(CLI::Range(0, 100000))->capture_default_str();
      app.add_option("--pixel-sigma-px", opts->pixel_sigma_px, "image noise of the plate origin per camera")
          ->check(finite_in(1e-6, 10, "px"))->capture_default_str();
      app.add_option("--seed", opts->seed, "noise seed")->capture_default_str();
      app.add_flag("--no-thesis-rows", opts->no_thesis_rows, "leave out the mid and limit rows of the thesis's method");
      return [] { return run(*opts); };
    });

}  // namespace
