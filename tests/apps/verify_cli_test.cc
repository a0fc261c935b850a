// CLI tests of `stiffscope verify` on the twin: the true rig passes and its record goes into a session folder before
// the session is recorded there (simulate --session, the one session writer), `process` carries it into the campaign's
// provenance, and a second record is refused; a rig file whose baseline is 0.1 % long fails with exit 1 and the cause
// in one sentence on stderr. The physics of the causes is held by tests/calibration/verify_test.cc.
#include <gtest/gtest.h>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <regex>

#include "cli_util.hpp"

namespace fs = std::filesystem;
using nlohmann::json;

namespace {
const fs::path kDir = stiffscope_test::scratch_dir("stiffscope_verify_cli");
const std::string kRig = std::string(STIFFSCOPE_SOURCE_DIR) + "/config/rig_sim.yaml";

stiffscope_test::CliRun run(const std::string& args) { return stiffscope_test::run_stiffscope(args, kDir); }
std::string p(const std::string& name) { return (kDir / name).string(); }

TEST(VerifyCli, TheTrueRigPassesAndItsRecordGoesIntoTheSessionThatProcessCarries) {
  fs::remove_all(kDir);
  fs::create_directories(kDir);
  const auto r = run("verify --rig " + kRig + " --threads 2 --json " + p("v.json") + " --report " + p("v.html") + " --session " + p("s"));
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_NE(r.out.find("PASS"), std::string::npos) << r.out;
  const json j = json::parse(stiffscope_test::slurp(p("v.json")));
  EXPECT_EQ(j["format"], "stiffscope-verify-1");
  EXPECT_TRUE(j["pass"].get<bool>());
  EXPECT_EQ(j["moves"].size(), 21u);
  EXPECT_EQ(stiffscope_test::slurp(p("s/verify/verify.json")), stiffscope_test::slurp(p("v.json")));
  const std::string html = stiffscope_test::slurp(p("v.html"));
  EXPECT_NE(html.find("<svg"), std::string::npos);
  EXPECT_NE(html.find("Length measurement error of each move"), std::string::npos);
  // Never over a record, never into a recorded session.
  const auto again = run("verify --rig " + kRig + " --threads 2 --session " + p("s"));
  EXPECT_EQ(again.code, 1);
  EXPECT_NE(again.err.find("already holds an acceptance test's record"), std::string::npos) << again.err;
  EXPECT_EQ(stiffscope_test::slurp(p("s/verify/verify.json")), stiffscope_test::slurp(p("v.json")));
  // The session is recorded in the folder that holds the record, and processing carries it.
  std::ofstream(p("plan1.yaml")) << "{name: one, series: [{nodes: [[220, 220, 220]], directions: [-u3], loads_n: [6.867]}]}\n";
  const auto sim = run("simulate --plan " + p("plan1.yaml") + " --session " + p("s") + " --threads 2");
  ASSERT_EQ(sim.code, 0) << sim.err;
  const auto proc = run("process --session " + p("s") + " --json " + p("c.json") + " --threads 2");
  ASSERT_EQ(proc.code, 0) << proc.err;
  const json c = json::parse(stiffscope_test::slurp(p("c.json")));
  const json& prov = c["provenance"]["processing"];
  EXPECT_EQ(prov["verify.pass"], "true") << c["provenance"].dump();
  EXPECT_EQ(prov["verify.sha256"].get<std::string>().size(), 64u);
  const auto late = run("verify --rig " + kRig + " --threads 2 --session " + p("s"));
  EXPECT_EQ(late.code, 1);
  EXPECT_NE(late.err.find("already holds a session"), std::string::npos) << late.err;
}

TEST(VerifyCli, ARigFileWhoseBaselineIsATenthOfAPercentLongFailsWithTheCauseInOneSentence) {
  fs::create_directories(kDir);
  // The right camera's translation 0.1 % longer: -275 mm -> -275.275 mm, 73.686 mm -> 73.760 mm.
  std::string text = stiffscope_test::slurp(kRig);
  text = std::regex_replace(text, std::regex("translation_mm: \\[-275, 0, 73.6860279185587\\]"), "translation_mm: [-275.275, 0, 73.7597139464772]");
  ASSERT_NE(text, stiffscope_test::slurp(kRig));
  std::ofstream(p("long.yaml")) << text;
  const auto r = run("verify --rig " + p("long.yaml") + " --threads 2 --json " + p("long.json"));
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.err.find("stereo scale"), std::string::npos) << r.err;
  EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
  const json j = json::parse(stiffscope_test::slurp(p("long.json")));
  EXPECT_FALSE(j["pass"].get<bool>());
  EXPECT_NEAR(j["figures"]["artefact_scale_ppm"]["value"].get<double>(), 1000, 30);
}

TEST(VerifyCli, TheLabsLimitsInTheRigFileAreUsedAndTheCommandLineWins) {
  fs::create_directories(kDir);
  // The baseline 0.1 % long again, with a lab's limits that allow it (maximum permissible errors, not 4 u).
  std::string text = std::regex_replace(stiffscope_test::slurp(kRig), std::regex("translation_mm: \\[-275, 0, 73.6860279185587\\]"),
                                        "translation_mm: [-275.275, 0, 73.7597139464772]");
  text += "verify:\n  max_length_error_um: 400\n  max_scale_error_ppm: 2000\n  max_rotation_mrad: 5\n  max_artefact_error_um: 60\n"
          "  max_direction_error_mrad: 1\n";
  std::ofstream(p("loose.yaml")) << text;
  const auto ok = run("verify --rig " + p("loose.yaml") + " --threads 2 --json " + p("loose.json"));
  EXPECT_EQ(ok.code, 0) << ok.err;
  const json j = json::parse(stiffscope_test::slurp(p("loose.json")));
  EXPECT_DOUBLE_EQ(j["figures"]["scale_error_ppm"]["limit"].get<double>(), 2000);
  const auto tight = run("verify --rig " + p("loose.yaml") + " --threads 2 --max-scale-error-ppm 300");
  EXPECT_EQ(tight.code, 1);
  EXPECT_NE(tight.err.find("stereo scale"), std::string::npos) << tight.err;
}

}  // namespace
