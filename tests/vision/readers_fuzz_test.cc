// Mutation fuzzing of vision's readers (the target file and the rig file): no crash, no hang, and every refusal is one
// sentence naming the file (common/fuzz.hpp).
#include <gtest/gtest.h>
#include <unistd.h>

#include "common/fuzz.hpp"
#include "stiffscope/vision/rig.hpp"
#include "stiffscope/vision/target.hpp"

namespace fz = stiffscope::test::fuzz;
namespace fs = std::filesystem;
namespace vi = stiffscope::vision;

namespace {

fs::path fuzz_file(const std::string& name) {
  return fs::temp_directory_path() / ("stiffscope_fuzz_" + std::to_string(::getpid()) + "_" + name);
}

std::string config(const std::string& name) {
  std::ifstream in(std::string(STIFFSCOPE_SOURCE_DIR) + "/config/" + name, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(in), {});
}

}  // namespace

TEST(VisionReadersFuzz, Target) {
  const fs::path p = fuzz_file("target.yaml");
  const std::string seed = config("four_circle.yaml");
  const auto t = fz::run_file(p, seed, fz::Syntax::yaml, 1500, 5, [&] { vi::load_target(p); });
  t.print("target");
  fz::expect_non_files_refused(p, [&] { vi::load_target(p); });
  EXPECT_GT(t.refused, t.inputs / 4);
}

TEST(VisionReadersFuzz, Rig) {
  const fs::path p = fuzz_file("rig.yaml");
  const std::string seed = config("rig_sim.yaml");
  ASSERT_NO_THROW(vi::parse_rig(seed, "rig_sim.yaml"));
  const auto t = fz::run_file(p, seed, fz::Syntax::yaml, 1500, 6, [&] { vi::load_rig(p); });
  t.print("rig");
  fz::expect_non_files_refused(p, [&] { vi::load_rig(p); });
  EXPECT_GT(t.refused, t.inputs / 4);
}
