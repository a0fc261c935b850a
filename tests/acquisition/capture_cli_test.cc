// `stiffscope capture` as the operator and the lab's scripts use it: kill -9 at random moments (the session always
// validates, resuming always completes it, no capture half-written or duplicated); a fake GigE camera process killed
// mid-session (capture stops within 10 s naming the camera, the captures before are intact, --resume completes it once
// the camera is back); bad input and faults, each one sentence.
#include <gtest/gtest.h>

#include <nlohmann/json.hpp>
#include <random>
#include <regex>

#include "gige_fixture.hpp"
#include "process_util.hpp"
#include "stiffscope/acquisition/capture_driver.hpp"
#include "stiffscope/analysis/hiphad.hpp"
#include "stiffscope/calibration/encoder.hpp"
#include "stiffscope/recordings/atomic_file.hpp"
#include "stiffscope/recordings/session.hpp"
#include "stiffscope/recordings/sha256.hpp"

using namespace stiffscope;
namespace fs = std::filesystem;
using CliClock = std::chrono::steady_clock;

namespace {

const std::string kSrc = STIFFSCOPE_SOURCE_DIR;
const std::string kBin = std::string(STIFFSCOPE_BIN_DIR) + "/stiffscope";
const std::string kPlan = kSrc + "/tests/acquisition/data/plan_kill.yaml";

double cli_since(CliClock::time_point t) { return std::chrono::duration<double>(CliClock::now() - t).count(); }

struct Scratch {
  fs::path dir;
  explicit Scratch(const std::string& name) : dir(fs::temp_directory_path() / ("stiffscope-capture-" + name + "-" + std::to_string(::getpid()))) {
    fs::remove_all(dir);
    fs::create_directories(dir);
  }
  ~Scratch() { fs::remove_all(dir); }
};

test::Child capture(const Scratch& s, const std::string& tag, std::vector<std::string> args, const std::vector<std::string>& env = {},
                    bool stdin_pipe = false) {
  args.insert(args.begin(), {kBin, "capture"});
  return test::Child(args, s.dir / (tag + ".out"), s.dir / (tag + ".err"), env, stdin_pipe);
}

// The plan's captures (what every complete session of it must hold, in order).
std::vector<recordings::CaptureState> plan_steps(const std::string& plan) {
  const analysis::DeviceModel d = analysis::load_device(analysis::default_device_path());
  analysis::Plan p = analysis::load_plan(plan, d);
  analysis::number_captures(p);
  return acquisition::capture_steps(p);
}

// The session holds exactly the plan's captures, each once, in order, and validates in full.
void expect_complete(const fs::path& dir, const std::vector<recordings::CaptureState>& steps) {
  ASSERT_NO_THROW(recordings::validate_session(dir));
  const recordings::SessionReader r = recordings::SessionReader::open(dir);
  ASSERT_EQ(r.captures().size(), steps.size());
  for (size_t k = 0; k < steps.size(); ++k) {
    const recordings::CaptureRecord& c = r.captures()[k];
    EXPECT_EQ(c.role, steps[k].role) << "capture " << k;
    EXPECT_EQ(c.node_mm, steps[k].node_mm) << "capture " << k;
    EXPECT_EQ(c.reference_capture, steps[k].reference_capture) << "capture " << k;
    EXPECT_EQ(c.plan_item, steps[k].plan_item) << "capture " << k;
  }
}

// The rig file of the simulated pair with the cameras made GigE cameras named by serial.
fs::path gige_rig(const Scratch& s, const std::string& left_serial, const std::string& right_serial, const std::string& left_ip = "") {
  std::string t = recordings::read_text_file(kSrc + "/config/rig_sim.yaml");
  const std::string sim = "connection: {kind: sim}";
  const auto a = t.find(sim);
  t.replace(a, sim.size(), "connection: {kind: gige, " + (left_ip.empty() ? "" : "ip: " + left_ip + ", ") + "serial: " + left_serial + "}");
  const auto b = t.find(sim);
  t.replace(b, sim.size(), "connection: {kind: gige, serial: " + right_serial + "}");
  const fs::path p = s.dir / "rig_gige.yaml";
  recordings::write_file_atomically(p, t);
  return p;
}

std::string netns_env(const test::GigENamespaces& ns) { return "STIFFSCOPE_GIGE_NETNS=" + ns[0] + "," + ns[1]; }

test::Child fake_camera(const Scratch& s, const std::string& netns, const std::string& serial, int camera, const std::string& tag) {
  return test::Child({std::string(STIFFSCOPE_BIN_DIR) + "/fake_camera_process", netns, serial, std::to_string(camera)}, s.dir / (tag + ".out"),
                     s.dir / (tag + ".err"));
}

}  // namespace

TEST(CaptureCli, KillNineAtRandomMomentsNeverLosesOrDuplicatesACapture) {
  Scratch s("kill");
  const auto steps = plan_steps(kPlan);
  const std::vector<std::string> args = {"--plan", kPlan, "--yes", "--averaging", "1", "--pixel-format", "Mono8"};
  // How long an uninterrupted session takes: the kills are spread over it.
  const fs::path full = s.dir / "full";
  auto t0 = CliClock::now();
  {
    auto a = args;
    a.insert(a.end(), {"--session", full.string()});
    test::Child c = capture(s, "full", a);
    ASSERT_EQ(c.wait(120), 0) << c.err();
  }
  const double full_s = cli_since(t0);
  expect_complete(full, steps);
  std::mt19937 rng(12345);
  int killed = 0, incomplete_seen = 0, no_session_seen = 0;
  // The number of kills must not depend on the machine's speed: kill times within 90 % of the uninterrupted run, and
  // trials until 20 kills (at most 60 trials).
  for (int trial = 0; killed < 20 && trial < 60; ++trial) {
    const fs::path dir = s.dir / ("t" + std::to_string(trial));
    auto a = args;
    a.insert(a.end(), {"--session", dir.string()});
    test::Child c = capture(s, "t", a);
    const double at = std::uniform_real_distribution<double>(0.0, 0.9 * full_s)(rng);
    if (c.wait(at) == test::Child::kRunning) {
      c.kill(SIGKILL);
      ++killed;
    }
    // Whatever the moment: a valid session, or one naming its one incomplete capture, or no session yet.
    try {
      recordings::SessionReader::open(dir, recordings::Check::images);
    } catch (const recordings::SessionError& e) {
      if (e.kind() == recordings::SessionError::Kind::incomplete) {
        ++incomplete_seen;
      } else {
        ASSERT_EQ(e.kind(), recordings::SessionError::Kind::not_a_session) << "trial " << trial << ": " << e.what();
        ++no_session_seen;
      }
    }
    // Resuming completes it, every capture once.
    auto r = args;
    r.insert(r.end(), {"--session", dir.string(), "--resume"});
    test::Child res = capture(s, "r", r);
    ASSERT_EQ(res.wait(120), 0) << "trial " << trial << ": " << res.err();
    expect_complete(dir, steps);
    fs::remove_all(dir);
  }
  EXPECT_GE(killed, 20) << "20 kills mid-session";
  std::printf("[ numbers  ] full session %.1f s; %d kills: %d left an incomplete capture, %d no session yet\n", full_s, killed, incomplete_seen,
              no_session_seen);
}

TEST(CaptureCli, ACameraProcessKilledMidSessionStopsCaptureAndResumeCompletesIt) {
  test::GigENamespaces ns(2, "d");
  ASSERT_TRUE(ns.ok()) << ns.error();
  Scratch s("dies");
  const auto steps = plan_steps(kPlan);
  test::Child left = fake_camera(s, ns[0], "FAKE-L", 0, "left"), right = fake_camera(s, ns[1], "FAKE-R", 1, "right");
  ASSERT_TRUE(left.wait_for_output("ready", 30)) << left.err();
  ASSERT_TRUE(right.wait_for_output("ready", 30)) << right.err();
  const fs::path rig = gige_rig(s, "FAKE-L", "FAKE-R");
  const fs::path dir = s.dir / "session";
  const std::vector<std::string> args = {"--plan", kPlan, "--rig", rig.string(), "--camera", "aravis", "--session", dir.string(), "--yes",
                                         "--averaging", "2", "--pixel-format", "Mono8"};
  test::Child c = capture(s, "c", args, {netns_env(ns)});
  ASSERT_TRUE(c.wait_for_output("capture 2/4 (loaded", 90)) << c.out() << c.err();
  // The right camera dies.
  right.kill(SIGKILL);
  const auto t0 = CliClock::now();
  const int code = c.wait(30);
  const double stop_s = cli_since(t0);
  EXPECT_EQ(code, 1) << c.out();
  // Issue 12: within 10 s. (One trigger command that times out is 5 tries of 0.5 s; the dead camera's release, which
  // waits out more such commands, runs in the background and no longer holds up the exit.)
  EXPECT_LT(stop_s, 10.0);
  EXPECT_NE(c.err().find("capture stopped: camera 'right' (serial FAKE-R) is lost"), std::string::npos) << c.err();
  // Every capture written before the fault is intact.
  ASSERT_NO_THROW(recordings::validate_session(dir));
  const recordings::SessionReader before = recordings::SessionReader::open(dir);
  const size_t written = before.captures().size();
  ASSERT_GE(written, 2u);
  ASSERT_LT(written, steps.size());
  // The camera is back: --resume completes the session; the captures from before are untouched.
  test::Child again = fake_camera(s, ns[1], "FAKE-R", 1, "right2");
  ASSERT_TRUE(again.wait_for_output("ready", 30)) << again.err();
  auto r = args;
  r.push_back("--resume");
  test::Child res = capture(s, "res", r, {netns_env(ns)});
  ASSERT_EQ(res.wait(120), 0) << res.out() << res.err();
  expect_complete(dir, steps);
  const recordings::SessionReader after = recordings::SessionReader::open(dir);
  for (size_t k = 0; k < written; ++k) EXPECT_EQ(after.captures()[k].json.sha256, before.captures()[k].json.sha256) << "capture " << k;
  std::printf("[ numbers  ] capture stopped %.2f s after the camera process was killed; %zu captures were intact, resume took the other %zu\n",
              stop_s, written, steps.size() - written);
}

TEST(CaptureCli, BadInputAndFaultsEachOneSentence) {
  Scratch s("bad");
  auto one_sentence = [](const std::string& err) {
    const std::string e = err.substr(0, err.find_last_not_of("\n") + 1);
    EXPECT_EQ(e.find('\n'), std::string::npos) << "more than one line: " << err;
    EXPECT_FALSE(e.empty());
  };
  // A plan node outside the workspace: refused before anything is written.
  {
    test::Child c = capture(s, "outside", {"--plan", kSrc + "/tests/acquisition/data/plan_outside.yaml", "--session", (s.dir / "o").string(), "--yes"});
    EXPECT_EQ(c.wait(60), 1);
    EXPECT_NE(c.err().find("node (320, 220, 220) mm is outside the workspace"), std::string::npos) << c.err();
    one_sentence(c.err());
    EXPECT_FALSE(fs::exists(s.dir / "o"));
  }
  // A rig file naming one camera twice.
  {
    const fs::path rig = gige_rig(s, "SAME", "SAME");
    test::Child c = capture(s, "twice", {"--plan", kPlan, "--rig", rig.string(), "--camera", "aravis", "--session", (s.dir / "t").string(), "--yes"});
    EXPECT_EQ(c.wait(60), 1);
    EXPECT_NE(c.err().find("rig_gige.yaml"), std::string::npos) << c.err();
    EXPECT_NE(c.err().find("SAME"), std::string::npos) << c.err();
    one_sentence(c.err());
  }
  // A camera IP that does not answer (nothing listens on this namespace's 127.0.0.1): within a few seconds, naming it.
  {
    const fs::path rig = gige_rig(s, "NOBODY-L", "NOBODY-R", "127.0.0.1");
    const auto t0 = CliClock::now();
    test::Child c = capture(s, "noanswer", {"--plan", kPlan, "--rig", rig.string(), "--camera", "aravis", "--session", (s.dir / "n").string(), "--yes"});
    EXPECT_EQ(c.wait(60), 1);
    EXPECT_LT(cli_since(t0), 10.0);
    EXPECT_NE(c.err().find("camera 'left' (127.0.0.1, serial NOBODY-L) does not answer at 127.0.0.1"), std::string::npos) << c.err();
    one_sentence(c.err());
    EXPECT_FALSE(fs::exists(s.dir / "n")) << "no session folder for cameras that are not there";
  }
  // A session folder that belongs to another plan.
  {
    const fs::path dir = s.dir / "other";
    test::Child a = capture(s, "first", {"--plan", kPlan, "--session", dir.string(), "--yes", "--averaging", "1"});
    ASSERT_EQ(a.wait(120), 0) << a.err();
    test::Child b = capture(s, "second", {"--plan", kSrc + "/tests/acquisition/data/plan_two_nodes.yaml", "--session", dir.string(), "--yes", "--resume"});
    EXPECT_EQ(b.wait(60), 1);
    EXPECT_NE(b.err().find("plan"), std::string::npos) << b.err();
    one_sentence(b.err());
    test::Child c = capture(s, "third", {"--plan", kPlan, "--session", dir.string(), "--yes"});
    EXPECT_EQ(c.wait(60), 1) << "a new session into a full folder";
    one_sentence(c.err());
  }
}

TEST(CaptureCli, FakeCamerasRefuseAPixelFormatAndEncodersThatStopEndTheRun) {
  test::GigENamespaces ns(2, "p");
  ASSERT_TRUE(ns.ok()) << ns.error();
  Scratch s("fmt");
  test::Child left = fake_camera(s, ns[0], "FAKE-L", 0, "left"), right = fake_camera(s, ns[1], "FAKE-R", 1, "right");
  ASSERT_TRUE(left.wait_for_output("ready", 30)) << left.err();
  ASSERT_TRUE(right.wait_for_output("ready", 30)) << right.err();
  const fs::path rig = gige_rig(s, "FAKE-L", "FAKE-R");
  // A pixel format the camera lacks.
  {
    test::Child c = capture(s, "mono12p", {"--plan", kPlan, "--rig", rig.string(), "--camera", "aravis", "--session", (s.dir / "a").string(),
                                           "--yes", "--pixel-format", "Mono12Packed"},
                            {netns_env(ns)});
    EXPECT_EQ(c.wait(60), 1);
    EXPECT_NE(c.err().find("camera 'left' (serial FAKE-L) does not offer pixel format Mono12Packed (it offers"), std::string::npos) << c.err();
  }
  // An encoder source that stops: three readings in a file, then its end.
  {
    const analysis::DeviceModel d = analysis::load_device(analysis::default_device_path());
    const fs::path cal = s.dir / "encoders.json";
    recordings::write_file_atomically(cal, calibration::to_json(calibration::nominal_calibration(d, Eigen::Vector3d(795, 768, 798))).dump());
    const fs::path counts = s.dir / "counts.txt";
    recordings::write_file_atomically(counts, "795 768 798\n795 768 798\n795 768 798\n");
    test::Child c = capture(s, "enc", {"--plan", kPlan, "--rig", rig.string(), "--camera", "aravis", "--session", (s.dir / "e").string(), "--yes",
                                       "--pixel-format", "Mono8", "--averaging", "1", "--encoders", counts.string(), "--encoder-calibration", cal.string()},
                            {netns_env(ns)});
    EXPECT_EQ(c.wait(60), 1);
    EXPECT_NE(c.err().find("capture stopped: the encoders stopped: "), std::string::npos) << c.err();
    EXPECT_NE(c.err().find("counts.txt"), std::string::npos) << c.err();
    EXPECT_NO_THROW(recordings::SessionReader::open(s.dir / "e"));
  }
}
