// acquisition/clock.hpp - the time the capture driver waits on: an interface (now, sleep) and the system's steady
// clock behind it. A simulated bench brings its own clock (the twin's, twin/twin_device.hpp).
#pragma once
#include <chrono>

namespace stiffscope::acquisition {

class Clock {
 public:
  virtual ~Clock() = default;
  virtual double now_s() const = 0;   // seconds since some start
  virtual void sleep_s(double s) = 0;
};

// The system's steady clock, counted from its construction.
class SteadyClock : public Clock {
 public:
  SteadyClock() : start_(std::chrono::steady_clock::now()) {}
  double now_s() const override;
  void sleep_s(double s) override;

 private:
  std::chrono::steady_clock::time_point start_;
};

}  // namespace stiffscope::acquisition
