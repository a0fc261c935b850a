// An unknown command is an error whatever follows it (issue 22: `stiffscope process-nonexistent --help` printed the
// main help and exited 0): exit 2, one sentence on stderr naming the word and the nearest command, nothing on stdout.
#include <gtest/gtest.h>

#include "cli_util.hpp"

namespace unknown_command_test {

using stiffscope_test::run_stiffscope;
using stiffscope_test::scratch_dir;

TEST(UnknownCommand, IsAnErrorWhateverFollowsIt) {
  const auto dir = scratch_dir("unknown_command");
  for (const std::string tail : {"--help", "", "--json x.json", "-h", "predict"}) {
    const auto r = run_stiffscope("process-nonexistent " + tail, dir);
    EXPECT_EQ(r.code, 2) << tail;
    EXPECT_TRUE(r.out.empty()) << tail << ": " << r.out.substr(0, 200);
    EXPECT_NE(r.err.find("'process-nonexistent' is not a stiffscope command"), std::string::npos) << r.err;
    EXPECT_NE(r.err.find("did you mean process?"), std::string::npos) << r.err;
    EXPECT_EQ(r.err.find('\n'), r.err.size() - 1) << "not one line: " << r.err;
  }
  // A slip of a letter or two names the command meant; a word near none names none.
  auto r = run_stiffscope("diagnoze --help", dir);
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("did you mean diagnose?"), std::string::npos) << r.err;
  r = run_stiffscope("zzzzzzzzzz", dir);
  EXPECT_EQ(r.code, 2);
  EXPECT_EQ(r.err.find("did you mean"), std::string::npos) << r.err;
  // Known commands and the main help are as before.
  r = run_stiffscope("process --help", dir);
  EXPECT_EQ(r.code, 0);
  EXPECT_NE(r.out.find("--session"), std::string::npos);
  r = run_stiffscope("--help", dir);
  EXPECT_EQ(r.code, 0);
  EXPECT_NE(r.out.find("Every command: stiffscope COMMAND --help"), std::string::npos);
}

}  // namespace unknown_command_test
