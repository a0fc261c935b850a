// stiffscope simulate: a measured campaign from the twin (nominal model + effects, analysis/EFFECTS.md).
#include <iostream>

#include "command.hpp"
#include "options.hpp"
#include "stiffscope/analysis/hiphad.hpp"
#include "stiffscope/analysis/twin.hpp"
#include "stiffscope/recordings/atomic_file.hpp"

namespace {

using namespace stiffscope::analysis;

struct Options {
  std::string device, effects, plan, json_out, model = "vjm", joints = "thesis";
  std::uint64_t seed = 1;
};
auto opts = std::make_shared<Options>();

int run(const Options& o) {
  const ModelKind kind = stiffscope::app::full_model_option(o.model);
  const DeviceModel m = stiffscope::app::device_option(o.device);
  const Effects e = o.effects.empty() ? Effects{} : load_effects(o.effects);
  const Plan p = load_plan(o.plan, m);
  Campaign c = simulate(kind, m, m.joint_set(o.joints), e, p, o.seed);
  c.source = o.json_out;
  stiffscope::recordings::write_file_atomically(o.json_out, campaign_to_json(c));
  std::cout << "simulated " << c.measurements.size() << " measurements (plan " << p.name << ", model "
            << model_name(kind) << ", seed " << o.seed << ") -> " << o.json_out << "\n";
  return 0;
}

stiffscope::app::Register reg("simulate", "Simulate a measured campaign on the twin (model + effects)", [](CLI::App& app) {
  app.add_option("--device", opts->device, "device file (default config/hiphad.yaml)");
  app.add_option("--effects", opts->effects, "effects file (config/effects/*.yaml); none = the nominal model");
  app.add_option("--plan", opts->plan, "plan file (config/plans/*.yaml)")->required();
  app.add_option("--seed", opts->seed, "noise seed")->capture_default_str();
  app.add_option("--model", opts->model, "model the twin is built on: vjm | sma")->capture_default_str();
  app.add_option("--joints", opts->joints, "joint stiffness set of the device file")->capture_default_str();
  app.add_option("--json", opts->json_out, "campaign JSON to write")->required();
  return [] { return run(*opts); };
});

}  // namespace
