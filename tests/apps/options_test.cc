// apps/options: the shared vocabulary's parsers and file checks, in-process (one rule per test).
#include <gtest/gtest.h>
#include <sys/stat.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <limits>

#include "cli_util.hpp"
#include "options.hpp"
#include "stiffscope/analysis/diagnosis.hpp"

namespace fs = std::filesystem;
namespace app = stiffscope::app;

namespace {

// The message of the exception E that f() throws ("" if none).
template <class E, class F>
std::string message_of(F f) {
  try {
    f();
  } catch (const E& e) {
    return e.what();
  }
  return "";
}
template <class F>
std::string usage_error(F f) {
  return message_of<CLI::ValidationError>(f);
}
template <class F>
std::string run_error(F f) {
  return message_of<app::RunError>(f);
}

const app::RealRange kForce{0, 1e4, true, false, "N"};

TEST(Options, RealsAreFiniteInRangeAndTheMessageNamesOptionAndUnit) {
  EXPECT_DOUBLE_EQ(app::parse_real("6.867", "--force-n", kForce), 6.867);
  EXPECT_DOUBLE_EQ(app::parse_real("1e4", "--force-n", kForce), 1e4);  // closed end
  EXPECT_DOUBLE_EQ(app::parse_real("-2.5e-1", "--x", {-1, 1, false, false, ""}), -0.25);
  for (const char* bad : {"0", "-5", "nan", "NaN", "inf", "-inf", "1e999", "", " 1", "1 ", "0x10", "1,5", "abc", "10000.001", "1e4x"}) {
    const std::string e = usage_error([&] { app::parse_real(bad, "--force-n", kForce); });
    EXPECT_NE(e.find("--force-n"), std::string::npos) << bad << ": " << e;
    EXPECT_NE(e.find("N"), std::string::npos) << bad << ": " << e;
  }
  // the range in words, with the unit
  EXPECT_NE(usage_error([] { app::parse_real("-5", "--force-n", kForce); }).find("greater than 0 N and at most 10000 N"),
            std::string::npos);
}

TEST(Options, IntegersRefuseSignsFractionsAndOverflow) {
  EXPECT_EQ(app::parse_integer("0", "--trials", 0, 10), 0);
  EXPECT_EQ(app::parse_integer("-3", "--x", -5, 5), -3);
  for (const char* bad : {"-1", "1.5", "1e3", "", "+", "-", "11", "9223372036854775808", "99999999999999999999", "2-1", " 1"}) {
    const std::string e = usage_error([&] { app::parse_integer(bad, "--trials", 0, 10); });
    EXPECT_NE(e.find("--trials"), std::string::npos) << bad;
    EXPECT_NE(e.find("0 to 10"), std::string::npos) << bad;
  }
  // --seed is a uint64: the full range, and no wrap of -1 into 18446744073709551615
  CLI::App cli;
  std::uint64_t seed = 7;
  app::add_seed(cli, seed);
  cli.parse(std::vector<std::string>{"18446744073709551615", "--seed"});  // CLI11 takes them reversed
  EXPECT_EQ(seed, std::numeric_limits<std::uint64_t>::max());
  for (const std::string bad : {"-1", "18446744073709551616", "1.0", "-0"}) {
    CLI::App c2;
    app::add_seed(c2, seed);
    EXPECT_THROW(c2.parse(std::vector<std::string>{bad, "--seed"}), CLI::ValidationError) << bad;
  }
}

TEST(Options, AnOptionNotGivenHasNoValue) {
  CLI::App cli;
  std::optional<double> f;
  app::add_real(cli, "--force-n", f, kForce, "load");
  cli.parse(std::vector<std::string>{});
  EXPECT_FALSE(f.has_value());
  CLI::App c2;
  app::add_real(c2, "--force-n", f, kForce, "load");
  EXPECT_THROW(c2.parse(std::vector<std::string>{"0", "--force-n"}), CLI::ValidationError);  // 0 is refused, not "not given"
  EXPECT_FALSE(f.has_value());
}

TEST(Options, TriplesAreThreeFiniteNumbers) {
  const auto v = app::parse_triple("220,-1.5,3e2", "--node", "mm");
  EXPECT_EQ(v[1], -1.5);
  EXPECT_EQ(v[2], 300);
  for (const char* bad : {"220,220", "220,220,220,", "220,,220", "nan,1,1", "1,inf,1", "", "a,b,c", "1;2;3"})
    EXPECT_NE(usage_error([&] { app::parse_triple(bad, "--node", "mm"); }).find("--node"), std::string::npos) << bad;
}

TEST(Options, CandidateListsRefuseEmptyUnknownAndRepeatedNames) {
  const auto set = app::parse_candidates("j1_rz_all,clearance", "--candidates");
  ASSERT_EQ(set.size(), 2u);
  EXPECT_EQ(stiffscope::analysis::candidate_library()[set[1]].name, "clearance");
  for (const char* bad : {"", ",", "j1_rz_all,", ",j1_rz_all", "j1_rz_all,,clearance", "j1_rz_all,j1_rz_all", "nope"})
    EXPECT_NE(usage_error([&] { app::parse_candidates(bad, "--candidates"); }).find("--candidates"), std::string::npos) << bad;
  EXPECT_NE(usage_error([] { app::parse_candidates("nope", "--candidates"); }).find("stiffscope candidates"), std::string::npos);
}

TEST(Options, NamedPlansAndEffectsResolveInOnePlace) {
  EXPECT_EQ(app::resolve_named("thesis", "plans", "--plan"), std::string(STIFFSCOPE_SOURCE_DIR) + "/config/plans/thesis.yaml");
  EXPECT_EQ(app::resolve_named("realistic", "effects", "--effects"),
            std::string(STIFFSCOPE_SOURCE_DIR) + "/config/effects/realistic.yaml");
  EXPECT_EQ(app::resolve_named("my.yaml", "plans", "--plan"), "my.yaml");  // a file: has an extension or a '/'
  EXPECT_EQ(app::resolve_named("dir/plan", "plans", "--plan"), "dir/plan");
  const std::string e = usage_error([] { app::resolve_named("thesys", "plans", "--plan"); });
  EXPECT_NE(e.find("--plan"), std::string::npos) << e;
  EXPECT_NE(e.find("extended, hysteresis, thesis"), std::string::npos) << e;  // the known names
}

class OptionFiles : public ::testing::Test {
 protected:
  fs::path dir = stiffscope_test::scratch_dir("stiffscope_options_files");
  void SetUp() override {
    fs::remove_all(dir);
    fs::create_directories(dir / "folder");
    std::ofstream(dir / "in.json") << "{}";
    std::ofstream(dir / "empty.json");
  }
  void TearDown() override { fs::remove_all(dir); }
  std::string p(const std::string& n) const { return (dir / n).string(); }
};

TEST_F(OptionFiles, InputsMissingFolderEmptyOrUnreadableAreOneSentenceNamingThePath) {
  EXPECT_NO_THROW(app::check_input_file(p("in.json"), "campaign", "--measured"));
  const std::string missing = run_error([&] { app::check_input_file(p("nope.json"), "campaign", "--measured"); });
  EXPECT_NE(missing.find(p("nope.json") + " (--measured) does not exist"), std::string::npos) << missing;
  EXPECT_NE(run_error([&] { app::check_input_file(p("folder"), "campaign", "--measured"); }).find("is a folder, not a file"),
            std::string::npos);
  EXPECT_NE(run_error([&] { app::check_input_file(p("empty.json"), "campaign", "--measured"); }).find("is empty"),
            std::string::npos);
  fs::create_symlink(p("gone.json"), p("dangling.json"));
  EXPECT_NE(run_error([&] { app::check_input_file(p("dangling.json"), "campaign", "--measured"); }).find("broken symbolic link"),
            std::string::npos);
  // unreadable: a file the kernel refuses to read (as root, permissions do not stop reading)
  const std::string unreadable = ::geteuid() == 0 ? std::string("/proc/self/mem") : p("secret.json");
  if (::geteuid() != 0) {
    std::ofstream(unreadable) << "{}";
    ::chmod(unreadable.c_str(), 0);
  }
  const std::string e = run_error([&] { app::check_input_file(unreadable, "campaign", "--measured"); });
  EXPECT_NE(e.find(unreadable + " (--measured) cannot be read"), std::string::npos) << e;
}

TEST_F(OptionFiles, AnOutputIsNeverAnInputByAnyPath) {
  std::string in = p("in.json"), out;
  app::Files io;
  io.input("--measured", "campaign", [&] { return std::vector<std::string>{in}; });
  io.output_file("--json", [&] { return std::vector<std::string>{out}; }, true);
  fs::create_hard_link(p("in.json"), p("hard.json"));
  fs::create_symlink(p("in.json"), p("sym.json"));
  for (const std::string& same : {p("in.json"), p("folder/../in.json"), p("./in.json"), p("hard.json"), p("sym.json")}) {
    out = same;
    const std::string e = run_error([&] { io.check(); });
    EXPECT_NE(e.find("--json " + same + " is the input " + in + " (--measured)"), std::string::npos) << same << ": " << e;
  }
  out = p("new.json");
  EXPECT_NO_THROW(io.check());
  out = "-";
  EXPECT_NO_THROW(io.check());
  EXPECT_TRUE(io.stdout_taken());
}

TEST_F(OptionFiles, AnOutputNeedsAnExistingWritableFolderAndNothingIsCreated) {
  std::string out;
  app::Files io;
  io.output_file("--json", [&] { return std::vector<std::string>{out}; }, false);
  out = p("no_such/x.json");
  EXPECT_NE(run_error([&] { io.check(); }).find("the folder " + p("no_such") + " does not exist"), std::string::npos);
  EXPECT_FALSE(fs::exists(p("no_such")));
  out = "/proc/stiffscope_x.json";  // a folder nobody can create files in, root included
  EXPECT_NE(run_error([&] { io.check(); }).find("the folder /proc is not writable"), std::string::npos);
  out = p("folder");
  EXPECT_NE(run_error([&] { io.check(); }).find("is a folder; give a file name"), std::string::npos);
  out = "-";
  EXPECT_NE(run_error([&] { io.check(); }).find("cannot be standard output"), std::string::npos);
  const auto before = std::distance(fs::directory_iterator(dir), fs::directory_iterator{});
  out = p("ok.json");
  EXPECT_NO_THROW(io.check());  // the writability probe leaves nothing behind
  EXPECT_EQ(std::distance(fs::directory_iterator(dir), fs::directory_iterator{}), before);
}

TEST_F(OptionFiles, TwoOutputsCannotBeTheSameFileOrBothStdout) {
  std::string a = p("a.json"), b = p("./a.json");
  app::Files io;
  io.output_file("--json", [&] { return std::vector<std::string>{a}; }, true);
  io.output_file("--csv", [&] { return std::vector<std::string>{b}; }, true);
  EXPECT_NE(run_error([&] { io.check(); }).find("is also the output of --json"), std::string::npos);
  a = b = "-";
  EXPECT_NE(run_error([&] { io.check(); }).find("only one output can go to standard output"), std::string::npos);
}

TEST_F(OptionFiles, AnOutputFolderIsCreatedOneLevelOnly) {
  std::string out;
  app::Files io;
  io.output_dir("--out", [&] { return out; }, [] { return std::vector<std::string>{"report.html"}; });
  out = p("a/b");
  EXPECT_NE(run_error([&] { io.check(); }).find("the folder " + p("a") + " does not exist"), std::string::npos);
  out = p("in.json");
  EXPECT_NE(run_error([&] { io.check(); }).find("is a file, not a folder"), std::string::npos);
  out = p("new");
  EXPECT_NO_THROW(io.check());
  EXPECT_FALSE(fs::exists(p("new")));  // checking creates nothing
  app::make_output_dir(out, "--out");
  EXPECT_TRUE(fs::is_directory(p("new")));
  // a file the folder would receive may not be an input either
  std::string in = p("new/report.html");
  std::ofstream(in) << "x";
  io.input("--plan", "plan file", [&] { return std::vector<std::string>{in}; });
  EXPECT_NE(run_error([&] { io.check(); }).find("is the input"), std::string::npos);
}

}  // namespace
