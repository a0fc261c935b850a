// acquisition/clock.cc - the system's steady clock (clock.hpp).
#include "stiffscope/acquisition/clock.hpp"

#include <thread>

namespace stiffscope::acquisition {

double SteadyClock::now_s() const { return std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count(); }
void SteadyClock::sleep_s(double s) {
  if (s > 0) std::this_thread::sleep_for(std::chrono::duration<double>(s));
}

}  // namespace stiffscope::acquisition
