// stiffscope diagnose: where / which / how far for a measured campaign (analysis/diagnosis.hpp).
#include <iostream>
#include <nlohmann/json.hpp>
#include <sstream>

#include "command.hpp"
#include "stiffscope/analysis/diagnosis.hpp"
#include "stiffscope/analysis/hiphad.hpp"
#include "stiffscope/recordings/atomic_file.hpp"

namespace {

using namespace stiffscope::analysis;

struct Options {
  std::string measured, device, json_out, model = "vjm", joints = "thesis", library;
  int max_effects = 3;
  bool no_cv = false;
};
auto opts = std::make_shared<Options>();

std::vector<int> parse_library(const std::string& s, const char* option) {
  std::vector<int> out;
  std::string item;
  std::istringstream in(s);
  while (std::getline(in, item, ',')) {
    const int c = find_candidate(item);
    if (c < 0) {
      std::string names;
      for (const auto& k : candidate_library()) names += (names.empty() ? "" : ", ") + k.name;
      throw CLI::ValidationError(option, "unknown candidate '" + item + "' (known: " + names + ")");
    }
    out.push_back(c);
  }
  return out;
}

int run(const Options& o) {
  ModelKind kind;
  try {
    kind = parse_model_kind(o.model);
  } catch (const std::invalid_argument& e) {
    throw CLI::ValidationError("--model", e.what());
  }
  const DeviceModel m = load_device(o.device.empty() ? default_device_path() : o.device);
  const Campaign c = load_campaign(o.measured, m);
  DiagnosisContext ctx{kind, &m, m.joint_set(o.joints), &c};
  DiagnoseOptions opt;
  if (!o.library.empty()) opt.library = parse_library(o.library, "--library");
  opt.max_effects = o.max_effects;
  opt.cross_validate = !o.no_cv;
  const Diagnosis d = diagnose(ctx, opt);
  if (!o.json_out.empty()) stiffscope::recordings::write_file_atomically(o.json_out, diagnosis_to_json(ctx, d));
  std::printf("noise floor %.4f mm (covariances)", d.noise_sigma_m * 1e3);
  if (d.noise_sigma_repeat_m >= 0) std::printf(", %.4f mm (repetitions)", d.noise_sigma_repeat_m * 1e3);
  std::printf("\nRMSE nominal per axis: %.4f %.4f %.4f mm\n", d.rmse_axis_nominal.x() * 1e3, d.rmse_axis_nominal.y() * 1e3,
              d.rmse_axis_nominal.z() * 1e3);
  for (const auto& p : d.audit.not_separable)
    std::printf("not separable with this plan: %s / %s (cos %.5f) - %s\n", p.a.c_str(), p.b.c_str(), p.cos, p.advice.c_str());
  std::printf("verdict: %s\n", d.verdict.c_str());
  return 0;
}

stiffscope::app::Register reg("diagnose", "Diagnose the model-measurement gap of a campaign (where, which effect, how far)",
                              [](CLI::App& app) {
                                app.add_option("--measured", opts->measured, "campaign JSON")->required();
                                app.add_option("--model", opts->model, "vjm | sma")->capture_default_str();
                                app.add_option("--device", opts->device, "device file (default config/hiphad.yaml)");
                                app.add_option("--joints", opts->joints, "nominal joint stiffness set")->capture_default_str();
                                app.add_option("--library", opts->library, "comma-separated candidates (default: all)");
                                app.add_option("--max-effects", opts->max_effects, "forward-selection depth")->capture_default_str();
                                app.add_flag("--no-cv", opts->no_cv, "skip leave-one-node-out (BIC only)");
                                app.add_option("--json", opts->json_out, "diagnosis JSON to write");
                                return [] { return run(*opts); };
                              });

}  // namespace
