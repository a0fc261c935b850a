#include "stiffscope/twin/twin_session.hpp"

#include <atomic>
#include <cmath>
#include <condition_variable>
#include <exception>
#include <fstream>
#include <map>
#include <mutex>
#include <nlohmann/json.hpp>
#include <sstream>
#include <stdexcept>
#include <thread>

#include "stiffscope/acquisition/frame_source.hpp"
#include "stiffscope/analysis/kinematics.hpp"
#include "stiffscope/recordings/atomic_file.hpp"
#include "stiffscope/twin/sim_stereo.hpp"
#include "stiffscope/twin/twin_bench.hpp"

namespace stiffscope::twin {

namespace fs = std::filesystem;
using acquisition::CameraConfig;
using acquisition::Frame;
using acquisition::PixelFormat;
using acquisition::planned_captures;
using acquisition::session_plan;
using analysis::Vec3;
using analysis::Vec6;

namespace {

nlohmann::json vec_json(const Eigen::Vector3d& v, double scale) { return {v.x() * scale, v.y() * scale, v.z() * scale}; }
nlohmann::json twist_json(const Vec6& v) {
  return {{"translation_mm", vec_json(v.head<3>(), 1e3)}, {"rotation_mrad", vec_json(v.tail<3>(), 1e3)}};
}

}  // namespace

std::uint64_t image_seed(std::uint64_t seed, int capture) { return mix_seed(mix_seed(seed) ^ static_cast<uint64_t>(capture)); }

TwinScene::TwinScene(analysis::ModelKind kind, const analysis::DeviceModel& device, const analysis::JointSet& joints,
                     const analysis::Effects& effects, const analysis::Plan& plan, const vision::StereoRig& rig)
    : plan_(session_plan(plan)), effects_(effects), rig_(rig), device_source_(device.source) {
  captures_ = planned_captures(plan_);
  std::vector<recordings::CaptureState> steps;
  for (const PlannedCapture& c : captures_) steps.push_back(c.state);
  // Where the plate is: the twin's one placement (the rig's truth, the node where the device really is, the motion
  // under the load), as on the bench.
  const std::vector<TwinState> states = twin_states(kind, device, joints, effects, steps, rig);
  const analysis::DeviceModel dm = analysis::apply_modulus(device, effects.modulus_scale);
  motions_.resize(plan_.items.size());
  truth_.resize(captures_.size());
  for (size_t k = 0; k < captures_.size(); ++k) {
    const recordings::CaptureState& s = captures_[k].state;
    CaptureTruth& t = truth_[k];
    t.index = static_cast<int>(k);
    t.wrist_m = states[k].wrist_m;
    t.device_from_plate = states[k].device_from_plate;
    if (s.role == recordings::Role::loaded) {
      t.motion = states[k].motion;
      t.rotation_rad = t.motion.measured.tail<3>();
      motions_.at(static_cast<size_t>(captures_[k].plan_item)) = t.motion;
    }
    // The encoders read the commanded node (reachable: twin_states placed it).
    const analysis::DevicePose pose = analysis::inverse_kinematics(dm, Vec3(s.node_mm[0] * 1e-3, s.node_mm[1] * 1e-3, s.node_mm[2] * 1e-3));
    for (int leg = 0; leg < 3; ++leg)
      t.encoder_counts.push_back(std::llround(pose.legs[leg].theta1 / (2 * M_PI) * kEncoderCountsPerTurn));
  }
}

analysis::Campaign TwinScene::true_campaign() const {
  analysis::Campaign c;
  c.source = "twin truth";
  c.provenance.device = analysis::portable_path(device_source_);
  c.provenance.rig = analysis::portable_path(rig_.source);
  c.provenance.produced_by = "simulate";
  c.provenance.software_version = recordings::software_version();
  c.directions = plan_.directions;
  Vec6 var;
  var << Vec3::Constant(effects_.noise_sigma_m * effects_.noise_sigma_m),
      Vec3::Constant(effects_.noise_sigma_rad * effects_.noise_sigma_rad);
  for (size_t i = 0; i < plan_.items.size(); ++i) {
    analysis::Measurement x = analysis::planned_measurement(plan_.items[i]);
    x.displacement_m = motions_[i].measured.head<3>();
    x.has_rotation = true;
    x.rotation_rad = motions_[i].measured.tail<3>();
    x.covariance = var.asDiagonal();
    c.measurements.push_back(x);
  }
  return c;
}

std::vector<recordings::CameraShot> twin_shots(const TwinScene& scene, const vision::Target& target, int k,
                                               const RenderOptions& imaging, const SimCameraSettings& camera,
                                               std::uint64_t seed) {
  SimStereoOptions so;
  so.render = imaging;  // the mean of N frames, rendered at once (see SimCameraSettings)
  so.render.read_noise_dn8 /= std::sqrt(static_cast<double>(camera.averaged_frames));
  so.render.full_well_e *= camera.averaged_frames;
  so.nominal_exposure_s = camera.exposure_s;
  so.seed = image_seed(seed, k);
  SimStereoSource source(scene.rig(), target, so);
  CameraConfig config;
  config.exposure_s = camera.exposure_s;
  config.gain_db = camera.gain_db;
  config.pixel_format = imaging.bits == 8 ? PixelFormat::Mono8 : PixelFormat::Mono16;
  source.configure_all(config);
  source.set_plate(scene.truth().at(static_cast<size_t>(k)).device_from_plate);
  std::vector<recordings::CameraShot> shots;
  for (const Frame& f : grab_set(source)) {
    shots.push_back(camera_shot(f, config));
    shots.back().averaged_frames = camera.averaged_frames;
  }
  return shots;
}

recordings::Capture twin_capture(const TwinScene& scene, int k, std::vector<recordings::CameraShot> shots) {
  recordings::Capture c;
  static_cast<recordings::CaptureState&>(c) = scene.captures().at(static_cast<size_t>(k)).state;
  c.encoder_counts = scene.truth()[static_cast<size_t>(k)].encoder_counts;
  for (recordings::CameraShot& s : shots) {
    s.frame_id = k;
    s.timestamp_ns = std::isfinite(c.time_s) ? std::llround(c.time_s * 1e9) : -1;
  }
  c.cameras = std::move(shots);
  return c;
}

std::string TwinSessionOptions::check() const {
  if (device_file.empty()) return "--device: no device file given.";
  if (rig_file.empty()) return "--rig: no rig file given.";
  if (plan_file.empty()) return "--plan: no plan file given.";
  if (session_dir.empty()) return "--session: no session folder given.";
  if (threads < 1 || threads > 256) return "--threads must be 1 to 256 (got " + std::to_string(threads) + ").";
  if (imaging.bits != 8 && imaging.bits != 16) return "the simulated cameras write 8-bit (Mono8) or 16-bit (Mono16) images.";
  if (!(camera.exposure_s > 0 && std::isfinite(camera.exposure_s))) return "the exposure must be a positive number of seconds.";
  if (camera.averaged_frames < 1 || camera.averaged_frames > 1024) return "the frames averaged per image must be 1 to 1024.";
  if (!truth_dir.empty()) {
    if (recordings::path_is_within(truth_dir, session_dir))
      return "--truth-out " + truth_dir.string() + " is inside the session folder " + session_dir.string() + ": the truth never goes into the session.";
    if (recordings::path_is_within(session_dir, truth_dir))
      return "--session " + session_dir.string() + " is inside the truth folder " + truth_dir.string() + ": keep them apart.";
  }
  return "";
}

namespace {

// Renders the captures on `threads` threads, ahead of the writer by at most 2 x threads captures, and hands them to
// `consume` in capture order on the calling thread.
using Shots = std::vector<recordings::CameraShot>;
void render_in_order(size_t n, int threads, const std::function<Shots(size_t)>& make,
                     const std::function<void(size_t, Shots&&)>& consume) {
  std::mutex mu;
  std::condition_variable cv;
  std::map<size_t, Shots> ready;
  size_t next_job = 0, consumed = 0;
  std::exception_ptr failure;
  bool stop = false;
  const size_t window = 2 * static_cast<size_t>(threads);
  auto worker = [&] {
    for (;;) {
      size_t k;
      {
        std::unique_lock<std::mutex> lock(mu);
        cv.wait(lock, [&] { return stop || next_job >= n || next_job < consumed + window; });
        if (stop || next_job >= n) return;
        k = next_job++;
      }
      Shots r;
      try {
        r = make(k);
      } catch (...) {
        std::lock_guard<std::mutex> lock(mu);
        if (!failure) failure = std::current_exception();
        stop = true;
        cv.notify_all();
        return;
      }
      std::lock_guard<std::mutex> lock(mu);
      ready.emplace(k, std::move(r));
      cv.notify_all();
    }
  };
  std::vector<std::thread> pool;
  for (int t = 0; t < threads; ++t) pool.emplace_back(worker);
  std::exception_ptr consumer_failure;
  for (size_t k = 0; k < n; ++k) {
    Shots r;
    {
      std::unique_lock<std::mutex> lock(mu);
      cv.wait(lock, [&] { return stop || ready.count(k) > 0; });
      if (!ready.count(k)) break;  // a worker failed
      r = std::move(ready[k]);
      ready.erase(k);
    }
    try {
      consume(k, std::move(r));
    } catch (...) {
      consumer_failure = std::current_exception();
    }
    std::lock_guard<std::mutex> lock(mu);
    ++consumed;
    if (consumer_failure) stop = true;
    cv.notify_all();
    if (consumer_failure) break;
  }
  {
    std::lock_guard<std::mutex> lock(mu);
    stop = true;
    cv.notify_all();
  }
  for (auto& t : pool) t.join();
  if (consumer_failure) std::rethrow_exception(consumer_failure);
  if (failure) std::rethrow_exception(failure);
}

std::string read_bytes(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  if (!in) throw std::runtime_error(p.string() + ": cannot be read.");
  std::ostringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

void write_truth(const TwinSessionOptions& o, const TwinScene& scene, const analysis::Campaign& truth_campaign) {
  std::error_code ec;
  fs::create_directories(o.truth_dir, ec);
  if (ec) throw std::runtime_error(o.truth_dir.string() + ": the truth folder cannot be created (" + ec.message() + ").");
  using nlohmann::json;
  json caps = json::array();
  for (size_t k = 0; k < scene.captures().size(); ++k) {
    const recordings::CaptureState& s = scene.captures()[k].state;
    const CaptureTruth& t = scene.truth()[k];
    json c = {{"index", t.index},
              {"role", s.role == recordings::Role::reference ? "reference" : "loaded"},
              {"wrist_mm", vec_json(t.wrist_m, 1e3)},
              {"platform_rotation_mrad", vec_json(t.rotation_rad, 1e3)},
              {"device_from_plate", {{"rotation_vector_rad", vec_json(t.device_from_plate.rotation_vector(), 1)},
                                     {"translation_mm", vec_json(t.device_from_plate.t_m, 1e3)}}},
              {"encoder_counts", t.encoder_counts}};
    if (s.role == recordings::Role::loaded) {
      c["reference_capture"] = s.reference_capture;
      c["plan_item"] = scene.captures()[k].plan_item;
      c["physical"] = twist_json(t.motion.physical);
      c["measured"] = twist_json(t.motion.measured);
    }
    caps.push_back(c);
  }
  const RenderOptions& im = o.imaging;
  json truth = {
      {"format", "stiffscope-twin-truth-1"},
      {"note", "The twin's truth of the session (never inside the session). 'physical' is the platform's motion at W_r "
               "from the capture's reference (device axes u1 u2 u3); 'measured' is what an ideal measurement with the "
               "session's rig reports (camera effects and drift included, no noise); the plate was rendered at "
               "wrist_mm with platform_rotation_mrad about W_r."},
      {"session", analysis::portable_path(o.session_dir.string())},
      {"device", analysis::portable_path(o.device_file.string())},
      {"rig", analysis::portable_path(o.rig_file.string())},
      {"plan", analysis::portable_path(o.plan_file.string())},
      {"effects", o.effects_file.empty() ? "" : "effects.yaml"},
      {"effects_source", o.effects_file.empty() ? "" : analysis::portable_path(o.effects_file.string())},
      {"model", analysis::model_name(o.model)},
      {"joints", o.joints},
      {"seed", o.seed},
      {"imaging", {{"white_dn8", im.white_dn8}, {"contrast_dn8", im.contrast_dn8}, {"blur_sigma_px", im.blur_sigma_px},
                   {"vignetting", im.vignetting}, {"read_noise_dn8", im.read_noise_dn8}, {"full_well_e", im.full_well_e},
                   {"bits", im.bits}, {"supersampling", im.supersampling}}},
      {"captures", caps}};
  if (!o.effects_file.empty()) recordings::write_file_atomically(o.truth_dir / "effects.yaml", read_bytes(o.effects_file));
  analysis::Campaign c = truth_campaign;
  c.provenance.session = o.session_dir.string();
  recordings::write_file_atomically(o.truth_dir / "campaign.json", analysis::campaign_to_json(c));
  recordings::write_file_atomically(o.truth_dir / "truth.json", truth.dump(1) + "\n");
}

}  // namespace

TwinSessionResult simulate_session(const TwinSessionOptions& o) {
  const std::string why = o.check();
  if (!why.empty()) throw std::runtime_error(why);
  const analysis::DeviceModel device = analysis::load_device(o.device_file.string());
  const analysis::Effects effects = o.effects_file.empty() ? analysis::Effects{} : analysis::load_effects(o.effects_file.string());
  const analysis::Plan plan = analysis::load_plan(o.plan_file.string(), device);
  vision::StereoRig rig = vision::load_rig(o.rig_file);
  const TwinScene scene(o.model, device, device.joint_set(o.joints), effects, plan, rig);
  const analysis::Campaign truth_campaign = scene.true_campaign();
  // Every capture is checked to be in view before anything is written (the largest circle images at < 30 px).
  for (const CaptureTruth& t : scene.truth())
    for (size_t k = 0; k < rig.cameras.size(); ++k)
      for (const auto& c : project_truth(o.target, vision::cam_from_plate(rig, static_cast<int>(k), t.device_from_plate),
                                         rig.cameras[k].model))
        if (!rig.cameras[k].model.in_image(c.ellipse_center_px, 30))
          throw std::runtime_error(o.rig_file.string() + ": camera '" + rig.cameras[k].name + "' does not see circle " +
                                   std::to_string(c.id) + " of the plate whole at capture " + std::to_string(t.index) +
                                   " of plan " + plan.name + " (its centre images at " + std::to_string(c.ellipse_center_px.x()) +
                                   ", " + std::to_string(c.ellipse_center_px.y()) + " px).");

  recordings::SessionInfo info;
  info.device = o.device_file;
  info.rig = o.rig_file;
  info.plan = o.plan_file;
  info.operator_name = o.operator_name;
  info.notes = "simulated by the twin (model " + std::string(analysis::model_name(o.model)) + ", joints " + o.joints +
               ", seed " + std::to_string(o.seed) + "); the truth is kept apart";
  info.cameras.clear();
  for (const auto& c : rig.cameras) info.cameras.push_back(c.name);
  recordings::SessionWriter writer = recordings::SessionWriter::create(o.session_dir, info);
  if (!o.truth_dir.empty()) write_truth(o, scene, truth_campaign);

  const size_t n = scene.captures().size();
  render_in_order(
      n, o.threads,
      [&](size_t k) { return twin_shots(scene, o.target, static_cast<int>(k), o.imaging, o.camera, o.seed); },
      [&](size_t k, Shots&& shots) {
        const recordings::Capture c = twin_capture(scene, static_cast<int>(k), std::move(shots));
        writer.append(c);
        if (o.progress) o.progress(k + 1, n);
      });
  TwinSessionResult res;
  res.captures = static_cast<int>(n);
  for (const auto& c : scene.captures()) res.loaded += c.state.role == recordings::Role::loaded;
  res.truth = scene.truth();
  res.true_campaign = truth_campaign;
  return res;
}

}  // namespace stiffscope::twin
