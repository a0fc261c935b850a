// Child processes for the tests of `stiffscope capture`: started with their output in files, waited for with a
// deadline, killed. Every child is killed when its handle goes out of scope.
#pragma once
#include <fcntl.h>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

extern char** environ;

namespace stiffscope::test {

inline std::string read_file(const std::filesystem::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

class Child {
 public:
  Child() = default;
  // argv[0] is the executable's path; `env` entries ("NAME=value") are added to this process's environment.
  Child(const std::vector<std::string>& argv, const std::filesystem::path& out, const std::filesystem::path& err,
        const std::vector<std::string>& env = {}, bool stdin_pipe = false)
      : out_(out), err_(err) {
    std::vector<std::string> a = argv, e;
    for (char** p = environ; *p; ++p) e.push_back(*p);
    e.insert(e.end(), env.begin(), env.end());
    std::vector<char*> av, ev;
    for (auto& s : a) av.push_back(s.data());
    av.push_back(nullptr);
    for (auto& s : e) ev.push_back(s.data());
    ev.push_back(nullptr);
    posix_spawn_file_actions_t fa;
    posix_spawn_file_actions_init(&fa);
    int fds[2] = {-1, -1};
    if (stdin_pipe && ::pipe(fds) == 0) {
      posix_spawn_file_actions_adddup2(&fa, fds[0], 0);
      posix_spawn_file_actions_addclose(&fa, fds[1]);
      posix_spawn_file_actions_addclose(&fa, fds[0]);
    } else {
      posix_spawn_file_actions_addopen(&fa, 0, "/dev/null", O_RDONLY, 0);
    }
    posix_spawn_file_actions_addopen(&fa, 1, out.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    posix_spawn_file_actions_addopen(&fa, 2, err.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    if (posix_spawn(&pid_, av[0], &fa, nullptr, av.data(), ev.data()) != 0) pid_ = -1;
    posix_spawn_file_actions_destroy(&fa);
    if (fds[0] >= 0) {
      ::close(fds[0]);
      stdin_ = fds[1];
    }
  }
  Child(Child&& o) noexcept { *this = std::move(o); }
  Child& operator=(Child&& o) noexcept {
    std::swap(pid_, o.pid_);
    std::swap(code_, o.code_);
    std::swap(stdin_, o.stdin_);
    out_ = o.out_;
    err_ = o.err_;
    return *this;
  }
  ~Child() {
    kill(SIGKILL);
    close_input();
  }
  // Writes to its standard input (a child started with stdin_pipe).
  void send(const std::string& text) {
    if (stdin_ >= 0) (void)!::write(stdin_, text.data(), text.size());
  }
  void close_input() {
    if (stdin_ >= 0) ::close(stdin_);
    stdin_ = -1;
  }
  bool started() const { return pid_ > 0; }
  pid_t pid() const { return pid_; }
  void kill(int sig) {
    if (pid_ > 0 && code_ == kRunning) {
      ::kill(pid_, sig);
      if (sig == SIGKILL) wait(5);
    }
  }
  // The exit code (-1: killed by a signal), or kRunning if it still runs after `timeout_s`.
  int wait(double timeout_s) {
    const auto end = std::chrono::steady_clock::now() + std::chrono::duration<double>(timeout_s);
    while (pid_ > 0 && code_ == kRunning) {
      int status = 0;
      const pid_t r = ::waitpid(pid_, &status, WNOHANG);
      if (r == pid_) {
        code_ = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
        break;
      }
      if (std::chrono::steady_clock::now() > end) break;
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    }
    return code_;
  }
  std::string out() const { return read_file(out_); }
  std::string err() const { return read_file(err_); }
  // Waits until its standard output holds `text`; false after `timeout_s` or when it ended without.
  bool wait_for_output(const std::string& text, double timeout_s) {
    const auto end = std::chrono::steady_clock::now() + std::chrono::duration<double>(timeout_s);
    while (std::chrono::steady_clock::now() < end) {
      if (out().find(text) != std::string::npos) return true;
      if (wait(0) != kRunning) return out().find(text) != std::string::npos;
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
    return false;
  }
  static constexpr int kRunning = -1000;

 private:
  pid_t pid_ = -1;
  int code_ = kRunning;
  int stdin_ = -1;
  std::filesystem::path out_, err_;
};

}  // namespace stiffscope::test
