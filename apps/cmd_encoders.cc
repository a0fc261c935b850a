// stiffscope encoders: encoder calibration from a run file (calibration/README.md): the thesis's method (eqs
// 3.63-3.65) and the least-squares fit with the device axes, both judged on held-out rows; optionally the rig file
// with the fitted device axes.
#include <iostream>
#include <nlohmann/json.hpp>

#include "command.hpp"
#include "options.hpp"
#include "stiffscope/calibration/encoder_report.hpp"
#include "stiffscope/recordings/atomic_file.hpp"

namespace {

namespace cal = stiffscope::calibration;

struct Options {
  std::string run, device, rig, rig_out, json;
  double holdout_fraction = 0.25, count_step = 1;
  std::uint64_t seed = 1;
  bool keep_rig_axes = false;
  void check() const {
    if (!rig_out.empty() && rig.empty()) throw std::invalid_argument("--rig-out: needs --rig (the cameras of the rig file to write)");
    if (keep_rig_axes && rig.empty()) throw std::invalid_argument("--keep-rig-axes: needs --rig");
  }
};

int run(const Options& o, bool quiet) {
  stiffscope::app::check_usage(o);
  const cal::EncoderRun r = cal::load_encoder_run(o.run);
  const auto device = stiffscope::app::load_device_option(o.device);
  std::optional<stiffscope::vision::StereoRig> rig;
  if (!o.rig.empty()) rig = stiffscope::vision::load_rig(o.rig);
  cal::EncoderReportOptions ro;
  ro.holdout_fraction = o.holdout_fraction;
  ro.seed = o.seed;
  ro.count_step = o.count_step;
  ro.keep_rig_axes = o.keep_rig_axes;
  const cal::EncoderReport rep = cal::calibrate_encoders(r, device, rig, ro);
  if (!quiet) std::cout << cal::summary_text(rep);
  if (!o.json.empty()) {
    nlohmann::json j = cal::to_json(rep);
    j["device"] = o.device;
    if (rig) j["rig"] = o.rig;
    stiffscope::recordings::write_file_atomically(o.json, j.dump(2) + "\n");
  }
  if (!o.rig_out.empty()) {
    stiffscope::recordings::write_file_atomically(o.rig_out,
                                                  stiffscope::vision::rig_to_yaml(cal::with_device_axes(*rig, rep.least_squares.device)));
    if (!quiet) std::cout << "rig file with the fitted device axes -> " << o.rig_out << "\n";
  }
  return 0;
}

stiffscope::app::Register reg(
    "encoders", "Encoder calibration from a run file: the thesis's method and least squares, with the device axes",
    [](CLI::App& app, stiffscope::app::Files& io) {
      namespace a = stiffscope::app;
      auto o = std::make_shared<Options>();
      a::add_input(app, io, "--run", o->run, "run file", "run file (CSV, format stiffscope-encoder-run-1, calibration/README.md)")
          ->required();
      a::add_device(app, io, o->device);
      a::add_input(app, io, "--rig", o->rig, "rig file", "rig file: its plate mount, and its cameras for --rig-out");
      a::add_output(app, io, "--rig-out", o->rig_out, "write the rig file with the fitted device axes here");
      a::add_json(app, io, o->json, "the result as JSON; its 'calibration' is the one to use");
      a::add_real(app, "--holdout-fraction", o->holdout_fraction, {0, 0.9, false, false, ""},
                  "share of the sweep rows held out when the run has no check rows (default 0.25)");
      a::add_seed(app, o->seed, "seed of the held-out draw");
      a::add_real(app, "--count-step", o->count_step, {0, 1000, false, false, ""},
                  "the counts' resolution in counts; its variance step^2/12 is in the weights (0 = none; default 1)");
      app.add_flag("--keep-rig-axes", o->keep_rig_axes, "keep the rig's device axes and fit S_i - E instead");
      app.footer(a::examples({"stiffscope encoders --run run.csv --rig config/rig_sim.yaml",
                              "stiffscope encoders --run run.csv --rig config/rig_sim.yaml --rig-out rig_fitted.yaml --json enc.json"}));
      return [o, &io] { return run(*o, io.stdout_taken()); };
    });

}  // namespace
