// acquisition/live_view.cc - the operator's live view (live_view.hpp).
#include "stiffscope/acquisition/live_view.hpp"

#include <httplib.h>

#include <atomic>
#include <condition_variable>
#include <mutex>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <thread>

namespace stiffscope::acquisition {

namespace {

constexpr int kViewWidthPx = 800;  // frames are sent scaled to this width

const char* kPage = R"HTML(<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>stiffscope capture</title>
<style>
body{font-family:sans-serif;margin:12px;background:#f4f4f4;color:#222}
.cams{display:flex;gap:12px;flex-wrap:wrap}
.cam{position:relative;background:#000;width:800px;max-width:48vw}
.cam img{display:block;width:100%}
.cam svg{position:absolute;left:0;top:0;width:100%;height:100%}
.cam .name{position:absolute;left:6px;top:4px;color:#fff;font-size:14px;text-shadow:0 0 3px #000}
table{border-collapse:collapse;margin-top:10px}td{padding:2px 10px 2px 0}
.bar{width:300px;height:12px;background:#ccc}.bar div{height:100%;background:#2a7}
.still{color:#2a7}.moving{color:#c33}.waiting{color:#555}
</style></head><body>
<h1>stiffscope capture</h1>
<div class="cams" id="cams"></div>
<table>
<tr><td>progress</td><td><div class="bar"><div id="progressbar" style="width:0%"></div></div><span id="progress">-</span></td></tr>
<tr><td>now</td><td id="line">-</td></tr>
<tr><td>node</td><td id="node">-</td></tr>
<tr><td>device</td><td id="wrist">-</td></tr>
<tr><td>settle</td><td id="settle">-</td></tr>
<tr><td>last displacement</td><td id="displacement">-</td></tr>
<tr><td>frames dropped</td><td id="dropped">-</td></tr>
</table>
<script>
"use strict";
let seen = -1, updates = 0, polls = 0;
const cams = document.getElementById("cams");
function f1(x) { return (Math.round(x * 10) / 10).toFixed(1); }
function camBox(k, name) {
  let d = document.getElementById("cam" + k);
  if (d) return d;
  d = document.createElement("div");
  d.className = "cam"; d.id = "cam" + k;
  d.innerHTML = '<img id="img' + k + '" alt="camera ' + name + '"><svg id="svg' + k + '" preserveAspectRatio="none"></svg><span class="name">' + name + '</span>';
  cams.appendChild(d);
  return d;
}
function draw(k, c) {
  const svg = document.getElementById("svg" + k);
  svg.setAttribute("viewBox", "0 0 " + c.width_px + " " + c.height_px);
  let s = "";
  for (const e of c.circles) {
    s += '<ellipse class="circle" cx="' + e.cx_px + '" cy="' + e.cy_px + '" rx="' + Math.max(e.a_px, 2) * 1.6 + '" ry="' + Math.max(e.b_px, 2) * 1.6 +
         '" transform="rotate(' + e.angle_deg + ' ' + e.cx_px + ' ' + e.cy_px + ')" fill="none" stroke="#0f0" stroke-width="' + c.width_px / 400 + '"/>';
  }
  svg.innerHTML = s;
  svg.setAttribute("data-circles", c.circles.length);
}
async function poll() {
  try {
    const r = await fetch("status.json", {cache: "no-store"});
    const s = await r.json();
    s.cameras.forEach((c, k) => {
      camBox(k, c.name);
      const img = document.getElementById("img" + k);
      if (c.frame_seq >= 0 && img.getAttribute("data-seq") != String(c.frame_seq)) {
        img.onload = () => { img.setAttribute("data-loaded", "1"); img.setAttribute("data-width", img.naturalWidth); };
        img.src = "frame/" + k + ".jpg?seq=" + c.frame_seq;
        img.setAttribute("data-seq", c.frame_seq);
      }
      draw(k, c);
    });
    polls++;
    document.body.setAttribute("data-polls", polls);
    if (s.seq != seen) { seen = s.seq; updates++; document.body.setAttribute("data-updates", updates); }
    const p = s.progress;
    document.getElementById("progress").textContent = p.done + " / " + p.total + " captures";
    document.getElementById("progressbar").style.width = (p.total ? 100 * p.done / p.total : 0) + "%";
    document.getElementById("line").textContent = s.phase + ": " + s.line;
    document.getElementById("node").textContent = s.node_mm ? "(" + s.node_mm.map(f1).join(", ") + ") mm, " + s.direction : "-";
    const w = document.getElementById("wrist");
    w.textContent = s.wrist_mm ? "(" + s.wrist_mm.map(f1).join(", ") + ") mm, " + s.distance_mm.toFixed(2) + " mm from the node" + (s.within ? " (within tolerance)" : "") : "no encoders";
    const st = document.getElementById("settle");
    // What the settle line says depends on what the capture waits for: the operator's hands, the device, the images.
    if (s.phase == "waiting") {
      st.textContent = "waiting for the operator: " + (s.settle.waiting_for || s.line);
      st.className = "waiting";
    } else if (s.phase == "positioning") {
      st.textContent = "waiting for the device to reach the node";
      st.className = "waiting";
    } else if (s.phase == "settling" && !s.settle.settled) {
      st.textContent = "motion " + s.settle.motion_sigma.toFixed(1) + " sigma, still " + s.settle.still + "/" + s.settle.needed;
      st.className = "moving";
    } else {
      st.textContent = s.settle.settled ? "still" : "-";
      st.className = s.settle.settled ? "still" : "";
    }
    const d = document.getElementById("displacement");
    if (s.last) {
      d.textContent = s.last.ok ? "capture " + (s.last.capture + 1) + ": (" + s.last.displacement_um.map(f1).join(", ") + ") um +- (" + s.last.sigma_um.map(f1).join(", ") + ") um" +
        (s.last.flags.length ? " [" + s.last.flags.join(", ") + "]" : "") : "capture " + (s.last.capture + 1) + ": " + s.last.message;
      d.setAttribute("data-capture", s.last.capture);
    }
    document.getElementById("dropped").textContent = s.frames_dropped;
  } catch (e) {
    document.getElementById("line").textContent = "the capture is not answering (" + e + ")";
  }
  setTimeout(poll, 500);
}
poll();
</script></body></html>
)HTML";

struct CameraView {
  std::string name;
  cv::Mat frame;              // latest, 8-bit, scaled to kViewWidthPx wide
  double scale = 1;           // view px per camera px
  int width_px = 0, height_px = 0;
  int64_t seq = -1;
  std::vector<vision::Ellipse> circles;  // in camera px
  std::string detect_error;
  std::vector<uchar> jpeg;
  int64_t jpeg_seq = -2;
};

// What a prompt asks the operator to do: "capture 3/36: hang 700 g on the +u1 pulley, then press Enter" ->
// "hang 700 g on the +u1 pulley".
std::string operator_task(std::string line) {
  const size_t colon = line.find(": ");
  if (line.rfind("capture ", 0) == 0 && colon != std::string::npos) line = line.substr(colon + 2);
  const std::string tail = ", then press Enter";
  if (line.size() >= tail.size() && line.compare(line.size() - tail.size(), tail.size(), tail) == 0) line.resize(line.size() - tail.size());
  return line;
}

}  // namespace

struct LiveView::Impl {
  vision::Target target;
  httplib::Server server;
  std::thread http, detector;
  int port = 0;
  mutable std::mutex mu;
  std::condition_variable cv;
  bool stop = false;
  std::vector<CameraView> cams;
  std::vector<cv::Mat> to_detect;  // full-resolution frames waiting for the detector
  int64_t status_seq = 0;
  nlohmann::json status = nlohmann::json::object();

  void detect_loop() {
    std::unique_lock<std::mutex> lock(mu);
    for (;;) {
      cv.wait(lock, [&] { return stop || !to_detect.empty(); });
      if (stop) return;
      std::vector<cv::Mat> frames = std::move(to_detect);
      to_detect.clear();
      lock.unlock();
      std::vector<CameraDetection> found;
      for (size_t k = 0; k < frames.size(); ++k)
        found.push_back(frames[k].empty() ? CameraDetection{} : detect_circles(frames[k], target, k < cams.size() ? cams[k].name : "?"));
      lock.lock();
      for (size_t k = 0; k < found.size() && k < cams.size(); ++k) {
        cams[k].circles = found[k].circles;
        cams[k].detect_error = found[k].ok ? "" : found[k].error;
      }
      ++status_seq;
      lock.unlock();
      std::this_thread::sleep_for(std::chrono::milliseconds(400));  // at most ~2 detections a second
      lock.lock();
    }
  }
};

LiveView::LiveView(int port, const vision::Target& target, std::vector<std::string> camera_names) : impl_(std::make_unique<Impl>()) {
  impl_->target = target;
  for (const std::string& n : camera_names) {
    CameraView v;
    v.name = n;
    impl_->cams.push_back(v);
  }
  Impl* im = impl_.get();
  im->server.Get("/", [](const httplib::Request&, httplib::Response& res) { res.set_content(kPage, "text/html; charset=utf-8"); });
  im->server.Get("/status.json", [this](const httplib::Request&, httplib::Response& res) {
    res.set_header("Cache-Control", "no-store");
    res.set_content(status_json(), "application/json");
  });
  im->server.Get(R"(/frame/(\d+)\.jpg)", [im](const httplib::Request& req, httplib::Response& res) {
    const size_t k = std::stoul(req.matches[1]);
    std::lock_guard<std::mutex> lock(im->mu);
    if (k >= im->cams.size() || im->cams[k].frame.empty()) {
      res.status = 404;
      res.set_content("no frame yet", "text/plain");
      return;
    }
    CameraView& c = im->cams[k];
    if (c.jpeg_seq != c.seq) {
      cv::imencode(".jpg", c.frame, c.jpeg, {cv::IMWRITE_JPEG_QUALITY, 85});
      c.jpeg_seq = c.seq;
    }
    res.set_header("Cache-Control", "no-store");
    res.set_content(reinterpret_cast<const char*>(c.jpeg.data()), c.jpeg.size(), "image/jpeg");
  });
  if (port == 0) {
    im->port = im->server.bind_to_any_port("127.0.0.1");
  } else {
    im->port = im->server.bind_to_port("127.0.0.1", port) ? port : -1;
  }
  if (im->port <= 0) throw std::runtime_error("the live view cannot listen on 127.0.0.1 port " + std::to_string(port) + " (is it taken?)");
  im->http = std::thread([im] { im->server.listen_after_bind(); });
  im->detector = std::thread([im] { im->detect_loop(); });
}

LiveView::~LiveView() {
  {
    std::lock_guard<std::mutex> lock(impl_->mu);
    impl_->stop = true;
  }
  impl_->cv.notify_all();
  impl_->server.stop();
  if (impl_->http.joinable()) impl_->http.join();
  if (impl_->detector.joinable()) impl_->detector.join();
}

int LiveView::port() const { return impl_->port; }
std::string LiveView::url() const { return "http://127.0.0.1:" + std::to_string(impl_->port) + "/"; }
std::string LiveView::page_html() { return kPage; }

void LiveView::update_frames(const std::vector<Frame>& frames) {
  std::vector<cv::Mat> views(frames.size());
  std::vector<double> scales(frames.size(), 1);
  for (size_t k = 0; k < frames.size(); ++k) {
    const Frame& f = frames[k];
    if (f.image.empty()) continue;
    cv::Mat eight;
    f.image.convertTo(eight, CV_8U, f.image.depth() == CV_8U ? 1.0 : 255.0 / f.full_scale_dn);
    scales[k] = std::min(1.0, static_cast<double>(kViewWidthPx) / eight.cols);
    cv::resize(eight, views[k], cv::Size(), scales[k], scales[k], cv::INTER_AREA);
  }
  std::lock_guard<std::mutex> lock(impl_->mu);
  for (size_t k = 0; k < frames.size() && k < impl_->cams.size(); ++k) {
    if (views[k].empty()) continue;
    CameraView& c = impl_->cams[k];
    c.frame = views[k];
    c.scale = scales[k];
    c.width_px = frames[k].image.cols;
    c.height_px = frames[k].image.rows;
    ++c.seq;
  }
  if (impl_->to_detect.empty()) {
    for (const Frame& f : frames) impl_->to_detect.push_back(f.image);
    impl_->cv.notify_all();
  }
  ++impl_->status_seq;
}

void LiveView::update_status(const CaptureStatus& s) {
  using nlohmann::json;
  json j;
  j["phase"] = phase_name(s.phase);
  j["line"] = s.line;
  j["progress"] = {{"done", s.done}, {"total", s.total}, {"capture", s.capture}};
  j["node_mm"] = {s.state.node_mm[0], s.state.node_mm[1], s.state.node_mm[2]};
  j["direction"] = s.state.role == recordings::Role::reference ? "reference" : s.state.direction() + " " + std::to_string(s.state.load_level_n) + " N";
  if (s.wrist_m) {
    j["wrist_mm"] = {s.wrist_m->x() * 1e3, s.wrist_m->y() * 1e3, s.wrist_m->z() * 1e3};
    j["distance_mm"] = s.distance_m * 1e3;
    j["within"] = s.within_tolerance;
  } else {
    j["wrist_mm"] = nullptr;
  }
  j["settle"] = {{"motion_sigma", s.settle.motion_sigma}, {"still", s.settle.still_count}, {"settled", s.settle.settled}, {"needed", s.settle_needed}};
  if (s.phase == CaptureStatus::Phase::waiting) j["settle"]["waiting_for"] = operator_task(s.line);
  if (s.last) {
    const Feedback& f = *s.last;
    const Eigen::Vector3d d = f.displacement_m * 1e6, sd = f.sigma_m() * 1e6;
    j["last"] = {{"capture", s.last_capture}, {"ok", f.ok}, {"displacement_um", {d.x(), d.y(), d.z()}}, {"sigma_um", {sd.x(), sd.y(), sd.z()}},
                 {"flags", f.flags}, {"message", f.message}, {"device_axes", f.device_axes}};
  } else {
    j["last"] = nullptr;
  }
  j["frames_dropped"] = s.frames_dropped;
  std::lock_guard<std::mutex> lock(impl_->mu);
  impl_->status = j;
  ++impl_->status_seq;
}

std::string LiveView::status_json() const {
  std::lock_guard<std::mutex> lock(impl_->mu);
  nlohmann::json j = impl_->status;
  if (!j.contains("progress")) {
    j["phase"] = "starting";
    j["line"] = "";
    j["progress"] = {{"done", 0}, {"total", 0}, {"capture", 0}};
    j["settle"] = {{"motion_sigma", 0}, {"still", 0}, {"settled", false}, {"needed", 0}};
    j["last"] = nullptr;
    j["wrist_mm"] = nullptr;
    j["node_mm"] = nullptr;
    j["frames_dropped"] = 0;
  }
  j["seq"] = impl_->status_seq;
  j["cameras"] = nlohmann::json::array();
  for (const CameraView& c : impl_->cams) {
    nlohmann::json cj = {{"name", c.name}, {"frame_seq", c.seq}, {"width_px", c.width_px}, {"height_px", c.height_px}, {"detect_error", c.detect_error}};
    cj["circles"] = nlohmann::json::array();
    for (const vision::Ellipse& e : c.circles)
      cj["circles"].push_back({{"cx_px", e.center_px.x()}, {"cy_px", e.center_px.y()}, {"a_px", e.a_px}, {"b_px", e.b_px}, {"angle_deg", e.angle_rad * 180 / M_PI}});
    j["cameras"].push_back(cj);
  }
  return j.dump();
}

}  // namespace stiffscope::acquisition
