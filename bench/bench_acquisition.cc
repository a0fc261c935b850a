// bench_acquisition: GigE throughput through the real Aravis path, and the twin's frames.
//   BM_GigEStereoThroughput: two fake GigE cameras (Aravis's, in this process, each in its own network namespace on
//   127.0.0.1; needs root) at 1600 x 1200 Mono8 in 8000-byte packets, software-triggered together, grabbed through
//   AravisSource and grab_set. Counters: sets (and frames per camera) per second, sets dropped.
//   BM_TwinFrame: one simulated camera frame of the twin's plate (cached exact render + noise + quantisation).
#include <benchmark/benchmark.h>
#include <unistd.h>

#include "stiffscope/acquisition/aravis_source.hpp"
#include "stiffscope/acquisition/fake_gige.hpp"
#include "stiffscope/twin/twin_imager.hpp"

namespace acq = stiffscope::acquisition;
namespace twin = stiffscope::twin;

static void BM_GigEStereoThroughput(benchmark::State& state) {
  if (::geteuid() != 0) {
    state.SkipWithError("needs root: two network namespaces for the two fake cameras");
    return;
  }
  std::vector<std::string> ns;
  std::vector<std::unique_ptr<acq::FakeGigECamera>> fakes;
  std::vector<acq::GigECamera> specs;
  cv::Mat pattern(1200, 1600, CV_8U);
  cv::randu(pattern, 0, 255);
  for (int k = 0; k < 2; ++k) {
    ns.push_back("stiffscope-bench-" + std::to_string(::getpid()) + "-" + std::to_string(k));
    acq::create_network_namespace(ns.back());
    acq::FakeGigEOptions o;
    o.netns = ns.back();
    o.serial = k ? "BENCH-R" : "BENCH-L";
    fakes.push_back(std::make_unique<acq::FakeGigECamera>(o, [&pattern](cv::Mat& img, const acq::FakeFrameRequest&) { pattern.copyTo(img); }));
    acq::GigECamera g;
    g.name = k ? "right" : "left";
    g.serial = o.serial;
    g.netns = o.netns;
    g.width_px = 1600;
    g.height_px = 1200;
    specs.push_back(g);
  }
  {
    acq::AravisSource src(specs);
    acq::CameraConfig c;
    c.pixel_format = acq::PixelFormat::Mono8;
    c.packet_size_bytes = 8000;
    src.configure_all(c);
    int64_t sets = 0, dropped = 0;
    grab_set(src);  // the streams are running
    const auto t0 = std::chrono::steady_clock::now();
    for (auto _ : state) {
      const auto f = acq::grab_set(src);
      dropped += f[0].stream.frames_dropped;
      ++sets;
    }
    const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    state.counters["sets_per_s"] = sets / s;
    state.counters["sets_dropped"] = static_cast<double>(dropped);
    state.counters["incomplete_frames"] = static_cast<double>(src.totals(0).incomplete + src.totals(1).incomplete);
  }
  fakes.clear();
  for (const auto& n : ns) acq::delete_network_namespace(n);
}
BENCHMARK(BM_GigEStereoThroughput)->Unit(benchmark::kMillisecond)->Iterations(150)->UseRealTime();

static void BM_TwinFrame(benchmark::State& state) {
  const auto rig = stiffscope::vision::load_default_sim_rig();
  twin::TwinImager imager(rig, stiffscope::vision::hiphad_four_circle_target());
  twin::PlateView v;
  v.settled = stiffscope::vision::device_from_plate(*rig.plate, Eigen::Vector3d(0.22, 0.22, 0.22));
  imager.frame(0, v, acq::PixelFormat::Mono12, 0.01, 0, 1);  // the exact render, cached
  uint64_t seed = 2;
  for (auto _ : state) benchmark::DoNotOptimize(imager.frame(0, v, acq::PixelFormat::Mono12, 0.01, 0, seed++));
}
BENCHMARK(BM_TwinFrame)->Unit(benchmark::kMillisecond);
