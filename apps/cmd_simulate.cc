// stiffscope simulate: a measured campaign from the twin (nominal model + effects, analysis/EFFECTS.md), or with
// --session a full session of stereo images of the twin (acquisition/twin_session.hpp), its truth kept apart.
#include <iostream>
#include <thread>

#include "command.hpp"
#include "options.hpp"
#include "stiffscope/acquisition/twin_session.hpp"
#include "stiffscope/analysis/hiphad.hpp"
#include "stiffscope/analysis/twin.hpp"
#include "stiffscope/recordings/atomic_file.hpp"
#include "stiffscope/vision/rig.hpp"

namespace {

using namespace stiffscope::analysis;

struct Options {
  std::string device, effects, plan, json_out, model = "vjm", joints = "thesis";
  std::string session, rig, truth;
  int threads = 0;
  std::uint64_t seed = 1;
};
auto opts = std::make_shared<Options>();

int run_session(const Options& o) {
  namespace acq = stiffscope::acquisition;
  acq::TwinSessionOptions s;
  s.device_file = o.device.empty() ? default_device_path() : o.device;
  s.rig_file = o.rig.empty() ? stiffscope::vision::default_sim_rig_path() : std::filesystem::path(o.rig);
  s.plan_file = o.plan;
  s.effects_file = o.effects;
  s.model = stiffscope::app::full_model_option(o.model);
  s.joints = o.joints;
  s.seed = o.seed;
  s.threads = o.threads > 0 ? o.threads : std::max(1u, std::thread::hardware_concurrency());
  s.session_dir = o.session;
  s.truth_dir = o.truth;
  const std::string why = s.check();
  if (!why.empty()) throw CLI::ValidationError(why);
  s.progress = [](size_t done, size_t total) {
    if (done == total || done % 20 == 0) std::cerr << "simulate: " << done << "/" << total << " captures\n";
  };
  const acq::TwinSessionResult r = acq::simulate_session(s);
  std::cout << "simulated a session of " << r.captures << " captures (" << r.loaded << " loaded, " << r.captures - r.loaded
            << " references; seed " << o.seed << ") -> " << o.session << "\n";
  if (o.truth.empty())
    std::cout << "the truth was not written (give --truth DIR to keep it)\n";
  else
    std::cout << "the twin's truth (truth.json, campaign.json, effects) -> " << o.truth << "\n";
  return 0;
}

int run(const Options& o) {
  if (o.session.empty() == o.json_out.empty())
    throw CLI::ValidationError("--json/--session", "give either --json CAMPAIGN.json (displacements) or --session DIR (images)");
  if (o.session.empty() && (!o.rig.empty() || !o.truth.empty()))
    throw CLI::ValidationError("--rig/--truth", "--rig and --truth go with --session");
  if (!o.session.empty()) return run_session(o);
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

stiffscope::app::Register reg("simulate", "Simulate a measured campaign on the twin (model + effects), or a session of its images", [](CLI::App& app) {
  app.add_option("--device", opts->device, "device file (default config/hiphad.yaml)");
  app.add_option("--effects", opts->effects, "effects file (config/effects/*.yaml); none = the nominal model");
  app.add_option("--plan", opts->plan, "plan file (config/plans/*.yaml)")->required();
  app.add_option("--seed", opts->seed, "noise seed")->capture_default_str();
  app.add_option("--model", opts->model, "model the twin is built on: vjm | sma")->capture_default_str();
  app.add_option("--joints", opts->joints, "joint stiffness set of the device file")->capture_default_str();
  app.add_option("--json", opts->json_out, "campaign JSON to write (displacements)");
  app.add_option("--session", opts->session, "session folder to write (stereo images; must not exist or be empty)");
  app.add_option("--rig", opts->rig, "with --session: the rig's truth the images are rendered with (default config/rig_sim.yaml)");
  app.add_option("--truth", opts->truth, "with --session: folder for the twin's truth (kept out of the session)");
  app.add_option("--threads", opts->threads, "with --session: rendering threads (default: all cores; the images do not depend on it)")
      ->check(CLI::Range(0, 256));
  return [] { return run(*opts); };
});

}  // namespace
