// apps/progress.hpp - the progress line of long commands on stderr. Libraries report through a callback
// `std::function<void(size_t done, size_t total)>` (progress_callback()); this turns it into
// - on a terminal: one line, rewritten in place at most 10 times a second: "blindtest: 12/200 trials, 0:31 elapsed, about 8:10 left";
// - otherwise (a log file, a pipe): the same text as plain lines, at most one per `interval_s` (default 10 s), and a
//   last line when the work ends if any line was printed (a short run stays silent).
#pragma once
#include <chrono>
#include <cstddef>
#include <functional>
#include <mutex>
#include <ostream>
#include <string>

namespace stiffscope::app {

using ProgressCallback = std::function<void(std::size_t done, std::size_t total)>;

class Progress {
 public:
  using Clock = std::function<double()>;  // seconds, monotonic

  // label: "blindtest"; unit: what is counted ("trials").
  Progress(std::string label, std::string unit, std::ostream& out, bool terminal, double interval_s = 10,
           Clock clock = steady_seconds);
  // On stderr; terminal = isatty(2).
  static Progress on_stderr(std::string label, std::string unit);
  ~Progress();  // finish()

  void update(std::size_t done, std::size_t total);  // thread-safe
  ProgressCallback callback();                       // calls update(); valid while this object lives
  void finish();                                     // ends the line (terminal) or prints the last one

  // "12/200 trials, 0:31 elapsed, about 8:10 left" (no estimate before the first item is done)
  static std::string text(std::size_t done, std::size_t total, const std::string& unit, double elapsed_s);
  static double steady_seconds();

 private:
  void print(std::size_t done, std::size_t total, double now);
  std::string label_, unit_;
  std::ostream& out_;
  bool terminal_;
  double interval_s_;
  Clock clock_;
  double start_ = 0, last_ = -1;
  std::size_t done_ = 0, total_ = 0;
  bool printed_ = false, finished_ = false;
  std::mutex mu_;
};

}  // namespace stiffscope::app
