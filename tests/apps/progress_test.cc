// apps/progress: the progress line on a terminal (one line rewritten in place, with counts and time left) and as
// plain rate-limited lines otherwise; and blindtest's progress on a real pseudo-terminal.
#include <gtest/gtest.h>
#include <pty.h>
#include <sys/wait.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <sstream>

#include "cli_util.hpp"
#include "progress.hpp"

using stiffscope::app::Progress;

namespace {

struct FakeClock {
  double t = 100;
  Progress::Clock clock() {
    return [this] { return t; };
  }
};

TEST(Progress, TextHasCountsElapsedAndTimeLeft) {
  EXPECT_EQ(Progress::text(0, 200, "trials", 0), "0/200 trials, 0:00 elapsed");
  EXPECT_EQ(Progress::text(50, 200, "trials", 30), "50/200 trials, 0:30 elapsed, about 1:30 left");
  EXPECT_EQ(Progress::text(200, 200, "trials", 3725), "200/200 trials, 1:02:05 elapsed");
}

TEST(Progress, OnATerminalOneLineIsRewrittenAtMostTenTimesASecond) {
  std::ostringstream out;
  FakeClock c;
  {
    Progress p("blindtest", "trials", out, true, 10, c.clock());
    auto cb = p.callback();  // the library-side interface: void(done, total)
    cb(1, 4);
    c.t += 0.01;
    cb(2, 4);  // too soon: not drawn
    c.t += 0.5;
    cb(3, 4);
    c.t += 0.01;
    cb(4, 4);  // the last one is always drawn
  }
  const std::string s = out.str();
  EXPECT_EQ(s, "\r\033[Kblindtest: 1/4 trials, 0:00 elapsed, about 0:00 left"
               "\r\033[Kblindtest: 3/4 trials, 0:01 elapsed, about 0:00 left"
               "\r\033[Kblindtest: 4/4 trials, 0:01 elapsed\n");
}

TEST(Progress, OffATerminalPlainLinesAtMostOneAnIntervalAndSilentWhenShort) {
  std::ostringstream out;
  FakeClock c;
  {
    Progress p("render", "images", out, false, 10, c.clock());
    for (int k = 1; k <= 30; ++k) {
      c.t += 1;
      p.update(k, 30);
    }
  }
  EXPECT_EQ(out.str(), "render: 10/30 images, 0:10 elapsed, about 0:20 left\n"
                       "render: 20/30 images, 0:20 elapsed, about 0:10 left\n"
                       "render: 30/30 images, 0:30 elapsed\n");
  std::ostringstream quiet;
  {
    Progress p("render", "images", quiet, false, 10, c.clock());
    p.update(1, 2);
    c.t += 1;
    p.update(2, 2);
  }
  EXPECT_EQ(quiet.str(), "");  // a run shorter than the interval leaves no lines in a log
}

// blindtest's progress, seen on a pseudo-terminal as a user sees it.
TEST(Progress, BlindtestShowsItsProgressLineOnATerminal) {
  const std::filesystem::path dir = stiffscope_test::scratch_dir("stiffscope_progress_pty");
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  std::ofstream(dir / "plan.yaml") << "{name: small, series: [{nodes: [[200, 200, 200], [240, 240, 240], [220, 220, 220]], "
                                      "directions: [+u1, +u2, -u3], loads_n: [6.867]}]}\n";
  const std::string bin = std::string(STIFFSCOPE_BIN_DIR) + "/stiffscope";
  const std::string plan = (dir / "plan.yaml").string(), json = (dir / "b.json").string();
  int master = -1;
  const pid_t pid = ::forkpty(&master, nullptr, nullptr, nullptr);
  ASSERT_GE(pid, 0);
  if (pid == 0) {
    ::execl(bin.c_str(), bin.c_str(), "blindtest", "--trials", "2", "--threads", "1", "--plan", plan.c_str(), "--json",
            json.c_str(), static_cast<char*>(nullptr));
    ::_exit(127);
  }
  std::string seen;
  char buf[4096];
  for (ssize_t n; (n = ::read(master, buf, sizeof buf)) > 0;) seen.append(buf, n);
  int st = 0;
  ::waitpid(pid, &st, 0);
  ::close(master);
  ASSERT_TRUE(WIFEXITED(st) && WEXITSTATUS(st) == 0) << seen;
  EXPECT_NE(seen.find("\r\033[Kblindtest: 1/2 trials"), std::string::npos) << seen;
  EXPECT_NE(seen.find("about"), std::string::npos) << seen;  // time left
  EXPECT_NE(seen.find("\r\033[Kblindtest: 2/2 trials"), std::string::npos) << seen;
  std::filesystem::remove_all(dir);
}

}  // namespace
