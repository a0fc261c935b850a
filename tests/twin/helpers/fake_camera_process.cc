// A fake GigE camera in its own process (so that a test can kill it): Aravis's in-process fake camera on 127.0.0.1 in
// network namespace NETNS, serving camera CAMERA's view of the twin's plate at rest at the centre node of the simulated
// rig (config/rig_sim.yaml), with fresh noise in every frame. Prints "ready" once it listens; runs until killed.
//   fake_camera_process NETNS SERIAL CAMERA [LOST_RATIO]
#include <sys/prctl.h>

#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <thread>

#include "stiffscope/acquisition/fake_gige.hpp"
#include "stiffscope/twin/twin_device.hpp"
#include "stiffscope/twin/twin_imager.hpp"

using namespace stiffscope;
using namespace stiffscope::acquisition;
using namespace stiffscope::twin;

namespace {
volatile std::sig_atomic_t stop = 0;
void on_signal(int) { stop = 1; }
}  // namespace

int main(int argc, char** argv) {
  if (argc < 4) {
    std::fprintf(stderr, "usage: fake_camera_process NETNS SERIAL CAMERA [LOST_RATIO]\n");
    return 2;
  }
  ::prctl(PR_SET_PDEATHSIG, SIGTERM);  // a test that dies takes its cameras with it
  std::signal(SIGTERM, on_signal);
  std::signal(SIGINT, on_signal);
  const int camera = std::atoi(argv[3]);
  try {
    const vision::StereoRig rig = vision::load_default_sim_rig();
    TwinImager imager(rig, vision::hiphad_four_circle_target());
    PlateView view;
    view.settled = vision::device_from_plate(*rig.plate, Eigen::Vector3d(0.22, 0.22, 0.22));
    FakeGigEOptions o;
    o.netns = argv[1];
    o.serial = argv[2];
    o.lost_packet_ratio = argc > 4 ? std::atof(argv[4]) : 0;
    FakeGigECamera cam(o, [&](cv::Mat& img, const FakeFrameRequest& r) {
      imager.frame_into(img, camera, view, r.format, r.exposure_s > 0 ? r.exposure_s : 0.01, 0, twin_frame_seed(7, r.frame_index, camera));
    });
    std::printf("ready\n");
    std::fflush(stdout);
    while (!stop) std::this_thread::sleep_for(std::chrono::milliseconds(50));
  } catch (const std::exception& e) {
    std::fprintf(stderr, "fake_camera_process: %s\n", e.what());
    return 1;
  }
  return 0;
}
