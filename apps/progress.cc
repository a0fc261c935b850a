// apps/progress.cc - see progress.hpp.
#include "progress.hpp"

#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <iostream>

namespace stiffscope::app {

namespace {
std::string clock_text(double s) {
  const long t = std::lround(std::max(0.0, s));
  char b[32];
  if (t >= 3600) std::snprintf(b, sizeof b, "%ld:%02ld:%02ld", t / 3600, (t / 60) % 60, t % 60);
  else std::snprintf(b, sizeof b, "%ld:%02ld", t / 60, t % 60);
  return b;
}
}  // namespace

double Progress::steady_seconds() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

Progress::Progress(std::string label, std::string unit, std::ostream& out, bool terminal, double interval_s, Clock clock)
    : label_(std::move(label)), unit_(std::move(unit)), out_(out), terminal_(terminal), interval_s_(interval_s),
      clock_(std::move(clock)) {
  start_ = clock_();
}

Progress Progress::on_stderr(std::string label, std::string unit) {
  return Progress(std::move(label), std::move(unit), std::cerr, ::isatty(STDERR_FILENO) == 1);
}

Progress::~Progress() { finish(); }

std::string Progress::text(std::size_t done, std::size_t total, const std::string& unit, double elapsed_s) {
  std::string s = std::to_string(done) + "/" + std::to_string(total) + " " + unit + ", " + clock_text(elapsed_s) + " elapsed";
  if (done > 0 && done < total) s += ", about " + clock_text(elapsed_s / done * (total - done)) + " left";
  return s;
}

void Progress::print(std::size_t done, std::size_t total, double now) {
  const std::string line = label_ + ": " + text(done, total, unit_, now - start_);
  if (terminal_) out_ << "\r\033[K" << line << std::flush;
  else out_ << line << "\n" << std::flush;
  printed_ = true;
  last_ = now;
}

void Progress::update(std::size_t done, std::size_t total) {
  std::lock_guard<std::mutex> lock(mu_);
  if (finished_) return;
  done_ = done;
  total_ = total;
  const double now = clock_();
  if (terminal_) {
    if (last_ < 0 || now - last_ >= 0.1 || done == total) print(done, total, now);
  } else if (now - (last_ < 0 ? start_ : last_) >= interval_s_ && done < total) {
    print(done, total, now);
  }
}

ProgressCallback Progress::callback() {
  return [this](std::size_t done, std::size_t total) { update(done, total); };
}

void Progress::finish() {
  std::lock_guard<std::mutex> lock(mu_);
  if (finished_) return;
  finished_ = true;
  if (terminal_) {
    if (printed_) out_ << "\n" << std::flush;
  } else if (printed_) {
    print(done_, total_, clock_());
  }
}

}  // namespace stiffscope::app
