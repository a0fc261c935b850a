// stiffscope capture: the operator's measurement session (acquisition/capture_session.hpp): for each capture of the
// plan, guidance to the node, the unloaded reference, the load prompt, the settle wait, the loaded capture and its
// displacement at once; --camera sim runs it on the twin, --camera aravis on the rig's GigE cameras.
#include <unistd.h>

#include <cstdio>
#include <iostream>
#include <memory>

#include "command.hpp"
#include "options.hpp"
#include "stiffscope/acquisition/capture_session.hpp"
#include "stiffscope/acquisition/live_view.hpp"

namespace {

namespace acq = stiffscope::acquisition;

struct Options {
  std::string plan, session, rig, device, effects, camera = "sim", model = "vjm", joints = "thesis";
  std::string encoders, encoder_calibration, pixel_format = "Mono12", trigger_line, operator_name;
  bool resume = false, yes = false;
  int view_port = -1;  // -1: no live view
  uint64_t seed = 1;
  int averaging = 4, packet_size_bytes = 0;
  double exposure_s = 0.01, gain_db = 0, tolerance_mm = 0.5, settle_timeout_s = 60;
};
auto opts = std::make_shared<Options>();

// The terminal: transient lines (guidance, settle wait) overwrite each other on a TTY; everything else is one line.
class Terminal {
 public:
  Terminal() : tty_(::isatty(1)) {}
  void show(const acq::CaptureStatus& s) {
    using P = acq::CaptureStatus::Phase;
    const bool transient = s.phase == P::positioning || s.phase == P::settling || s.phase == P::grabbing;
    if (tty_) {
      std::printf("\r\033[K%s%s", s.line.c_str(), transient ? "" : "\n");
    } else if (!transient || s.line.substr(0, 24) != last_.substr(0, 24)) {
      std::printf("%s\n", s.line.c_str());  // plain lines: one per kind of transient line
    }
    last_ = s.line;
    std::fflush(stdout);
  }

 private:
  bool tty_;
  std::string last_;
};

// NAME (config/<folder>/NAME.yaml of the sources) or a FILE.
std::string named_file(const std::string& v, const std::string& folder) {
  if (v.empty() || v.find('/') != std::string::npos || v.find(".yaml") != std::string::npos) return v;
  return std::string(STIFFSCOPE_SOURCE_DIR) + "/config/" + folder + "/" + v + ".yaml";
}

int run(const Options& o) {
  acq::CaptureSessionOptions s;
  s.plan_file = named_file(o.plan, "plans");
  s.session_dir = o.session;
  s.rig_file = o.rig;
  s.device_file = o.device;
  s.effects_file = o.effects.empty() ? std::filesystem::path() : std::filesystem::path(named_file(o.effects, "effects"));
  s.camera = o.camera == "aravis" ? acq::CameraBackend::aravis : acq::CameraBackend::sim;
  s.resume = o.resume;
  s.operator_name = o.operator_name;
  s.model = stiffscope::app::full_model_option(o.model);
  s.joints = o.joints;
  s.seed = o.seed;
  const auto pf = acq::parse_pixel_format(o.pixel_format);
  if (!pf) throw CLI::ValidationError("--pixel-format", "must be Mono8, Mono12, Mono12Packed or Mono16 (got " + o.pixel_format + ")");
  s.capture.camera.pixel_format = *pf;
  s.capture.camera.exposure_s = o.exposure_s;
  s.capture.camera.gain_db = o.gain_db;
  s.capture.camera.averaging = o.averaging;
  s.capture.camera.packet_size_bytes = o.packet_size_bytes;
  s.capture.position_tolerance_m = o.tolerance_mm * 1e-3;
  s.capture.settle.timeout_s = o.settle_timeout_s;
  if (!o.trigger_line.empty()) {
    s.aravis.trigger = acq::TriggerMode::hardware;
    s.aravis.trigger_line = o.trigger_line;
  }
  s.netns = acq::gige_netns_from_env();
  s.encoders = o.encoders;
  s.encoder_calibration = o.encoder_calibration;
  const std::string why = s.check();
  if (!why.empty()) throw CLI::ValidationError(why);

  Terminal term;
  std::unique_ptr<acq::LiveView> view;
  acq::CaptureCallbacks cb;
  if (!o.yes)
    cb.confirm = [](const std::string&) {
      std::string answer;
      if (!std::getline(std::cin, answer)) return false;  // end of input: stop (the session stays resumable)
      return answer != "q" && answer != "stop";
    };
  cb.on_status = [&](const acq::CaptureStatus& st) {
    term.show(st);
    if (view) view->update_status(st);
  };
  cb.on_frames = [&](const std::vector<acq::Frame>& f, const acq::CaptureStatus&) {
    if (view) view->update_frames(f);
  };
  cb.on_ready = [&](const acq::CaptureEnvironment& env) {
    if (o.view_port < 0) return;
    std::vector<std::string> names;
    for (int k = 0; k < env.cameras->camera_count(); ++k) names.push_back(env.cameras->camera_name(k));
    view = std::make_unique<acq::LiveView>(o.view_port, env.target, names);
    std::printf("live view: %s\n", view->url().c_str());
    std::fflush(stdout);
  };
  const acq::CaptureSessionResult r = acq::run_capture_session(s, cb);
  if (o.resume) {
    if (r.resume.created) std::printf("resume: %s held no session; started it\n", o.session.c_str());
    else std::printf("resume: %d captures were recorded%s%s\n", r.resume.complete_captures,
                     r.resume.adopted >= 0 ? ("; capture " + std::to_string(r.resume.adopted) + " was complete and is now recorded").c_str() : "",
                     r.resume.removed >= 0 ? ("; the half-written capture " + std::to_string(r.resume.removed) + " was removed").c_str() : "");
  }
  std::printf("%d captures taken in this run (%d of %d in the session); %lld incomplete sets dropped and grabbed again, %lld packets missing, %lld resent\n",
              r.run.captured, r.run.first + r.run.captured, r.total, static_cast<long long>(r.run.frames_dropped),
              static_cast<long long>(r.run.missing_packets), static_cast<long long>(r.run.resent_packets));
  if (!r.run.stopped.empty()) {
    std::fprintf(stderr, "capture stopped: %s; the %d captures written are intact: run again with --resume to go on.\n", r.run.stopped.c_str(),
                 r.run.first + r.run.captured);
    return 1;
  }
  std::printf("session %s is complete -> %s\n", o.session.c_str(), "stiffscope process --session DIR");
  return 0;
}

stiffscope::app::Register reg("capture", "Capture a measurement session: guidance, reference, load, settle, loaded, displacement", [](CLI::App& app) {
  app.add_option("--plan", opts->plan, "plan NAME (config/plans/NAME.yaml) or FILE")->required();
  app.add_option("--session", opts->session, "session folder to write (new, or --resume)")->required();
  app.add_option("--rig", opts->rig, "rig file (default config/rig_sim.yaml, the twin's)");
  app.add_option("--camera", opts->camera, "sim (the twin) | aravis (the rig's GigE cameras)")->check(CLI::IsMember({"sim", "aravis"}))->capture_default_str();
  app.add_flag("--resume", opts->resume, "continue an interrupted session");
  app.add_flag("--yes", opts->yes, "no prompts (scripted or simulated use)");
  app.add_option("--view", opts->view_port, "serve the live view on 127.0.0.1:PORT (0: any free port)")->expected(0, 1)->default_str("8765")->check(CLI::Range(0, 65535));
  app.add_option("--device", opts->device, "device file (default config/hiphad.yaml)");
  app.add_option("--effects", opts->effects, "--camera sim: the twin's effects NAME or FILE");
  app.add_option("--model", opts->model, "--camera sim: model the twin is built on: vjm | sma")->capture_default_str();
  app.add_option("--joints", opts->joints, "--camera sim: joint stiffness set of the device file")->capture_default_str();
  app.add_option("--seed", opts->seed, "--camera sim: image noise seed")->capture_default_str();
  app.add_option("--encoders", opts->encoders, "--camera aravis: encoder counts from FILE, a named pipe or - (stdin)");
  app.add_option("--encoder-calibration", opts->encoder_calibration, "--camera aravis: encoder calibration file (stiffscope encoders --json)");
  app.add_option("--pixel-format", opts->pixel_format, "Mono8 | Mono12 | Mono12Packed | Mono16")->capture_default_str();
  app.add_option("--exposure-s", opts->exposure_s, "exposure time, s")->check(CLI::Range(1e-6, 10.0))->capture_default_str();
  app.add_option("--gain-db", opts->gain_db, "gain, dB")->check(CLI::Range(-48.0, 48.0))->capture_default_str();
  app.add_option("--averaging", opts->averaging, "frames averaged per state")->check(CLI::Range(1, 1000))->capture_default_str();
  app.add_option("--packet-size-bytes", opts->packet_size_bytes, "GigE stream packet size (0: the camera's)")->check(CLI::Range(0, 65500));
  app.add_option("--trigger-line", opts->trigger_line, "--camera aravis: a hardware trigger on this input line (e.g. Line0) instead of software triggers");
  app.add_option("--tolerance-mm", opts->tolerance_mm, "how close to the node the wrist must be, mm")->check(CLI::Range(0.001, 10.0))->capture_default_str();
  app.add_option("--settle-timeout-s", opts->settle_timeout_s, "give up when the images have not settled after this long, s")->check(CLI::Range(0.1, 3600.0))->capture_default_str();
  app.add_option("--operator", opts->operator_name, "the operator's name (recorded)");
  return [] { return run(*opts); };
});

}  // namespace
