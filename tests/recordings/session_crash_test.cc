// Crash safety of the session writer: a real writer process (helpers/session_crash_writer.cc) is killed with SIGKILL at
// random moments, up to three times per trial (the later kills hit resuming writers). After every kill the folder
// validates, or names the one incomplete capture (always the one after the last listed), or holds no session yet (its
// creation was interrupted, no capture taken). Resuming always completes the session, the captures recorded before a
// kill are untouched, and the finished session holds each capture exactly once, equal to what its generator made.
#include <gtest/gtest.h>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>

#include <chrono>
#include <nlohmann/json.hpp>
#include <random>
#include <thread>

#include "session_fixture.hpp"
#include "stiffscope/recordings/atomic_file.hpp"

extern char** environ;

using namespace stiffscope::test;

namespace {

constexpr int kCaptures = 6, kWidth = 160, kHeight = 120;

// The writer process, its stdout on `out_fd` (it prints "open" once the session is created or resumed).
pid_t spawn_writer(const fs::path& dir, const fs::path& inputs, int* out_fd) {
  const std::string exe = std::string(STIFFSCOPE_BIN_DIR) + "/session_crash_writer";
  const std::string n = std::to_string(kCaptures), w = std::to_string(kWidth), h = std::to_string(kHeight);
  std::vector<std::string> args = {exe, dir.string(), inputs.string(), n, w, h};
  std::vector<char*> argv;
  for (auto& a : args) argv.push_back(a.data());
  argv.push_back(nullptr);
  int fds[2];
  if (::pipe(fds) != 0) return -1;
  posix_spawn_file_actions_t fa;
  posix_spawn_file_actions_init(&fa);
  posix_spawn_file_actions_adddup2(&fa, fds[1], 1);
  posix_spawn_file_actions_addclose(&fa, fds[0]);
  pid_t pid = -1;
  const int rc = posix_spawn(&pid, exe.c_str(), &fa, nullptr, argv.data(), environ);
  posix_spawn_file_actions_destroy(&fa);
  ::close(fds[1]);
  *out_fd = fds[0];
  return rc == 0 ? pid : -1;
}

// When to kill the writer: `after_s` after it was started, or after it said that the session is open.
struct Kill {
  bool never = false;
  bool after_open = false;
  double after_s = 0;
};

struct WriterRun {
  bool killed = false;
  double open_s = 0, total_s = 0;  // from the start to "open", and to the end
};

// Runs the writer and kills it as `k` says. If it is not killed it must exit with 0.
WriterRun run_writer(const fs::path& dir, const fs::path& inputs, Kill k) {
  const auto t0 = std::chrono::steady_clock::now();
  auto since = [&] { return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count(); };
  int out = -1;
  const pid_t pid = spawn_writer(dir, inputs, &out);
  EXPECT_GT(pid, 0);
  WriterRun r;
  if (!k.never && !k.after_open) std::this_thread::sleep_for(std::chrono::duration<double>(k.after_s));
  if (!k.never && !k.after_open) ::kill(pid, SIGKILL);
  char c;
  const bool opened = ::read(out, &c, 1) == 1;  // "open", or EOF if it was killed or failed before
  r.open_s = since();
  if (opened && !k.never && k.after_open) {
    std::this_thread::sleep_for(std::chrono::duration<double>(k.after_s));
    ::kill(pid, SIGKILL);
  }
  int status = 0;
  ::waitpid(pid, &status, 0);
  ::close(out);
  r.total_s = since();
  if (WIFSIGNALED(status)) {
    EXPECT_EQ(WTERMSIG(status), SIGKILL);
    r.killed = true;
    return r;
  }
  EXPECT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0) << "the writer failed (status " << status << ")";
  return r;
}

std::string capture_name(int i) {
  char b[16];
  std::snprintf(b, sizeof b, "%05d", i);
  return b;
}

// The captures session.json lists, read with plain JSON (0 if there is no manifest yet).
int listed_captures(const fs::path& dir) {
  if (!fs::exists(dir / "session.json")) return 0;
  return static_cast<int>(nlohmann::json::parse(read_text_file(dir / "session.json"))["captures"].size());
}

// The fingerprint of the files of the captures 0..n-1 (which nothing may change once they are listed).
std::map<std::string, std::string> listed_files(const fs::path& dir, int n) {
  std::map<std::string, std::string> f;
  if (!fs::exists(dir / "captures")) return f;
  for (const auto& [path, sha] : fingerprint(dir / "captures"))
    if (path.size() >= 5 && path.find(".partial") == std::string::npos && std::stoi(path.substr(0, 5)) < n) f[path] = sha;
  return f;
}

// A capture folder that the manifest does not list yet must be complete: capture.json and every image it names, with
// their recorded checksums (a writer that filled captures/NNNNN in place would fail here).
void expect_complete_folder(const fs::path& folder) {
  ASSERT_TRUE(fs::exists(folder / "capture.json")) << folder;
  const nlohmann::json c = nlohmann::json::parse(read_text_file(folder / "capture.json"));
  ASSERT_EQ(c["cameras"].size(), 2u);
  for (const auto& cam : c["cameras"])
    EXPECT_EQ(sha256_file(folder / cam["file"].get<std::string>()), cam["sha256"].get<std::string>()) << folder;
}

struct Tally {
  int kills = 0, clean = 0, no_session = 0, partial = 0, unlisted = 0;
};

// After a kill: the folder validates, or names the one incomplete capture, or holds no session (and no capture).
void check_after_kill(const fs::path& dir, Tally& t) {
  const int listed = listed_captures(dir);
  try {
    validate_session(dir);
    ++t.clean;
  } catch (const SessionError& e) {
    switch (e.kind()) {
      case SessionError::Kind::incomplete:
        EXPECT_EQ(e.capture(), listed) << e.what();
        EXPECT_NE(std::string(e.what()).find("capture " + std::to_string(listed)), std::string::npos) << e.what();
        if (std::string(e.what()).find("is incomplete") != std::string::npos) {
          EXPECT_TRUE(fs::is_directory(dir / "captures" / (capture_name(listed) + ".partial")));
          ++t.partial;
        } else {
          expect_complete_folder(dir / "captures" / capture_name(listed));
          ++t.unlisted;
        }
        break;
      case SessionError::Kind::not_a_session:
        EXPECT_FALSE(fs::exists(dir / "session.json")) << e.what();
        EXPECT_TRUE(!fs::exists(dir / "captures") || fs::is_empty(dir / "captures")) << e.what();
        ++t.no_session;
        break;
      default:
        ADD_FAILURE() << "after a kill: " << e.what();
    }
  }
}

}  // namespace

TEST(SessionCrash, KilledWriterAlwaysLeavesAValidOrResumableSession) {
  const fs::path root = fresh_dir("session_crash");
  const fs::path inputs = root / "inputs";
  fs::create_directories(inputs);
  test_inputs(inputs);
  // An uninterrupted run sets the range of the kill times: a quarter of the kills fall into the start (creating or
  // resuming the session), the rest into the captures.
  const WriterRun ref = run_writer(root / "reference", inputs, {.never = true});
  ASSERT_FALSE(ref.killed);
  validate_session(root / "reference");
  const double open_s = ref.open_s, captures_s = ref.total_s - ref.open_s;

  std::mt19937 rng(12345);
  std::uniform_real_distribution<double> u(0, 1);
  Tally t;
  int trials = 0;
  // The number of kills must not depend on the machine's speed: a trial's kill times are drawn within the part of the
  // work still to do (a resuming writer has fewer captures left), and trials go on until 20 kills, at most 400 trials.
  while (t.kills < 20 && trials < 400) {
    const fs::path dir = root / ("trial" + std::to_string(trials++));
    for (int attempt = 0; attempt < 3; ++attempt) {
      const int listed_before = listed_captures(dir);
      const auto before = listed_files(dir, listed_before);
      const bool early = u(rng) < 0.25;
      const double left = static_cast<double>(kCaptures - listed_before) / kCaptures;
      if (!run_writer(dir, inputs, {.after_open = !early, .after_s = u(rng) * (early ? open_s : 0.9 * left * captures_s)})
               .killed)
        break;  // it finished before the kill
      ++t.kills;
      check_after_kill(dir, t);
      EXPECT_GE(listed_captures(dir), listed_before);
      EXPECT_EQ(listed_files(dir, listed_before), before) << "a kill changed a capture recorded before it";
    }
    // Resuming completes the session; nothing recorded before is touched.
    const int listed = listed_captures(dir);
    const auto before = listed_files(dir, listed);
    EXPECT_FALSE(run_writer(dir, inputs, {.never = true}).killed);
    EXPECT_EQ(listed_files(dir, listed), before);
    const SessionReader r = SessionReader::open(dir, Check::images);
    ASSERT_EQ(r.captures().size(), static_cast<size_t>(kCaptures)) << dir;
    // Each capture exactly once and as generated: index, state and every pixel.
    for (int i = 0; i < kCaptures; ++i) {
      const Capture want = synthetic_capture(i, kWidth, kHeight);
      EXPECT_EQ(r.captures()[i].index, i);
      EXPECT_EQ(r.captures()[i].time_s, want.time_s);
      EXPECT_EQ(r.captures()[i].role, want.role);
      for (int k = 0; k < 2; ++k) EXPECT_EQ(cv::norm(r.image(i, k), want.cameras[k].image, cv::NORM_INF), 0) << i;
    }
    fs::remove_all(dir);
  }
  std::cout << "trials " << trials << ", kills " << t.kills << ": valid " << t.clean << ", no session yet " << t.no_session
            << ", half-written capture " << t.partial << ", complete but unlisted capture " << t.unlisted
            << " (uninterrupted run: " << open_s << " s to open, " << captures_s << " s of captures)\n";
  EXPECT_GE(t.kills, 20);
  // The kills landed in the middle of the work, not all before or after it.
  EXPECT_GT(t.partial + t.unlisted + t.clean, 0);
  fs::remove_all(root);
}
