// stiffscope simulate: a measured campaign from the twin (nominal model + effects, analysis/EFFECTS.md), or with
// --session a full session of stereo images of the twin (twin/twin_session.hpp), its truth kept apart.
#include <iostream>

#include "command.hpp"
#include "options.hpp"
#include "progress.hpp"
#include "stiffscope/analysis/hiphad.hpp"
#include "stiffscope/analysis/twin.hpp"
#include "stiffscope/core/parallel.hpp"
#include "stiffscope/recordings/atomic_file.hpp"
#include "stiffscope/twin/twin_session.hpp"
#include "stiffscope/vision/rig.hpp"

namespace {

using namespace stiffscope::analysis;

struct Options {
  std::string device, effects, plan, json_out, joints = "thesis";
  ModelKind model = ModelKind::Vjm;
  std::uint64_t seed = 1;
  std::string session, rig, truth, bits = "8";
  int threads = 0;  // --threads; 0 when not given (it goes with --session only)
};


int run_session(const Options& o, bool quiet) {
  namespace twin = stiffscope::twin;
  twin::TwinSessionOptions s;
  s.device_file = o.device;
  s.rig_file = o.rig.empty() ? stiffscope::vision::default_sim_rig_path() : std::filesystem::path(o.rig);
  s.plan_file = o.plan;
  s.effects_file = o.effects;
  s.model = o.model;
  s.joints = o.joints;
  s.seed = o.seed;
  s.threads = o.threads > 0 ? o.threads : stiffscope::core::hardware_threads();
  s.imaging.bits = std::stoi(o.bits);
  s.session_dir = o.session;
  s.truth_dir = o.truth;
  if (const std::string why = s.check(); !why.empty()) throw CLI::ValidationError(why);
  stiffscope::app::Progress progress = stiffscope::app::Progress::on_stderr("simulate", "captures");
  s.progress = progress.callback();
  const twin::TwinSessionResult r = twin::simulate_session(s);
  progress.finish();
  if (quiet) return 0;
  std::cout << "simulated a session of " << r.captures << " captures (" << r.loaded << " loaded, " << r.captures - r.loaded
            << " references; seed " << o.seed << ") -> " << o.session << "\n";
  if (o.truth.empty())
    std::cout << "the truth was not written (give --truth-out DIR to keep it)\n";
  else
    std::cout << "the twin's truth (truth.json, campaign.json, effects.yaml) -> " << o.truth << "\n";
  return 0;
}

int run(const Options& o, bool quiet) {
  if (o.session.empty() == o.json_out.empty())
    throw CLI::ValidationError("--json/--session", "give either --json CAMPAIGN.json (displacements) or --session DIR (images)");
  if (o.session.empty() && (!o.rig.empty() || !o.truth.empty() || o.threads > 0 || o.bits != "8"))
    throw CLI::ValidationError("--rig/--truth-out/--threads/--bits", "go with --session");
  if (!o.session.empty()) return run_session(o, quiet);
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

stiffscope::app::Register reg(
    "simulate", "Simulate a measured campaign on the twin (model + effects), or a session of its stereo images",
    [](CLI::App& app, stiffscope::app::Files& io) {
      namespace a = stiffscope::app;
      auto o = std::make_shared<Options>();
      a::add_device(app, io, o->device);
      a::add_effects(app, io, o->effects, "the twin's effects (default: none, the nominal model)");
      a::add_plan(app, io, o->plan, "measurement plan")->required();
      a::add_seed(app, o->seed);
      a::add_model(app, o->model, true);
      a::add_joints(app, o->joints);
      a::add_json(app, io, o->json_out, "the campaign to write (displacements; or --session for images)");
      a::add_output_dir(app, io, "--session", o->session,
                        "the session of stereo images to write (a new or empty folder; recordings/FORMAT.md)");
      a::add_input(app, io, "--rig", o->rig, "rig file", "with --session: the rig's truth the images are rendered with (default config/rig_sim.yaml)");
      a::add_output_dir(app, io, "--truth-out", o->truth, "with --session: the folder for the twin's truth (kept out of the session)",
                        [] { return std::vector<std::string>{"truth.json", "campaign.json", "effects.yaml"}; });
      a::add_integer(app, "--threads", o->threads, 1, stiffscope::core::hardware_threads(), "with --session: rendering threads (default: all cores; the images do not depend on it)");
      a::add_choice(app, "--bits", o->bits, {"8", "16"}, "with --session: bits per pixel of the images (default 8: Mono8; 16: Mono16)");
      app.footer(a::examples({"stiffscope simulate --plan thesis --effects realistic --seed 4 --json campaign.json",
                              "stiffscope simulate --plan thesis --effects realistic --seed 4 --session S --truth-out S_truth"},
                             "--json writes a campaign of displacements; --session a session of stereo images (its truth in --truth-out)."));
      return [o, &io] { return run(*o, io.stdout_taken()); };
    });

}  // namespace
