// bench_diagnosis: a full diagnosis (whole library, leave-one-node-out) of a 27-node x 3-direction x 4-level
// campaign (issue 3 target: <= 10 s; now with leave-one-plane-out in the selection, the whiteness tests and the element
// projections), the same with the design help, the design help alone on the thesis plan, and one VJM-based fit of
// three shared joint stiffnesses.
#include <benchmark/benchmark.h>

#include "stiffscope/analysis/diagnosis.hpp"
#include "stiffscope/analysis/hiphad.hpp"

using namespace stiffscope::analysis;

namespace {
struct Setup {
  DeviceModel m = load_device(default_device_path());
  Campaign c;
  Setup() {
    Plan p;
    int k = 0;
    const double levels[4] = {0.981, 1.962, 4.905, 6.867};
    for (const Vec3& n : thesis_grid(m))
      for (const char* d : {"+u1", "+u2", "-u3"})
        for (double f : levels) p.items.push_back({n, d, f, 0, k++});
    p.directions = {"+u1", "+u2", "-u3"};
    Effects e;
    e.joint_scales.push_back({0, 5, 1, 0.7});
    e.clearance_m = Vec3(20e-6, 20e-6, 20e-6);
    e.noise_sigma_m = 10e-6;
    c = simulate(ModelKind::Vjm, m, m.joint_set("thesis"), e, p, 3);
  }
};
const Setup& setup() {
  static const Setup s;
  return s;
}
}  // namespace

static void BM_DiagnoseFull27x3x4(benchmark::State& st) {
  const Setup& s = setup();
  const DiagnosisContext ctx{ModelKind::Vjm, &s.m, s.m.joint_set("thesis"), &s.c};
  for (auto _ : st) {
    const Diagnosis d = diagnose(ctx);
    benchmark::DoNotOptimize(d.final_fit.chi2);
  }
  st.counters["measurements"] = static_cast<double>(s.c.measurements.size());
}
BENCHMARK(BM_DiagnoseFull27x3x4)->Unit(benchmark::kMillisecond)->Iterations(3);

static void BM_DiagnoseFullWithDesign27x3x4(benchmark::State& st) {
  const Setup& s = setup();
  const DiagnosisContext ctx{ModelKind::Vjm, &s.m, s.m.joint_set("thesis"), &s.c};
  DiagnoseOptions o;
  o.design = true;
  for (auto _ : st) benchmark::DoNotOptimize(diagnose(ctx, o).design.n_separable);
}
BENCHMARK(BM_DiagnoseFullWithDesign27x3x4)->Unit(benchmark::kMillisecond)->Iterations(3);

static void BM_DesignThesisPlan(benchmark::State& st) {
  const Setup& s = setup();
  const Plan p = load_plan(std::string(STIFFSCOPE_SOURCE_DIR) + "/config/plans/thesis.yaml", s.m);
  for (auto _ : st) benchmark::DoNotOptimize(design_plan(ModelKind::Vjm, s.m, s.m.joint_set("thesis"), p).n_separable);
}
BENCHMARK(BM_DesignThesisPlan)->Unit(benchmark::kMillisecond);

static void BM_IdentifyThreeJoints(benchmark::State& st) {
  const Setup& s = setup();
  const DiagnosisContext ctx{ModelKind::Vjm, &s.m, s.m.joint_set("thesis"), &s.c};
  const std::vector<int> set = {find_candidate("j1_rz_all"), find_candidate("j5_tilt_all"), find_candidate("j6_tilt_all")};
  for (auto _ : st) benchmark::DoNotOptimize(fit_candidates(ctx, set).chi2);
}
BENCHMARK(BM_IdentifyThreeJoints)->Unit(benchmark::kMillisecond);
