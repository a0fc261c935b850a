#include "stiffscope/processing/process.hpp"

#include <Eigen/Dense>
#include <cmath>
#include <limits>
#include <map>
#include <stdexcept>

#include <nlohmann/json.hpp>

#include "stiffscope/analysis/device.hpp"
#include "stiffscope/core/parallel.hpp"
#include "stiffscope/core/text.hpp"
#include "stiffscope/recordings/atomic_file.hpp"
#include "stiffscope/recordings/sha256.hpp"

namespace stiffscope::processing {

namespace fs = std::filesystem;

namespace {

std::string capture_name(int capture) { return capture >= 0 ? "capture " + std::to_string(capture) : "the capture"; }

// The chi-square value x of k degrees of freedom in standard deviations of a normal (Wilson-Hilferty).
double chi2_sigmas(double x, int k) {
  if (k <= 0) return 0;
  const double v = 2.0 / (9.0 * k);
  return (std::cbrt(x / k) - (1 - v)) / std::sqrt(v);
}

}  // namespace

void QualityOptions::check() const {
  auto positive = [](double v) { return std::isfinite(v) && v > 0; };
  auto fail = [](const std::string& why) { throw std::invalid_argument("quality limits: " + why + "."); };
  if (!positive(max_blur_px)) fail("max_blur_px must be a positive number of pixels");
  if (!(std::isfinite(max_blur_anisotropy) && max_blur_anisotropy >= 1)) fail("max_blur_anisotropy must be at least 1");
  if (!positive(max_edge_residual_px)) fail("max_edge_residual_px must be a positive number of pixels");
  if (!positive(edge_residual_noise_factor)) fail("edge_residual_noise_factor must be positive");
  if (!(positive(scale_tolerance) && scale_tolerance < 0.5)) fail("scale_tolerance must be within 0 to 0.5 (relative)");
  if (!positive(max_pose_chi2_sigmas)) fail("max_pose_chi2_sigmas must be positive");
}

void ProcessOptions::check() const {
  if (threads < 1 || threads > 256) throw std::invalid_argument("--threads must be 1 to 256 (got " + std::to_string(threads) + ").");
  quality.check();
  pose.check();
  detector.check();
}

bool CaptureResult::has_flag(const std::string& name) const {
  for (const QualityFlag& f : flags)
    if (f.name == name) return true;
  return false;
}

CaptureResult measure_capture(const vision::StereoRig& rig, const vision::Target& target, const std::vector<cv::Mat>& images,
                              int capture, const ProcessOptions& options) {
  if (images.size() != rig.cameras.size())
    throw std::invalid_argument(capture_name(capture) + " has " + std::to_string(images.size()) + " images for the rig's " +
                                std::to_string(rig.cameras.size()) + " cameras.");
  const QualityOptions& q = options.quality;
  // The detector's own quality limits are lifted: the flags below measure the same things and keep the capture's data.
  vision::DetectorOptions dopt = options.detector;
  dopt.max_blur_px = std::numeric_limits<double>::infinity();
  dopt.max_blur_anisotropy = std::numeric_limits<double>::infinity();
  dopt.max_residual_px = std::numeric_limits<double>::infinity();
  CaptureResult r;
  r.capture = capture;
  auto flag = [&](const std::string& name, const std::string& msg) { r.flags.push_back({name, capture_name(capture) + ": " + msg}); };
  for (size_t k = 0; k < images.size(); ++k) {
    const std::string cam = "camera '" + rig.cameras[k].name + "'";
    r.detections.push_back(vision::detect_target(images[k], target, dopt));
    const vision::Detection& d = r.detections.back();
    if (!d.ok) {
      flag("target_not_found", cam + " does not find the target: " + d.error);
      continue;
    }
    double aniso = 0;
    for (const vision::DetectedCircle& c : d.circles) {
      aniso += c.fit.blur_anisotropy / d.circles.size();
      if (c.fit.blur_px > q.max_blur_px)
        flag("blur", cam + " is out of focus (circle " + std::to_string(c.id) + " has an edge blur of " + core::fixed(c.fit.blur_px, 2) +
                         " px, above " + core::fixed(q.max_blur_px, 2) + " px).");
      const double limit = std::max(q.max_edge_residual_px, q.edge_residual_noise_factor * c.fit.residual_noise_px);
      if (c.fit.residual_px > limit)
        flag("edge_not_elliptic", cam + ": the edge of circle " + std::to_string(c.id) + " is not an ellipse (residual " +
                                      core::fixed(c.fit.residual_px, 3) + " px, above " + core::fixed(limit, 3) +
                                      " px): covered, dirty or damaged.");
    }
    if (aniso > q.max_blur_anisotropy)
      flag("blur", cam + " has motion blur (edges " + core::fixed(aniso, 2) + " times more blurred along one direction than across, above " +
                       core::fixed(q.max_blur_anisotropy, 2) + "): the plate moved during the exposure.");
  }
  if (r.has_flag("target_not_found")) return r;
  try {
    r.pose = calibration::estimate_plate_pose(rig, target, r.detections, options.pose);
    r.pose->capture = capture;
  } catch (const std::exception& e) {
    flag("target_not_found", std::string("the plate's pose cannot be fitted: ") + e.what());
    return r;
  }
  const double z = chi2_sigmas(r.pose->chi2, r.pose->dof);
  if (z > q.max_pose_chi2_sigmas)
    flag("not_settled", "the cameras disagree about where the plate is (pose fit chi-square " + core::fixed(r.pose->chi2, 1) + " for " +
                            std::to_string(r.pose->dof) + " degrees of freedom, " + core::fixed(z, 1) + " sigma, above " +
                            core::fixed(q.max_pose_chi2_sigmas, 1) + "): the plate moved between the exposures, or the rig does not fit.");
  // Scale self-check: each circle triangulated on its own, the distances against the target's.
  std::vector<Eigen::Vector3d> p(target.circles.size());
  try {
    for (size_t i = 0; i < target.circles.size(); ++i) {
      std::vector<vision::PixelObservation> obs;
      for (size_t k = 0; k < r.detections.size(); ++k) {
        const vision::DetectedCircle& c = r.detections[k].circles.at(i);
        obs.push_back({static_cast<int>(k), c.fit.ellipse.center_px, c.fit.center_cov_px2});
      }
      p[i] = vision::triangulate(rig, obs).p_rig_m;
    }
    double measured = 0, nominal = 0;
    for (size_t i = 0; i < p.size(); ++i)
      for (size_t j = i + 1; j < p.size(); ++j) {
        measured += (p[i] - p[j]).norm();
        nominal += (target.circles[i].center_m - target.circles[j].center_m).norm();
      }
    r.scale_ratio = measured / nominal;
    if (std::abs(r.scale_ratio - 1) > q.scale_tolerance)
      flag("scale", "the circles triangulated one by one lie " + core::fixed(std::abs(r.scale_ratio - 1) * 100, 3) +
                        (r.scale_ratio > 1 ? " % further apart" : " % closer together") + " than the target's spacing (tolerance " +
                        core::fixed(q.scale_tolerance * 100, 2) + " %): the rig's calibration or the target file does not fit the images.");
  } catch (const std::exception& e) {
    flag("scale", std::string("the circles cannot be triangulated for the scale check: ") + e.what());
  }
  return r;
}

MeasuredDisplacement measure_displacement(const vision::StereoRig& rig, const CaptureResult& reference,
                                          const CaptureResult& loaded) {
  if (!rig.device || !rig.plate)
    throw std::invalid_argument(rig.source + ": the rig does not give the device axes and the plate mount, so no displacement at W_r can be measured.");
  MeasuredDisplacement m;
  m.capture = loaded.capture;
  m.reference_capture = reference.capture;
  m.flags = loaded.flags;
  if (!reference.usable()) {
    std::string names;
    for (const QualityFlag& f : reference.flags) names += (names.empty() ? "" : ", ") + f.name;
    m.flags.push_back({"reference_flagged", capture_name(loaded.capture) + ": its reference " + capture_name(reference.capture) +
                                                " is flagged (" + names + ")."});
  }
  if (!m.flags.empty() || !loaded.pose || !reference.pose) return m;
  m.displacement = calibration::plate_displacement(rig, *reference.pose, *loaded.pose);
  return m;
}

std::vector<int> rig_cameras_of_session(const recordings::SessionReader& session, const vision::StereoRig& rig) {
  const recordings::SessionManifest& man = session.manifest();
  const std::string mf = (session.dir() / "session.json").string();
  std::vector<int> out;
  for (size_t s = 0; s < man.cameras.size(); ++s) {
    const int r = rig.camera_index(man.cameras[s]);
    if (r < 0)
      throw std::runtime_error(mf + ": field 'cameras[" + std::to_string(s) + "]' names camera '" + man.cameras[s] +
                               "', which the rig " + rig.source + " does not have.");
    out.push_back(r);
  }
  for (size_t r = 0; r < rig.cameras.size(); ++r) {
    bool found = false;
    for (int x : out) found = found || x == static_cast<int>(r);
    if (!found)
      throw std::runtime_error(rig.source + ": camera '" + rig.cameras[r].name + "' of the rig is not in the session " + mf +
                               " (its cameras must be the rig's).");
  }
  for (const recordings::CaptureRecord& c : man.captures)
    for (size_t s = 0; s < c.cameras.size(); ++s) {
      const vision::RigCamera& rc = rig.cameras[static_cast<size_t>(out[s])];
      if (c.cameras[s].width_px != rc.model.width_px || c.cameras[s].height_px != rc.model.height_px)
        throw std::runtime_error((session.dir() / c.json.file).string() + ": capture " + std::to_string(c.index) + " field 'cameras[" +
                                 std::to_string(s) + "]' is " +
                                 std::to_string(c.cameras[s].width_px) + " x " + std::to_string(c.cameras[s].height_px) +
                                 " px, but camera '" + rc.name + "' of the rig " + rig.source + " is " +
                                 std::to_string(rc.model.width_px) + " x " + std::to_string(rc.model.height_px) + " px.");
    }
  return out;
}

namespace {

std::string file_sha256(const fs::path& p) {
  return recordings::sha256_hex(recordings::read_text_file(p));
}

}  // namespace

// How the rig stood that day: the acceptance test recorded in the session before its capture (`stiffscope verify
// --session`, recordings/FORMAT.md), when there is one: its SHA-256, pass and first cause. An unreadable record is
// said so, not fatal (the images are what is processed).
static void add_verify_provenance(const std::filesystem::path& session_dir, std::map<std::string, std::string>& m) {
  const std::filesystem::path f = session_dir / recordings::kVerifyRecord;
  std::error_code ec;
  if (!std::filesystem::is_regular_file(std::filesystem::symlink_status(f, ec))) return;
  try {
    const std::string text = recordings::read_text_file(f);
    m["verify.sha256"] = recordings::sha256_hex(text);
    const nlohmann::json j = nlohmann::json::parse(text);
    m["verify.pass"] = j.at("pass").get<bool>() ? "true" : "false";
    if (!j.at("causes").empty()) m["verify.cause"] = j.at("causes").at(0).get<std::string>();
  } catch (const std::exception&) {
    m["verify.unreadable"] = "verify/verify.json is not an acceptance test's record";
  }
}

std::map<std::string, std::string> processing_provenance(const ProcessOptions& o, const vision::Target& target) {
  std::map<std::string, std::string> m;
  m["algorithm"] = kAlgorithmVersion;
  std::string circles;
  for (const vision::TargetCircle& c : target.circles)
    circles += std::to_string(c.id) + " " + core::exact(c.center_m.x()) + " " + core::exact(c.center_m.y()) + " " + core::exact(c.diameter_m) + "\n";
  m["target"] = target.name;
  m["target_sha256"] = recordings::sha256_hex(circles);
  const vision::DetectorOptions& d = o.detector;
  m["detector.blobs.min_diameter_px"] = core::exact(d.blobs.min_diameter_px);
  m["detector.blobs.max_diameter_px"] = core::exact(d.blobs.max_diameter_px);
  m["detector.blobs.threshold_fraction"] = core::exact(d.blobs.threshold_fraction);
  m["detector.blobs.min_contrast_fraction"] = core::exact(d.blobs.min_contrast_fraction);
  m["detector.blobs.decimation"] = std::to_string(d.blobs.decimation);
  m["detector.refine.initial_blur_px"] = core::exact(d.refine.initial_blur_px);
  m["detector.refine.band_min_px"] = core::exact(d.refine.band_min_px);
  m["detector.refine.band_sigmas"] = core::exact(d.refine.band_sigmas);
  m["detector.refine.background_ring_min_px"] = core::exact(d.refine.background_ring_min_px);
  m["detector.refine.background_ring_radii"] = core::exact(d.refine.background_ring_radii);
  m["detector.refine.max_iterations"] = std::to_string(d.refine.max_iterations);
  m["detector.refine.sectors"] = std::to_string(d.refine.sectors);
  m["detector.refine.weight_by_noise"] = d.refine.weight_by_noise ? "true" : "false";
  m["detector.geometry_tolerance"] = core::exact(d.geometry_tolerance);
  m["detector.diameter_tolerance"] = core::exact(d.diameter_tolerance);
  m["detector.max_clipped_fraction"] = core::exact(d.max_clipped_fraction);
  m["detector.stray_blob_min_fraction"] = core::exact(d.stray_blob_min_fraction);
  m["detector.max_candidates"] = std::to_string(d.max_candidates);
  m["pose.rim_points"] = std::to_string(o.pose.rim_points);
  m["pose.max_iterations"] = std::to_string(o.pose.max_iterations);
  const QualityOptions& q = o.quality;
  m["quality.max_blur_px"] = core::exact(q.max_blur_px);
  m["quality.max_blur_anisotropy"] = core::exact(q.max_blur_anisotropy);
  m["quality.max_edge_residual_px"] = core::exact(q.max_edge_residual_px);
  m["quality.edge_residual_noise_factor"] = core::exact(q.edge_residual_noise_factor);
  m["quality.scale_tolerance"] = core::exact(q.scale_tolerance);
  m["quality.max_pose_chi2_sigmas"] = core::exact(q.max_pose_chi2_sigmas);
  return m;
}

namespace {

// Every capture measured, in parallel; each result lands in its own slot, so the outcome does not depend on the
// threads. The first failure stops the work and is rethrown.
void measure_captures(const recordings::SessionReader& session, const vision::StereoRig& rig, const std::vector<int>& rig_of,
                      const vision::Target& target, const ProcessOptions& options, std::vector<CaptureResult>& captures) {
  const size_t n = session.captures().size();
  captures.resize(n);
  core::parallel_for(
      n, options.threads,
      [&](size_t k) {
        std::vector<cv::Mat> images(rig.cameras.size());
        for (size_t s = 0; s < rig_of.size(); ++s) images[static_cast<size_t>(rig_of[s])] = session.image(static_cast<int>(k), static_cast<int>(s));
        captures[k] = measure_capture(rig, target, images, static_cast<int>(k), options);
      },
      options.progress);
}

// The campaign's provenance: the session, rig and device files with their SHA-256, the software, the processing's
// options and the session's acceptance test.
void set_provenance(const recordings::SessionReader& session, const fs::path& session_dir, const fs::path& rig_file,
                    const fs::path& dev_path, const ProcessOptions& options, const vision::Target& target, bool rig_as_recorded,
                    analysis::Campaign& c) {
  c.source = "process " + analysis::portable_path(session_dir.string());
  c.provenance.device = session.manifest().input("device").source;
  c.provenance.device_sha256 = file_sha256(dev_path);
  c.provenance.rig = analysis::portable_path(rig_file.string());
  c.provenance.rig_sha256 = file_sha256(rig_file);
  c.provenance.session = analysis::portable_path(session_dir.string());
  c.provenance.software_version = recordings::software_version();
  c.provenance.produced_by = "process";
  if (!rig_as_recorded) c.provenance.session_rig_sha256 = session.manifest().input("rig").copy.sha256;
  c.provenance.session_sha256 = file_sha256(session.dir() / "session.json");
  c.provenance.processing = processing_provenance(options, target);
  add_verify_provenance(session.dir(), c.provenance.processing);
}

// The usable displacements as the campaign's measurements (the others listed as left out), with the
// cross-covariances of the measurements that share a reference capture.
void add_measurements(const recordings::SessionReader& session, const vision::StereoRig& rig, ProcessResult& res) {
  const auto& caps = session.captures();
  analysis::Campaign& c = res.campaign;
  std::map<int, std::vector<int>> by_reference;  // reference capture -> measurement indices
  std::vector<const calibration::Displacement*> wrist;
  for (const MeasuredDisplacement& md : res.measured) {
    if (!md.usable()) {
      res.left_out.push_back(md.capture);
      continue;
    }
    const recordings::CaptureRecord& cr = caps[static_cast<size_t>(md.capture)];
    const recordings::CaptureRecord& ref = caps[static_cast<size_t>(md.reference_capture)];
    const calibration::Displacement& w = *md.displacement->wrist;
    analysis::PlannedMeasurement p;
    p.node_m = analysis::Vec3(cr.node_mm[0], cr.node_mm[1], cr.node_mm[2]) * 1e-3;
    p.direction = cr.direction();
    p.load_level_n = cr.load_level_n;
    p.repetition = cr.repetition;
    p.capture_index = cr.index;
    p.branch = cr.branch;
    p.reference_capture = cr.reference_capture;
    p.time_s = cr.time_s;
    p.reference_time_s = ref.time_s;
    analysis::Measurement x = analysis::planned_measurement(p);
    x.displacement_m = w.translation_m;
    x.has_rotation = true;
    x.rotation_rad = w.rotation_rad;
    x.covariance = w.covariance;
    by_reference[cr.reference_capture].push_back(static_cast<int>(c.measurements.size()));
    c.measurements.push_back(x);
    wrist.push_back(&w);
  }
  for (const auto& [r, group] : by_reference)
    for (size_t a = 0; a < group.size(); ++a)
      for (size_t b = a + 1; b < group.size(); ++b)
        c.cross_covariances.push_back({group[a], group[b], calibration::cross_covariance(rig, *wrist[static_cast<size_t>(group[a])],
                                                                                          *wrist[static_cast<size_t>(group[b])])});
}

}  // namespace

ProcessResult process_session(const fs::path& session_dir, const fs::path& rig_file, const vision::Target& target,
                              const ProcessOptions& options, const fs::path& device_file) {
  options.check();
  const recordings::SessionReader session = recordings::SessionReader::open(session_dir, recordings::Check::metadata);
  const vision::StereoRig rig = vision::load_rig(rig_file);
  if (!rig.device || !rig.plate)
    throw std::runtime_error(rig_file.string() + ": the rig does not give the device axes (device) and the plate mount (plate), "
                                                 "so no displacement at W_r can be measured.");
  const std::vector<int> rig_of = rig_cameras_of_session(session, rig);
  ProcessResult res;
  try {
    session.check_same_input("rig", rig_file);
  } catch (const recordings::SessionError& e) {
    if (e.kind() != recordings::SessionError::Kind::refused) throw;
    res.rig_as_recorded = false;
    res.notes.push_back("The rig " + analysis::portable_path(rig_file.string()) + " is not the one the session recorded (" +
                        session.manifest().input("rig").source + ", SHA-256 " + session.manifest().input("rig").copy.sha256.substr(0, 12) +
                        "...): the session is reprocessed with another calibration.");
  }
  const fs::path dev_path = device_file.empty() ? session.input_path("device") : device_file;
  const analysis::DeviceModel device = analysis::load_device(dev_path.string());
  measure_captures(session, rig, rig_of, target, options, res.captures);
  // The displacements, in capture order.
  analysis::Campaign& c = res.campaign;
  set_provenance(session, session_dir, rig_file, dev_path, options, target, res.rig_as_recorded, c);
  const auto& caps = session.captures();
  for (size_t k = 0; k < caps.size(); ++k) {
    const recordings::CaptureRecord& cr = caps[k];
    if (cr.role != recordings::Role::loaded) continue;
    res.measured.push_back(measure_displacement(rig, res.captures[static_cast<size_t>(cr.reference_capture)], res.captures[k]));
  }
  add_measurements(session, rig, res);
  // The plan's directions that kept at least one measurement.
  const analysis::Plan plan = analysis::load_plan(session.input_path("plan").string(), device);
  for (const std::string& d : plan.directions) {
    bool measured = false;
    for (const analysis::Measurement& x : c.measurements) measured = measured || x.direction == d;
    if (measured)
      c.directions.push_back(d);
    else
      res.notes.push_back("The plan's direction " + d + " has no usable measurement.");
  }
  if (c.measurements.empty()) throw std::runtime_error(session_dir.string() + ": no capture of the session gave a usable measurement.");
  analysis::validate_campaign(c, device);
  return res;
}

}  // namespace stiffscope::processing
