// acquisition/aravis_source.cc - GigE Vision cameras through Aravis (aravis_source.hpp).
#include "stiffscope/acquisition/aravis_source.hpp"

#include <arv.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <condition_variable>
#include <cstdlib>
#include <deque>
#include <map>
#include <mutex>
#include <set>
#include <sstream>
#include <thread>

#include "stiffscope/acquisition/fake_gige.hpp"
#include "stiffscope/acquisition/pixel_unpack.hpp"

namespace stiffscope::acquisition {

namespace {

int64_t host_now_ns() { return g_get_real_time() * 1000LL; }  // the clock of Aravis's buffer system timestamps

// The message of a GError, which is cleared.
std::string take(GError*& e) {
  std::string m = e && e->message ? e->message : "unknown error";
  g_clear_error(&e);
  return m;
}

std::string fmt_s(double s) {
  std::ostringstream o;
  o.precision(3);
  o << s;
  return o.str();
}

// Releasing a lost camera's stream and device talks to the camera (the stream channel closed, control given up), and
// every such command to a dead camera waits out Aravis's 5 tries of 0.5 s: about 10 s in all. That release runs on a
// thread of its own, so that a source whose camera died closes at once; opening cameras again waits until every
// release has finished, so that a late command of an old device never reaches a camera opened anew at the same
// address. The counter is never destroyed (a release may still run while the process exits).
struct Releases {
  std::mutex mu;
  std::condition_variable cv;
  int pending = 0;
};
Releases& releases() {
  static Releases* r = new Releases;
  return *r;
}

void release_in_background(ArvStream* stream, ArvCamera* camera) {
  Releases& r = releases();
  {
    std::lock_guard<std::mutex> lock(r.mu);
    ++r.pending;
  }
  std::thread([stream, camera] {
    if (stream) g_object_unref(stream);
    if (camera) g_object_unref(camera);
    Releases& q = releases();
    std::lock_guard<std::mutex> lock(q.mu);
    --q.pending;
    q.cv.notify_all();
  }).detach();
}

}  // namespace

int aravis_releases_pending() {
  Releases& r = releases();
  std::lock_guard<std::mutex> lock(r.mu);
  return r.pending;
}

void wait_for_aravis_releases(double max_s) {
  Releases& r = releases();
  std::unique_lock<std::mutex> lock(r.mu);
  r.cv.wait_for(lock, std::chrono::duration<double>(max_s), [&] { return r.pending == 0; });
}

std::string GigECamera::describe() const {
  std::string where = ip;
  if (!serial.empty()) where += (where.empty() ? "serial " : ", serial ") + serial;
  return "camera '" + name + "' (" + where + ")";
}

std::vector<std::string> gige_netns_from_env() {
  std::vector<std::string> out;
  const char* v = std::getenv("STIFFSCOPE_GIGE_NETNS");
  if (!v || !*v) return out;
  std::stringstream ss(v);
  for (std::string item; std::getline(ss, item, ',');) out.push_back(item);
  return out;
}

std::vector<GigECamera> gige_cameras(const vision::StereoRig& rig, const std::vector<std::string>& netns) {
  std::vector<GigECamera> out;
  std::set<std::string> names, ips, serials;
  if (!netns.empty() && netns.size() != rig.cameras.size())
    throw std::invalid_argument("STIFFSCOPE_GIGE_NETNS names " + std::to_string(netns.size()) + " network namespaces for the " +
                                std::to_string(rig.cameras.size()) + " cameras of " + rig.source);
  for (size_t k = 0; k < rig.cameras.size(); ++k) {
    const vision::RigCamera& c = rig.cameras[k];
    const std::string who = rig.source + ": camera '" + c.name + "'";
    if (c.connection.kind != vision::CameraConnection::Kind::GigE)
      throw std::invalid_argument(who + " is a simulated camera (connection kind sim): --camera aravis needs connection {kind: gige, ip: ..., serial: ...}");
    if (c.connection.ip.empty() && c.connection.serial.empty())
      throw std::invalid_argument(who + ": a GigE camera needs connection.ip or connection.serial");
    if (!names.insert(c.name).second) throw std::invalid_argument(rig.source + ": camera '" + c.name + "' is named twice");
    if (!c.connection.ip.empty() && !ips.insert(c.connection.ip).second)
      throw std::invalid_argument(who + ": IP " + c.connection.ip + " is another camera's too (one camera named twice)");
    if (!c.connection.serial.empty() && !serials.insert(c.connection.serial).second)
      throw std::invalid_argument(who + ": serial " + c.connection.serial + " is another camera's too (one camera named twice)");
    GigECamera g;
    g.name = c.name;
    g.ip = c.connection.ip;
    g.serial = c.connection.serial;
    g.width_px = c.model.width_px;
    g.height_px = c.model.height_px;
    if (!netns.empty()) g.netns = netns[k];
    out.push_back(g);
  }
  return out;
}

std::string AravisOptions::check() const {
  if (buffers < 4 || buffers > 64) return "buffers must be 4 to 64 per camera";
  if (!(sync_tolerance_s > 0 && sync_tolerance_s <= 1)) return "sync_tolerance_s must be within 0 and 1 s";
  if (max_command_failures < 1 || max_command_failures > 100) return "max_command_failures must be 1 to 100";
  if (!(frame_retention_s == 0 || (frame_retention_s >= 0.001 && frame_retention_s <= 10)))
    return "frame_retention_s must be 0 (Aravis's own) or within 0.001 and 10 s";
  if (trigger == TriggerMode::hardware && trigger_line.empty()) return "a hardware trigger needs trigger_line (e.g. Line0)";
  return "";
}

// One camera: its Aravis objects, its grab thread (pops the stream's buffers, matches them to triggers) and its
// command thread (sends the software triggers, so that a camera that stopped answering blocks nobody).
struct AravisSource::Cam {
  GigECamera spec;
  AravisOptions opt;
  std::string who;  // "camera 'left' (127.0.0.1)"
  ArvCamera* camera = nullptr;
  ArvStream* stream = nullptr;
  gulong lost_handler = 0;
  CameraConfig config;
  PixelFormat format = PixelFormat::Mono8;
  int width = 0, height = 0;
  std::thread grabber, commander;
  std::atomic<bool> stop_grabber{false};
  bool stop_commander = false;

  mutable std::mutex mu;
  std::condition_variable cv;
  std::deque<uint64_t> to_fire;          // software triggers for the command thread
  std::map<uint64_t, int64_t> fired;     // trigger -> host time it was fired (ns); hardware: armed
  std::map<uint64_t, Frame> answered;    // trigger -> its frame
  std::map<uint64_t, int64_t> exposure_ns;  // trigger -> its frame's exposure on the host clock
  std::deque<int64_t> offsets;           // recent host arrival - camera timestamp (ns): their minimum maps the clocks
  bool lost = false;
  std::string lost_message;
  int command_failures = 0;
  StreamTotals totals;
  uint64_t seen_missing = 0, seen_resent = 0;
  int64_t frame_counter = 0;

  void set_lost(const std::string& why) {
    std::lock_guard<std::mutex> lock(mu);
    if (!lost) {
      lost = true;
      lost_message = why;
    }
    cv.notify_all();
  }

  static void on_control_lost(ArvDevice*, gpointer data) {
    auto* c = static_cast<Cam*>(data);
    c->set_lost(c->who + " is lost: its control channel stopped answering (control-lost); the camera is off, unplugged or its network is down");
  }

  // ---- the stream and its buffer pool ----
  void open_stream() {
    GError* e = nullptr;
    in_network_namespace(spec.netns, [&] { stream = arv_camera_create_stream(camera, nullptr, nullptr, &e); });
    if (!stream) throw AcquisitionError(AcquisitionError::Kind::config, -1, who + ": its stream cannot be opened (" + take(e) + ")");
    if (ARV_IS_GV_STREAM(stream))
      g_object_set(stream, "packet-resend", opt.packet_resend ? ARV_GV_STREAM_PACKET_RESEND_ALWAYS : ARV_GV_STREAM_PACKET_RESEND_NEVER, nullptr);
    if (ARV_IS_GV_STREAM(stream) && opt.frame_retention_s > 0)
      g_object_set(stream, "frame-retention", static_cast<guint>(std::lround(opt.frame_retention_s * 1e6)), nullptr);
    const guint payload = arv_camera_get_payload(camera, &e);
    if (e) throw AcquisitionError(AcquisitionError::Kind::config, -1, who + ": its payload size cannot be read (" + take(e) + ")");
    for (int i = 0; i < opt.buffers; ++i) arv_stream_push_buffer(stream, arv_buffer_new(payload, nullptr));
    seen_missing = seen_resent = 0;
    arv_camera_start_acquisition(camera, &e);
    if (e) throw AcquisitionError(AcquisitionError::Kind::config, -1, who + ": acquisition cannot be started (" + take(e) + ")");
    stop_grabber = false;
    grabber = std::thread([this] { grab_loop(); });
  }

  // A live camera is stopped and its stream freed here; a lost one's stream is left for close_all to release.
  void close_stream(bool camera_alive) {
    stop_grabber = true;
    if (grabber.joinable()) grabber.join();
    if (!camera_alive) return;
    if (camera) {
      GError* e = nullptr;
      arv_camera_stop_acquisition(camera, &e);
      g_clear_error(&e);
    }
    if (stream) {
      g_object_unref(stream);  // stops its receiving thread and frees the pool
      stream = nullptr;
    }
  }

  uint64_t stat(const char* name) const { return stream && ARV_IS_GV_STREAM(stream) ? arv_stream_get_info_uint64_by_name(stream, name) : 0; }

  void grab_loop() {
    while (!stop_grabber) {
      ArvBuffer* b = arv_stream_timeout_pop_buffer(stream, 20000);  // 20 ms: the stop flag is looked at that often
      if (!b) continue;
      handle(b);
      arv_stream_push_buffer(stream, b);
    }
  }

  void handle(ArvBuffer* b) {
    Frame f;
    const ArvBufferStatus status = arv_buffer_get_status(b);
    const int64_t arrival = static_cast<int64_t>(arv_buffer_get_system_timestamp(b));
    const int64_t ts = static_cast<int64_t>(arv_buffer_get_timestamp(b));
    f.frame_id = static_cast<int64_t>(arv_buffer_get_frame_id(b));
    f.timestamp_ns = ts;
    f.full_scale_dn = full_scale_dn(format);
    const uint64_t missing = stat("n_missing_packets"), resent = stat("n_resent_packets");
    f.stream.missing_packets = static_cast<int64_t>(missing - std::min(missing, seen_missing));
    f.stream.resent_packets = static_cast<int64_t>(resent - std::min(resent, seen_resent));
    seen_missing = missing;
    seen_resent = resent;
    if (status == ARV_BUFFER_STATUS_SUCCESS) {
      size_t size = 0;
      const void* data = arv_buffer_get_data(b, &size);
      const uint32_t got = static_cast<uint32_t>(arv_buffer_get_image_pixel_format(b));
      const int w = arv_buffer_get_image_width(b), h = arv_buffer_get_image_height(b);
      try {
        if (got != genicam_pixel_format(format))
          throw std::invalid_argument("it carries pixel format 0x" + [&] { std::ostringstream o; o << std::hex << got; return o.str(); }() +
                                      ", not the " + pixel_format_name(format) + " configured");
        f.image = unpack_image(static_cast<const uint8_t*>(data), size, w, h, format);
      } catch (const std::exception& ex) {
        f.status = FrameStatus::incomplete;
        f.message = who + ": frame " + std::to_string(f.frame_id) + " cannot be read (" + ex.what() + ")";
      }
    } else {
      f.status = FrameStatus::incomplete;
      static const char* names[] = {"cleared", "timeout", "missing packets", "wrong packet id", "size mismatch", "filling", "aborted"};
      const int s = static_cast<int>(status);
      f.message = who + ": frame " + std::to_string(f.frame_id) + " arrived incomplete (" +
                  (s >= 1 && s <= 7 ? names[s - 1] : "unknown status") + ", " + std::to_string(f.stream.missing_packets) +
                  " packets missing)";
    }
    std::lock_guard<std::mutex> lock(mu);
    ++totals.frames;
    if (f.status != FrameStatus::ok) ++totals.incomplete;
    totals.missing_packets += f.stream.missing_packets;
    totals.resent_packets += f.stream.resent_packets;
    // The clocks: the camera's timestamp + offset is when it exposed, on the host clock (the smallest transfer delay
    // seen recently is taken as none: a frame never arrives before it was exposed).
    int64_t exposure = arrival;
    if (ts > 0 && arrival > 0) {
      offsets.push_back(arrival - ts);
      if (offsets.size() > 64) offsets.pop_front();
      exposure = ts + *std::min_element(offsets.begin(), offsets.end());
    }
    // It answers the latest trigger fired before it was exposed that has no frame yet; a frame exposed before every
    // open trigger (late, or free-running) answers none.
    uint64_t id = 0;
    for (auto it = fired.rbegin(); it != fired.rend(); ++it)
      if (it->second <= exposure) {
        if (!answered.count(it->first)) id = it->first;
        break;
      }
    if (id == 0) {
      ++totals.unmatched;
      return;
    }
    f.trigger_id = id;
    f.camera = -1;  // set by grab()
    answered[id] = std::move(f);
    exposure_ns[id] = exposure;
    while (answered.size() > 64) answered.erase(answered.begin());
    while (exposure_ns.size() > 64) exposure_ns.erase(exposure_ns.begin());
    cv.notify_all();
  }

  // ---- the command thread ----
  void command_loop() {
    std::unique_lock<std::mutex> lock(mu);
    for (;;) {
      cv.wait(lock, [&] { return stop_commander || !to_fire.empty(); });
      if (stop_commander) return;
      const uint64_t id = to_fire.front();
      to_fire.pop_front();
      if (lost) continue;
      fired[id] = host_now_ns();
      while (fired.size() > 64) fired.erase(fired.begin());
      lock.unlock();
      GError* e = nullptr;
      arv_camera_software_trigger(camera, &e);
      std::string failure = e ? take(e) : "";
      lock.lock();
      if (failure.empty()) {
        command_failures = 0;
      } else if (++command_failures >= opt.max_command_failures && !lost) {
        lost = true;
        lost_message = who + " is lost: it did not answer " + std::to_string(command_failures) + " trigger commands in a row (" + failure + ")";
        cv.notify_all();
      }
    }
  }
};

AravisSource::AravisSource(std::vector<GigECamera> cameras, const AravisOptions& options) : opt_(options) {
  const std::string why = opt_.check();
  if (!why.empty()) throw AcquisitionError(AcquisitionError::Kind::config, -1, "Aravis options: " + why);
  if (cameras.empty()) throw AcquisitionError(AcquisitionError::Kind::config, -1, "no GigE camera to open");
  wait_for_aravis_releases(30.0);  // a lost camera of an earlier source is released first (at most its timeouts)
  try {
    open_all(cameras);
  } catch (...) {
    close_all();  // the cameras opened before the one that failed (no destructor runs for a constructor that throws)
    throw;
  }
}

void AravisSource::open_all(const std::vector<GigECamera>& cameras) {
  for (size_t k = 0; k < cameras.size(); ++k) {
    auto c = std::make_unique<Cam>();
    c->spec = cameras[k];
    c->opt = opt_;
    c->who = c->spec.describe();
    const int idx = static_cast<int>(k);
    auto fail = [&](const std::string& m) { throw AcquisitionError(AcquisitionError::Kind::config, idx, m); };
    GError* e = nullptr;
    // In a network namespace of its own (fake cameras), a camera named by serial only is at that namespace's 127.0.0.1.
    std::string address = c->spec.ip.empty() && !c->spec.netns.empty() ? "127.0.0.1" : c->spec.ip;
    in_network_namespace(c->spec.netns, [&] {
      if (address.empty()) {  // by serial number: discovery
        arv_update_device_list();
        for (unsigned i = 0; i < arv_get_n_devices(); ++i) {
          const char* s = arv_get_device_serial_nbr(i);
          if (s && c->spec.serial == s && arv_get_device_address(i)) address = arv_get_device_address(i);
        }
        if (address.empty()) return;
      }
      c->camera = arv_camera_new(address.c_str(), &e);
    });
    if (address.empty())
      fail(c->who + " was not found: no GigE Vision camera with serial " + c->spec.serial +
           " answered the discovery (give its IP in the rig file's connection.ip)");
    if (!c->camera) fail(c->who + " does not answer at " + address + " (" + take(e) + ")");
    if (!c->spec.serial.empty()) {
      const char* s = arv_camera_get_device_serial_number(c->camera, &e);
      const std::string got = s ? s : "";
      g_clear_error(&e);
      if (got != c->spec.serial) {
        g_object_unref(c->camera);
        c->camera = nullptr;
        fail(c->who + ": the camera at " + address + " has serial " + (got.empty() ? "(none)" : got) + ", not " + c->spec.serial);
      }
    }
    c->lost_handler = g_signal_connect(arv_camera_get_device(c->camera), "control-lost", G_CALLBACK(&Cam::on_control_lost), c.get());
    Cam* raw = c.get();
    cams_.push_back(std::move(c));  // from here close_all() cleans up
    // The image size, the trigger, continuous acquisition.
    if (raw->spec.width_px > 0 && raw->spec.height_px > 0) {
      arv_camera_set_region(raw->camera, 0, 0, raw->spec.width_px, raw->spec.height_px, &e);
      if (e) fail(raw->who + ": the image size " + std::to_string(raw->spec.width_px) + " x " + std::to_string(raw->spec.height_px) + " px cannot be set (" + take(e) + ")");
    }
    gint x, y;
    arv_camera_get_region(raw->camera, &x, &y, &raw->width, &raw->height, &e);
    g_clear_error(&e);
    if (raw->spec.width_px > 0 && (raw->width != raw->spec.width_px || raw->height != raw->spec.height_px))
      fail(raw->who + ": asked for " + std::to_string(raw->spec.width_px) + " x " + std::to_string(raw->spec.height_px) +
           " px, the camera delivers " + std::to_string(raw->width) + " x " + std::to_string(raw->height) + " px");
    arv_camera_set_acquisition_mode(raw->camera, ARV_ACQUISITION_MODE_CONTINUOUS, &e);
    g_clear_error(&e);
    if (opt_.trigger == TriggerMode::software) {
      if (!arv_camera_is_software_trigger_supported(raw->camera, &e)) fail(raw->who + " has no software trigger (TriggerSoftware)");
      arv_camera_set_trigger(raw->camera, "Software", &e);
    } else {
      arv_camera_set_trigger(raw->camera, opt_.trigger_line.c_str(), &e);
    }
    if (e) fail(raw->who + ": the trigger (" + (opt_.trigger == TriggerMode::software ? std::string("Software") : opt_.trigger_line) + ") cannot be set (" + take(e) + ")");
    // Start from what the camera is set to (a pixel format of ours, or Mono8), then configure() sets the rest.
    CameraConfig initial;
    const char* current = arv_camera_get_pixel_format_as_string(raw->camera, &e);
    g_clear_error(&e);
    const auto pf = current ? parse_pixel_format(current) : std::nullopt;
    initial.pixel_format = pf ? *pf : PixelFormat::Mono8;
    initial.exposure_s = std::clamp(arv_camera_get_exposure_time(raw->camera, &e) * 1e-6, 1e-6, 10.0);
    g_clear_error(&e);
    configure(idx, initial);
    raw->commander = std::thread([raw] { raw->command_loop(); });
  }
}

AravisSource::~AravisSource() { close_all(); }

void AravisSource::close_all() {  // stops and frees every camera opened (cams_ is empty afterwards)
  for (auto& c : cams_) {
    {
      std::lock_guard<std::mutex> lock(c->mu);
      c->stop_commander = true;
      c->cv.notify_all();
    }
    if (c->commander.joinable()) c->commander.join();  // at most one command's timeout on a dead camera
    bool alive;
    {
      std::lock_guard<std::mutex> lock(c->mu);
      alive = !c->lost;
    }
    c->close_stream(alive);
    if (c->camera && c->lost_handler) g_signal_handler_disconnect(arv_camera_get_device(c->camera), c->lost_handler);
    if (alive) {
      if (c->camera) g_object_unref(c->camera);
    } else {
      release_in_background(c->stream, c->camera);  // a dead camera: without waiting for its commands to time out
    }
    c->stream = nullptr;
    c->camera = nullptr;
  }
  cams_.clear();
}

void AravisSource::check_camera(int camera) const {
  if (camera < 0 || camera >= camera_count()) throw std::out_of_range("there is no GigE camera " + std::to_string(camera));
}

int AravisSource::camera_count() const { return static_cast<int>(cams_.size()); }
std::string AravisSource::camera_name(int camera) const {
  check_camera(camera);
  return cams_[static_cast<size_t>(camera)]->spec.name;
}
const GigECamera& AravisSource::camera(int camera) const {
  check_camera(camera);
  return cams_[static_cast<size_t>(camera)]->spec;
}
bool AravisSource::lost(int camera) const {
  check_camera(camera);
  std::lock_guard<std::mutex> lock(cams_[static_cast<size_t>(camera)]->mu);
  return cams_[static_cast<size_t>(camera)]->lost;
}
StreamTotals AravisSource::totals(int camera) const {
  check_camera(camera);
  std::lock_guard<std::mutex> lock(cams_[static_cast<size_t>(camera)]->mu);
  return cams_[static_cast<size_t>(camera)]->totals;
}
CameraConfig AravisSource::config(int camera) const {
  check_camera(camera);
  return cams_[static_cast<size_t>(camera)]->config;
}

void AravisSource::configure(int camera, const CameraConfig& c) {
  check_camera(camera);
  Cam& k = *cams_[static_cast<size_t>(camera)];
  auto fail = [&](const std::string& m) { throw AcquisitionError(AcquisitionError::Kind::config, camera, m); };
  const std::string why = c.check();
  if (!why.empty()) fail(k.who + ": " + why);
  {
    std::lock_guard<std::mutex> lock(k.mu);
    if (k.lost) throw AcquisitionError(AcquisitionError::Kind::lost, camera, k.lost_message);
  }
  GError* e = nullptr;
  // The pixel format: one the camera offers.
  guint n = 0;
  const char** offered = arv_camera_dup_available_pixel_formats_as_strings(k.camera, &n, &e);
  g_clear_error(&e);
  bool has = false;
  std::string list;
  for (guint i = 0; i < n; ++i) {
    has = has || std::string(offered[i]) == pixel_format_name(c.pixel_format);
    list += (i ? ", " : "") + std::string(offered[i]);
  }
  g_free(offered);
  if (!has) fail(k.who + " does not offer pixel format " + pixel_format_name(c.pixel_format) + " (it offers " + list + ")");
  k.close_stream(true);  // features such as the pixel format are locked while acquiring
  arv_camera_set_pixel_format_from_string(k.camera, pixel_format_name(c.pixel_format), &e);
  if (e) fail(k.who + ": pixel format " + pixel_format_name(c.pixel_format) + " cannot be set (" + take(e) + ")");
  double lo = 0, hi = 0;
  arv_camera_get_exposure_time_bounds(k.camera, &lo, &hi, &e);
  if (e) fail(k.who + ": its exposure time cannot be read (" + take(e) + ")");
  const double us = c.exposure_s * 1e6;
  if (us < lo || us > hi)
    fail(k.who + ": exposure_s " + fmt_s(c.exposure_s) + " s is outside the camera's " + fmt_s(lo * 1e-6) + " to " + fmt_s(hi * 1e-6) + " s");
  arv_camera_set_exposure_time(k.camera, us, &e);
  if (e) fail(k.who + ": exposure_s cannot be set (" + take(e) + ")");
  if (arv_camera_is_feature_available(k.camera, "Gain", nullptr)) {
    arv_camera_get_float_bounds(k.camera, "Gain", &lo, &hi, &e);
    g_clear_error(&e);
    if (c.gain_db < lo || c.gain_db > hi)
      fail(k.who + ": gain_db " + fmt_s(c.gain_db) + " dB is outside the camera's " + fmt_s(lo) + " to " + fmt_s(hi) + " dB");
    arv_camera_set_float(k.camera, "Gain", c.gain_db, &e);
    if (e) fail(k.who + ": gain_db cannot be set (" + take(e) + ")");
  } else if (c.gain_db != 0) {
    fail(k.who + " has no gain in dB (no 'Gain' feature): gain_db must be 0");
  }
  if (c.packet_size_bytes > 0 && arv_camera_is_gv_device(k.camera)) {
    arv_camera_gv_set_packet_size(k.camera, c.packet_size_bytes, &e);
    if (e) fail(k.who + ": packet_size_bytes " + std::to_string(c.packet_size_bytes) + " cannot be set (" + take(e) + ")");
  }
  CameraConfig applied = c;
  applied.exposure_s = arv_camera_get_exposure_time(k.camera, &e) * 1e-6;
  g_clear_error(&e);
  k.format = c.pixel_format;
  k.config = applied;
  k.open_stream();
}

uint64_t AravisSource::trigger() {
  const uint64_t id = next_trigger_++;
  const int64_t now = host_now_ns();
  for (auto& c : cams_) {
    std::lock_guard<std::mutex> lock(c->mu);
    if (opt_.trigger == TriggerMode::software) {
      c->to_fire.push_back(id);
    } else {
      c->fired[id] = now;
      while (c->fired.size() > 64) c->fired.erase(c->fired.begin());
    }
    c->cv.notify_all();
  }
  return id;
}

Frame AravisSource::grab(int camera, uint64_t trigger_id, double timeout_s) {
  check_camera(camera);
  Cam& k = *cams_[static_cast<size_t>(camera)];
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::duration<double>(std::max(0.0, timeout_s));
  std::unique_lock<std::mutex> lock(k.mu);
  k.cv.wait_until(lock, deadline, [&] { return k.lost || k.answered.count(trigger_id) > 0; });
  Frame f;
  f.camera = camera;
  f.trigger_id = trigger_id;
  f.full_scale_dn = full_scale_dn(k.format);
  if (k.lost) {
    f.status = FrameStatus::lost;
    f.message = k.lost_message;
    return f;
  }
  const auto it = k.answered.find(trigger_id);
  if (it == k.answered.end()) {
    f.status = FrameStatus::timeout;
    f.message = k.who + ": no frame for trigger " + std::to_string(trigger_id) + " within " + fmt_s(timeout_s) + " s";
    return f;
  }
  f = std::move(it->second);
  f.camera = camera;
  const int64_t mine = k.exposure_ns[trigger_id];
  k.answered.erase(it);
  lock.unlock();
  // The other cameras' frames of this trigger: exposed together, or this is not one set.
  if (f.status == FrameStatus::ok)
    for (int j = 0; j < camera_count(); ++j) {
      if (j == camera) continue;
      Cam& o = *cams_[static_cast<size_t>(j)];
      std::lock_guard<std::mutex> other(o.mu);
      const auto e = o.exposure_ns.find(trigger_id);
      if (e == o.exposure_ns.end()) continue;
      const double apart_s = std::abs(static_cast<double>(mine - e->second)) * 1e-9;
      if (apart_s > opt_.sync_tolerance_s) {
        f.status = FrameStatus::incomplete;
        f.image.release();
        f.message = k.who + ": its frame of trigger " + std::to_string(trigger_id) + " was exposed " + fmt_s(apart_s * 1e3) +
                    " ms apart from " + o.who + "'s (more than the " + fmt_s(opt_.sync_tolerance_s * 1e3) + " ms of one set)";
      }
    }
  return f;
}

}  // namespace stiffscope::acquisition
