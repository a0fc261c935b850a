// The cases listed in issue 8, each as it was reported: a crash, runs that exited 0 with wrong numbers, inputs
// overwritten, surprising messages and dialects. Each must now give exit 1 or 2 and one sentence, or (where the
// run is legitimate) finite, honest numbers.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <thread>

#include "cli_util.hpp"
#include "stiffscope/analysis/diagnosis.hpp"
#include "stiffscope/analysis/hiphad.hpp"
#include "stiffscope/analysis/twin.hpp"

namespace fs = std::filesystem;
using nlohmann::json;
using stiffscope_test::CliRun;
using stiffscope_test::slurp;

namespace {

const std::string kSrc = STIFFSCOPE_SOURCE_DIR;
const std::string kThesisCsv = std::string(STIFFSCOPE_SHARED_DIR) + "/data/thesis/measured_extremes.csv";

class Issue8 : public ::testing::Test {
 protected:
  static fs::path dir;
  static void SetUpTestSuite() {
    dir = stiffscope_test::scratch_dir("stiffscope_issue8");
    fs::remove_all(dir);
    fs::create_directories(dir / "cap");
    std::ofstream(dir / "small.yaml") << "{name: small, series: [{nodes: [[200, 200, 200], [240, 200, 200], [200, 240, 200], "
                                         "[200, 200, 240], [240, 240, 240], [220, 220, 220]], directions: [+u1, +u2, -u3], loads_n: [6.867]}]}\n";
    ASSERT_EQ(run({"simulate", "--plan", p("small.yaml"), "--effects", "realistic", "--json", p("c.json")}).code, 0);
  }
  static void TearDownTestSuite() { fs::remove_all(dir); }
  static std::string p(const std::string& n) { return (dir / n).string(); }
  static CliRun run(const std::vector<std::string>& args) { return stiffscope_test::run_in_fork(args, dir / "cap"); }
  // exit `code`, one line naming `word`
  static void expect_refused(const std::vector<std::string>& args, int code, const std::string& word) {
    const CliRun r = run(args);
    std::string cmd;
    for (const auto& a : args) cmd += a + " ";
    EXPECT_EQ(r.signal, 0) << cmd;
    EXPECT_EQ(r.code, code) << cmd << ": " << r.err;
    EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << cmd << ": " << r.err;
    EXPECT_NE(r.err.find(word), std::string::npos) << cmd << ": " << r.err;
    EXPECT_EQ(r.out, "") << cmd;
  }
};
fs::path Issue8::dir;

TEST_F(Issue8, AnEmptyOrRepeatedCandidateListIsRefusedNotACrash) {
  expect_refused({"identify", "--measured", p("c.json"), "--candidates", ""}, 2, "--candidates");
  expect_refused({"identify", "--measured", p("c.json"), "--candidates", "j1_rz_all,j1_rz_all"}, 2, "twice");
  // and by the library itself, not only by the app
  using namespace stiffscope::analysis;
  const DeviceModel m = load_device(default_device_path());
  const Campaign c = load_campaign(p("c.json"), m);
  const DiagnosisContext ctx{ModelKind::Vjm, &m, m.joint_set("thesis"), &c};
  EXPECT_THROW(audit_identifiability(ctx, {}), std::invalid_argument);
  EXPECT_THROW(fit_candidates(ctx, {}), std::invalid_argument);
  const int j1 = find_candidate("j1_rz_all");
  EXPECT_THROW(fit_candidates(ctx, {j1, j1}), std::invalid_argument);
  EXPECT_THROW(audit_identifiability(ctx, {j1, 999}), std::invalid_argument);
  DiagnoseOptions o;
  o.library = {j1, j1};
  EXPECT_THROW(diagnose(ctx, o), std::invalid_argument);
  EXPECT_THROW(design_plan(ModelKind::Vjm, m, m.joint_set("thesis"), load_plan(p("small.yaml"), m), {j1, j1}), std::invalid_argument);
}

TEST_F(Issue8, ForcesThatAreNotPositiveAreRefusedNotTakenAsNotGiven) {
  for (const std::string f : {"0", "-5", "nan", "inf"}) expect_refused({"predict", "--force-n", f}, 2, "--force-n");
  // given: used; not given: the device file's 6.867 N
  const CliRun a = run({"predict", "--node", "220,220,220", "--force-n", "10", "--json", p("f10.json")});
  const CliRun b = run({"predict", "--node", "220,220,220", "--json", p("fdef.json")});
  ASSERT_EQ(a.code, 0);
  ASSERT_EQ(b.code, 0);
  EXPECT_EQ(json::parse(slurp(p("f10.json")))["force_n"], 10.0);
  EXPECT_EQ(json::parse(slurp(p("fdef.json")))["force_n"], 6.867);
}

TEST_F(Issue8, ThesisSigmaOfOneMillimetreIsASigmaNotUnknown) {
  // σ >= 1 mm used to mean "unknown": every component left out, RMSEs of nan, "Explained" on nothing
  const CliRun r = run({"diagnose", "--thesis-extremes", kThesisCsv, "--sigma-mm", "1", "--no-design", "--json", p("t1.json")});
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_EQ(r.out.find("nan"), std::string::npos) << r.out;
  const json d = json::parse(slurp(p("t1.json")));
  EXPECT_NEAR(d["noise_floor_mm"]["from_covariances"].get<double>(), 1.0, 1e-9) << d["noise_floor_mm"];
  for (const auto& x : d["rmse_nominal_per_axis_mm"]) EXPECT_GT(x.get<double>(), 0.5);
  // 11 along-load values, 2.1 mm from the model: at sigma 1 mm that is a gap, and the held-out RMSE is finite
  EXPECT_TRUE(std::isfinite(d["heldout"]["rmse_before_mm"].get<double>()));
  EXPECT_GT(d["heldout"]["rmse_before_mm"].get<double>(), 1.5);
}

TEST_F(Issue8, NoVerdictRestsOnParametersTheDataCannotDetermine) {
  // --sigma-mm 0.2 --no-cv used to select camera_scale, base_rotation and gravity_backlash_j1_leg2 with every sigma
  // infinite (11 along-load values cannot determine them together) and call that "Explained"; these candidates
  // reproduce it
  const CliRun r = run({"diagnose", "--thesis-extremes", kThesisCsv, "--sigma-mm", "0.2", "--no-cv", "--no-design", "--candidates",
                        "camera_scale,base_rotation,gravity_backlash_j1_leg2,j5_tilt_all", "--json", p("t2.json")});
  ASSERT_EQ(r.code, 0) << r.err;
  const json d = json::parse(slurp(p("t2.json")));
  ASSERT_GT(d["fit"]["effects"].size(), 0u);
  for (const auto& e : d["fit"]["effects"])
    for (const auto& q : e["params"]) EXPECT_TRUE(q["sigma"].is_number()) << e["name"] << ": " << q.dump();
}

TEST_F(Issue8, RenderRefusesNonFiniteAndNegativeImagingValues) {
  expect_refused({"render", "--out", p("r1"), "--k1", "nan"}, 2, "--k1");
  expect_refused({"render", "--out", p("r2"), "--read-noise-dn", "-3"}, 2, "DN");
  EXPECT_FALSE(fs::exists(p("r1")) || fs::exists(p("r2")));
}

TEST_F(Issue8, SeedsDoNotWrapAndThreadsKeepTheirLimit) {
  expect_refused({"simulate", "--plan", "thesis", "--seed", "-1", "--json", p("s.json")}, 2, "--seed");
  expect_refused({"blindtest", "--threads", std::to_string(std::thread::hardware_concurrency() + 1)}, 2, "--threads");
  expect_refused({"blindtest", "--sigma-mm", "-1"}, 2, "--sigma-mm must be greater than 0 mm");
  EXPECT_FALSE(fs::exists(p("s.json")));
}

TEST_F(Issue8, AnOutputOverAnInputIsRefusedAndTheInputKept) {
  const std::string before = slurp(p("c.json"));
  expect_refused({"diagnose", "--measured", p("c.json"), "--json", p("c.json")}, 1, "is the input");
  expect_refused({"diagnose", "--measured", p("c.json"), "--report", p("c.json")}, 1, "is the input");
  expect_refused({"identify", "--measured", p("c.json"), "--json", p("./c.json")}, 1, "is the input");
  EXPECT_EQ(slurp(p("c.json")), before);
  // a named plan is an input too: its file in config/plans is never overwritten
  const std::string plan = kSrc + "/config/plans/thesis.yaml", keep = slurp(plan);
  expect_refused({"simulate", "--plan", "thesis", "--json", plan}, 1, "is the input");
  expect_refused({"predict", "--device", kSrc + "/config/hiphad.yaml", "--json", kSrc + "/config/hiphad.yaml"}, 1, "is the input");
  if (slurp(plan) != keep) std::ofstream(plan) << keep;  // restore before failing
  EXPECT_EQ(slurp(plan), keep);
  // detect's image
  ASSERT_EQ(run({"render", "--out", p("frames")}).code, 0);
  const std::string img = p("frames/image_000.png"), bytes = slurp(img);
  expect_refused({"detect", img, "--json", img}, 1, "is the input");
  EXPECT_EQ(slurp(img), bytes);
}

TEST_F(Issue8, NoFolderIsCreatedThatWasNotAskedFor) {
  expect_refused({"diagnose", "--measured", p("c.json"), "--report", p("no_such_dir/r.html")}, 1, "does not exist");
  EXPECT_FALSE(fs::exists(p("no_such_dir")));
  expect_refused({"diagnose", "--measured", p("c.json"), "--report", "/stiffscope_no_such_dir/r.html"}, 1, "/stiffscope_no_such_dir");
  EXPECT_FALSE(fs::exists("/stiffscope_no_such_dir"));
  expect_refused({"demo", "--out", p("a/b/c")}, 1, "does not exist");
  EXPECT_FALSE(fs::exists(p("a")));
}

TEST_F(Issue8, FilesThatAreFoldersOrMissingSaySoAndNameThePath) {
  expect_refused({"diagnose", "--measured", p("cap")}, 1, p("cap") + " (--measured) is a folder");
  expect_refused({"design", "--plan", p("missing.yaml")}, 1, p("missing.yaml") + " (--plan) does not exist");
  expect_refused({"simulate", "--plan", "thesis", "--json", p("cap")}, 1, "--json " + p("cap") + " is a folder");
}

TEST_F(Issue8, ModelChoicesListOnlyWhatTheCommandTakes) {
  const CliRun r = run({"simulate", "--plan", "thesis", "--json", p("m.json"), "--model", "foo"});
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("vjm|sma,"), std::string::npos) << r.err;
  EXPECT_EQ(r.err.find("vjm-thesis"), std::string::npos) << r.err;
}

TEST_F(Issue8, OldDialectsPointToTheOneVocabulary) {
  expect_refused({"identify", "--measured", p("c.json"), "--effects", "j1_rz_all"}, 2, "--candidates");
  expect_refused({"diagnose", "--measured", p("c.json"), "--library", "j1_rz_all"}, 2, "--library is now called --candidates");
  expect_refused({"design", "--plan", "thesis", "--noise-sigma-mm", "0.01"}, 2, "--sigma-mm");
  expect_refused({"diagnose", "--thesis-extremes", kThesisCsv, "--thesis-sigma-mm", "0.1"}, 2, "--sigma-mm");
  expect_refused({"diagnose", "--measured", p("c.json"), "--sigma-mm", "0.1"}, 2, "--thesis-extremes");
}

TEST_F(Issue8, NamedPlansAndEffectSetsWorkInEveryCommandThatTakesThem) {
  // Each command is stopped right after parsing by an output that is a folder: if the name had not resolved, the
  // error would be about --plan (exit 2) instead.
  for (const std::vector<std::string>& args : {std::vector<std::string>{"simulate", "--plan", "thesis", "--effects", "realistic", "--json"},
                                              {"design", "--plan", "thesis", "--json"},
                                              {"blindtest", "--plan", "hysteresis", "--json"},
                                              {"demo", "--plan", "extended", "--effects", "fixture", "--out"}}) {
    auto a = args;
    a.push_back(args[0] == "demo" ? p("c.json") : p("cap"));
    const CliRun r = run(a);
    EXPECT_EQ(r.code, 1) << args[0] << ": " << r.err;
    EXPECT_EQ(r.err.find("--plan"), std::string::npos) << r.err;
    EXPECT_EQ(r.err.find("--effects"), std::string::npos) << r.err;
  }
  const CliRun ok = run({"simulate", "--plan", "thesis", "--effects", "none", "--json", p("named.json")});
  ASSERT_EQ(ok.code, 0) << ok.err;
  EXPECT_EQ(json::parse(slurp(p("named.json")))["measurements"].size(), 84u);
}

TEST_F(Issue8, JsonToStdoutIsTheOnlyThingOnStdout) {
  const CliRun r = run({"predict", "--node", "220,220,220", "--json", "-"});
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_NO_THROW(json::parse(r.out)) << r.out;  // the table is not mixed in
  const CliRun t = run({"predict", "--node", "220,220,220", "--json", p("x.json")});
  EXPECT_NE(t.out.find("displacement along the load"), std::string::npos);  // the summary when stdout is free
}

}  // namespace
