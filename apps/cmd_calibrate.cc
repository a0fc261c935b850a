// stiffscope calibrate: mono or stereo camera calibration from images of a chessboard or a dot grid (calibration/):
// writes the rig file (with the parameters' covariance) and the calibration record (per-view RMS, outliers,
// cross-validation, standard deviations).
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <iostream>

#include "command.hpp"
#include "options.hpp"
#include "progress.hpp"
#include "stiffscope/core/parallel.hpp"
#include "stiffscope/calibration/calibrate_images.hpp"
#include "stiffscope/recordings/atomic_file.hpp"
#include "stiffscope/vision/rig.hpp"

namespace {
namespace cal = stiffscope::calibration;
namespace fs = std::filesystem;
using stiffscope::app::RunError;

struct Args {
  std::string target, json, rig_out, rig;
  std::vector<std::string> left, right;
  bool refine_target = false, ellipse_centres = false, fix_k3 = false, quick = false;
  int threads = 2;
};

// A target spec string (chessboard:..., dots:...) rather than a file.
bool is_spec_string(const std::string& s) { return s.rfind("chessboard:", 0) == 0 || s.rfind("dots:", 0) == 0; }

// The files the patterns of one option match, sorted by name, each once. A pattern that matches nothing stays as it is
// (the file checks then say it does not exist).
std::vector<std::string> expand(const std::vector<std::string>& patterns) {
  std::vector<std::string> out;
  for (const auto& p : patterns) {
    try {
      for (const auto& f : cal::files_matching(p)) out.push_back(f.string());
    } catch (const std::invalid_argument&) {
      out.push_back(p);
    }
  }
  std::sort(out.begin(), out.end(), [](const std::string& a, const std::string& b) {
    return fs::path(a).filename() != fs::path(b).filename() ? fs::path(a).filename() < fs::path(b).filename() : a < b;
  });
  out.erase(std::unique(out.begin(), out.end()), out.end());
  return out;
}

void print_summary(const cal::ImageCalibration& c, const stiffscope::vision::StereoRig& rig) {
  const cal::CalibrationResult& r = c.result;
  int used = 0;
  for (const auto& v : r.views) used += v.used;
  std::printf("%s, %d of %zu views used: RMS %.4f px over %d observations (detection %.1f s, calibration %.1f s)\n",
              c.target.to_string().c_str(), used, r.views.size(), r.rms_px, r.observations, c.detect_s, c.calibrate_s);
  const auto names = rig.parameter_names();
  const bool sd = r.stddev.size() == static_cast<int>(names.size());
  for (size_t k = 0; k < rig.cameras.size(); ++k) {
    const auto& p = rig.cameras[k].model.params;
    const int o = rig.intrinsics_offset(static_cast<int>(k));
    std::printf("  %s: fx %.2f fy %.2f cx %.2f cy %.2f px", rig.cameras[k].name.c_str(), p[0], p[1], p[2], p[3]);
    if (sd) std::printf(" (sd %.2f %.2f %.2f %.2f)", r.stddev[o], r.stddev[o + 1], r.stddev[o + 2], r.stddev[o + 3]);
    std::printf(", k1 %.4g k2 %.4g p1 %.3g p2 %.3g k3 %.4g\n", p[4], p[5], p[6], p[7], p[8]);
    if (r.cross_validation.done)
      std::printf("    cross-validation (two halves of the views): %.3f px RMS, %.3f px worst\n", r.cross_validation.camera[k].rms_px,
                  r.cross_validation.camera[k].worst_px);
  }
  if (!r.cross_validation.done && !r.cross_validation.reason.empty())
    std::printf("  no cross-validation: %s\n", r.cross_validation.reason.c_str());
  for (size_t k = 1; k < rig.cameras.size(); ++k) {
    const auto& T = rig.cameras[k].cam_from_rig;
    std::printf("  %s from %s: t = (%.3f, %.3f, %.3f) mm, rotation %.4f deg\n", rig.cameras[k].name.c_str(), rig.cameras[0].name.c_str(),
                T.t_m.x() * 1e3, T.t_m.y() * 1e3, T.t_m.z() * 1e3, T.rotation_vector().norm() * 180 / M_PI);
  }
  for (const auto& v : r.views) {
    std::printf("  view %-40s %s", v.name.c_str(), v.used ? "used" : ("not used: " + v.reason).c_str());
    for (double x : v.rms_px) std::isfinite(x) ? std::printf(" %.3f px", x) : std::printf(" -");
    std::printf("\n");
  }
  if (!r.target_points.empty())
    std::printf("  target points: %zu refined, print errors %.2f um RMS, %.2f um worst\n", r.target_points.size(), r.print_error_rms_m * 1e6,
                r.print_error_max_m * 1e6);
}

int run(const Args& a, bool to_stdout) {
  cal::TargetSpec spec;
  try {
    spec = cal::parse_target_spec(a.target);
  } catch (const std::invalid_argument& e) {
    if (is_spec_string(a.target)) throw CLI::ValidationError("--target", e.what());
    throw RunError(e.what());
  }
  std::vector<std::vector<fs::path>> files;
  for (const auto* list : {&a.left, &a.right}) {
    if (list->empty()) continue;
    std::vector<fs::path> f;
    for (const auto& s : expand(*list)) f.emplace_back(s);
    files.push_back(std::move(f));
  }
  // The cameras' names and connections: from --rig, else left/right (connection sim: edit it before use).
  std::vector<stiffscope::vision::RigCamera> cams(files.size());
  stiffscope::vision::StereoRig base;
  if (!a.rig.empty()) {
    base = stiffscope::vision::load_rig(a.rig);  // a bad rig file: its sentence (exit 1)
    if (base.cameras.size() != files.size())
      throw RunError("--rig " + a.rig + " has " + std::to_string(base.cameras.size()) + " cameras but " + std::to_string(files.size()) +
                     " image sets were given (--left" + (files.size() > 1 ? " and --right" : "") + ").");
    cams = base.cameras;
  } else {
    cams[0].name = "left";
    if (cams.size() > 1) cams[1].name = "right";
  }
  cal::ImageCalibrationOptions opt;
  opt.threads = a.threads;
  opt.calibration.refine_target = a.refine_target;
  opt.calibration.projected_circles = !a.ellipse_centres;
  opt.calibration.fix_k3 = a.fix_k3;
  opt.calibration.cross_validate = !a.quick;
  stiffscope::app::Progress progress = stiffscope::app::Progress::on_stderr("calibrate", "images");
  const cal::ImageCalibration c = [&] {
    try {
      return cal::calibrate_images(spec, cams, files, opt, [&](size_t done, size_t total) { progress.update(done, total); });
    } catch (const std::exception& e) {
      throw RunError(e.what());
    }
  }();
  const cal::CalibrationResult& r = c.result;
  stiffscope::vision::StereoRig rig = r.rig;
  rig.name = base.name.empty() ? "calibrated" : base.name;
  rig.device = base.device;
  rig.plate = base.plate;
  rig.verify_limits = base.verify_limits;  // the lab's limits for `verify` survive a recalibration
  const std::string rig_text = a.rig_out.empty() ? "" : stiffscope::vision::rig_to_yaml(rig);
  const std::string json_text = a.json.empty() ? "" : cal::calibration_json(c);
  if (!a.json.empty()) {
    if (a.json == "-") std::cout << json_text;
    else stiffscope::recordings::write_file_atomically(a.json, json_text);
  }
  if (!a.rig_out.empty()) stiffscope::recordings::write_file_atomically(a.rig_out, rig_text);
  if (!r.covariance_error.empty()) std::cerr << "stiffscope calibrate: no standard deviations: " << r.covariance_error << ".\n";
  if (!to_stdout) print_summary(c, rig);
  return 0;
}

stiffscope::app::Register reg(
    "calibrate", "Calibrate one camera or a stereo pair from images of a chessboard or a dot grid (Ceres, with covariance)",
    [](CLI::App& app, stiffscope::app::Files& io) {
      namespace o = stiffscope::app;
      auto a = std::make_shared<Args>();
      app.add_option_function<std::string>(
             "--target",
             [a](const std::string& s) {
               if (s.empty()) throw CLI::ValidationError("--target", "must be a spec (chessboard:COLSxROWS:SIZEmm, dots:COLSxROWS:PITCHmm[:donut]) or a target file");
               a->target = s;
             },
             "the calibration target: chessboard:COLSxROWS:SIZEmm (inner corners), dots:COLSxROWS:PITCHmm[:donut], or a YAML "
             "file (calibration/README.md)")
          ->type_name("SPEC|FILE")
          ->required();
      io.input("--target", "target file", [a] { return is_spec_string(a->target) ? std::vector<std::string>{} : std::vector<std::string>{a->target}; });
      app.add_option("--left", a->left, "images of camera 0: files or quoted globs (repeatable; views pair --left and --right in sorted file-name order)")
          ->type_name("GLOB")
          ->required();
      app.add_option("--right", a->right, "images of camera 1 (stereo), as --left")->type_name("GLOB");
      io.input("--left", "image", [a] { return expand(a->left); });
      io.input("--right", "image", [a] { return expand(a->right); });
      o::add_input(app, io, "--rig", a->rig, "rig file",
                   "a rig file whose camera names, connections, device axes and plate mount are kept (default: cameras left, right)");
      o::add_output(app, io, "--rig-out", a->rig_out, "write the calibrated rig file (rig.yaml, with the covariance)");
      o::add_json(app, io, a->json, "write the calibration record (per-view RMS, outliers, standard deviations, cross-validation)");
      app.add_flag("--refine-target", a->refine_target, "also estimate each target point's position on the plate (print errors, um)");
      app.add_flag("--ellipse-centres", a->ellipse_centres, "dots: take the ellipse centre for the dot centre (no projected-circle model)");
      app.add_flag("--fix-k3", a->fix_k3, "keep k3 at 0");
      app.add_flag("--quick", a->quick, "no cross-validation");
      o::add_integer(app, "--threads", a->threads, 1, stiffscope::core::hardware_threads(),
                     "threads for detection and Ceres (default 2)");
      app.footer(o::examples(
          {"stiffscope calibrate --target dots:10x8:3.5mm:donut --left '../shared/data/real/dice-calb-sys2/*_0.jpeg' --right "
           "'../shared/data/real/dice-calb-sys2/*_1.jpeg' --rig-out rig.yaml --json calibration.json",
           "stiffscope calibrate --target chessboard:9x6:25mm --left 'left*.jpg' --json -"},
          "Each view is image k of --left with image k of --right (sorted by file name); a view where the target is not found is "
          "reported and not used."));
      return [a, &io]() {
        if (a->threads > 1) a->threads = std::min(a->threads, 64);
        return run(*a, io.stdout_taken());
      };
    });
}  // namespace
