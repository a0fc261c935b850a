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
  const ModelKind kind = o.model;
  const std::vector<int>& set = o.candidates;
  const DeviceModel m = stiffscope::app::load_device_option(o.device);
  const Campaign c = load_campaign(o.measured, m);
  DiagnosisContext ctx{kind, &m, m.joint_set(o.joints), &c};
  const FitResult f = fit_candidates(ctx, set);
  const Identifiability a = audit_identifiability(ctx, set);
  if (!o.json_out.empty()) {
    nlohmann::json j = nlohmann::json::parse(fit_to_json(f));
    j["condition_number"] = std::isfinite(a.condition_number) ? nlohmann::json(a.condition_number) : nlohmann::json("infinite");
    for (const auto& p : a.not_separable) j["not_separable_with_this_plan"].push_back({{"a", p.a}, {"b", p.b}, {"add", p.advice}});
    stiffscope::recordings::write_file_atomically(o.json_out, j.dump(1) + "\n");
  }
  if (quiet) return 0;
  int q = 0;
  for (int ci : f.candidates) {
    const Candidate& cand = candidate_library()[ci];
    for (const auto& pn : cand.params) {
      if (std::isfinite(f.sigma[q]))
        std::printf("%-16s %s = %.5g +- %.2g\n", cand.name.c_str(), pn.c_str(), f.params[q], f.sigma[q]);
      else
        std::printf("%-16s %s = %.5g (not identifiable with this plan)\n", cand.name.c_str(), pn.c_str(), f.params[q]);
      ++q;
    }
  }
  std::printf("chi2/dof %.3f, condition number %.3g\n", f.chi2 / std::max(1, f.n_residuals - q), a.condition_number);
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
