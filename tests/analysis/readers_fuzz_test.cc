// Mutation fuzzing of analysis's readers (campaign JSON, plan, effects and device YAML): thousands of broken variants
// of a valid file each; no crash, no hang, and every refusal is one sentence naming the file (common/fuzz.hpp).
#include <gtest/gtest.h>
#include <unistd.h>

#include "common/fuzz.hpp"
#include "fixtures.hpp"
#include "stiffscope/analysis/campaign.hpp"
#include "stiffscope/analysis/twin.hpp"

namespace an = stiffscope::analysis;
namespace fz = stiffscope::test::fuzz;
namespace fs = std::filesystem;
using stiffscope_test::dev;

namespace {

fs::path fuzz_file(const std::string& name) {
  return fs::temp_directory_path() / ("stiffscope_fuzz_" + std::to_string(::getpid()) + "_" + name);
}

std::string read(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(in), {});
}

}  // namespace

TEST(ReadersFuzz, Campaign) {
  an::Campaign c = stiffscope_test::sim(an::Effects{}, "thesis", 3);
  c.measurements.resize(8);
  c.cross_covariances.clear();
  std::set<std::string> dirs;
  for (const auto& m : c.measurements) dirs.insert(m.direction);
  c.directions.assign(dirs.begin(), dirs.end());
  const std::string seed = an::campaign_to_json(c);
  const fs::path p = fuzz_file("campaign.json");
  ASSERT_NO_THROW(an::parse_campaign(seed, p.string(), dev()));
  const auto t = fz::run_file(p, seed, fz::Syntax::json, 2000, 1, [&] { an::load_campaign(p.string(), dev()); });
  t.print("campaign");
  fz::expect_non_files_refused(p, [&] { an::load_campaign(p.string(), dev()); });
  EXPECT_GT(t.refused, t.inputs / 2);
}

TEST(ReadersFuzz, Plan) {
  const fs::path p = fuzz_file("plan.yaml");
  const std::string seed = read(stiffscope_test::plan_path("hysteresis"));
  const auto t = fz::run_file(p, seed, fz::Syntax::yaml, 1500, 2, [&] { an::load_plan(p.string(), dev()); });
  t.print("plan");
  fz::expect_non_files_refused(p, [&] { an::load_plan(p.string(), dev()); });
  EXPECT_GT(t.refused, t.inputs / 4);
}

TEST(ReadersFuzz, Effects) {
  const fs::path p = fuzz_file("effects.yaml");
  const std::string seed = read(std::string(STIFFSCOPE_SOURCE_DIR) + "/config/effects/realistic.yaml");
  const auto t = fz::run_file(p, seed, fz::Syntax::yaml, 1500, 3, [&] { an::load_effects(p.string()); });
  t.print("effects");
  fz::expect_non_files_refused(p, [&] { an::load_effects(p.string()); }, /*empty_is_valid=*/true);
  EXPECT_GT(t.refused, t.inputs / 4);
}

TEST(ReadersFuzz, Device) {
  const fs::path p = fuzz_file("device.yaml");
  const std::string seed = read(an::default_device_path());
  const auto t = fz::run_file(p, seed, fz::Syntax::yaml, 1500, 4, [&] { an::load_device(p.string()); });
  t.print("device");
  fz::expect_non_files_refused(p, [&] { an::load_device(p.string()); });
  EXPECT_GT(t.refused, t.inputs / 4);
}
