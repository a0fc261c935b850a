// session_crash_writer DIR INPUTS N [WIDTH HEIGHT]: creates or resumes the session DIR (inputs from the folder INPUTS,
// as test_inputs writes them), prints "open", and appends the synthetic captures next_index() .. N-1. The crash test kills it with
// SIGKILL at random moments and runs it again to resume. Exit 0 when the session holds N captures, 1 on an error.
#include <cstdio>
#include <string>

#include "../session_fixture.hpp"

int main(int argc, char** argv) {
  using namespace stiffscope::test;
  if (argc != 4 && argc != 6) {
    std::fprintf(stderr, "usage: session_crash_writer DIR INPUTS N [WIDTH HEIGHT]\n");
    return 2;
  }
  const fs::path dir = argv[1], inputs = argv[2];
  const int n = std::stoi(argv[3]);
  const int width = argc == 6 ? std::stoi(argv[4]) : 64, height = argc == 6 ? std::stoi(argv[5]) : 48;
  SessionInfo info;
  info.device = inputs / "device.yaml";
  info.rig = inputs / "rig.yaml";
  info.plan = inputs / "plan.yaml";
  info.operator_name = "test";
  try {
    SessionWriter w = SessionWriter::resume(dir, info);
    std::fputs("open\n", stdout);  // the test times its kill from here (or from the start)
    std::fflush(stdout);
    for (int i = w.next_index(); i < n; ++i) w.append(synthetic_capture(i, width, height));
  } catch (const std::exception& e) {
    std::fprintf(stderr, "%s\n", e.what());
    return 1;
  }
  return 0;
}
