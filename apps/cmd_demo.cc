// stiffscope demo: the main job on the built-in HIPHAD twin. It simulates a thesis-plan campaign with a
// "realistic" effect set, diagnoses it from the measurements alone, writes DIR/report.html, and prints a summary.
#include <chrono>
#include <filesystem>
#include <iostream>

#include "command.hpp"
#include "diagnosis_report.hpp"
#include "options.hpp"
#include "stiffscope/analysis/hiphad.hpp"
#include "stiffscope/analysis/twin.hpp"
#include "stiffscope/recordings/atomic_file.hpp"

namespace {

using namespace stiffscope::analysis;
namespace fs = std::filesystem;

struct Options {
  std::string out = "out";
  std::string device;
  std::string plan = stiffscope::app::config_path("plans/thesis.yaml");
  std::string effects = stiffscope::app::config_path("effects/realistic.yaml");
  std::uint64_t seed = 2026;
  bool quick = false;
};
// What the demo writes into its folder (checked before the work: none of them may be an input).
const std::vector<std::string> kWrites = {"campaign.json", "truth/effects.yaml", "report.html", "diagnosis.json"};

int run(const Options& o) {
  const auto t0 = std::chrono::steady_clock::now();
  const DeviceModel m = stiffscope::app::load_device_option(o.device);
  const Plan plan = load_plan(o.plan, m);
  const std::string& effects_path = o.effects;
  const Effects truth = load_effects(effects_path);
  stiffscope::app::make_output_dir(o.out, "--out");
  stiffscope::app::make_output_dir((fs::path(o.out) / "truth").string(), "--out");

  // 1. The twin measures. The truth (the effects file) stays in truth/, which the diagnosis never reads.
  const JointSet& joints = m.joint_set("thesis");
  Campaign campaign = simulate(ModelKind::Vjm, m, joints, truth, plan, o.seed);
  campaign.source = (fs::path(o.out) / "campaign.json").string();
  stiffscope::recordings::write_file_atomically(campaign.source, campaign_to_json(campaign));
  stiffscope::recordings::write_file_atomically(fs::path(o.out) / "truth" / "effects.yaml",
                                                stiffscope::recordings::read_text_file(effects_path));

  // 2. Diagnosis from the measurements alone (the campaign file as written).
  const Campaign measured = load_campaign(campaign.source, m);
  DiagnosisContext ctx{ModelKind::Vjm, &m, joints, &measured};
  DiagnoseOptions dopt;
  dopt.cross_validate = !o.quick;
  const Diagnosis d = diagnose(ctx, dopt);

  // 3. Report and summary.
  const fs::path report = fs::path(o.out) / "report.html";
  stiffscope::recordings::write_report(stiffscope::app::diagnosis_report(ctx, d, "stiffscope demo: the HIPHAD twin, thesis plan"), report);
  stiffscope::recordings::write_file_atomically(fs::path(o.out) / "diagnosis.json", diagnosis_to_json(ctx, d));
  const double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  std::cout << "stiffscope demo: twin with " << effects_path << " (kept in " << (fs::path(o.out) / "truth").string()
            << ", not read by the diagnosis), plan " << plan.name << ", seed " << o.seed << "\n";
  for (const auto& line : stiffscope::app::diagnosis_summary(ctx, d)) std::cout << "  " << line << "\n";
  std::cout << "  report: " << report.string() << " (figures as CSV in " << (fs::path(o.out) / "report_figures").string()
            << "), " << secs << " s\n";
  return 0;
}

stiffscope::app::Register reg(
    "demo", "Simulate a thesis campaign on the HIPHAD twin, diagnose it, write the report",
    [](CLI::App& app, stiffscope::app::Files& io) {
      namespace a = stiffscope::app;
      auto o = std::make_shared<Options>();
      a::add_out_dir(app, io, o->out, "output folder (default out)", kWrites);
      app.add_flag("--quick", o->quick, "skip the leave-one-node-out cross-validation");
      a::add_seed(app, o->seed);
      a::add_device(app, io, o->device);
      a::add_plan(app, io, o->plan, "measurement plan (default thesis)");
      a::add_effects(app, io, o->effects, "the twin's hidden effects (default realistic)");
      app.footer(a::examples({"stiffscope demo", "stiffscope demo --quick --plan extended --effects fixture --out out/extended"}));
      return [o] { return run(*o); };
    });

}  // namespace
