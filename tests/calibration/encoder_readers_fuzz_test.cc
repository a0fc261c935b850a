// Mutation fuzzing of the encoder readers (the run file, the calibration file): no crash, no hang, and every refusal is
// one sentence naming the file (common/fuzz.hpp).
#include <gtest/gtest.h>
#include <unistd.h>

#include <nlohmann/json.hpp>

#include "common/fuzz.hpp"
#include "stiffscope/calibration/encoder.hpp"
#include "stiffscope/calibration/encoder_run.hpp"
#include "stiffscope/twin/encoder_sim.hpp"

namespace fz = stiffscope::test::fuzz;
namespace fs = std::filesystem;
using namespace stiffscope;

namespace {

fs::path fuzz_file(const std::string& name) {
  return fs::temp_directory_path() / ("stiffscope_fuzz_" + std::to_string(::getpid()) + "_" + name);
}

twin::SimulatedSweep small_sweep() {
  twin::EncoderSweepSpec spec;
  spec.points_per_axis = 4;
  spec.random_points = 3;
  return twin::simulate_sweep(analysis::load_device(analysis::default_device_path()), vision::load_default_sim_rig(),
                                     spec);
}

}  // namespace

TEST(EncoderReadersFuzz, RunFile) {
  const fs::path p = fuzz_file("run.csv");
  const std::string seed = calibration::encoder_run_to_csv(small_sweep().run);
  ASSERT_NO_THROW(calibration::parse_encoder_run(seed, "run.csv"));
  const auto t = fz::run_file(p, seed, fz::Syntax::yaml, 1500, 7, [&] { calibration::load_encoder_run(p); });
  t.print("encoder run");
  fz::expect_non_files_refused(p, [&] { calibration::load_encoder_run(p); });
  EXPECT_GT(t.refused, t.inputs / 4);
}

TEST(EncoderReadersFuzz, CalibrationFile) {
  const fs::path p = fuzz_file("calibration.json");
  const std::string seed = calibration::to_json(small_sweep().true_calibration).dump(2);
  const auto t = fz::run_file(p, seed, fz::Syntax::json, 1500, 8, [&] { calibration::load_encoder_calibration(p); });
  t.print("encoder calibration");
  fz::expect_non_files_refused(p, [&] { calibration::load_encoder_calibration(p); });
  EXPECT_GT(t.refused, t.inputs / 4);
}
