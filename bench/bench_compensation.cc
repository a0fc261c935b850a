// Compensation benchmarks (issue 23): one call of the exact VJM compensation and of the map, each timed on its own
// over 10^6 calls at random poses and wrenches (median and p99.9 as counters, in us; the timer's own cost, measured
// the same way, is subtracted), and a 1 kHz loop on absolute-deadline sleeps (opt-in: name it in the filter).
#include <benchmark/benchmark.h>
#include <pthread.h>
#include <sched.h>
#include <time.h>

#include <algorithm>
#include <fstream>
#include <random>
#include <string>
#include <vector>

#include "stiffscope/compensation/compliance_map.hpp"

namespace {

using namespace stiffscope::compensation;
namespace an = stiffscope::analysis;

struct Input {
  std::array<double, 3> crank;
  Vec6 wrench;
};

// 4096 random reachable poses in the box and wrenches up to twice the thesis load (cycled through by the calls).
std::vector<Input> inputs(const Compensator& c) {
  const auto& g = c.device().geometry;
  std::mt19937_64 rng(17);
  std::uniform_real_distribution<double> pos(g.workspace_min_m, g.workspace_max_m), f(-8, 8), mo(-0.1, 0.1);
  std::vector<Input> v(4096);
  for (Input& in : v) {
    for (int i = 0; i < 3; ++i)
      in.crank[i] = std::asin((pos(rng) + g.platform_offset_e_m - g.s_m[i]) / g.crank_length_m);
    in.wrench << f(rng), f(rng), f(rng), mo(rng), mo(rng), mo(rng);
  }
  return v;
}

double now_ns() {
  timespec t;
  clock_gettime(CLOCK_MONOTONIC, &t);
  return t.tv_sec * 1e9 + t.tv_nsec;
}

double quantile(std::vector<double>& v, double q) {
  const std::size_t k = std::min(v.size() - 1, static_cast<std::size_t>(q * (v.size() - 1) + 0.5));
  std::nth_element(v.begin(), v.begin() + k, v.end());
  return v[k];
}

template <class F>
void per_call(benchmark::State& state, F&& call) {
  constexpr int kCalls = 1000000;
  std::vector<double> dt(kCalls), empty(100000);
  for (auto _ : state) {
    for (double& e : empty) {
      const double t0 = now_ns();
      e = now_ns() - t0;
    }
    const double overhead = quantile(empty, 0.5);
    for (int i = 0; i < kCalls; ++i) {
      const double t0 = now_ns();
      call(i);
      dt[i] = now_ns() - t0 - overhead;
    }
  }
  state.counters["median_us"] = quantile(dt, 0.5) * 1e-3;
  state.counters["p99_us"] = quantile(dt, 0.99) * 1e-3;
  state.counters["p99.9_us"] = quantile(dt, 0.999) * 1e-3;
  state.counters["max_us"] = *std::max_element(dt.begin(), dt.end()) * 1e-3;
  state.counters["timer_overhead_us"] = quantile(empty, 0.5) * 1e-3;
}

void compensate_bench(benchmark::State& state, const Compensator& c) {
  const std::vector<Input> in = inputs(c);
  double sink = 0;
  per_call(state, [&](int i) {
    const Input& x = in[i & 4095];
    const Compensation r = c.compensate(x.crank, x.wrench);
    sink += r.corrected_wrist_m[0];
  });
  benchmark::DoNotOptimize(sink);
}

void BM_CompensateExactVjm(benchmark::State& state) {
  compensate_bench(state, Compensator::from_file(an::default_device_path()));
}

void map_bench(benchmark::State& state, Interpolation kind) {
  Compensator c = Compensator::from_file(an::default_device_path());
  MapOptions o;
  o.interpolation = kind;
  o.error_samples = 10;
  c.use_map(std::make_shared<const ComplianceMap>(ComplianceMap::build(c, o)));
  compensate_bench(state, c);
}
void BM_CompensateMapCubic(benchmark::State& s) { map_bench(s, Interpolation::Cubic); }
void BM_CompensateMapTrilinear(benchmark::State& s) { map_bench(s, Interpolation::Trilinear); }

bool named_in_filter(const char* name) {
  std::ifstream in("/proc/self/cmdline", std::ios::binary);
  const std::string cmd((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  return cmd.find(name) != std::string::npos;
}

// 10 s at 1 kHz on one thread: sleep to the next absolute deadline (clock_nanosleep TIMER_ABSTIME), then compensate;
// the latency is the wake-up's lateness plus the call (from the deadline to the result).
void BM_CompensationLoop1kHz(benchmark::State& state) {
  if (!named_in_filter("CompensationLoop1kHz")) {
    state.SkipWithError("opt-in: run with --benchmark_filter=BM_CompensationLoop1kHz (10 s)");
    return;
  }
  const Compensator c = Compensator::from_file(an::default_device_path());
  const std::vector<Input> in = inputs(c);
  // A controller's loop runs at a real-time priority when it may (root or CAP_SYS_NICE); the counter says whether it did.
  sched_param prio{};
  prio.sched_priority = 80;
  int old_policy = 0;
  sched_param old_prio{};
  pthread_getschedparam(pthread_self(), &old_policy, &old_prio);
  const bool fifo = pthread_setschedparam(pthread_self(), SCHED_FIFO, &prio) == 0;
  constexpr int kTicks = 10000;
  std::vector<double> lat(kTicks), call(kTicks);
  double sink = 0;
  for (auto _ : state) {
    timespec next;
    clock_gettime(CLOCK_MONOTONIC, &next);
    for (int i = 0; i < kTicks; ++i) {
      next.tv_nsec += 1000000;
      if (next.tv_nsec >= 1000000000) {
        next.tv_nsec -= 1000000000;
        ++next.tv_sec;
      }
      while (clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &next, nullptr) != 0) {
      }
      const double deadline = next.tv_sec * 1e9 + next.tv_nsec, t0 = now_ns();
      const Input& x = in[i & 4095];
      sink += c.compensate(x.crank, x.wrench).corrected_wrist_m[2];
      const double t1 = now_ns();
      lat[i] = t1 - deadline;
      call[i] = t1 - t0;
    }
  }
  if (fifo) pthread_setschedparam(pthread_self(), old_policy, &old_prio);
  benchmark::DoNotOptimize(sink);
  state.counters["sched_fifo"] = fifo ? 1 : 0;
  std::vector<double> sorted = lat;
  state.counters["latency_p50_us"] = quantile(sorted, 0.5) * 1e-3;
  state.counters["latency_p99_us"] = quantile(sorted, 0.99) * 1e-3;
  state.counters["latency_p99.9_us"] = quantile(sorted, 0.999) * 1e-3;
  state.counters["latency_max_us"] = *std::max_element(lat.begin(), lat.end()) * 1e-3;
  state.counters["call_p99.9_us"] = quantile(call, 0.999) * 1e-3;
  state.counters["missed_deadlines"] = static_cast<double>(std::count_if(lat.begin(), lat.end(), [](double l) { return l > 1e6; }));
}

}  // namespace

BENCHMARK(BM_CompensateExactVjm)->Iterations(1)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_CompensateMapCubic)->Iterations(1)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_CompensateMapTrilinear)->Iterations(1)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_CompensationLoop1kHz)->Iterations(1)->Unit(benchmark::kSecond);
