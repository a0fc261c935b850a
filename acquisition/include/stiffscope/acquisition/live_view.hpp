// acquisition/live_view.hpp - the operator's live view of a capture session: a small web page served on 127.0.0.1 only
// (cpp-httplib) showing both cameras' latest frames with the detected circles drawn over them, the device's position
// against the target node, the settle indicator, the session's progress and the last displacement with its
// uncertainty. It updates by itself (the page polls /status.json and reloads /frame/K.jpg when a new frame came); it
// needs nothing from the internet.
#pragma once
#include <memory>
#include <string>
#include <vector>

#include "stiffscope/acquisition/capture_driver.hpp"

namespace stiffscope::acquisition {

class LiveView {
 public:
  // Listens on 127.0.0.1:port (0: a free port; see port()). Throws std::runtime_error naming the port when it is taken.
  LiveView(int port, const vision::Target& target, std::vector<std::string> camera_names);
  ~LiveView();
  LiveView(const LiveView&) = delete;
  LiveView& operator=(const LiveView&) = delete;
  int port() const;
  std::string url() const;  // http://127.0.0.1:PORT/

  // What the driver reports (thread-safe, cheap: the circles are found on the view's own thread, at most twice a second).
  void update_status(const CaptureStatus& status);
  void update_frames(const std::vector<Frame>& frames);

  // The page and the JSON as served (for tests without a browser).
  static std::string page_html();
  std::string status_json() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace stiffscope::acquisition
