// stiffscope capture: the operator's measurement session (acquisition/capture_session.hpp): for each capture of the
// plan, guidance to the node, the unloaded reference, the load prompt, the settle wait, the loaded capture and its
// displacement at once; --camera sim runs it on the twin (twin/twin_capture.hpp), --camera aravis on the rig's GigE
// cameras.
#include <unistd.h>

#include <cstdio>
#include <iostream>
#include <memory>

#include "command.hpp"
#include "options.hpp"
#include "stiffscope/acquisition/capture_session.hpp"
#include "stiffscope/acquisition/live_view.hpp"
#include "stiffscope/twin/twin_capture.hpp"

namespace {

namespace acq = stiffscope::acquisition;
namespace twin = stiffscope::twin;
namespace a = stiffscope::app;

struct Options {
  std::string plan, session, rig, device, effects, camera = "sim", joints = "thesis";
  std::string encoders, encoder_calibration, pixel_format = "Mono12", trigger_line, operator_name;
  stiffscope::analysis::ModelKind model = stiffscope::analysis::ModelKind::Vjm;
  bool resume = false, yes = false;
  int view_port = -1;  // -1: no live view
  uint64_t seed = 1;
  int averaging = 4, packet_size_bytes = 0;
  double exposure_s = 0.01, gain_db = 0, tolerance_mm = 0.5, settle_timeout_s = 60;
};

// The terminal: transient lines (guidance, settle wait) overwrite each other on a TTY; everything else is one line.
class Terminal {
 public:
  Terminal() : tty_(::isatty(1)) {}
  void show(const acq::CaptureStatus& s) {
    using P = acq::CaptureStatus::Phase;
    const bool transient = s.phase == P::positioning || s.phase == P::settling || s.phase == P::grabbing;
    if (tty_) {
      // A transient line overwrites the one before it while it is of the same kind; the last line of each kind stays.
      const bool same_kind = last_transient_ && s.phase == last_phase_ && s.capture == last_capture_;
      if (transient && last_transient_ && !same_kind) std::printf("\n");
      std::printf("\r\033[K%s%s", s.line.c_str(), transient ? "" : "\n");
      last_transient_ = transient;
      last_phase_ = s.phase;
      last_capture_ = s.capture;
    } else if (!transient || s.line.substr(0, 24) != last_.substr(0, 24)) {
      std::printf("%s\n", s.line.c_str());  // plain lines: one per kind of transient line
    }
    last_ = s.line;
    std::fflush(stdout);
  }

 private:
  bool tty_;
  bool last_transient_ = false;
  acq::CaptureStatus::Phase last_phase_ = acq::CaptureStatus::Phase::done;
  int last_capture_ = -1;
  std::string last_;
};

twin::CaptureSessionOptions session_options(const Options& o) {
  twin::CaptureSessionOptions s;
  s.plan_file = o.plan;
  s.session_dir = o.session;
  s.rig_file = o.rig;
  s.device_file = o.device;
  s.effects_file = o.effects;
  s.camera = o.camera == "aravis" ? acq::CameraBackend::aravis : acq::CameraBackend::sim;
  s.resume = o.resume;
  s.operator_name = o.operator_name;
  s.model = o.model;
  s.joints = o.joints;
  s.seed = o.seed;
  s.capture.camera.pixel_format = *acq::parse_pixel_format(o.pixel_format);  // add_choice: one of the four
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
  return s;
}

int run(const Options& o) {
  const twin::CaptureSessionOptions s = session_options(o);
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
  acq::CaptureSessionResult r;
  try {
    r = twin::run_capture_session(s, cb);
  } catch (const std::exception& e) {
    throw a::RunError(e.what());
  }
  if (o.resume) {
    if (r.resume.created) std::printf("resume: %s held no session; started it\n", o.session.c_str());
    else std::printf("resume: %d captures were recorded%s%s\n", r.resume.complete_captures,
                     r.resume.adopted >= 0 ? ("; capture " + std::to_string(r.resume.adopted) + " was complete and is now recorded").c_str() : "",
                     r.resume.removed >= 0 ? ("; the half-written capture " + std::to_string(r.resume.removed) + " was removed").c_str() : "");
  }
  std::printf("%d captures taken in this run (%d of %d in the session); %lld incomplete sets dropped and grabbed again, %lld packets missing, %lld resent\n",
              r.run.captured, r.run.first + r.run.captured, r.total, static_cast<long long>(r.run.frames_dropped),
              static_cast<long long>(r.run.missing_packets), static_cast<long long>(r.run.resent_packets));
  std::fflush(stdout);
  if (!r.run.stopped.empty())
    throw a::RunError("capture stopped: " + r.run.stopped + "; the " + std::to_string(r.run.first + r.run.captured) +
                      " captures written are intact: run again with --resume to go on");
  std::printf("session %s is complete (stiffscope process --session %s measures it)\n", o.session.c_str(), o.session.c_str());
  if (view && !o.yes) {  // the operator still sees the last displacement until they close the view
    std::printf("press Enter to close the live view\n");
    std::fflush(stdout);
    std::string line;
    std::getline(std::cin, line);
  }
  return 0;
}

a::Register reg(
    "capture", "Capture a measurement session: guidance to each node, reference, load, settle, loaded, displacement at once",
    [](CLI::App& app, a::Files& io) {
      auto o = std::make_shared<Options>();
      o->rig = a::config_path("rig_sim.yaml");
      a::add_plan(app, io, o->plan, "the plan to capture")->required();
      a::add_output_dir(app, io, "--session", o->session, "session folder to write (new, or with --resume the one to go on with)")->required();
      a::add_input(app, io, "--rig", o->rig, "rig file", "rig file (default config/rig_sim.yaml, the twin's rig)");
      a::add_choice(app, "--camera", o->camera, {"sim", "aravis"}, "sim (the twin) or aravis (the rig's GigE cameras; default sim)");
      app.add_flag("--resume", o->resume, "continue an interrupted session");
      app.add_flag("--yes", o->yes, "no prompts (scripted or simulated use)");
      CLI::Option* view = app.add_option_function<std::string>(
             "--view",
             [o](const std::string& v) {
               o->view_port = v.empty() ? 8765 : static_cast<int>(a::parse_integer(v, "--view", 0, 65535));
             },
             "serve the live view on 127.0.0.1:PORT (default 8765; 0: any free port, printed)")
          ->expected(0, 1)
          ->type_name("PORT");
      a::add_device(app, io, o->device);
      a::add_effects(app, io, o->effects, "--camera sim: the twin's effects");
      a::add_model(app, o->model, true);
      a::add_joints(app, o->joints);
      a::add_seed(app, o->seed, "--camera sim: image noise seed");
      app.add_option("--encoders", o->encoders, "--camera aravis: encoder counts from FILE, a named pipe or - (standard input)")
          ->type_name("FILE|PIPE|-");
      a::add_input(app, io, "--encoder-calibration", o->encoder_calibration, "encoder calibration file",
                   "--camera aravis: encoder calibration file (stiffscope encoders --json)");
      a::add_choice(app, "--pixel-format", o->pixel_format, {"Mono8", "Mono12", "Mono12Packed", "Mono16"}, "pixel format (default Mono12)");
      a::add_real(app, "--exposure-s", o->exposure_s, {1e-6, 10, false, false, "s"}, "exposure time (default 0.01 s)");
      a::add_real(app, "--gain-db", o->gain_db, {-48, 48, false, false, "dB"}, "gain (default 0 dB)");
      a::add_integer(app, "--averaging", o->averaging, 1, 1000, "frames averaged per state (default 4)");
      a::add_integer(app, "--packet-size-bytes", o->packet_size_bytes, 0, 65500, "GigE stream packet size (0: the camera's)");
      app.add_option("--trigger-line", o->trigger_line,
                     "--camera aravis: a hardware trigger on this input line (e.g. Line0) instead of software triggers")
          ->type_name("LINE");
      a::add_real(app, "--tolerance-mm", o->tolerance_mm, {0, 10, true, false, "mm"}, "how close to the node the wrist must be (default 0.5 mm)");
      a::add_real(app, "--settle-timeout-s", o->settle_timeout_s, {0.1, 3600, false, false, "s"},
                  "give up when the images have not settled after this long (default 60 s)");
      app.add_option("--operator", o->operator_name, "the operator's name (recorded)")->type_name("NAME");
      app.footer(a::examples(
          {"stiffscope capture --plan thesis --session s1 --camera sim --yes --view 8765",
           "stiffscope capture --plan thesis --session lab1 --rig rig.yaml --camera aravis --encoders - --encoder-calibration enc.json"},
          "Prompts wait for Enter (q stops; the session stays resumable: run again with --resume). --camera sim captures the "
          "twin through the same driver; its effects and seed are not recorded in the session."));
      return [o, view] {
        if (view->count() > 0 && o->view_port < 0) o->view_port = 8765;  // --view without a port
        return run(*o);
      };
    });

}  // namespace
