// Calibration from image files, and its JSON record.
#include "stiffscope/calibration/calibrate_images.hpp"

#include <glob.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <nlohmann/json.hpp>

#include "stiffscope/core/parallel.hpp"
#include "stiffscope/vision/image_io.hpp"

namespace stiffscope::calibration {
namespace {

std::string size_text(const cv::Size& s) { return std::to_string(s.width) + "x" + std::to_string(s.height); }

double seconds_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

}  // namespace

std::vector<std::filesystem::path> files_matching(const std::string& pattern) {
  if (pattern.empty()) throw std::invalid_argument("an empty file pattern matches no images.");
  std::vector<std::filesystem::path> out;
  glob_t g{};
  const int rc = ::glob(pattern.c_str(), GLOB_NOSORT, nullptr, &g);
  if (rc == 0)
    for (size_t k = 0; k < g.gl_pathc; ++k) out.emplace_back(g.gl_pathv[k]);
  globfree(&g);
  if (out.empty()) throw std::invalid_argument("no file matches '" + pattern + "'.");
  std::sort(out.begin(), out.end());
  for (const auto& p : out) {
    std::error_code ec;
    if (!std::filesystem::is_regular_file(p, ec)) throw std::invalid_argument("'" + p.string() + "' (from '" + pattern + "') is not a regular file.");
  }
  return out;
}

void ImageCalibrationOptions::check() const {
  calibration.check();
  detect.check();
  if (threads < 1 || threads > 256) throw std::invalid_argument("calibration options: threads must be 1 to 256.");
}

namespace {

// The work of calibrate_images and calibrate_image_set: `load(v, c)` gives image c of view v, `label[v][c]` names it
// in messages and view names (a file name, or "view 01 left").
ImageCalibration calibrate_loaded(const TargetSpec& spec, const std::vector<vision::RigCamera>& cameras_in, size_t views,
                                  const std::function<cv::Mat(size_t, int)>& load,
                                  const std::vector<std::vector<std::string>>& label, const ImageCalibrationOptions& opt,
                                  const Progress& progress, ImageCalibration out) {
  const int n = static_cast<int>(cameras_in.size());
  out.target = spec;
  out.detections.assign(views, std::vector<TargetDetection>(n));
  // Read and search every image (in parallel); the first unreadable file stops the run.
  auto t0 = std::chrono::steady_clock::now();
  std::unique_ptr<CalibrationTarget> target = make_target(spec);
  std::vector<cv::Size> sizes(views * n);
  // An image that cannot be read is noted, not thrown, so that the error reported is the first in view order
  // whatever the threads.
  std::vector<std::string> errors(views * n);
  core::parallel_for(
      views * n, opt.threads,
      [&](size_t k) {
        const size_t v = k / n, c = k % n;
        try {
          const cv::Mat img = load(v, static_cast<int>(c));
          sizes[k] = img.size();
          out.detections[v][c] = target->detect(img, opt.detect);
        } catch (const std::exception& e) {
          errors[k] = e.what();
        }
      },
      progress);
  for (size_t k = 0; k < views * n; ++k)
    if (!errors[k].empty()) throw CalibrationError(errors[k]);
  // One image size per camera, and the same for all cameras.
  std::vector<vision::RigCamera> cameras = cameras_in;
  for (int c = 0; c < n; ++c) {
    const cv::Size first = sizes[c];
    for (size_t v = 1; v < views; ++v)
      if (sizes[v * n + c] != first)
        throw CalibrationError(cameras[c].name + " image " + label[v][c] + " is " + size_text(sizes[v * n + c]) + " px but " +
                               label[0][c] + " is " + size_text(first) + " px; one camera's images must all have one size.");
    if (c > 0 && first != sizes[0])
      throw CalibrationError(cameras[c].name + " images are " + size_text(first) + " px but " + cameras[0].name + " images are " +
                             size_text(sizes[0]) + " px; both cameras must give images of one size.");
    cameras[c].model.width_px = first.width;
    cameras[c].model.height_px = first.height;
  }
  // A target found in no image of a camera: the spec does not match the images.
  for (int c = 0; c < n; ++c) {
    size_t found = 0, first_missing = views;
    for (size_t v = 0; v < views; ++v) {
      if (out.detections[v][c].found) ++found;
      else if (first_missing == views) first_missing = v;
    }
    if (found == 0)
      throw CalibrationError("the target " + spec.to_string() + " (" + target->describe() + ") was found in none of the " +
                             std::to_string(views) + " " + cameras[c].name + " images (" + label[first_missing][c] +
                             ": " + out.detections[first_missing][c].reason + "); check that the target spec matches the images.");
  }
  // Dots: the printed diameter, when not given, from the dots' size relative to their spacing.
  if (spec.kind == TargetSpec::Kind::Dots && spec.dot_diameter_m <= 0) {
    std::vector<double> r;
    for (const auto& dv : out.detections)
      for (const auto& d : dv)
        if (d.found && d.dot_diameter_per_pitch > 0) r.push_back(d.dot_diameter_per_pitch);
    std::nth_element(r.begin(), r.begin() + r.size() / 2, r.end());
    out.target.dot_diameter_m = std::clamp(r[r.size() / 2], 0.05, 0.95) * spec.pitch_m;
    out.dot_diameter_estimated = true;
    target = make_target(out.target);
  }
  out.detect_s = seconds_since(t0);
  // The views.
  out.views.resize(views);
  for (size_t v = 0; v < views; ++v) {
    CalibrationView& cv = out.views[v];
    for (int c = 0; c < n; ++c) cv.name += (c ? " + " : "") + label[v][c];
    cv.cameras.resize(n);
    for (int c = 0; c < n; ++c)
      if (out.detections[v][c].found) cv.cameras[c] = std::move(out.detections[v][c].points);
  }
  t0 = std::chrono::steady_clock::now();
  CalibrationOptions co = opt.calibration;
  co.threads = opt.threads;
  out.result = calibrate_cameras(out.views, *target, cameras, co);
  out.calibrate_s = seconds_since(t0);
  // Views the calibration could not use because the target was not found: the detector's reasons.
  for (size_t v = 0; v < views; ++v) {
    ViewResult& vr = out.result.views[v];
    if (vr.used) continue;
    std::string r;
    for (int c = 0; c < n; ++c)
      if (!out.detections[v][c].found) r += (r.empty() ? "" : "; ") + label[v][c] + ": " + out.detections[v][c].reason;
    if (!r.empty() && vr.unused != ViewResult::Unused::outliers) vr.reason = r;
  }
  return out;
}

void check_counts(const std::vector<vision::RigCamera>& cameras, const std::vector<size_t>& counts, const ImageCalibrationOptions& opt) {
  opt.check();
  if (cameras.empty() || counts.size() != cameras.size()) throw std::invalid_argument("calibrate_images: one image list per camera.");
  for (size_t c = 1; c < cameras.size(); ++c)
    if (counts[c] != counts[0])
      throw CalibrationError("there are " + std::to_string(counts[0]) + " " + cameras[0].name + " images but " +
                             std::to_string(counts[c]) + " " + cameras[c].name +
                             " images; views are made of the images in sorted file-name order, so the counts must be equal.");
  if (counts[0] == 0) throw CalibrationError("no images were given.");
}

}  // namespace

ImageCalibration calibrate_images(const TargetSpec& spec, const std::vector<vision::RigCamera>& cameras,
                                  const std::vector<std::vector<std::filesystem::path>>& files,
                                  const ImageCalibrationOptions& opt, const Progress& progress) {
  std::vector<size_t> counts;
  for (const auto& f : files) counts.push_back(f.size());
  check_counts(cameras, counts, opt);
  const size_t views = files[0].size(), n = files.size();
  ImageCalibration out;
  out.files.assign(views, std::vector<std::filesystem::path>(n));
  std::vector<std::vector<std::string>> label(views, std::vector<std::string>(n));
  for (size_t v = 0; v < views; ++v)
    for (size_t c = 0; c < n; ++c) out.files[v][c] = files[c][v], label[v][c] = files[c][v].filename().string();
  const std::vector<std::vector<std::filesystem::path>> paths = out.files;  // `out` is moved into the call
  return calibrate_loaded(spec, cameras, views, [&paths](size_t v, int c) { return vision::load_grey_image(paths[v][c]); }, label, opt,
                          progress, std::move(out));
}

ImageCalibration calibrate_image_set(const TargetSpec& spec, const std::vector<vision::RigCamera>& cameras,
                                     const std::vector<std::vector<cv::Mat>>& images, const std::vector<std::string>& view_names,
                                     const ImageCalibrationOptions& opt, const Progress& progress) {
  std::vector<size_t> counts(cameras.size(), images.size());
  check_counts(cameras, counts, opt);
  if (view_names.size() != images.size()) throw std::invalid_argument("calibrate_image_set: one name per view.");
  std::vector<std::vector<std::string>> label(images.size());
  for (size_t v = 0; v < images.size(); ++v) {
    if (images[v].size() != cameras.size())
      throw CalibrationError(view_names[v] + " has " + std::to_string(images[v].size()) + " images for " + std::to_string(cameras.size()) + " cameras.");
    for (const auto& c : cameras) label[v].push_back(view_names[v] + " " + c.name);
  }
  return calibrate_loaded(spec, cameras, images.size(), [&images](size_t v, int c) { return images[v][c]; }, label, opt, progress, {});
}

namespace {

using json = nlohmann::ordered_json;

json num(double x) { return std::isfinite(x) ? json(x) : json(nullptr); }

// Units of a rig parameter name as the JSON writes it (translations in mm, like the rig file).
std::pair<std::string, double> json_unit(const std::string& name) {
  if (name.size() > 2 && name.ends_with("_m")) return {name + "m", 1e3};
  return {name, 1.0};
}

// One camera of the record: its intrinsics and distortion (with their standard deviations), and for camera k > 0 its
// pose in camera 0.
json camera_json(const CalibrationResult& r, int k, bool have_sd) {
  const vision::StereoRig& rig = r.rig;
  const auto& cam = rig.cameras[k];
  const auto& p = cam.model.params;
  json cj = {{"name", cam.name},
             {"image_size_px", {cam.model.width_px, cam.model.height_px}},
             {"intrinsics", {{"fx_px", p[0]}, {"fy_px", p[1]}, {"cx_px", p[2]}, {"cy_px", p[3]}}},
             {"distortion", {{"k1", p[4]}, {"k2", p[5]}, {"p1", p[6]}, {"p2", p[7]}, {"k3", p[8]}}},
             {"rms_px", num(r.camera_rms_px[k])}};
  if (have_sd) {
    json sd;
    for (int i = 0; i < vision::BrownConrady::kNumParams; ++i) sd[vision::BrownConrady::kNames[i]] = r.stddev[rig.intrinsics_offset(k) + i];
    cj["stddev"] = sd;
  }
  if (k > 0) {
    const vision::Rigid3& T = cam.cam_from_rig;
    const Eigen::Vector3d rv = T.rotation_vector();
    json pose = {{"R", {{T.R(0, 0), T.R(0, 1), T.R(0, 2)}, {T.R(1, 0), T.R(1, 1), T.R(1, 2)}, {T.R(2, 0), T.R(2, 1), T.R(2, 2)}}},
                 {"t_mm", {T.t_m.x() * 1e3, T.t_m.y() * 1e3, T.t_m.z() * 1e3}},
                 {"rotation_vector_rad", {rv.x(), rv.y(), rv.z()}},
                 {"baseline_mm", T.t_m.norm() * 1e3}};
    if (have_sd) {
      const int o = rig.pose_offset(k);
      pose["stddev"] = {{"rx_rad", r.stddev[o]},          {"ry_rad", r.stddev[o + 1]},         {"rz_rad", r.stddev[o + 2]},
                        {"tx_mm", r.stddev[o + 3] * 1e3}, {"ty_mm", r.stddev[o + 4] * 1e3}, {"tz_mm", r.stddev[o + 5] * 1e3}};
    }
    cj["in_camera0"] = pose;  // p_this = R p_camera0 + t
  }
  return cj;
}

json cross_validation_json(const CrossValidation& cv, const vision::StereoRig& rig) {
  const int n = static_cast<int>(rig.cameras.size());
  if (!cv.done) return {{"done", false}, {"reason", cv.reason.empty() ? "not asked for" : cv.reason}};
  json cc = json::array();
  for (int k = 0; k < n; ++k) cc.push_back({{"camera", rig.cameras[k].name},
                                              {"rms", cv.camera[k].rms_px},
                                              {"worst", cv.camera[k].worst_px},
                                              {"cells", cv.camera[k].cells},
                                              {"rms_whole_image", cv.camera[k].rms_whole_px},
                                              {"worst_whole_image", cv.camera[k].worst_whole_px}});
  json x = {{"views_a", cv.views_a}, {"views_b", cv.views_b}, {"cameras", cc}};
  if (n > 1) {
    x["extrinsic_rotation_urad"] = cv.extrinsic_rotation_rad[0] * 1e6;
    x["extrinsic_translation_um"] = cv.extrinsic_translation_m[0] * 1e6;
  }
  return x;
}

// View v of the record: its files, whether used (or why not), points and RMS per camera, the cameras that did not
// see the target in it, its outliers.
json view_json(const ImageCalibration& c, size_t v) {
  const CalibrationResult& r = c.result;
  const vision::StereoRig& rig = r.rig;
  const int n = static_cast<int>(rig.cameras.size());
  const ViewResult& vr = r.views[v];
  json files = json::array();
  if (v < c.files.size())
    for (const auto& f : c.files[v]) files.push_back(f.string());
  json e = {{"index", v}, {"name", vr.name}, {"files", files}, {"used", vr.used}};
  if (!vr.used) e["reason"] = vr.reason;
  e["points"] = vr.points;
  json rms = json::array();
  for (double x : vr.rms_px) rms.push_back(num(x));
  e["rms_px"] = rms;
  json notes = json::array();
  for (int k = 0; k < n; ++k)
    if (vr.used && !c.detections[v][k].found)
      notes.push_back((v < c.files.size() ? c.files[v][k].filename().string() : rig.cameras[k].name) + ": " + c.detections[v][k].reason);
  if (!notes.empty()) e["not_seen"] = notes;
  json out = json::array();
  for (const auto& o : vr.outliers)
    out.push_back({{"camera", rig.cameras[o.camera].name}, {"point", point_label(o.point)}, {"residual_px", o.residual_px}});
  e["outliers"] = out;
  return e;
}

}  // namespace

std::string calibration_json(const ImageCalibration& c) {
  const CalibrationResult& r = c.result;
  const vision::StereoRig& rig = r.rig;
  const int n = static_cast<int>(rig.cameras.size());
  json j;
  j["format"] = "stiffscope-calibration-1";
  j["target"] = c.target.to_string();
  if (c.target.kind == TargetSpec::Kind::Dots) {
    j["dot_diameter_mm"] = c.target.dot_diameter_m * 1e3;
    j["dot_diameter_estimated"] = c.dot_diameter_estimated;
  }
  const std::vector<std::string> names = rig.parameter_names();
  const bool have_sd = r.stddev.size() == static_cast<int>(names.size());
  json cams = json::array();
  for (int k = 0; k < n; ++k) cams.push_back(camera_json(r, k, have_sd));
  j["cameras"] = cams;
  if (n > 1) {  // camera 1 in camera 0, at the top level too (p_1 = R p_0 + t)
    const vision::Rigid3& T = rig.cameras[1].cam_from_rig;
    j["R"] = cams[1]["in_camera0"]["R"];
    j["t_mm"] = {T.t_m.x() * 1e3, T.t_m.y() * 1e3, T.t_m.z() * 1e3};
  }
  j["rms_px"] = r.rms_px;
  j["observations"] = r.observations;
  json per_view = json::array();
  for (const auto& v : r.views) per_view.push_back(v.used ? num(v.rms_all_px) : json(nullptr));
  j["per_view_rms_px"] = per_view;
  j["floor_px"] = r.floor_px;
  j["variance_factor"] = r.variance_factor;
  if (have_sd) {
    json sd;
    for (size_t i = 0; i < names.size(); ++i) {
      const auto [nm, s] = json_unit(names[i]);
      sd[nm] = r.stddev[static_cast<int>(i)] * s;
    }
    j["stddev"] = sd;
  } else {
    j["stddev"] = nullptr;
    j["covariance_error"] = r.covariance_error.empty() ? "not computed" : r.covariance_error;
  }
  j["cross_validation_px"] = cross_validation_json(r.cross_validation, rig);
  if (!r.target_points.empty()) {
    json tp = json::array();
    for (const auto& t : r.target_points)
      tp.push_back({{"point", point_label(t.id)},
                    {"offset_um", {t.offset_m.x() * 1e6, t.offset_m.y() * 1e6, t.offset_m.z() * 1e6}},
                    {"sigma_um", {t.sigma_m.x() * 1e6, t.sigma_m.y() * 1e6, t.sigma_m.z() * 1e6}},
                    {"observations", t.observations}});
    j["target_points"] = tp;
    j["print_error_rms_um"] = r.print_error_rms_m * 1e6;
    j["print_error_max_um"] = r.print_error_max_m * 1e6;
  }
  json vs = json::array();
  for (size_t v = 0; v < r.views.size(); ++v) vs.push_back(view_json(c, v));
  j["views"] = vs;
  return j.dump(2) + "\n";
}

}  // namespace stiffscope::calibration
