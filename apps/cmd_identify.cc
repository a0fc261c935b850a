// stiffscope identify: fit a chosen effect set (e.g. joint stiffness) over every node and direction at once.
#include <cmath>
#include <iostream>
#include <nlohmann/json.hpp>
#include <sstream>

#include "command.hpp"
#include "options.hpp"
#include "stiffscope/analysis/diagnosis.hpp"
#include "stiffscope/analysis/hiphad.hpp"
#include "stiffscope/recordings/atomic_file.hpp"

namespace {

using namespace stiffscope::analysis;

struct Options {
  std::string measured, device, json_out, joints = "thesis";
  ModelKind model = ModelKind::Vjm;
  std::vector<int> candidates = stiffscope::app::parse_candidates("j1_rz_all,j5_tilt_all,j6_tilt_all", "--candidates");
};

int run(const Options& o, bool quiet) {
  const std::vector<int>& set = o.candidates;
  const DeviceModel m = stiffscope::app::load_device_option(o.device);
  const Campaign c = load_campaign(o.measured, m);
  const DiagnosisContext ctx{o.model, &m, m.joint_set(o.joints), &c};
  check_candidate_set(ctx.table(), set, "identify", false);
  const CampaignModel model(ctx);
  const FitResult f = fit_candidates(model, set);
  const Identifiability a = audit_identifiability(model, set);
  if (!o.json_out.empty()) {
    nlohmann::json j = nlohmann::json::parse(fit_to_json(model.table(), model.statement_context(), f));
    j["condition_number"] = std::isfinite(a.condition_number) ? nlohmann::json(a.condition_number) : nlohmann::json("infinite");
    j["condition_number_explained"] = a.condition_explained;
    for (const auto& p : a.not_separable) j["not_separable_with_this_plan"].push_back({{"a", p.a}, {"b", p.b}, {"add", p.advice}});
    stiffscope::recordings::write_file_atomically(o.json_out, j.dump(1) + "\n");
  }
  if (quiet) return 0;
  for (const NamedEffect& e : named_effects(model, f))
    for (const DeviceStatement& s : e.statements) std::printf("%-16s %s\n", e.name.c_str(), s.text().c_str());
  std::printf("chi2/dof %.3f, condition number %.3g\n", f.reduced_chi2(), a.condition_number);
  return 0;
}

stiffscope::app::Register reg(
    "identify", "Fit a chosen effect set (default: shared j1 rz, j5 and j6 tilts) with uncertainties",
    [](CLI::App& app, stiffscope::app::Files& io) {
      namespace a = stiffscope::app;
      auto o = std::make_shared<Options>();
      a::add_input(app, io, "--measured", o->measured, "campaign", "the measured campaign (JSON)")->required();
      a::add_candidates(app, o->candidates, "comma-separated candidates to fit (default j1_rz_all,j5_tilt_all,j6_tilt_all)");
      a::add_model(app, o->model, true);
      a::add_device(app, io, o->device);
      a::add_joints(app, o->joints);
      a::add_json(app, io, o->json_out, "the fit to write");
      app.footer(a::examples({"stiffscope identify --measured campaign.json",
                              "stiffscope identify --measured campaign.json --candidates j1_rz_all,clearance --json fit.json"},
                             "Candidates (stiffscope candidates gives their meaning and units): " + a::candidate_names()));
      return [o, &io] { return run(*o, io.stdout_taken()); };
    });

}  // namespace
