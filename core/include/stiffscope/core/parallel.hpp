// core/parallel.hpp - the one thread pool: items 0..n-1 handed out one at a time to at most `threads` threads.
#pragma once
#include <cstddef>
#include <functional>

namespace stiffscope::core {

// Runs body(i) for every i in [0, n) on min(threads, n) threads, the calling thread being one of them (threads <= 1:
// in order on the caller). A body that writes only its own item's result gives results independent of the thread
// count. progress(done, n), if given, is called under a lock after each item. The first exception a body throws stops
// the hand-out of further items; once every thread has stopped it is rethrown (later ones are dropped).
void parallel_for(std::size_t n, int threads, const std::function<void(std::size_t)>& body,
                  const std::function<void(std::size_t done, std::size_t total)>& progress = {});

// The number of hardware threads (at least 1).
int hardware_threads();

}  // namespace stiffscope::core
