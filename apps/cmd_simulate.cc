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
  std::string device, effects, plan, json_out, joints = "thesis";
  ModelKind model = ModelKind::Vjm;
  std::uint64_t seed = 1;
};

int run(const Options& o, bool quiet) {
  const DeviceModel m = stiffscope::app::load_device_option(o.device);
  const Effects e = o.effects.empty() ? Effects{} : load_effects(o.effects);
  const Plan p = load_plan(o.plan, m);
  Campaign c = simulate(o.model, m, m.joint_set(o.joints), e, p, o.seed);
  c.source = o.json_out;
  stiffscope::recordings::write_file_atomically(o.json_out, campaign_to_json(c));
  if (!quiet)
    std::cout << "simulated " << c.measurements.size() << " measurements (plan " << p.name << ", model " << model_name(o.model)
              << ", seed " << o.seed << ") -> " << o.json_out << "\n";
  return 0;
}

stiffscope::app::Register reg("simulate", "Simulate a measured campaign on the twin (model + effects)",
                              [](CLI::App& app, stiffscope::app::Files& io) {
                                namespace a = stiffscope::app;
                                auto o = std::make_shared<Options>();
                                a::add_device(app, io, o->device);
                                a::add_effects(app, io, o->effects, "the twin's effects (default: none, the nominal model)");
                                a::add_plan(app, io, o->plan, "measurement plan")->required();
                                a::add_seed(app, o->seed);
                                a::add_model(app, o->model, true);
                                a::add_joints(app, o->joints);
                                a::add_json(app, io, o->json_out, "the campaign to write")->required();
                                app.footer(a::examples(
                                    {"stiffscope simulate --plan thesis --effects realistic --seed 4 --json campaign.json",
                                     "stiffscope simulate --plan config/plans/extended.yaml --json - > nominal.json"}));
                                return [o, &io] { return run(*o, io.stdout_taken()); };
                              });

}  // namespace
