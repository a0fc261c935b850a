// stiffscope process: a recorded session of stereo images -> the campaign the diagnosis reads
// (processing/process.hpp). Never writes into the session.
#include <filesystem>
#include <iostream>

#include "command.hpp"
#include "options.hpp"
#include "progress.hpp"
#include "stiffscope/analysis/campaign.hpp"
#include "stiffscope/core/parallel.hpp"
#include "stiffscope/processing/process.hpp"
#include "stiffscope/recordings/atomic_file.hpp"
#include "stiffscope/vision/target.hpp"

namespace {

namespace fs = std::filesystem;
namespace a = stiffscope::app;

struct Options {
  std::string session, rig, json_out, device, target;
  int threads = stiffscope::core::hardware_threads();  // --threads (default: all cores)
};

int run(const Options& o, bool quiet) {
  if (o.json_out != "-" && stiffscope::recordings::path_is_within(o.json_out, o.session))
    throw a::RunError("--json " + o.json_out + " is inside the session folder " + o.session +
                      ": a recorded session is never written to, put the campaign elsewhere");
  stiffscope::processing::ProcessOptions p;
  p.threads = o.threads;
  try {
    p.check();
  } catch (const std::invalid_argument& e) {
    throw CLI::ValidationError(e.what());
  }
  stiffscope::vision::Target target;
  try {
    target = stiffscope::vision::load_target(o.target);
  } catch (const std::exception& e) {
    throw a::RunError(e.what());
  }
  // Without --rig: the rig the session recorded (its copy in the session).
  const fs::path rig = o.rig.empty() ? fs::path(o.session) / "inputs" / "rig.yaml" : fs::path(o.rig);
  a::Progress progress = a::Progress::on_stderr("process", "captures");
  p.progress = progress.callback();
  const stiffscope::processing::ProcessResult r = stiffscope::processing::process_session(o.session, rig, target, p, o.device);
  progress.finish();
  stiffscope::analysis::Campaign c = r.campaign;
  c.source = o.json_out;
  stiffscope::recordings::write_file_atomically(o.json_out, stiffscope::analysis::campaign_to_json(c));
  if (quiet) return 0;
  for (const std::string& n : r.notes) std::cout << n << "\n";
  for (const auto& m : r.measured)
    for (const auto& f : m.flags) std::cout << "left out: " << f.message << "\n";
  std::cout << "processed " << r.captures.size() << " captures of " << o.session << ": " << c.measurements.size()
            << " measurements, " << r.left_out.size() << " left out (flagged), " << c.cross_covariances.size()
            << " cross covariances -> " << o.json_out << "\n";
  return 0;
}

a::Register reg("process", "Turn a recorded session of stereo images into a campaign (never writes into the session)",
                [](CLI::App& app, a::Files& io) {
                  auto o = std::make_shared<Options>();
                  app.add_option("--session", o->session, "the recorded session folder to read (recordings/FORMAT.md)")
                      ->type_name("DIR")
                      ->required();
                  a::add_input(app, io, "--rig", o->rig, "rig file",
                               "the rig to measure with (default: the rig the session recorded, DIR/inputs/rig.yaml)");
                  a::add_json(app, io, o->json_out, "the campaign to write (outside the session)")->required();
                  a::add_input(app, io, "--device", o->device, "device file",
                               "the device file the campaign is checked against (default: the session's copy)");
                  a::add_target(app, io, o->target);
                  a::add_integer(app, "--threads", o->threads, 1, stiffscope::core::hardware_threads(),
                                 "captures processed at once (default: all cores; the campaign does not depend on it)");
                  app.footer(a::examples(
                      {"stiffscope process --session S --json campaign.json",
                       "stiffscope process --session S --rig rig_recalibrated.yaml --json campaign2.json --threads 2"},
                      "A session of the twin: stiffscope simulate --plan thesis --effects realistic --session S --truth-out T; then "
                      "stiffscope diagnose --measured campaign.json. Each capture is detected, its plate pose fitted, its reference's pose subtracted; flagged captures "
                      "(blur, edge_not_elliptic, scale, not_settled, target_not_found) are listed and left out."));
                  return [o, &io] {
                    return run(*o, io.stdout_taken());
                  };
                });

}  // namespace
