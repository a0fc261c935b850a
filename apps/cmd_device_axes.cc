// stiffscope device-axes: the rig-to-device transform from a commanded sweep (issue 9 section 4): the linear fit of
// the camera-measured plate positions against the positions an encoder calibration gives; non-orthogonality, residual,
// and optionally the rig file with the axes in its device block.
#include <filesystem>
#include <iostream>
#include <nlohmann/json.hpp>

#include "command.hpp"
#include "encoder_options.hpp"
#include "options.hpp"
#include "stiffscope/calibration/encoder_report.hpp"
#include "stiffscope/recordings/atomic_file.hpp"

namespace {

namespace cal = stiffscope::calibration;
namespace fs = std::filesystem;

struct Options {
  std::string run, calibration, device, rig, rig_out, json;
  double count_step = 1;
};
auto opts = std::make_shared<Options>();

int run(const Options& o) {
  if (!o.rig_out.empty() && o.rig.empty()) throw CLI::ValidationError("--rig-out", "needs --rig (the cameras of the rig file to write)");
  std::error_code ec;
  for (const std::string* in : {&o.run, &o.rig, &o.calibration, &o.device})
    for (const std::string* out : {&o.rig_out, &o.json})
      if (!in->empty() && !out->empty() && *out != "-" && (fs::equivalent(*in, *out, ec) || *in == *out))
        throw stiffscope::app::RunError("the output " + *out + " is an input of this command; choose another path.");
  const cal::EncoderRun r = cal::load_encoder_run(o.run);
  const auto device = stiffscope::app::load_device_option(o.device.empty() ? stiffscope::analysis::default_device_path() : o.device);
  std::optional<stiffscope::vision::StereoRig> rig;
  if (!o.rig.empty()) rig = stiffscope::vision::load_rig(o.rig);
  cal::EncoderCalibration c;
  if (!o.calibration.empty()) {
    c = cal::load_encoder_calibration(o.calibration);
  } else if (cal::has_thesis_rows(r)) {
    c = cal::thesis_method(r, device).calibration;
  } else {
    throw stiffscope::app::RunError("run file " + o.run +
                                    " has no mid and limit rows for the thesis's calibration; give --calibration.");
  }
  std::vector<size_t> rows;
  for (size_t k = 0; k < r.rows.size(); ++k)
    if (r.rows[k].role.kind != cal::RunRole::Kind::Check) rows.push_back(k);
  cal::DeviceAxesOptions ao;
  if (rig && rig->plate) ao.wrist_from_plate_m = rig->plate->wrist_from_plate_m;
  ao.count_step = o.count_step;
  const cal::DeviceAxesResult d = cal::fit_device_axes(r, rows, c, ao);
  if (o.json != "-") std::cout << "encoder positions from the " << c.method << " calibration\n" << cal::summary_text(d, true);
  if (!o.json.empty()) {
    nlohmann::json j = {{"format", "stiffscope-device-axes-1"}, {"run", o.run}, {"calibration_method", c.method},
                        {"device_axes", cal::to_json(d, true)}};
    stiffscope::recordings::write_file_atomically(o.json, j.dump(2) + "\n");
  }
  if (!o.rig_out.empty()) {
    stiffscope::recordings::write_file_atomically(o.rig_out, stiffscope::vision::rig_to_yaml(cal::with_device_axes(*rig, d)));
    if (o.json != "-") std::cout << "rig file with the device axes -> " << o.rig_out << "\n";
  }
  return 0;
}

stiffscope::app::Register reg(
    "device-axes", "The rig-to-device transform from a sweep: positions from the encoders, plate positions from the cameras",
    [](CLI::App& app, stiffscope::app::Files&) {
      app.add_option("--run", opts->run, "run file (CSV, format stiffscope-encoder-run-1)")->required();
      app.add_option("--calibration", opts->calibration,
                     "encoder calibration JSON (from `stiffscope encoders --json`); default: the thesis's method on the run");
      app.add_option("--device", opts->device, "device file (default config/hiphad.yaml)");
      app.add_option("--rig", opts->rig, "rig file: its plate mount, and its cameras for --rig-out");
      app.add_option("--rig-out", opts->rig_out, "write the rig file with the device axes here");
      app.add_option("--json", opts->json, "the result as JSON ('-' = standard output)");
      app.add_option("--count-step", opts->count_step, "the counts' resolution (0 = none)")
          ->check(stiffscope::app::finite_in(0, 1000, "counts"))->capture_default_str();
      return [] { return run(*opts); };
    });

}  // namespace
