// Stiffness-model speed: one full node (kinematics + three legs + platform) and the 27-node map.
#include <benchmark/benchmark.h>

#include "stiffscope/analysis/hiphad.hpp"

namespace {

using namespace stiffscope::analysis;

const DeviceModel& model() {
  static const DeviceModel m = load_device(default_device_path());
  return m;
}

void node_bench(benchmark::State& state, ModelKind kind) {
  const auto grid = thesis_grid(model());
  const JointSet& j = model().joint_set("thesis");
  size_t i = 0;
  for (auto _ : state) {
    const DevicePose p = inverse_kinematics(model(), grid[i++ % grid.size()]);
    Mat6 k = wrist_stiffness(kind, model(), p, j);
    benchmark::DoNotOptimize(k);
  }
}

void BM_VjmNode(benchmark::State& s) { node_bench(s, ModelKind::Vjm); }
void BM_SmaNode(benchmark::State& s) { node_bench(s, ModelKind::Sma); }
void BM_VjmThesisNode(benchmark::State& s) { node_bench(s, ModelKind::VjmThesis); }

void BM_Map27(benchmark::State& state) {
  const auto grid = thesis_grid(model());
  const JointSet& j = model().joint_set("thesis");
  for (auto _ : state) {
    for (const Vec3& w : grid) {
      const DevicePose p = inverse_kinematics(model(), w);
      for (ModelKind kind : {ModelKind::Vjm, ModelKind::Sma}) {
        Mat6 k = wrist_stiffness(kind, model(), p, j);
        benchmark::DoNotOptimize(k);
      }
    }
  }
}

// The literal reference: the whole device as one KKT system, condensed to the wrist (thesis eqs 2.14-2.25).
void BM_SmaFullSystemNode(benchmark::State& state) {
  const DevicePose p = inverse_kinematics(model(), Vec3(0.22, 0.22, 0.22));
  const JointSet& j = model().joint_set("thesis");
  for (auto _ : state) {
    const DeviceStructure d = build_sma_structure(model(), p, j);
    Mat6 k = condensed_stiffness(d.structure, d.wrist_node);
    benchmark::DoNotOptimize(k);
  }
}

}  // namespace

BENCHMARK(BM_VjmNode);
BENCHMARK(BM_SmaNode);
BENCHMARK(BM_VjmThesisNode);
BENCHMARK(BM_Map27)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_SmaFullSystemNode)->Unit(benchmark::kMillisecond)->Iterations(3);
