// bench/bench_processing.cc - `process` of the twin's thesis session (27 nodes x 3 directions + the centre load series,
// 166 captures of two 1600 x 1200 Mono8 images), wall time with 2 threads (issue 10: <= 15 s on 2 cores).
// The session is rendered once (not timed) into a temporary folder.
#include <benchmark/benchmark.h>
#include <unistd.h>

#include <filesystem>

#include "stiffscope/analysis/hiphad.hpp"
#include "stiffscope/processing/process.hpp"
#include "stiffscope/twin/twin_session.hpp"
#include "stiffscope/vision/rig.hpp"

namespace {

namespace fs = std::filesystem;

const fs::path& thesis_session() {
  static const fs::path dir = [] {
    const fs::path d = fs::temp_directory_path() / ("stiffscope_bench_session_" + std::to_string(::getpid()));
    fs::remove_all(d);
    fs::create_directories(d);
    stiffscope::twin::TwinSessionOptions o;
    o.device_file = stiffscope::analysis::default_device_path();
    o.rig_file = stiffscope::vision::default_sim_rig_path();
    o.plan_file = std::string(STIFFSCOPE_SOURCE_DIR) + "/config/plans/thesis.yaml";
    o.effects_file = std::string(STIFFSCOPE_SOURCE_DIR) + "/config/effects/realistic.yaml";
    o.seed = 1;
    o.threads = 2;
    o.session_dir = d / "session";
    stiffscope::twin::simulate_session(o);
    return o.session_dir;
  }();
  return dir;
}

void BM_ProcessThesisSession(benchmark::State& state) {
  const fs::path& session = thesis_session();
  stiffscope::processing::ProcessOptions o;
  o.threads = static_cast<int>(state.range(0));
  size_t measurements = 0;
  for (auto _ : state) {
    const auto r = stiffscope::processing::process_session(session, stiffscope::vision::default_sim_rig_path(),
                                                           stiffscope::vision::hiphad_four_circle_target(), o);
    measurements = r.campaign.measurements.size();
  }
  state.counters["measurements"] = static_cast<double>(measurements);
}
BENCHMARK(BM_ProcessThesisSession)->Arg(2)->Arg(1)->Unit(benchmark::kSecond)->UseRealTime()->Iterations(1);

}  // namespace
