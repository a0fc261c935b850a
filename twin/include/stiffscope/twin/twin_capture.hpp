// twin/twin_capture.hpp - `stiffscope capture` on the twin's bench: the capture session of acquisition
// (capture_session.hpp) with the twin's device, cameras, encoders and clock (twin_bench.hpp) as its simulated bench.
// The effects and the seed are the twin's and are recorded nowhere (the truth stays out of the session).
#pragma once
#include <filesystem>
#include <string>

#include "stiffscope/acquisition/capture_session.hpp"
#include "stiffscope/twin/twin_bench.hpp"

namespace stiffscope::twin {

struct CaptureSessionOptions : acquisition::CaptureSessionOptions {
  // The twin (camera sim): model, joints, effects, seed, motion and cameras.
  analysis::ModelKind model = analysis::ModelKind::Vjm;
  std::string joints = "thesis";
  std::filesystem::path effects_file;
  uint64_t seed = 1;
  TwinBenchOptions twin;
  TwinCamerasOptions twin_cameras;
  // Empty when usable, else one sentence naming the option (the capture's own checks first).
  std::string check() const;
};

// The twin's bench for acquisition::run_capture_session: a TwinBench of the options' model, joints and effects, a
// simulated clock, the twin's cameras seeded with options.seed, its encoders and the operator's hands.
acquisition::BenchFactory twin_bench_factory(const CaptureSessionOptions& options);

// acquisition::run_capture_session with the twin's bench for camera sim (the lab's cameras for camera aravis).
acquisition::CaptureSessionResult run_capture_session(const CaptureSessionOptions& options,
                                                      const acquisition::CaptureCallbacks& callbacks = {});

}  // namespace stiffscope::twin
