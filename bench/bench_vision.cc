// Benchmarks of the vision module: detection speed, and the accuracy report against the simulator's truth
// (side by side with OpenCV's SimpleBlobDetector on the same images).
#include <benchmark/benchmark.h>

#include <Eigen/Dense>
#include <chrono>
#include <cmath>
#include <opencv2/features2d.hpp>
#include <random>

#include "stiffscope/twin/sim_camera.hpp"
#include "stiffscope/vision/vision.hpp"

namespace {
using namespace stiffscope;
constexpr double kDeg = M_PI / 180;

twin::RenderOptions reference_options(uint64_t seed, double full_well = 0) {
  twin::RenderOptions o;  // contrast 200 DN, read noise 2 DN, blur 1 px, 8-bit
  o.illumination_gradient = {0.08, -0.05};
  o.seed = seed;
  o.full_well_e = full_well;
  return o;
}
const cv::Mat& reference_image() {
  static const cv::Mat img = [] {
    const auto t = vision::hiphad_four_circle_target();
    return twin::render(t, twin::make_pose(t, 0.35, 10 * kDeg, -6 * kDeg, 0.4, 0.01, -0.005), stiffscope::vision::genie_c1600_16mm(),
                       reference_options(1)).image;
  }();
  return img;
}
cv::Ptr<cv::SimpleBlobDetector> simple_blob_detector() {
  cv::SimpleBlobDetector::Params p;
  p.minArea = 200;
  p.maxArea = 5000;
  p.filterByInertia = false;
  p.filterByConvexity = false;
  return cv::SimpleBlobDetector::create(p);
}
}  // namespace

// One 1600x1200 8-bit image, all four circles found, identified and refined.
static void BM_DetectImage(benchmark::State& state) {
  const auto t = vision::hiphad_four_circle_target();
  const cv::Mat& img = reference_image();
  for (auto _ : state) {
    auto d = vision::detect_target(img, t);
    if (!d.ok) state.SkipWithError(d.error.c_str());
    benchmark::DoNotOptimize(d);
  }
}
BENCHMARK(BM_DetectImage)->Unit(benchmark::kMillisecond);

// The same with the coarse search in a region around the previous detection (as from the frame before).
static void BM_DetectImageInRegion(benchmark::State& state) {
  const auto t = vision::hiphad_four_circle_target();
  const cv::Mat& img = reference_image();
  vision::DetectorOptions o;
  const auto full = vision::detect_target(img, t);
  o.search_region_px = vision::search_region_around(full, 40);
  size_t blobs = 0;
  int iterations = 0, iterations_whole = 0;
  for (const auto& c : full.circles) iterations_whole += c.fit.iterations;
  for (auto _ : state) {
    auto d = vision::detect_target(img, t, o);
    if (!d.ok) state.SkipWithError(d.error.c_str());
    blobs = d.blobs.size();
    iterations = 0;
    for (const auto& c : d.circles) iterations += c.fit.iterations;
    benchmark::DoNotOptimize(d);
  }
  state.counters["iterations"] = iterations;
  state.counters["iterations_whole_image"] = iterations_whole;
  state.counters["region_px"] = o.search_region_px.area();
  state.counters["blobs"] = static_cast<double>(blobs);
  state.counters["blobs_whole_image"] = static_cast<double>(full.blobs.size());
}
BENCHMARK(BM_DetectImageInRegion)->Unit(benchmark::kMillisecond);

// The stages of BM_DetectImage: the coarse blobs of the whole image, and the refinement of one circle.
static void BM_CoarseBlobs(benchmark::State& state) {
  const cv::Mat& img = reference_image();
  for (auto _ : state) benchmark::DoNotOptimize(vision::find_dark_blobs(img, 255));
}
BENCHMARK(BM_CoarseBlobs)->Unit(benchmark::kMillisecond);

static void BM_RefineOneCircle(benchmark::State& state) {
  const cv::Mat& img = reference_image();
  const auto blobs = vision::find_dark_blobs(img, 255);
  for (auto _ : state) benchmark::DoNotOptimize(vision::refine_dot(img, blobs.at(0).ellipse));
}
BENCHMARK(BM_RefineOneCircle)->Unit(benchmark::kMillisecond);

// OpenCV's SimpleBlobDetector on the same image (what it costs to get its less accurate centres).
static void BM_SimpleBlobDetector(benchmark::State& state) {
  const cv::Mat& img = reference_image();
  auto sbd = simple_blob_detector();
  for (auto _ : state) {
    std::vector<cv::KeyPoint> kp;
    sbd->detect(img, kp);
    benchmark::DoNotOptimize(kp);
  }
}
BENCHMARK(BM_SimpleBlobDetector)->Unit(benchmark::kMillisecond);

static void BM_RenderImage(benchmark::State& state) {
  const auto t = vision::hiphad_four_circle_target();
  const auto pose = twin::make_pose(t, 0.35, 10 * kDeg, -6 * kDeg, 0.4);
  uint64_t seed = 1;
  for (auto _ : state) benchmark::DoNotOptimize(twin::render(t, pose, stiffscope::vision::genie_c1600_16mm(), reference_options(seed++)));
}
BENCHMARK(BM_RenderImage)->Unit(benchmark::kMillisecond);

// Accuracy report: 200 random poses (300-400 mm, tilt <= 20 deg), ours and SimpleBlobDetector on the same
// images against the renderer's projected-ellipse centres. Counters: RMS radial centre error (px), sd of
// the covariance-normalised errors, time per image (ms). Arg: full well (0 = read noise only, the case).
static void BM_AccuracyReport(benchmark::State& state) {
  const auto t = vision::hiphad_four_circle_target();
  const auto cam = stiffscope::vision::genie_c1600_16mm();
  auto sbd = simple_blob_detector();
  for (auto _ : state) {
    std::mt19937 g(2024);
    std::uniform_real_distribution<double> U(0, 1);
    double se = 0, zs = 0, sbd_se = 0, t_ours = 0, t_sbd = 0;
    int n = 0, nz = 0, sbd_n = 0, sbd_miss = 0, fails = 0;
    for (int k = 0; k < 200; ++k) {
      const double tilt = 20 * kDeg * std::sqrt(U(g)), az = 2 * M_PI * U(g);
      const auto pose = twin::make_pose(t, 0.30 + 0.10 * U(g), tilt * std::cos(az), tilt * std::sin(az), M_PI * (2 * U(g) - 1),
                                       0.035 * (2 * U(g) - 1), 0.022 * (2 * U(g) - 1));
      const auto r = twin::render(t, pose, cam, reference_options(1000 + k, static_cast<double>(state.range(0))));
      auto t0 = std::chrono::steady_clock::now();
      const auto d = vision::detect_target(r.image, t);
      t_ours += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
      t0 = std::chrono::steady_clock::now();
      std::vector<cv::KeyPoint> kp;
      sbd->detect(r.image, kp);
      t_sbd += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
      if (!d.ok) {
        ++fails;
        continue;
      }
      for (int i = 0; i < 4; ++i) {
        const Eigen::Vector2d e = d.circles[i].fit.ellipse.center_px - r.truth[i].ellipse_center_px;
        se += e.squaredNorm();
        ++n;
        const Eigen::Matrix2d L = d.circles[i].fit.center_cov_px2.llt().matrixL();
        zs += L.triangularView<Eigen::Lower>().solve(e).squaredNorm();
        nz += 2;
        bool found = false;
        for (const auto& p : kp) {
          const Eigen::Vector2d es = Eigen::Vector2d(p.pt.x, p.pt.y) - r.truth[i].ellipse_center_px;
          if (es.norm() < 3) sbd_se += es.squaredNorm(), ++sbd_n, found = true;
        }
        sbd_miss += !found;
      }
    }
    state.counters["ours_rms_px"] = std::sqrt(se / std::max(n, 1));
    state.counters["ours_norm_sd"] = std::sqrt(zs / std::max(nz, 1));
    state.counters["ours_ms"] = t_ours / 200 * 1e3;
    state.counters["ours_fail"] = fails;
    state.counters["sbd_rms_px"] = std::sqrt(sbd_se / std::max(sbd_n, 1));
    state.counters["sbd_ms"] = t_sbd / 200 * 1e3;
    state.counters["sbd_missed"] = sbd_miss;
  }
}
BENCHMARK(BM_AccuracyReport)->Arg(0)->Arg(10000)->Iterations(1)->Unit(benchmark::kSecond);
