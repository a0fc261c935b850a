// acquisition/capture_session.cc - a whole capture session (capture_session.hpp).
#include "stiffscope/acquisition/capture_session.hpp"

#include <stdexcept>

#include "stiffscope/analysis/hiphad.hpp"
#include "stiffscope/calibration/encoder.hpp"

namespace stiffscope::acquisition {

namespace fs = std::filesystem;

std::string CaptureSessionOptions::check() const {
  if (plan_file.empty()) return "--plan: no plan given";
  if (session_dir.empty()) return "--session: no session folder given";
  std::string why = capture.check();
  if (!why.empty()) return "capture settings: " + why;
  if (camera == CameraBackend::aravis) {
    why = aravis.check();
    if (!why.empty()) return "--camera aravis: " + why;
    if (!encoders.empty() && encoder_calibration.empty())
      return "--encoders needs --encoder-calibration (the counts become the wrist through it)";
  } else {
    if (!encoders.empty()) return "--encoders is for --camera aravis (the twin has its own encoders)";
  }
  return "";
}

CaptureSessionResult run_capture_session(const CaptureSessionOptions& o, const CaptureCallbacks& cb) {
  const std::string why = o.check();
  if (!why.empty()) throw std::invalid_argument(why);
  CaptureSessionResult out;
  const analysis::DeviceModel device = analysis::load_device(o.device_file.empty() ? analysis::default_device_path() : o.device_file.string());
  analysis::Plan plan = analysis::load_plan(o.plan_file.string(), device);  // nodes outside the workspace refused here
  analysis::number_captures(plan);
  const std::vector<recordings::CaptureState> steps = capture_steps(plan);
  const fs::path rig_file = o.rig_file.empty() ? vision::default_sim_rig_path() : o.rig_file;
  const vision::StereoRig rig = vision::load_rig(rig_file);
  const vision::Target target = o.target_file.empty() ? vision::hiphad_four_circle_target() : vision::load_target(o.target_file);
  out.total = static_cast<int>(steps.size());
  out.session_dir = o.session_dir;

  // The cameras and the encoders (before the session folder is touched: a camera that does not answer leaves no folder).
  CaptureBench bench;
  std::unique_ptr<Clock> clock;
  std::unique_ptr<FrameSource> cameras;
  std::unique_ptr<EncoderSource> encoder_source;
  calibration::EncoderCalibration encoder_cal;
  CaptureEnvironment env;
  env.rig = rig;
  env.target = target;
  if (o.camera == CameraBackend::sim) {
    if (!o.simulated_bench) throw std::invalid_argument("--camera sim: no simulated bench given (the twin's: twin::run_capture_session)");
    bench = o.simulated_bench(BenchSetup{device, steps, rig, target});
    clock = std::move(bench.clock);
    cameras = std::move(bench.cameras);
    env.read_encoders = bench.read_encoders;
    env.act = bench.act;
  } else {
    clock = std::make_unique<SteadyClock>();
    std::vector<GigECamera> gige;
    try {
      gige = gige_cameras(rig, o.netns);
    } catch (const std::invalid_argument& e) {
      throw std::runtime_error(e.what());
    }
    cameras = std::make_unique<AravisSource>(gige, o.aravis);
    if (!o.encoders.empty()) {
      encoder_cal = calibration::load_encoder_calibration(o.encoder_calibration);
      encoder_source = std::make_unique<StreamEncoderSource>(o.encoders);
      EncoderSource* src = encoder_source.get();
      const calibration::EncoderCalibration* cal = &encoder_cal;
      env.read_encoders = [src, cal](double timeout_s) {
        const EncoderReading r = src->read(std::chrono::milliseconds(static_cast<int64_t>(timeout_s * 1000)));
        const WristReading w = to_wrist(r, *cal);
        EncoderSample s;
        for (int i = 0; i < 3; ++i) s.counts.push_back(std::llround(r.counts[i]));
        s.wrist_m = w.wrist_m;
        return s;
      };
    }
  }
  env.cameras = cameras.get();
  env.clock = clock.get();
  env.confirm = cb.confirm;
  env.on_status = cb.on_status;
  env.on_frames = cb.on_frames;

  // The session folder.
  recordings::SessionInfo info;
  info.device = o.device_file.empty() ? fs::path(analysis::default_device_path()) : o.device_file;
  info.rig = rig_file;
  info.plan = o.plan_file;
  info.operator_name = o.operator_name;
  info.notes = o.notes;
  info.cameras.clear();
  for (const vision::RigCamera& c : rig.cameras) info.cameras.push_back(c.name);
  recordings::SessionWriter writer = o.resume ? recordings::SessionWriter::resume(o.session_dir, info, &out.resume)
                                              : recordings::SessionWriter::create(o.session_dir, info);
  if (cb.on_ready) cb.on_ready(env);
  out.run = run_capture(writer, steps, env, o.capture);
  return out;
}

}  // namespace stiffscope::acquisition
