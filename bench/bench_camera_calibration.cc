// Benchmarks of camera calibration (calibration/README.md, "Camera and stereo calibration"): the stereo calibration of
// the 14 real DICe pairs with detection, and the uncertainty study over random simulated rigs (the renderer's truth).
#include <benchmark/benchmark.h>

#include <algorithm>
#include <filesystem>

#include "sim_fixture.hpp"  // tests/calibration: random rigs, rendered views
#include "stiffscope/calibration/calibrate_images.hpp"

namespace {
namespace cal = stiffscope::calibration;
namespace fs = std::filesystem;

// The 14 DICe pairs (dots:10x8:3.5mm:donut), detection included, on state.range(0) threads, cross-validation off.
void BM_DiceStereoCalibration(benchmark::State& state) {
  const fs::path dir = fs::path(STIFFSCOPE_SHARED_DIR) / "data/real/dice-calb-sys2";
  std::vector<stiffscope::vision::RigCamera> cams(2);
  cams[0].name = "left", cams[1].name = "right";
  cal::ImageCalibrationOptions opt;
  opt.threads = static_cast<int>(state.range(0));
  opt.calibration.cross_validate = false;
  const auto left = cal::files_matching((dir / "*_0.jpeg").string()), right = cal::files_matching((dir / "*_1.jpeg").string());
  double rms = 0;
  for (auto _ : state) rms = cal::calibrate_images(cal::parse_target_spec("dots:10x8:3.5mm:donut"), cams, {left, right}, opt).result.rms_px;
  state.counters["rms_px"] = rms;
}
BENCHMARK(BM_DiceStereoCalibration)->Arg(1)->Arg(2)->Iterations(3)->Unit(benchmark::kSecond)->UseRealTime();

// state.range(0) simulated stereo calibrations (random rigs, 8 views each): the share of parameter errors inside their
// 2 sigma interval (goal 90-98 %), the RMS of error/sigma (goal ~1), and the cross-validation figure over the halves'
// true projection difference (goal within a factor 1.5). With state.range(1) = 1 the detections are replaced by the
// renderer's true centres plus noise at the detector's covariance: what an unbiased detector would give.
void BM_CalibrationUncertainty(benchmark::State& state) {
  for (auto _ : state) {
    cal::CalibrationOptions opt;
    int inside = 0, total = 0, failed = 0;
    double z2 = 0;
    std::vector<double> ratio;
    for (uint32_t trial = 0; trial < state.range(0); ++trial) {
      const simcal::Trial t = simcal::run_trial(1000 + trial, 8, opt, simcal::sim_target(), state.range(1) == 1);
      if (!t.error.empty()) {
        ++failed;
        continue;
      }
      for (int k = 0; k < t.error_vector.size(); ++k) {
        const double z = t.error_vector[k] / t.stddev[k];
        inside += std::abs(z) <= 2, ++total, z2 += z * z;
      }
      for (size_t c = 0; c < t.cv_rms_px.size(); ++c) ratio.push_back(t.cv_rms_px[c] / t.halves_true_px[c]);
    }
    std::sort(ratio.begin(), ratio.end());
    state.counters["inside_2sigma_pct"] = total ? 100.0 * inside / total : 0;
    state.counters["rms_z"] = total ? std::sqrt(z2 / total) : 0;
    state.counters["cv_ratio_median"] = ratio.empty() ? 0 : ratio[ratio.size() / 2];
    state.counters["cv_within_1.5_pct"] =
        ratio.empty() ? 0 : 100.0 * std::count_if(ratio.begin(), ratio.end(), [](double r) { return r > 1 / 1.5 && r < 1.5; }) / ratio.size();
    state.counters["failed_trials"] = failed;
  }
}
BENCHMARK(BM_CalibrationUncertainty)->Args({10, 0})->Args({100, 0})->Args({30, 1})->Args({100, 1})->Iterations(1)->Unit(benchmark::kSecond);
}  // namespace
