// stiffscope device-axes: the rig-to-device transform from a commanded sweep: the linear fit of
// the camera-measured plate positions against the positions an encoder calibration gives; non-orthogonality, residual,
// and optionally the rig file with the axes in its device block.
#include <iostream>
#include <nlohmann/json.hpp>

#include "command.hpp"
#include "options.hpp"
#include "stiffscope/calibration/encoder_report.hpp"
#include "stiffscope/recordings/atomic_file.hpp"

namespace {

namespace cal = stiffscope::calibration;

struct Options {
  std::string run, calibration, device, rig, rig_out, json;
  double count_step = 1;
  void check() const {
    if (!rig_out.empty() && rig.empty()) throw std::invalid_argument("--rig-out: needs --rig (the cameras of the rig file to write)");
  }
};

int run(const Options& o, bool quiet) {
  stiffscope::app::check_usage(o);
  const cal::EncoderRun r = cal::load_encoder_run(o.run);
  const auto device = stiffscope::app::load_device_option(o.device);
  std::optional<stiffscope::vision::StereoRig> rig;
  if (!o.rig.empty()) rig = stiffscope::vision::load_rig(o.rig);
  cal::EncoderCalibration c;
  if (!o.calibration.empty()) {
    c = cal::load_encoder_calibration(o.calibration);
  } else if (cal::has_thesis_rows(r)) {
    c = cal::thesis_method(r, device).calibration;
  } else {
    throw stiffscope::app::RunError("run file " + o.run + " has no mid and limit rows for the thesis's calibration; give --calibration.");
  }
  std::vector<size_t> rows;
  for (size_t k = 0; k < r.rows.size(); ++k)
    if (r.rows[k].role.kind != cal::RunRole::Kind::Check) rows.push_back(k);
  cal::DeviceAxesOptions ao;
  if (rig && rig->plate) ao.wrist_from_plate_m = rig->plate->wrist_from_plate_m;
  ao.count_step = o.count_step;
  const cal::DeviceAxesResult d = cal::fit_device_axes(r, rows, c, ao);
  if (!quiet) std::cout << "encoder positions from the " << c.method << " calibration\n" << cal::summary_text(d, true);
  if (!o.json.empty()) {
    nlohmann::json j = {{"format", "stiffscope-device-axes-1"}, {"run", o.run}, {"calibration_method", c.method},
                        {"device_axes", cal::to_json(d, true)}};
    stiffscope::recordings::write_file_atomically(o.json, j.dump(2) + "\n");
  }
  if (!o.rig_out.empty()) {
    stiffscope::recordings::write_file_atomically(o.rig_out, stiffscope::vision::rig_to_yaml(cal::with_device_axes(*rig, d)));
    if (!quiet) std::cout << "rig file with the device axes -> " << o.rig_out << "\n";
  }
  return 0;
}

stiffscope::app::Register reg(
    "device-axes", "The rig-to-device transform from a sweep: positions from the encoders, plate positions from the cameras",
    [](CLI::App& app, stiffscope::app::Files& io) {
      namespace a = stiffscope::app;
      auto o = std::make_shared<Options>();
      a::add_input(app, io, "--run", o->run, "run file", "run file (CSV, format stiffscope-encoder-run-1)")->required();
      a::add_input(app, io, "--calibration", o->calibration, "encoder calibration",
                   "encoder calibration JSON (from `stiffscope encoders --json`); default: the thesis's method on the run");
      a::add_device(app, io, o->device);
      a::add_input(app, io, "--rig", o->rig, "rig file", "rig file: its plate mount, and its cameras for --rig-out");
      a::add_output(app, io, "--rig-out", o->rig_out, "write the rig file with the device axes here");
      a::add_json(app, io, o->json, "the result as JSON");
      a::add_real(app, "--count-step", o->count_step, {0, 1000, false, false, ""},
                  "the counts' resolution in counts (0 = none; default 1)");
      app.footer(a::examples({"stiffscope device-axes --run run.csv --rig config/rig_sim.yaml",
                              "stiffscope device-axes --run run.csv --rig rig.yaml --rig-out rig_axes.yaml --json axes.json"}));
      return [o, &io] { return run(*o, io.stdout_taken()); };
    });

}  // namespace
