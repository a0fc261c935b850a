// twin/twin_capture.cc - `stiffscope capture` on the twin's bench (twin_capture.hpp).
#include "stiffscope/twin/twin_capture.hpp"

#include <memory>

#include "stiffscope/analysis/twin.hpp"

namespace stiffscope::twin {

std::string CaptureSessionOptions::check() const {
  const std::string why = acquisition::CaptureSessionOptions::check();
  if (!why.empty()) return why;
  if (camera == acquisition::CameraBackend::aravis) {
    if (!effects_file.empty()) return "--effects is the twin's (--camera sim), not a real bench's";
    return "";
  }
  const std::string motion = twin.motion.check();
  if (!motion.empty()) return "twin motion: " + motion;
  return "";
}

acquisition::BenchFactory twin_bench_factory(const CaptureSessionOptions& o) {
  return [o](const acquisition::BenchSetup& s) {
    const analysis::Effects effects = o.effects_file.empty() ? analysis::Effects{} : analysis::load_effects(o.effects_file.string());
    auto bench = std::make_shared<TwinBench>(o.model, s.device, s.device.joint_set(o.joints), effects, s.steps, s.rig, s.target, o.twin);
    acquisition::CaptureBench b;
    b.clock = std::make_unique<SimulatedClock>();
    TwinCamerasOptions tc = o.twin_cameras;
    tc.seed = o.seed;
    b.cameras = std::make_unique<TwinCameras>(bench->imager(), bench->device(), *b.clock, tc);
    acquisition::Clock* c = b.clock.get();
    TwinBench* tb = bench.get();
    b.read_encoders = [tb, c](double) { return tb->read_encoders(c->now_s()); };
    b.act = [tb](int k, double t) { tb->act(k, t); };
    b.keep = bench;
    return b;
  };
}

acquisition::CaptureSessionResult run_capture_session(const CaptureSessionOptions& options,
                                                      const acquisition::CaptureCallbacks& callbacks) {
  const std::string why = options.check();
  if (!why.empty()) throw std::invalid_argument(why);
  acquisition::CaptureSessionOptions o = options;
  if (o.camera == acquisition::CameraBackend::sim) o.simulated_bench = twin_bench_factory(options);
  return acquisition::run_capture_session(o, callbacks);
}

}  // namespace stiffscope::twin
