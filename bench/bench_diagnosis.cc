// bench_diagnosis: a full diagnosis (whole library, leave-one-node-out) of a 27-node x 3-direction x 4-level
// campaign (issue 3 target: <= 10 s; now with leave-one-plane-out in the selection, the whiteness tests and the element
// projections), the same with the design help, campaigns of the thesis and extended plans with an anomaly outside the
// library (issue 11: <= 10 s with cross-validation and the design help, the case a real campaign is), the design
// help alone on the thesis plan, and one VJM-based fit of three shared joint stiffnesses.
#include <benchmark/benchmark.h>

#include "stiffscope/analysis/blindtest.hpp"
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
    benchmark::DoNotOptimize(d.final_fit().chi2);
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

// A campaign of a shipped plan with an out-of-library shape of 3 sigma on top of the nominal model (the blind test's
// shapes: 0 a bowl offset, 2 a displacement growing with the cube of the load).
Campaign outside(const DeviceModel& m, const std::string& plan, int shape) {
  Effects e;
  e.noise_sigma_m = 10e-6;
  Campaign c = simulate(ModelKind::Vjm, m, m.joint_set("thesis"), e,
                        load_plan(std::string(STIFFSCOPE_SOURCE_DIR) + "/config/plans/" + plan + ".yaml", m), 9);
  const std::vector<Vec3> add = out_of_library_shape(shape, 2, c, nullptr);
  for (size_t i = 0; i < add.size(); ++i) c.measurements[i].displacement_m += 30e-6 * add[i];
  return c;
}

static void BM_DiagnoseOutOfLibrary(benchmark::State& st, const std::string& plan, int shape) {
  const Setup& s = setup();
  const Campaign c = outside(s.m, plan, shape);
  const DiagnosisContext ctx{ModelKind::Vjm, &s.m, s.m.joint_set("thesis"), &c};
  DiagnoseOptions o;
  o.design = true;
  bool explained = true;
  for (auto _ : st) explained = diagnose(ctx, o).explained();
  st.counters["measurements"] = static_cast<double>(c.measurements.size());
  st.counters["explained"] = explained;
}
BENCHMARK_CAPTURE(BM_DiagnoseOutOfLibrary, ExtendedBowl, std::string("extended"), 0)->Unit(benchmark::kMillisecond)->Iterations(1);
BENCHMARK_CAPTURE(BM_DiagnoseOutOfLibrary, ExtendedCube, std::string("extended"), 2)->Unit(benchmark::kMillisecond)->Iterations(1);
BENCHMARK_CAPTURE(BM_DiagnoseOutOfLibrary, ThesisBowl, std::string("thesis"), 0)->Unit(benchmark::kMillisecond)->Iterations(1);
BENCHMARK_CAPTURE(BM_DiagnoseOutOfLibrary, ThesisCube, std::string("thesis"), 2)->Unit(benchmark::kMillisecond)->Iterations(1);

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
