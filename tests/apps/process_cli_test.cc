// stiffscope simulate --session and stiffscope process, run as a user would: a small session of the twin's images is
// processed into a campaign; bad input gets one sentence naming the capture and the field, and nothing is written.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>

#include "cli_util.hpp"

namespace {

namespace fs = std::filesystem;
using stiffscope_test::run_stiffscope;
using stiffscope_test::scratch_dir;
using stiffscope_test::slurp;

std::string src(const std::string& rel) { return std::string(STIFFSCOPE_SOURCE_DIR) + "/" + rel; }

int lines(const std::string& s) {
  int n = 0;
  for (char c : s) n += c == '\n';
  return n;
}

// One small session for the whole test process (simulated through the command line).
struct Small {
  fs::path dir = scratch_dir("stiffscope_process_cli");
  fs::path session = dir / "session", truth = dir / "truth";
  Small() {
    fs::remove_all(dir);
    fs::create_directories(dir);
    std::ofstream(dir / "plan.yaml") << "name: small\nseries:\n  - nodes: [[220, 220, 220]]\n    directions: [+u1, -u3]\n"
                                        "    loads_n: [6.867]\n";
    const auto r = run_stiffscope("simulate --plan " + (dir / "plan.yaml").string() + " --effects " +
                                      src("config/effects/realistic.yaml") + " --seed 2 --session " + session.string() +
                                      " --truth-out " + truth.string() + " --threads 2",
                                  dir / "sim");
    EXPECT_EQ(r.code, 0) << r.err;
  }
};
const Small& small() {
  static Small s;
  return s;
}

TEST(ProcessCli, ASimulatedSessionBecomesACampaignAgainstItsTruth) {
  const Small& s = small();
  const fs::path out = s.dir / "campaign.json";
  const auto r = run_stiffscope("process --session " + s.session.string() + " --json " + out.string() + " --threads 2", s.dir / "p");
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_NE(r.out.find("processed 4 captures"), std::string::npos) << r.out;
  const auto c = nlohmann::json::parse(slurp(out));
  const auto t = nlohmann::json::parse(slurp(s.truth / "campaign.json"));
  EXPECT_EQ(c["format"], "stiffscope-campaign-2");
  EXPECT_EQ(c["provenance"]["produced_by"], "process");
  EXPECT_FALSE(c["provenance"].contains("session_rig_sha256"));
  ASSERT_EQ(c["measurements"].size(), 2u);
  for (size_t i = 0; i < 2; ++i) {
    EXPECT_EQ(c["measurements"][i]["capture_index"], t["measurements"][i]["capture_index"]);
    for (int a = 0; a < 3; ++a)
      EXPECT_NEAR(c["measurements"][i]["displacement_mm"][a].get<double>(), t["measurements"][i]["displacement_mm"][a].get<double>(), 0.006);
    EXPECT_EQ(c["measurements"][i]["covariance_mm_mrad"].size(), 36u);
  }
}

TEST(ProcessCli, AnotherRigIsAllowedAndSaidSo) {
  const Small& s = small();
  // The same cameras, a slightly different calibration (a reprocessing with a better one).
  std::string rig = slurp(src("config/rig_sim.yaml"));
  const std::string from = "fx_px: 3632.8", to = "fx_px: 3632.9";
  ASSERT_NE(rig.find(from), std::string::npos);
  rig.replace(rig.find(from), from.size(), to);
  std::ofstream(s.dir / "better_rig.yaml") << rig;
  const fs::path out = s.dir / "campaign_better.json";
  const auto r = run_stiffscope("process --session " + s.session.string() + " --rig " + (s.dir / "better_rig.yaml").string() +
                                    " --json " + out.string(),
                                s.dir / "p2");
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_NE(r.out.find("is not the one the session recorded"), std::string::npos) << r.out;
  const auto c = nlohmann::json::parse(slurp(out));
  EXPECT_EQ(c["provenance"]["rig"], "better_rig.yaml");
  EXPECT_EQ(c["provenance"]["session_rig_sha256"].get<std::string>().size(), 64u);
  EXPECT_NE(c["provenance"]["session_rig_sha256"], c["provenance"]["rig_sha256"]);
}

TEST(ProcessCli, BadInputIsOneSentenceNamingCaptureAndFieldAndNothingIsWritten) {
  const Small& s = small();
  struct Case {
    std::string name, args;
    int code;
    std::vector<std::string> says;
  };
  // A copy of the session with one flipped byte in capture 3's right image.
  const fs::path broken = s.dir / "broken";
  fs::remove_all(broken);
  fs::copy(s.session, broken, fs::copy_options::recursive);
  {
    std::fstream f(broken / "captures/00003/cam1.png", std::ios::in | std::ios::out | std::ios::binary);
    f.seekp(5000);
    char c = 0;
    f.read(&c, 1);
    f.seekp(5000);
    c = static_cast<char>(c ^ 0x40);
    f.write(&c, 1);
  }
  // A rig whose cameras are 1280 x 1024.
  std::string rig = slurp(src("config/rig_sim.yaml"));
  for (size_t at = rig.find("[1600, 1200]"); at != std::string::npos; at = rig.find("[1600, 1200]")) rig.replace(at, 12, "[1280, 1024]");
  std::ofstream(s.dir / "small_rig.yaml") << rig;
  const fs::path out = s.dir / "never.json";
  const std::vector<Case> cases = {
      {"a session that does not validate", "process --session " + broken.string() + " --json " + out.string(), 1,
       {"captures/00003", "cameras[1]"}},
      {"a rig whose image sizes differ", "process --session " + s.session.string() + " --rig " + (s.dir / "small_rig.yaml").string() + " --json " + out.string(), 1,
       {"captures/00000/capture.json", "cameras[0]", "1600 x 1200", "1280 x 1024"}},
      {"--json inside the session", "process --session " + s.session.string() + " --json " + (s.session / "campaign.json").string(), 1,
       {"--json", "inside the session folder"}},
      {"--json inside the session through ..", "process --session " + s.session.string() + " --json " + (s.session / "captures" / ".." / "c.json").string(), 1,
       {"--json", "inside the session folder"}},
      {"no session", "process --session " + (s.dir / "nothing").string() + " --json " + out.string(), 1, {"nothing", "no such session folder"}},
  };
  for (const Case& c : cases) {
    const auto r = run_stiffscope(c.args, s.dir / "bad");
    EXPECT_EQ(r.code, c.code) << c.name << ": " << r.err;
    EXPECT_EQ(lines(r.err), 1) << c.name << ": " << r.err;
    for (const std::string& w : c.says) EXPECT_NE(r.err.find(w), std::string::npos) << c.name << ": " << r.err;
    EXPECT_FALSE(fs::exists(out)) << c.name;
  }
  EXPECT_FALSE(fs::exists(s.session / "campaign.json"));
  EXPECT_FALSE(fs::exists(s.session / "c.json"));
}

}  // namespace
