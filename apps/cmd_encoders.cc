// stiffscope encoders: encoder calibration from a run file (calibration/README.md): the thesis's method (eqs
// 3.63-3.65) and the least-squares fit with the device axes, both judged on held-out rows; optionally the rig file
// with the fitted device axes.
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
  std::string run, device, rig, rig_out, json;
  double holdout_fraction = 0.25, count_step = 1;
  std::uint64_t seed = 1;
  bool keep_rig_axes = false;
};
auto opts = std::make_shared<Options>();

bool same_file(const std::string& a, const std::string& b) {
  std::error_code ec;
  return fs::equivalent(a, b, ec) || fs::weakly_canonical(a, ec) == fs::weakly_canonical(b, ec);
}

int run(const Options& o) {
  if (!o.rig_out.empty() && o.rig.empty())
    throw CLI::ValidationError("--rig-out", "needs --rig (the cameras of the rig file to write)");
  if (o.keep_rig_axes && o.rig.empty()) throw CLI::ValidationError("--keep-rig-axes", "needs --rig");
  for (const std::string* in : {&o.run, &o.rig, &o.device})
    for (const std::string* out : {&o.rig_out, &o.json})
      if (!in->empty() && !out->empty() && *out != "-" && same_file(*in, *out))
        throw stiffscope::app::RunError("the output " + *out + " is an input of this command; choose another path.");
  const cal::EncoderRun r = cal::load_encoder_run(o.run);
  const auto device = stiffscope::app::load_device_option(o.device.empty() ? stiffscope::analysis::default_device_path() : o.device);
  std::optional<stiffscope::vision::StereoRig> rig;
  if (!o.rig.empty()) rig = stiffscope::vision::load_rig(o.rig);
  cal::EncoderReportOptions ro;
  ro.holdout_fraction = o.holdout_fraction;
  ro.seed = o.seed;
  ro.count_step = o.count_step;
  ro.keep_rig_axes = o.keep_rig_axes;
  const cal::EncoderReport rep = cal::calibrate_encoders(r, device, rig, ro);
  if (o.json != "-") std::cout << cal::summary_text(rep);
  if (!o.json.empty()) {
    nlohmann::json j = cal::to_json(rep);
    j["device"] = o.device.empty() ? "config/hiphad.yaml" : o.device;
    if (rig) j["rig"] = o.rig;
    stiffscope::recordings::write_file_atomically(o.json, j.dump(2) + "\n");
  }
  if (!o.rig_out.empty()) {
    stiffscope::recordings::write_file_atomically(o.rig_out,
                                                  stiffscope::vision::rig_to_yaml(cal::with_device_axes(*rig, rep.least_squares.device)));
    if (o.json != "-") std::cout << "rig file with the fitted device axes -> " << o.rig_out << "\n";
  }
  return 0;
}

stiffscope::app::Register reg(
    "encoders", "Encoder calibration from a run file: the thesis's method and least squares, with the device axes",
    [](CLI::App& app, stiffscope::app::Files&) {
      app.add_option("--run", opts->run, "run file (CSV, format stiffscope-encoder-run-1, calibration/README.md)")->required();
      app.add_option("--device", opts->device, "device file (default config/hiphad.yaml)");
      app.add_option("--rig", opts->rig, "rig file: its plate mount, and its cameras for --rig-out");
      app.add_option("--rig-out", opts->rig_out, "write the rig file with the fitted device axes here");
      app.add_option("--json", opts->json, "the result as JSON ('-' = standard output); its 'calibration' is the one to use");
      app.add_option("--holdout-fraction", opts->holdout_fraction, "share of the sweep rows held out (when the run has no check rows)")
          ->check(stiffscope::app::finite_in(0, 0.9, ""))
          ->capture_default_str();
      app.add_option("--seed", opts->seed, "seed of the held-out draw")->capture_default_str();
      app.add_option("--count-step", opts->count_step, "the counts' resolution (its variance step^2/12 is in the weights; 0 = none)")
          ->check(stiffscope::app::finite_in(0, 1000, "counts"))
          ->capture_default_str();
      app.add_flag("--keep-rig-axes", opts->keep_rig_axes, "keep the rig's device axes and fit S_i - E instead");
      app.footer("Example: stiffscope encoders-sim --csv run.csv && stiffscope encoders --run run.csv --rig config/rig_sim.yaml "
                 "--rig-out rig_fitted.yaml --json enc.json");
      return [] { return run(*opts); };
    });

}  // namespace
