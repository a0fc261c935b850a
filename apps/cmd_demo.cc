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
  std::string out = "out/demo";
  std::string device, plan, effects;
  std::uint64_t seed = 2026;
  bool quick = false;
};
auto opts = std::make_shared<Options>();

std::string source_path(const std::string& given, const std::string& rel) {
  return given.empty() ? std::string(STIFFSCOPE_SOURCE_DIR) + "/" + rel : given;
}

int run(const Options& o) {
  const auto t0 = std::chrono::steady_clock::now();
  const DeviceModel m = stiffscope::app::device_option(o.device);
  const Plan plan = load_plan(source_path(o.plan, "config/plans/thesis.yaml"), m);
  const std::string effects_path = source_path(o.effects, "config/effects/realistic.yaml");
  const Effects truth = load_effects(effects_path);
  std::error_code ec;
  fs::create_directories(o.out, ec);
  if (ec) throw stiffscope::app::RunError("cannot create the output folder " + o.out + ": " + ec.message());

  // 1. The twin measures. The truth (the effects file) stays in truth/, which the diagnosis never reads.
  const JointSet& joints = m.joint_set("thesis");
  Campaign campaign = simulate(ModelKind::Vjm, m, joints, truth, plan, o.seed);
  campaign.source = (fs::path(o.out) / "campaign.json").string();
  stiffscope::recordings::write_file_atomically(campaign.source, campaign_to_json(campaign));
  fs::create_directories(fs::path(o.out) / "truth", ec);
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

stiffscope::app::Register reg("demo", "Simulate a thesis campaign on the HIPHAD twin, diagnose it, write the report",
                              [](CLI::App& app) {
                                app.add_option("--out", opts->out, "output folder")->capture_default_str();
                                app.add_flag("--quick", opts->quick, "skip the leave-one-node-out cross-validation");
                                app.add_option("--seed", opts->seed, "noise seed")->capture_default_str();
                                app.add_option("--device", opts->device, "device file (default config/hiphad.yaml)");
                                app.add_option("--plan", opts->plan, "plan (default config/plans/thesis.yaml)");
                                app.add_option("--effects", opts->effects,
                                               "the twin's hidden effects (default config/effects/realistic.yaml)");
                                return [] { return run(*opts); };
                              });

}  // namespace
