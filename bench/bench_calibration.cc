// Benchmarks of the calibration module: the plate's pose and displacement per before/after stereo set (after
// detection), and the displacement accuracy study on rendered stereo pairs (the numbers of calibration/README.md).
#include <benchmark/benchmark.h>

#include "plate_study.hpp"  // tests/calibration: the study the tests run with fewer moves

namespace {
using namespace stiffscope_test;

// A before/after stereo set at the centre node of the twin's rig (a 1.5 mm move and a 0.3 mrad turn), detected once.
struct StereoSet {
  sv::StereoRig rig = sv::load_default_sim_rig();
  sv::Target target = sv::hiphad_four_circle_target();
  std::vector<sv::Detection> before, after;
  StereoSet() {
    const sv::Rigid3 b = sv::device_from_plate(*rig.plate, centre_node_m()),
                     a = sv::device_from_plate(*rig.plate, centre_node_m() + Eigen::Vector3d(1e-3, -0.5e-3, 1e-3), {3e-4, 0, 0});
    for (int c = 0; c < 2; ++c) {
      before.push_back(sv::detect_target(twin::render(target, sv::cam_from_plate(rig, c, b), rig.cameras[c].model,
                                                    study_render_options(10 + c)).image, target));
      after.push_back(sv::detect_target(twin::render(target, sv::cam_from_plate(rig, c, a), rig.cameras[c].model,
                                                   study_render_options(20 + c)).image, target));
    }
  }
};
const StereoSet& stereo_set() {
  static const StereoSet s;
  return s;
}
}  // namespace

// Two plate poses (Ceres on both cameras' ellipse centres, covariance and rig Jacobian) and their displacement with
// its 6x6 covariance, at the plate origin and at W_r.
static void BM_PlatePoseAndDisplacement(benchmark::State& state) {
  const StereoSet& s = stereo_set();
  for (auto _ : state) {
    const auto pb = sc::estimate_plate_pose(s.rig, s.target, s.before), pa = sc::estimate_plate_pose(s.rig, s.target, s.after);
    benchmark::DoNotOptimize(sc::plate_displacement(s.rig, pb, pa));
  }
}
BENCHMARK(BM_PlatePoseAndDisplacement)->Unit(benchmark::kMillisecond);

// The accuracy study: Arg 0 = distance (mm; 0 = config/rig_sim.yaml as it is, 550 mm at the centre node), Arg 1 = full
// well (e-, 0 = read noise only). 200 moves of 0.02-3.5 mm in every direction with up to 1 mrad of rotation.
static void BM_PlateDisplacementAccuracy(benchmark::State& state) {
  const sv::StereoRig rig = state.range(0) == 0 ? sv::load_default_sim_rig() : rig_at_distance(state.range(0) * 1e-3);
  for (auto _ : state) {
    StudyOptions o;
    o.trials = 200;
    o.seed = 100 + state.range(0);
    o.full_well_e = static_cast<double>(state.range(1));
    const StudyResult r = run_displacement_study(rig, o);
    print_study(rig.name.c_str(), r);
    state.counters["distance_mm"] = r.distance_m * 1e3;
    state.counters["across1_um"] = r.rms_translation_m[0] * 1e6;
    state.counters["across2_um"] = r.rms_translation_m[1] * 1e6;
    state.counters["along_um"] = r.rms_translation_m[2] * 1e6;
    state.counters["tilt1_urad"] = r.rms_rotation_rad[0] * 1e6;
    state.counters["tilt2_urad"] = r.rms_rotation_rad[1] * 1e6;
    state.counters["view_urad"] = r.rms_rotation_rad[2] * 1e6;
    state.counters["tilt1_floor_urad"] = r.floor_rotation_rad[0] * 1e6;
    state.counters["tilt2_floor_urad"] = r.floor_rotation_rad[1] * 1e6;
    state.counters["norm_sd"] = r.normalized_sd;
    state.counters["failed"] = r.failed;
  }
}
BENCHMARK(BM_PlateDisplacementAccuracy)->Args({0, 0})->Args({350, 0})->Args({0, 10000})->Args({350, 10000})->Iterations(1)->Unit(benchmark::kSecond);
