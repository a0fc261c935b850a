// `stiffscope capture` with a person at it: in a real terminal (tmux, driven by send-keys and read by capture-pane) the
// guidance to the node, the load prompt, the settle wait and the displacement appear and Enter moves the session on;
// and the live view in a real browser (headless Chromium) shows both frames with the circles drawn over them and the
// displacement, and updates by itself while the session goes on.
#include <gtest/gtest.h>

#include <csignal>

#include <regex>
#include <set>

#include "process_util.hpp"
#include "stiffscope/recordings/session.hpp"

namespace fs = std::filesystem;
using LiveClock = std::chrono::steady_clock;
using stiffscope::test::Child;

namespace {

const std::string kLiveSrc = STIFFSCOPE_SOURCE_DIR;
const std::string kLiveBin = std::string(STIFFSCOPE_BIN_DIR) + "/stiffscope";
const std::string kLivePlan = kLiveSrc + "/tests/acquisition/data/plan_kill.yaml";

struct LiveScratch {
  fs::path dir;
  explicit LiveScratch(const std::string& name) : dir(fs::temp_directory_path() / ("stiffscope-ui-" + name + "-" + std::to_string(::getpid()))) {
    fs::remove_all(dir);
    fs::create_directories(dir);
  }
  ~LiveScratch() { fs::remove_all(dir); }
};

std::string run(const std::string& cmd) {
  std::string out;
  FILE* p = ::popen(cmd.c_str(), "r");
  if (!p) return out;
  char buf[4096];
  size_t n;
  while ((n = std::fread(buf, 1, sizeof buf, p)) > 0) out.append(buf, n);
  ::pclose(p);
  return out;
}

// A tmux server of this test alone.
class Tmux {
 public:
  explicit Tmux(const std::string& command) : sock_("stiffscope-test-" + std::to_string(::getpid())) {
    run("tmux -L " + sock_ + " kill-server 2>/dev/null");
    run("tmux -L " + sock_ + " new-session -d -x 220 -y 50 -s cap '" + command + "; sleep 60'");
  }
  ~Tmux() { run("tmux -L " + sock_ + " kill-server 2>/dev/null"); }
  std::string screen() const { return run("tmux -L " + sock_ + " capture-pane -p -t cap -S -200"); }
  void enter() const { run("tmux -L " + sock_ + " send-keys -t cap Enter"); }
  void type_line(const std::string& text) const { run("tmux -L " + sock_ + " send-keys -t cap -l '" + text + "' \\; send-keys -t cap Enter"); }
  // Polls the screen until `pattern` shows, collecting every line seen on the way (transient lines are overwritten).
  bool wait_for(const std::string& pattern, double timeout_s, std::set<std::string>* seen) const {
    const auto end = LiveClock::now() + std::chrono::duration<double>(timeout_s);
    const std::regex re(pattern);
    while (LiveClock::now() < end) {
      const std::string s = screen();
      std::stringstream ss(s);
      for (std::string line; std::getline(ss, line);)
        if (seen) seen->insert(line);
      if (std::regex_search(s, re)) return true;
      std::this_thread::sleep_for(std::chrono::milliseconds(30));
    }
    return false;
  }

 private:
  std::string sock_;
};

bool any_line(const std::set<std::string>& lines, const std::string& pattern) {
  const std::regex re(pattern);
  for (const std::string& l : lines)
    if (std::regex_search(l, re)) return true;
  return false;
}

}  // namespace

TEST(CaptureInteractive, GuidancePromptSettleAndDisplacementInATerminal) {
  ASSERT_EQ(std::system("tmux -V >/dev/null 2>&1"), 0) << "tmux is needed for this test (scripts/install-deps.sh installs it)";
  LiveScratch s("tmux");
  const fs::path dir = s.dir / "session";
  // Slow simulated frames (real time is not involved: the twin runs on its simulated clock) so that the transient
  // lines stay on the screen long enough to be read: 2 frames per state, Mono8.
  Tmux t(kLiveBin + " capture --plan " + kLivePlan + " --session " + dir.string() + " --averaging 2 --pixel-format Mono8");
  std::set<std::string> seen;
  // Guidance to the first node, then the first load prompt.
  ASSERT_TRUE(t.wait_for("hang 700 g on the -u3 pulley, then press Enter", 120, &seen)) << t.screen();
  EXPECT_TRUE(any_line(seen, R"(node \(220\.00, 220\.00, 220\.00\) mm, the wrist is at \(.*\) mm: (move .* along u|within 0\.5 mm))"))
      << "no guidance was shown";
  EXPECT_TRUE(any_line(seen, R"(capture 1/4 \(reference\) written)"));
  std::this_thread::sleep_for(std::chrono::milliseconds(300));
  EXPECT_EQ(t.screen().find("capture 2/4 (loaded"), std::string::npos) << "it did not wait for Enter";
  t.enter();
  ASSERT_TRUE(t.wait_for(R"(capture 2/4 -u3 6\.867 N: displacement \([-+0-9., ]+\) um \+- \([0-9., ]+\) um \(u1 u2 u3\))", 120, &seen)) << t.screen();
  EXPECT_TRUE(any_line(seen, R"(waiting for the images to settle \(motion [0-9.]+ sigma, still [0-9]/3\))")) << "no settle wait was shown";
  // The rest: remove the weight, next node, hang again.
  ASSERT_TRUE(t.wait_for("remove the weights \\(700 g\\) from the -u3 pulley, then press Enter", 60, &seen)) << t.screen();
  t.enter();
  ASSERT_TRUE(t.wait_for("capture 4/4: hang 700 g on the -u3 pulley, then press Enter", 120, &seen)) << t.screen();
  EXPECT_TRUE(any_line(seen, R"(node \(160\.00, 280\.00, 220\.00\) mm, the wrist is at .* (move|within))")) << "no guidance to the second node";
  t.enter();
  ASSERT_TRUE(t.wait_for("is complete", 120, &seen)) << t.screen();
  EXPECT_NO_THROW(stiffscope::recordings::validate_session(dir));
}

TEST(CaptureInteractive, QuitAtAPromptNamesTheCaptureNotYetTaken) {
  // After capture 2 of 4 is written the operator answers the next prompt with q: the stop names capture 3 (the one
  // not taken) and capture 2 as the last written, and the session holds exactly those 2.
  ASSERT_EQ(std::system("tmux -V >/dev/null 2>&1"), 0) << "tmux is needed for this test (scripts/install-deps.sh installs it)";
  LiveScratch s("quit");
  const fs::path dir = s.dir / "session";
  Tmux t(kLiveBin + " capture --plan " + kLivePlan + " --session " + dir.string() + " --averaging 1 --pixel-format Mono8; echo exit=$?");
  ASSERT_TRUE(t.wait_for("capture 2/4: hang 700 g on the -u3 pulley, then press Enter", 120, nullptr)) << t.screen();
  t.enter();
  ASSERT_TRUE(t.wait_for(R"(capture 3/4: remove the weights \(700 g\) from the -u3 pulley, then press Enter)", 120, nullptr)) << t.screen();
  t.type_line("q");
  ASSERT_TRUE(t.wait_for("exit=[0-9]+", 60, nullptr)) << t.screen();
  const std::string screen = t.screen();
  EXPECT_NE(screen.find("stopped by the operator before capture 3 of 4 (after capture 2 of 4 was written)"), std::string::npos) << screen;
  EXPECT_EQ(screen.find("before capture 2"), std::string::npos) << screen;
  EXPECT_NE(screen.find("the 2 captures written are intact"), std::string::npos) << screen;
  EXPECT_NE(screen.find("exit=1"), std::string::npos) << screen;
  EXPECT_NO_THROW(stiffscope::recordings::validate_session(dir));
  EXPECT_EQ(stiffscope::recordings::SessionReader::open(dir).captures().size(), 2u);
}

TEST(CaptureInteractive, TheLiveViewInAHeadlessBrowser) {
  ASSERT_TRUE(fs::exists("/usr/bin/chromium")) << "chromium is needed for this test (scripts/install-deps.sh installs it)";
  std::signal(SIGPIPE, SIG_IGN);  // a child that exits early must fail the test, not kill it
  LiveScratch s("view");
  const fs::path dir = s.dir / "session";
  Child c({kLiveBin, "capture", "--plan", kLivePlan, "--session", dir.string(), "--view", "0", "--averaging", "1", "--pixel-format", "Mono8"},
          s.dir / "c.out", s.dir / "c.err", {}, true);
  ASSERT_TRUE(c.wait_for_output("live view: http://127.0.0.1:", 60)) << c.err();
  std::smatch m;
  const std::string out = c.out();
  ASSERT_TRUE(std::regex_search(out, m, std::regex(R"(live view: (http://127\.0\.0\.1:[0-9]+/))")));
  const std::string url = m[1];
  auto dump = [&](int k) {
    const fs::path profile = s.dir / ("profile" + std::to_string(k));
    return run("/usr/bin/chromium --headless --no-sandbox --disable-gpu --disable-quic --no-first-run --disable-background-networking "
               "--disable-component-update --disable-sync --user-data-dir=" + profile.string() +
               " --virtual-time-budget=4000 --dump-dom " + url + " 2>/dev/null");
  };
  auto attr = [](const std::string& dom, const std::string& pattern) {
    std::smatch x;
    return std::regex_search(dom, x, std::regex(pattern)) ? x[1].str() : std::string();
  };
  // First loaded capture measured, the session waits at the next prompt.
  ASSERT_TRUE(c.wait_for_output("hang 700 g on the -u3 pulley", 120)) << c.err();
  {
    // While the device waits for the weight, the settle line says so (not a red "motion 0.0 sigma, still 0/3").
    const std::string w = dump(0);
    std::smatch st;
    ASSERT_TRUE(std::regex_search(w, st, std::regex(R"re(<td id="settle"(?: class="([a-z]*)")?>([^<]*)<)re"))) << w.substr(0, 3000);
    EXPECT_EQ(st[2].str(), "waiting for the operator: hang 700 g on the -u3 pulley");
    EXPECT_NE(st[1].str(), "moving") << "the wait for the operator is shown as motion";
    EXPECT_EQ(st[2].str().find("sigma"), std::string::npos);
  }
  c.send("\n");
  ASSERT_TRUE(c.wait_for_output("capture 2/4 -u3 6.867 N: displacement", 120)) << c.out() << c.err();
  std::this_thread::sleep_for(std::chrono::milliseconds(1200));  // the view's detector finds the circles
  const std::string a = dump(1);
  ASSERT_FALSE(a.empty()) << "chromium printed nothing";
  // Both frames loaded, the circles drawn over each, the displacement shown.
  for (int k = 0; k < 2; ++k) {
    EXPECT_NE(std::regex_search(a, std::regex("<img id=\"img" + std::to_string(k) + "\"[^>]*data-loaded=\"1\"")), false) << "frame " << k << " not drawn\n" << a.substr(0, 3000);
    EXPECT_EQ(attr(a, "<svg id=\"svg" + std::to_string(k) + "\"[^>]*data-circles=\"([0-9]+)\""), "4") << "camera " << k << "'s circles";
  }
  const std::regex ellipse("<ellipse class=\"circle\"");
  EXPECT_GE(std::distance(std::sregex_iterator(a.begin(), a.end(), ellipse), std::sregex_iterator()), 8);
  EXPECT_TRUE(std::regex_search(a, std::regex(R"(id="displacement"[^>]*>capture 2: \([-+0-9., ]+\) um \+- \([0-9., ]+\) um)"))) << a.substr(a.find("displacement"), 300);
  EXPECT_GE(std::stoi("0" + attr(a, "data-polls=\"([0-9]+)\"")), 2) << "the page did not poll by itself";
  const std::string seq_a = attr(a, "<img id=\"img0\"[^>]*data-seq=\"([0-9]+)\"");
  // The session goes on: the view follows (new frames, the next displacement).
  c.send("\n");
  ASSERT_TRUE(c.wait_for_output("capture 4/4: hang", 120)) << c.out();
  c.send("\n");
  ASSERT_TRUE(c.wait_for_output("capture 4/4 -u3 6.867 N: displacement", 120)) << c.out();
  std::this_thread::sleep_for(std::chrono::milliseconds(1200));
  const std::string b = dump(2);  // the view stays up after the session until Enter
  const std::string seq_b = attr(b, "<img id=\"img0\"[^>]*data-seq=\"([0-9]+)\"");
  EXPECT_NE(seq_a, seq_b) << "the frames did not change";
  EXPECT_TRUE(std::regex_search(b, std::regex(R"(id="displacement"[^>]*>capture 4: \()"))) << "the displacement did not move on";
  c.send("\n");
  c.close_input();
  EXPECT_EQ(c.wait(60), 0) << c.err();
}
