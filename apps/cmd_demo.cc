// stiffscope demo: the main job end to end on the built-in HIPHAD twin (pipeline/demo.hpp runs it): calibrate the
// simulated rig, calibrate the encoders and find the device axes, capture a session through the lab's capture driver,
// process it from its images, predict with VJM and SMA, diagnose the gap, write DIR/report.html. This file parses the
// options, calls the pipeline and prints its summary.
#include <algorithm>
#include <iostream>
#include <map>
#include <memory>

#include <unistd.h>

#include "command.hpp"
#include "options.hpp"
#include "progress.hpp"
#include "stiffscope/core/parallel.hpp"
#include "stiffscope/pipeline/demo.hpp"

namespace {

namespace fs = std::filesystem;

struct Args {
  std::string out = "out", device, plan, effects = stiffscope::app::config_path("effects/realistic.yaml");
  std::uint64_t seed = 2026;
  int threads = 2;
  bool quick = false;
};

stiffscope::app::Register reg(
    "demo", "The main job on the HIPHAD twin: calibrate, encoders, capture, process, predict, diagnose, report",
    [](CLI::App& app, stiffscope::app::Files& io) {
      namespace a = stiffscope::app;
      auto o = std::make_shared<Args>();
      a::add_out_dir(app, io, o->out, "output folder (default out)", stiffscope::pipeline::demo_outputs());
      app.add_flag("--quick", o->quick, "a reduced plan (config/plans/demo_quick.yaml), fewer calibration views, no cross-validation");
      a::add_seed(app, o->seed);
      a::add_device(app, io, o->device);
      a::add_plan(app, io, o->plan, "measurement plan (default thesis; --quick: demo_quick)");
      a::add_effects(app, io, o->effects, "the twin's hidden effects (default realistic)");
      a::add_integer(app, "--threads", o->threads, 1, stiffscope::core::hardware_threads(),
                     "worker threads (default 2, at most the machine's cores)");
      app.footer(a::examples({"stiffscope demo", "stiffscope demo --quick --out out/quick"}));
      return [o] {
        stiffscope::pipeline::DemoOptions d;
        d.out = o->out;
        d.device = o->device;
        d.plan = !o->plan.empty() ? o->plan : stiffscope::app::config_path(o->quick ? "plans/demo_quick.yaml" : "plans/thesis.yaml");
        d.effects = o->effects;
        d.true_rig = stiffscope::app::config_path("rig_sim.yaml");
        d.calibration_target = stiffscope::app::config_path("calibration_dots.yaml");
        d.seed = o->seed;
        d.quick = o->quick;
        d.threads = o->threads;
        d.calibration_views = o->quick ? 8 : 12;
        std::map<std::string, std::unique_ptr<stiffscope::app::Progress>> bars;
        const auto res = stiffscope::pipeline::run_demo(d, [&](const std::string& stage, std::size_t done, std::size_t total) {
          auto& p = bars[stage];
          if (!p) p = std::make_unique<stiffscope::app::Progress>("demo " + stage, "items", std::cerr, ::isatty(2) != 0);
          p->update(done, total);
          if (done == total) p->finish();
        });
        for (const auto& line : res.summary) std::cout << line << "\n";
        return 0;
      };
    });

}  // namespace
