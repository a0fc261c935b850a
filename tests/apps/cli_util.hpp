// tests/apps/cli_util.hpp - running the built `stiffscope` binary from a test and reading what it wrote.
#pragma once
#include <sys/wait.h>
#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

namespace stiffscope_test {

// A scratch folder of this test process: ctest runs the tests of one executable as parallel processes, so
// folders shared between processes would be cleared and overwritten under each other.
inline std::filesystem::path scratch_dir(const std::string& name) {
  return std::filesystem::temp_directory_path() / (name + "_" + std::to_string(::getpid()));
}

struct CliRun {
  int code;  // exit code, -1 if the process did not exit normally
  std::string out, err;
};

inline std::string slurp(const std::filesystem::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

// Runs `stiffscope ARGS` with stdout and stderr captured in files inside `scratch` (created if missing).
inline CliRun run_stiffscope(const std::string& args, const std::filesystem::path& scratch) {
  std::filesystem::create_directories(scratch);
  const std::string cmd = std::string(STIFFSCOPE_BIN_DIR) + "/stiffscope " + args + " >" +
                          (scratch / "out.txt").string() + " 2>" + (scratch / "err.txt").string();
  const int rc = std::system(cmd.c_str());
  return {WIFEXITED(rc) ? WEXITSTATUS(rc) : -1, slurp(scratch / "out.txt"), slurp(scratch / "err.txt")};
}

}  // namespace stiffscope_test
