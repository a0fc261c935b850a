// tests/apps/cli_util.hpp - running the built `stiffscope` binary (or its command line in a forked copy of the test
// process) from a test and reading what it wrote.
#pragma once
#include <fcntl.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cstdio>
#include <iostream>
#include <vector>

#include "command.hpp"  // stiffscope::app::run_cli (the stiffscope_cli objects are linked into test_apps)

#include <cerrno>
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
  int signal = 0;  // the signal that ended the process, 0 if none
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

namespace detail {
// Waits for `pid` and reads what it wrote to `out` and `err`.
inline CliRun collect(pid_t pid, const std::filesystem::path& out, const std::filesystem::path& err) {
  int st = 0;
  while (::waitpid(pid, &st, 0) < 0 && errno == EINTR) {
  }
  CliRun r{WIFEXITED(st) ? WEXITSTATUS(st) : -1, slurp(out), slurp(err), WIFSIGNALED(st) ? WTERMSIG(st) : 0};
  return r;
}
inline void redirect(const std::filesystem::path& out, const std::filesystem::path& err) {
  const int o = ::open(out.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644), e = ::open(err.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
  if (o < 0 || e < 0) ::_exit(121);
  ::dup2(o, STDOUT_FILENO);
  ::dup2(e, STDERR_FILENO);
  ::close(o);
  ::close(e);
}
inline std::vector<char*> argv_of(std::vector<std::string>& args) {
  std::vector<char*> v;
  for (auto& a : args) v.push_back(a.data());
  v.push_back(nullptr);
  return v;
}
// Forks; the child captures its stdout and stderr in `capture` and calls child(argv) (which must not return).
template <class Child>
CliRun fork_and_collect(std::vector<std::string> args, const std::filesystem::path& capture, Child child) {
  std::filesystem::create_directories(capture);
  std::cout.flush();
  std::cerr.flush();
  std::fflush(nullptr);
  const pid_t pid = ::fork();
  if (pid == 0) {
    redirect(capture / "out.txt", capture / "err.txt");
    auto argv = argv_of(args);
    child(argv);
    ::_exit(127);
  }
  return collect(pid, capture / "out.txt", capture / "err.txt");
}
}  // namespace detail

// Runs the built binary with exactly `args` (no shell; args[0] is the first argument after the program name),
// stdout and stderr captured in files inside `capture` (created if missing).
inline CliRun run_binary(const std::vector<std::string>& args, const std::filesystem::path& capture) {
  std::vector<std::string> full{std::string(STIFFSCOPE_BIN_DIR) + "/stiffscope"};
  full.insert(full.end(), args.begin(), args.end());
  return detail::fork_and_collect(full, capture, [](std::vector<char*>& argv) { ::execv(argv[0], argv.data()); });
}

// Runs the command line `stiffscope ARGS` in a forked copy of this test process: the same code as the binary
// (stiffscope_cli), without exec and dynamic loading, for tables of many invocations. The exit code, stdout,
// stderr and a signal are observed exactly as for the binary. This process must not have run a command itself.
inline CliRun run_in_fork(const std::vector<std::string>& args, const std::filesystem::path& capture) {
  std::vector<std::string> full{"stiffscope"};
  full.insert(full.end(), args.begin(), args.end());
  return detail::fork_and_collect(full, capture, [](std::vector<char*>& argv) {
    const int rc = stiffscope::app::run_cli(static_cast<int>(argv.size() - 1), argv.data());
    std::cout.flush();
    std::cerr.flush();
    std::fflush(nullptr);
    ::_exit(rc);
  });
}
}  // namespace stiffscope_test
