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
  std::string measured, device, json_out, model = "vjm", joints = "thesis", effects = "j1_rz_all,j5_tilt_all,j6_tilt_all";
};
auto opts = std::make_shared<Options>();

int run(const Options& o) {
  const ModelKind kind = stiffscope::app::full_model_option(o.model);
  std::vector<int> set;
  try {
    set = parse_candidate_list(candidate_library(), o.effects);
  } catch (const std::invalid_argument& e) {
    throw CLI::ValidationError("--effects", e.what());
  }
  const DeviceModel m = stiffscope::app::device_option(o.device);
  const Campaign c = load_campaign(o.measured, m);
  const DiagnosisContext ctx{kind, &m, m.joint_set(o.joints), &c};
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
  for (const NamedEffect& e : named_effects(model, f))
    for (const DeviceStatement& s : e.statements) std::printf("%-16s %s\n", e.name.c_str(), s.text().c_str());
  std::printf("chi2/dof %.3f, condition number %.3g\n", f.reduced_chi2(), a.condition_number);
  return 0;
}

stiffscope::app::Register reg("identify", "Fit a chosen effect set (default: shared j1 rz, j5 and j6 tilts) with uncertainties",
                              [](CLI::App& app) {
                                app.add_option("--measured", opts->measured, "campaign JSON")->required();
                                app.add_option("--effects", opts->effects, "comma-separated candidates")->capture_default_str();
                                app.add_option("--model", opts->model, "vjm | sma")->capture_default_str();
                                app.add_option("--device", opts->device, "device file (default config/hiphad.yaml)");
                                app.add_option("--joints", opts->joints, "nominal joint stiffness set")->capture_default_str();
                                app.add_option("--json", opts->json_out, "fit JSON to write");
                                return [] { return run(*opts); };
                              });

}  // namespace
