// acquisition/fake_gige.hpp - Aravis's fake GigE Vision camera inside this process (arv_gv_fake_camera), serving
// images that a function draws (the twin's rendered plate, for the tests, the benchmark and simulated sessions through
// the real Aravis code path), and network namespaces: a fake camera listens on 127.0.0.1 at the fixed GVCP port 3956,
// so two of them need two network namespaces, each with its own loopback.
#pragma once
#include <cstdint>
#include <functional>
#include <memory>
#include <opencv2/core.hpp>
#include <string>

#include "stiffscope/acquisition/frame_source.hpp"

namespace stiffscope::acquisition {

// Runs `f` on the calling thread inside the network namespace /var/run/netns/NAME and returns to this thread's own
// namespace afterwards (also when `f` throws); an empty name runs `f` where we are. Sockets opened inside keep their
// namespace. Throws std::runtime_error naming the namespace when it cannot be entered (it does not exist, not root).
void in_network_namespace(const std::string& name, const std::function<void()>& f);

// Creates (ip netns add NAME; lo up) / deletes network namespaces; needs root. Throws std::runtime_error naming the
// namespace and what failed. network_namespace_exists: /var/run/netns/NAME is there.
void create_network_namespace(const std::string& name);
void delete_network_namespace(const std::string& name);
bool network_namespace_exists(const std::string& name);

// Draws one frame: `image` is the camera's buffer seen as CV_8U (Mono8) or CV_16U (Mono16) of its current region;
// write every pixel. Called on the fake camera's thread for each frame it sends.
struct FakeFrameRequest {
  PixelFormat format = PixelFormat::Mono8;
  double exposure_s = 0;
  uint32_t gain_raw = 0;
  uint64_t frame_index = 0;  // 0, 1, 2, ... frames drawn by this camera
};
using FakeFill = std::function<void(cv::Mat& image, const FakeFrameRequest& request)>;

struct FakeGigEOptions {
  std::string netns;                 // the namespace whose 127.0.0.1 it listens on; empty: this one
  std::string serial = "GV01";
  double lost_packet_ratio = 0;      // stream packets dropped at random (0.05 = 5 %); the fake camera never resends
  double trigger_frequency_hz = 100; // how often it looks for a software trigger (its frame clock in trigger mode)
};

// One fake camera (127.0.0.1 in its namespace). Without a fill function it serves Aravis's own test pattern.
class FakeGigECamera {
 public:
  explicit FakeGigECamera(const FakeGigEOptions& options, FakeFill fill = {});
  ~FakeGigECamera();
  FakeGigECamera(const FakeGigECamera&) = delete;
  FakeGigECamera& operator=(const FakeGigECamera&) = delete;
  const FakeGigEOptions& options() const;
  uint64_t frames_drawn() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace stiffscope::acquisition
