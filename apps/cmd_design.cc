// stiffscope design: which candidate pairs a measurement plan can tell apart, and for each confounded pair the
// cheapest addition to the plan (opposite load signs, a second level, more nodes, a reversed pass) that separates it
// (analysis/diagnosis.hpp design_plan; analysis/EFFECTS.md "Design help").
#include <cstdio>

#include "command.hpp"
#include "options.hpp"
#include "stiffscope/analysis/diagnosis.hpp"
#include "stiffscope/recordings/atomic_file.hpp"

namespace {

using namespace stiffscope::analysis;

struct Options {
  std::string plan, device, json_out, model = "vjm", joints = "thesis";
  double noise_sigma_mm = 0.01;
};
auto opts = std::make_shared<Options>();

int run(const Options& o) {
  const ModelKind kind = stiffscope::app::full_model_option(o.model);
  if (!(o.noise_sigma_mm > 0)) throw CLI::ValidationError("--noise-sigma-mm", "must be positive");
  const DeviceModel m = stiffscope::app::device_option(o.device);
  const Plan p = load_plan(o.plan, m);
  const DesignReport r = design_plan(kind, m, m.joint_set(o.joints), p, {}, o.noise_sigma_mm * 1e-3);
  if (!o.json_out.empty()) stiffscope::recordings::write_file_atomically(o.json_out, design_to_json(r));
  std::printf("plan %s: %d measurements; %d of %d candidate pairs separable\n", r.plan.c_str(), r.n_measurements, r.n_separable,
              r.n_pairs);
  for (const auto& s : r.insensitive) std::printf("not seen at all by this plan: %s\n", s.c_str());
  for (const auto& w : r.weak) std::printf("separable but barely (cos %.4f): %s / %s\n", w.cos, w.a.c_str(), w.b.c_str());
  for (const auto& h : r.confounded) {
    if (h.cheapest >= 0) {
      const DesignAddition& a = r.additions[h.cheapest];
      std::printf("%s / %s (cos %.6f): separable by adding %s (+%d measurements, cos %.4f)\n", h.a.c_str(), h.b.c_str(), h.cos,
                  a.description.c_str(), a.extra_measurements, h.cos_after[h.cheapest]);
    } else {
      std::printf("%s / %s (cos %.6f): no load addition tried separates them - %s\n", h.a.c_str(), h.b.c_str(), h.cos,
                  h.advice.c_str());
    }
  }
  if (!r.curvature_observable)
    std::printf("curvature in the load: not observable (%d of %d node/axis series have three levels on a side; cos %.6f with "
                "compliance and clearance)%s%s\n",
                r.curvature_series, r.load_series, r.curvature_cos, r.curvature_cheapest >= 0 ? " - add " : "",
                r.curvature_cheapest >= 0 ? r.additions[r.curvature_cheapest].description.c_str() : "");
  return 0;
}

stiffscope::app::Register reg("design", "Which candidate effects a plan can tell apart and the cheapest additions that separate the rest",
                              [](CLI::App& app) {
                                app.add_option("--plan", opts->plan, "measurement plan (config/plans/*.yaml)")->required();
                                app.add_option("--model", opts->model, "vjm | sma")->capture_default_str();
                                app.add_option("--device", opts->device, "device file (default config/hiphad.yaml)");
                                app.add_option("--joints", opts->joints, "nominal joint stiffness set")->capture_default_str();
                                app.add_option("--noise-sigma-mm", opts->noise_sigma_mm, "isotropic measurement sigma assumed")
                                    ->capture_default_str();
                                app.add_option("--json", opts->json_out, "design JSON to write");
                                return [] { return run(*opts); };
                              });

}  // namespace
