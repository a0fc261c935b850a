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
  std::string plan, device, json_out, joints = "thesis";
  ModelKind model = ModelKind::Vjm;
  std::vector<int> candidates;  // empty: the whole library
  double sigma_mm = 0.01;
};

int run(const Options& o, bool quiet) {
  const DeviceModel m = stiffscope::app::load_device_option(o.device);
  const Plan p = load_plan(o.plan, m);
  const DesignReport r = design_plan(o.model, m, m.joint_set(o.joints), p, o.candidates, o.sigma_mm * 1e-3);
  if (!o.json_out.empty()) stiffscope::recordings::write_file_atomically(o.json_out, design_to_json(r));
  if (quiet) return 0;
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
  return 0;
}

stiffscope::app::Register reg(
    "design", "Which candidate effects a plan can tell apart and the cheapest additions that separate the rest",
    [](CLI::App& app, stiffscope::app::Files& io) {
      namespace a = stiffscope::app;
      auto o = std::make_shared<Options>();
      a::add_plan(app, io, o->plan, "measurement plan")->required();
      a::add_model(app, o->model, true);
      a::add_device(app, io, o->device);
      a::add_joints(app, o->joints);
      a::add_sigma_mm(app, o->sigma_mm, 1.0, "isotropic measurement noise assumed");
      a::add_candidates(app, o->candidates, "comma-separated candidates to audit (default: all)");
      a::add_json(app, io, o->json_out, "the design report to write");
      app.footer(a::examples({"stiffscope design --plan thesis", "stiffscope design --plan hysteresis --sigma-mm 0.005 --json design.json"},
                             "Candidates (stiffscope candidates gives their meaning and units): " + a::candidate_names()));
      return [o, &io] { return run(*o, io.stdout_taken()); };
    });

}  // namespace
