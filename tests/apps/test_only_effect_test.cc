// A test-only effect added as one file (tests/common/hook_hinge_effect.hpp) plus one registration line
// (tests/apps/helpers/stiffscope_with_hook.cc): the effects file reads its field with its range check, `simulate`
// moves the twin by it, `diagnose` finds it with its value, `--device-out` says it cannot hold it, and `blindtest`'s
// diagnosing child (the same executable) knows it. The shipped binary refuses the field, so it is the registration
// that adds it. (The blind test's truth draw of the effect: TestOnlyEffect.* in tests/analysis.)
#include <gtest/gtest.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <string>
#include <sys/wait.h>

#include "cli_util.hpp"

namespace fs = std::filesystem;
using nlohmann::json;

namespace {

const fs::path kHookDir = stiffscope_test::scratch_dir("stiffscope_hook_effect");
const std::string kHookSrc = STIFFSCOPE_SOURCE_DIR;
std::string hp(const std::string& name) { return (kHookDir / name).string(); }

stiffscope_test::CliRun run_with(const std::string& binary, const std::string& args) {
  fs::create_directories(kHookDir);
  const std::string cmd = std::string(STIFFSCOPE_BIN_DIR) + "/" + binary + " " + args + " >" + hp("out.txt") + " 2>" + hp("err.txt");
  const int rc = std::system(cmd.c_str());
  return {WIFEXITED(rc) ? WEXITSTATUS(rc) : -1, stiffscope_test::slurp(hp("out.txt")), stiffscope_test::slurp(hp("err.txt"))};
}

}  // namespace

TEST(TestOnlyEffect, SimulateDiagnoseDeviceOutAndBlindtestHandleIt) {
  fs::remove_all(kHookDir);
  fs::create_directories(kHookDir);
  std::ofstream(hp("hook.yaml")) << "hook_hinge_um_per_n: 10\nnoise_sigma_mm: 0.01\n";
  std::ofstream(hp("too_big.yaml")) << "hook_hinge_um_per_n: 5000\n";
  const std::string plan = " --plan " + kHookSrc + "/config/plans/extended.yaml --seed 12";
  // the shipped binary does not know the field
  const auto shipped = run_with("stiffscope", "simulate --effects " + hp("hook.yaml") + plan + " --json " + hp("x.json"));
  EXPECT_NE(shipped.code, 0);
  EXPECT_NE(shipped.err.find("'hook_hinge_um_per_n' is not a known effect"), std::string::npos) << shipped.err;
  EXPECT_FALSE(fs::exists(hp("x.json")));
  // the effect's own range check, one sentence naming the file and field
  const auto big = run_with("stiffscope_with_hook", "simulate --effects " + hp("too_big.yaml") + plan + " --json " + hp("x.json"));
  EXPECT_NE(big.code, 0);
  EXPECT_NE(big.err.find(hp("too_big.yaml") + ": field 'hook_hinge_um_per_n' must be within -1000..1000 um/N"), std::string::npos) << big.err;
  // simulate with it; the nominal campaign of the same seed differs by k F_z along u1 only
  ASSERT_EQ(run_with("stiffscope_with_hook", "simulate --effects " + hp("hook.yaml") + plan + " --json " + hp("m.json")).code, 0);
  std::ofstream(hp("none.yaml")) << "noise_sigma_mm: 0.01\n";
  ASSERT_EQ(run_with("stiffscope_with_hook", "simulate --effects " + hp("none.yaml") + plan + " --json " + hp("n.json")).code, 0);
  const json m = json::parse(stiffscope_test::slurp(hp("m.json"))), n = json::parse(stiffscope_test::slurp(hp("n.json")));
  ASSERT_EQ(m["measurements"].size(), n["measurements"].size());
  for (size_t i = 0; i < m["measurements"].size(); ++i) {
    const json& a = m["measurements"][i];
    const double fz_n = a["load_n"][2].get<double>();
    EXPECT_NEAR(a["displacement_mm"][0].get<double>() - n["measurements"][i]["displacement_mm"][0].get<double>(), 10e-3 * fz_n, 1e-9) << i;
    EXPECT_NEAR(a["displacement_mm"][1].get<double>(), n["measurements"][i]["displacement_mm"][1].get<double>(), 1e-12) << i;
  }
  // diagnose finds it, with its value, and --device-out leaves it out, saying so
  const auto d = run_with("stiffscope_with_hook", "diagnose --measured " + hp("m.json") + " --json " + hp("d.json") + " --device-out " + hp("dev.yaml"));
  ASSERT_EQ(d.code, 0) << d.err;
  const json dj = json::parse(stiffscope_test::slurp(hp("d.json")));
  ASSERT_EQ(dj["fit"]["effects"].size(), 1u) << dj["verdict"]["text"];
  EXPECT_EQ(dj["fit"]["effects"][0]["name"], "hook_hinge");
  const json& k = dj["fit"]["effects"][0]["params"][0];
  EXPECT_NEAR(k["value"].get<double>(), 10.0, 4 * k["sigma"].get<double>());
  EXPECT_TRUE(dj["explained"].get<bool>());
  const std::string dev = stiffscope_test::slurp(hp("dev.yaml"));
  EXPECT_NE(dev.find("left out: hook_hinge"), std::string::npos) << dev.substr(0, 400);
  // blindtest: its diagnosing child is this executable, which reads the effect's candidate in every trial
  const auto b = run_with("stiffscope_with_hook", "blindtest --trials 3 --seed 7 --plan " + kHookSrc + "/config/plans/extended.yaml --threads 2 --json " + hp("b.json"));
  ASSERT_EQ(b.code, 0) << b.err;
  const json bj = json::parse(stiffscope_test::slurp(hp("b.json")));
  EXPECT_EQ(bj["records"].size(), 3u);
}
