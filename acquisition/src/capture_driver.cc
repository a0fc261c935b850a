// acquisition/capture_driver.cc - the one capture driver (capture_driver.hpp).
#include "stiffscope/acquisition/capture_driver.hpp"

#include <cmath>
#include <cstdio>
#include <map>
#include <sstream>
#include <stdexcept>

namespace stiffscope::acquisition {

namespace {

using recordings::CaptureState;
using recordings::Role;

std::string mm3(const Eigen::Vector3d& v_m) {
  char b[96];
  std::snprintf(b, sizeof b, "(%.2f, %.2f, %.2f) mm", v_m.x() * 1e3, v_m.y() * 1e3, v_m.z() * 1e3);
  return b;
}

Eigen::Vector3d node_of(const CaptureState& s) { return Eigen::Vector3d(s.node_mm[0], s.node_mm[1], s.node_mm[2]) * 1e-3; }

bool same_node(const CaptureState& a, const CaptureState& b) { return (node_of(a) - node_of(b)).norm() < 1e-6; }

std::string grams(double level_n, double g) {
  char b[32];
  std::snprintf(b, sizeof b, "%.0f g", level_n / g * 1000);
  return b;
}

std::string pulley(const CaptureState& s) { return "the " + s.direction() + " pulley"; }

}  // namespace

const char* phase_name(CaptureStatus::Phase p) {
  switch (p) {
    case CaptureStatus::Phase::positioning: return "positioning";
    case CaptureStatus::Phase::waiting: return "waiting";
    case CaptureStatus::Phase::settling: return "settling";
    case CaptureStatus::Phase::grabbing: return "grabbing";
    case CaptureStatus::Phase::captured: return "captured";
    case CaptureStatus::Phase::measured: return "measured";
    case CaptureStatus::Phase::done: return "done";
  }
  return "?";
}

std::vector<CaptureState> capture_steps(const analysis::Plan& p) {
  std::map<int, CaptureState> by_index;
  for (size_t i = 0; i < p.items.size(); ++i) {
    const analysis::PlannedMeasurement& m = p.items[i];
    const std::string where = "plan " + p.name + " item " + std::to_string(i);
    if (m.reference_capture < 0 || m.reference_capture >= m.capture_index)
      throw std::invalid_argument(where + ": its reference capture " + std::to_string(m.reference_capture) + " is not before its capture " +
                                  std::to_string(m.capture_index));
    const auto [axis, sign] = analysis::parse_direction(m.direction);
    CaptureState s;
    s.role = Role::loaded;
    s.reference_capture = m.reference_capture;
    for (int k = 0; k < 3; ++k) s.node_mm[static_cast<size_t>(k)] = m.node_m[k] * 1e3;
    s.load_axis = axis + 1;
    s.load_sign = static_cast<int>(sign);
    s.load_level_n = m.load_level_n;
    s.branch = m.branch;
    s.repetition = m.repetition;
    s.plan_item = static_cast<int>(i);
    s.time_s = std::numeric_limits<double>::quiet_NaN();  // the writer stamps the time of the capture
    if (!by_index.emplace(m.capture_index, s).second) throw std::invalid_argument(where + ": capture " + std::to_string(m.capture_index) + " is numbered twice");
    CaptureState r = s;
    r.role = Role::reference;
    r.reference_capture = -1;
    r.load_level_n = 0;
    r.branch = "loading";
    r.plan_item = -1;
    auto [it, fresh] = by_index.emplace(m.reference_capture, r);
    if (!fresh && (it->second.role != Role::reference || !same_node(it->second, s)))
      throw std::invalid_argument(where + ": its reference capture " + std::to_string(m.reference_capture) + " is not an unloaded capture at its node");
  }
  std::vector<CaptureState> out;
  for (const auto& [k, s] : by_index) {
    if (k != static_cast<int>(out.size())) throw std::invalid_argument("plan " + p.name + ": capture " + std::to_string(out.size()) + " is missing from its numbering");
    out.push_back(s);
  }
  return out;
}

std::string load_instruction(const CaptureState* prev, const CaptureState& next, double g) {
  const bool prev_loaded = prev && prev->role == Role::loaded && prev->load_level_n > 0;
  if (next.role == Role::reference) {
    if (!prev_loaded) return "";
    return "remove the weights (" + grams(prev->load_level_n, g) + ") from " + pulley(*prev);
  }
  if (prev_loaded && same_node(*prev, next) && prev->direction() == next.direction()) {
    const double d = next.load_level_n - prev->load_level_n;
    if (d > 0) return "add " + grams(d, g) + " on " + pulley(next) + " (" + grams(next.load_level_n, g) + " in all)";
    if (d < 0) return "remove " + grams(-d, g) + " from " + pulley(next) + " (leaving " + grams(next.load_level_n, g) + ")";
    return "keep " + grams(next.load_level_n, g) + " on " + pulley(next);
  }
  std::string s;
  if (prev_loaded) s = "remove the weights (" + grams(prev->load_level_n, g) + ") from " + pulley(*prev) + " and ";
  return s + "hang " + grams(next.load_level_n, g) + " on " + pulley(next);
}

std::string CaptureOptions::check() const {
  std::string why = camera.check();
  if (!why.empty()) return why;
  why = settle.check();
  if (!why.empty()) return why;
  if (!(position_tolerance_m > 0 && position_tolerance_m <= 0.01)) return "position_tolerance_m must be within 0 and 10 mm";
  if (position_readings < 1 || position_readings > 100) return "position_readings must be 1 to 100";
  if (!(guidance_period_s >= 0 && guidance_period_s <= 10)) return "guidance_period_s must be 0 to 10 s";
  if (!(guidance_timeout_s > 0)) return "guidance_timeout_s must be positive";
  if (!(encoder_timeout_s > 0 && encoder_timeout_s <= 60)) return "encoder_timeout_s must be within 0 and 60 s";
  if (!(grab.timeout_s > 0 && grab.timeout_s <= 60)) return "the grab timeout must be within 0 and 60 s";
  if (grab.max_dropped < 0) return "max_dropped must not be negative";
  return "";
}

namespace {

// A stop of the run with one sentence (not an error of the program).
struct Stop {
  std::string why;
};

class Driver {
 public:
  Driver(recordings::SessionWriter& w, const std::vector<CaptureState>& steps, CaptureEnvironment& env, const CaptureOptions& o)
      : w_(w), steps_(steps), env_(env), o_(o) {}

  CaptureResult run() {
    CaptureResult r;
    r.total = static_cast<int>(steps_.size());
    r.first = w_.next_index();
    status_.total = r.total;
    status_.settle_needed = o_.settle.still_frames;
    status_.done = w_.next_index();
    try {
      env_.cameras->configure_all(o_.camera);
      for (int k = w_.next_index(); k < r.total; ++k) {
        take(k, r);
        ++r.captured;
        status_.done = w_.next_index();
      }
      r.complete = w_.next_index() == r.total;
      status_.phase = CaptureStatus::Phase::done;
      status_.line = "session complete: " + std::to_string(w_.next_index()) + " captures";
      emit();
    } catch (const Stop& s) {
      r.stopped = s.why;
    } catch (const AcquisitionError& e) {
      r.stopped = e.what();
    }
    r.frames_dropped = dropped_;
    r.missing_packets = missing_;
    r.resent_packets = resent_;
    return r;
  }

 private:
  double now() const { return env_.clock->now_s(); }
  void emit() {
    if (env_.on_status) env_.on_status(status_);
  }

  const CaptureState* previous(int k) const { return k > 0 ? &steps_[static_cast<size_t>(k - 1)] : nullptr; }

  void ask(const std::string& prompt) {
    status_.phase = CaptureStatus::Phase::waiting;
    status_.line = prompt;
    emit();
    if (env_.confirm && !env_.confirm(prompt)) throw Stop{stopped_by_operator()};
  }

  // status_.capture counts from 0, the operator's captures from 1: the one not yet taken, and what the session holds.
  std::string stopped_by_operator() const {
    const int written = w_.next_index(), total = static_cast<int>(steps_.size());
    return "stopped by the operator before capture " + std::to_string(status_.capture + 1) + " of " + std::to_string(total) +
           (written == 0 ? " (no capture written)" : " (after capture " + std::to_string(written) + " of " + std::to_string(total) + " was written)");
  }

  EncoderSample read_encoders() {
    try {
      return env_.read_encoders(o_.encoder_timeout_s);
    } catch (const std::exception& e) {
      throw Stop{std::string("the encoders stopped: ") + e.what()};
    }
  }

  // Guidance to the node until the wrist is within tolerance (needs encoders).
  void position(int k) {
    const CaptureState& s = steps_[static_cast<size_t>(k)];
    const Eigen::Vector3d node = node_of(s);
    status_.phase = CaptureStatus::Phase::positioning;
    if (!env_.read_encoders) {
      ask("move the device to node " + mm3(node) + " (no encoders to guide), then press Enter");
      return;
    }
    const double start = now();
    int within = 0;
    for (;;) {
      const EncoderSample e = read_encoders();
      const Eigen::Vector3d d = node - e.wrist_m;
      status_.wrist_m = e.wrist_m;
      status_.distance_m = d.cwiseAbs().maxCoeff();
      status_.within_tolerance = status_.distance_m <= o_.position_tolerance_m;
      within = status_.within_tolerance ? within + 1 : 0;
      std::ostringstream line;
      line << "capture " << k + 1 << "/" << steps_.size() << ": node " << mm3(node) << ", the wrist is at " << mm3(e.wrist_m);
      if (status_.within_tolerance) {
        line << ": within " << o_.position_tolerance_m * 1e3 << " mm";
      } else {
        line << ": move";
        for (int a = 0; a < 3; ++a)
          if (std::abs(d[a]) > o_.position_tolerance_m) {
            char b[48];
            std::snprintf(b, sizeof b, " %+.2f mm along u%d", d[a] * 1e3, a + 1);
            line << b;
          }
      }
      status_.line = line.str();
      emit();
      if (within >= o_.position_readings) return;
      if (now() - start > o_.guidance_timeout_s)
        throw Stop{"the wrist did not reach node " + mm3(node) + " within " + std::to_string(static_cast<int>(o_.guidance_timeout_s)) + " s (it is " +
                   std::to_string(status_.distance_m * 1e3) + " mm away)"};
      env_.clock->sleep_s(o_.guidance_period_s);
    }
  }

  std::vector<Frame> account(std::vector<Frame> f) {
    if (!f.empty()) dropped_ += f[0].stream.frames_dropped;
    for (const Frame& x : f) {
      missing_ += x.stream.missing_packets;
      resent_ += x.stream.resent_packets;
    }
    status_.frames_dropped = dropped_;
    if (env_.on_frames) env_.on_frames(f, status_);
    return f;
  }

  // Waits until the images stop changing; returns the last set (single frames).
  void settle(int k) {
    status_.phase = CaptureStatus::Phase::settling;
    SettleDetector det(o_.settle);
    const double start = now();
    for (;;) {
      const std::vector<Frame> f = account(grab_set(*env_.cameras, single_));
      std::vector<cv::Mat> imgs;
      for (const Frame& x : f) imgs.push_back(x.image);
      status_.settle = det.update(imgs);
      char b[160];
      std::snprintf(b, sizeof b, "capture %d/%zu: waiting for the images to settle (motion %.1f sigma, still %d/%d)", k + 1, steps_.size(),
                    status_.settle.motion_sigma, status_.settle.still_count, o_.settle.still_frames);
      status_.line = b;
      emit();
      if (status_.settle.settled) return;
      if (now() - start > o_.settle.timeout_s) {
        const int cam = status_.settle.moving_camera;
        throw Stop{"the images did not settle within " + std::to_string(static_cast<int>(o_.settle.timeout_s)) + " s" +
                   (cam >= 0 ? " (camera '" + env_.cameras->camera_name(cam) + "' still sees motion)" : "")};
      }
    }
  }

  void take(int k, CaptureResult& r) {
    const CaptureState& s = steps_[static_cast<size_t>(k)];
    const CaptureState* prev = previous(k);
    status_.capture = k;
    status_.state = s;
    status_.settle = {};
    const bool first_of_run = k == r.first;
    const bool arrive = s.role == Role::reference && (!prev || !same_node(*prev, s) || first_of_run);
    // What the operator does before this capture.
    const std::string load = load_instruction(first_of_run ? nullptr : prev, s, o_.gravity_m_per_s2);
    if (s.role == Role::reference) {
      if (!load.empty()) ask("capture " + std::to_string(k + 1) + "/" + std::to_string(steps_.size()) + ": " + load + ", then press Enter");
      if (env_.act) env_.act(k, now());
      if (arrive) position(k);
    } else {
      if (first_of_run) {
        // Resuming at a loaded capture: its reference was taken before the stop; the device must not have moved.
        if (env_.act) env_.act(s.reference_capture, now());
        position(k);
      }
      ask("capture " + std::to_string(k + 1) + "/" + std::to_string(steps_.size()) + ": " + load + ", then press Enter");
      if (env_.act) env_.act(k, now());
    }
    settle(k);
    status_.phase = CaptureStatus::Phase::grabbing;
    status_.line = "capture " + std::to_string(k + 1) + "/" + std::to_string(steps_.size()) + ": grabbing";
    emit();
    const std::vector<Frame> frames = account(grab_set(*env_.cameras, o_.grab));
    recordings::Capture c;
    static_cast<CaptureState&>(c) = s;
    if (env_.read_encoders) {
      const EncoderSample e = read_encoders();
      c.encoder_counts = e.counts;
    }
    for (size_t i = 0; i < frames.size(); ++i) c.cameras.push_back(camera_shot(frames[i], env_.cameras->config(static_cast<int>(i))));
    const int index = w_.append(c);
    status_.phase = CaptureStatus::Phase::captured;
    status_.done = w_.next_index();
    status_.line = "capture " + std::to_string(index + 1) + "/" + std::to_string(steps_.size()) + " (" +
                   (s.role == Role::reference ? std::string("reference") : "loaded " + s.direction() + " " + grams(s.load_level_n, o_.gravity_m_per_s2)) +
                   ") written";
    emit();
    if (s.role == Role::reference) return;
    Feedback fb = measure(s.reference_capture, index);
    for (const Frame& f : frames)
      if (f.stream.frames_dropped > 0) {
        fb.flags.push_back("frames-dropped");
        break;
      }
    status_.last = fb;
    status_.last_capture = index;
    status_.phase = CaptureStatus::Phase::measured;
    std::ostringstream line;
    line << "capture " << index + 1 << "/" << steps_.size() << " " << s.direction() << " " << s.load_level_n << " N: ";
    if (fb.ok) {
      char b[200];
      const Eigen::Vector3d d = fb.displacement_m * 1e6, sd = fb.sigma_m() * 1e6;
      std::snprintf(b, sizeof b, "displacement (%+.1f, %+.1f, %+.1f) um +- (%.1f, %.1f, %.1f) um%s", d.x(), d.y(), d.z(), sd.x(), sd.y(), sd.z(),
                    fb.device_axes ? " (u1 u2 u3)" : " (rig axes)");
      line << b;
    } else {
      line << "no displacement: " << fb.message;
    }
    for (const std::string& f : fb.flags) line << " [" << f << "]";
    status_.line = line.str();
    emit();
    r.feedback.emplace_back(index, fb);
  }

  // The displacement from the two captures as written (the session's files: what `process` will measure).
  Feedback measure(int reference, int loaded) {
    if (env_.measure) return env_.measure(reference, loaded);
    return session_displacement(env_.rig, env_.target, w_.dir(), reference, loaded);
  }

  recordings::SessionWriter& w_;
  const std::vector<CaptureState>& steps_;
  CaptureEnvironment& env_;
  CaptureOptions o_;
  GrabOptions single_ = [this] {
    GrabOptions g = o_.grab;
    g.averaging = 1;  // the settle wait looks at single frames
    return g;
  }();
  CaptureStatus status_;
  int64_t dropped_ = 0, missing_ = 0, resent_ = 0;
};

}  // namespace

CaptureResult run_capture(recordings::SessionWriter& writer, const std::vector<CaptureState>& steps, CaptureEnvironment& env,
                          const CaptureOptions& options) {
  const std::string why = options.check();
  if (!why.empty()) throw std::invalid_argument("capture options: " + why);
  if (!env.cameras || !env.clock) throw std::invalid_argument("run_capture: the environment needs cameras and a clock");
  if (env.cameras->camera_count() != static_cast<int>(writer.manifest().cameras.size()))
    throw std::invalid_argument("run_capture: " + std::to_string(env.cameras->camera_count()) + " cameras for a session of " +
                                std::to_string(writer.manifest().cameras.size()));
  Driver d(writer, steps, env, options);
  return d.run();
}

}  // namespace stiffscope::acquisition
