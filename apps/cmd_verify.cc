// stiffscope verify: the acceptance test of the measuring system as set up (calibration/verify.hpp), on the twin
// (twin/verify_twin.hpp): the lab's rig file and target file judged against the plate moved by the device over
// the measuring volume and against the plate's own circles. Exit 0 when it passes, 1 with the cause when it fails.
#include <cmath>
#include <cstdio>
#include <memory>
#include <optional>

#include "command.hpp"
#include "options.hpp"
#include "report_output.hpp"
#include "stiffscope/analysis/campaign.hpp"
#include "stiffscope/analysis/device.hpp"
#include "stiffscope/calibration/verify.hpp"
#include "stiffscope/core/parallel.hpp"
#include "stiffscope/recordings/atomic_file.hpp"
#include "stiffscope/recordings/session.hpp"
#include "stiffscope/recordings/sha256.hpp"
#include "stiffscope/report/verify_report.hpp"
#include "stiffscope/twin/verify_twin.hpp"
#include "stiffscope/vision/vision.hpp"

namespace {
namespace a = stiffscope::app;
namespace v = stiffscope::vision;
namespace cal = stiffscope::calibration;
namespace twin = stiffscope::twin;

struct Options {
  std::string rig, target, device, camera = "sim", json, report, session;
  std::uint64_t seed = 1;
  int threads = stiffscope::core::hardware_threads();  // --threads (default: all cores)
  std::optional<double> half_span_mm, count_step;
  std::optional<double> max_length_error_um, max_scale_error_ppm, max_direction_error_mrad, max_rotation_mrad, max_ray_residual_px,
      max_artefact_error_um;
};


cal::VerifyLimits limits_of(const Options& o) {
  cal::VerifyLimits l;
  auto scaled = [](const std::optional<double>& x, double f) { return x ? std::optional<double>(*x * f) : std::nullopt; };
  l.max_length_error_m = scaled(o.max_length_error_um, 1e-6);
  l.max_scale_error_ppm = o.max_scale_error_ppm;
  l.max_direction_error_rad = scaled(o.max_direction_error_mrad, 1e-3);
  l.max_rotation_rad = scaled(o.max_rotation_mrad, 1e-3);
  l.max_ray_residual_px = o.max_ray_residual_px;
  l.max_artefact_error_m = scaled(o.max_artefact_error_um, 1e-6);
  return l;
}

void print_row(const char* name, const cal::VerifyFigure& f, double unit, const char* u, int digits) {
  std::printf("  %-34s %10.*f +- %-8.*f limit %-9.*f %s %s\n", name, digits, f.value * unit, digits, f.sigma * unit, digits, f.limit * unit,
              u, f.exceeded ? "EXCEEDED" : "ok");
}

void print_summary(const cal::VerifyResult& r, const std::string& rig, const std::string& target) {
  std::printf("verify (the twin): rig %s, target %s, %d positions, %d moves, %d circle distances\n", rig.c_str(), target.c_str(), r.positions,
              r.moves, r.distances);
  print_row("length error, max |E| (um)", r.max_length_error_m, 1e6, "um", 2);
  std::printf("  %-34s %10.2f\n", "length error, RMS (um)", r.rms_length_error_m * 1e6);
  print_row("moves' scale error (ppm)", r.scale_error_ppm, 1, "ppm", 0);
  print_row("scale along - across the view (ppm)", r.along_minus_across_ppm, 1, "ppm", 0);
  print_row("direction error (mrad)", r.direction_error_rad, 1e3, "mrad", 4);
  print_row("rotation read back, max (mrad)", r.max_rotation_rad, 1e3, "mrad", 4);
  print_row("circles' scale error (ppm)", r.artefact_scale_ppm, 1, "ppm", 0);
  print_row("circle distance error, max (um)", r.max_artefact_error_m, 1e6, "um", 2);
  print_row("circles' scale per 100 mm of depth (ppm)", r.artefact_depth_slope_ppm, 1, "ppm", 1);
  print_row("ray residual, RMS (px; +- = expected)", r.ray_residual_px, 1, "px", 4);
  std::printf("%s\n", r.pass ? "PASS: the rig measures as it states." : ("FAIL: " + r.causes.front()).c_str());
  for (size_t k = 1; k < r.causes.size(); ++k) std::printf("  also: %s\n", r.causes[k].c_str());
}

// The report's plain data (report/verify_report.hpp) from the result.
stiffscope::report::VerifyReportData report_data(const cal::VerifyResult& r, const Options& o) {
  stiffscope::report::VerifyReportData d;
  d.rig = stiffscope::analysis::portable_path(o.rig), d.target = stiffscope::analysis::portable_path(o.target);
  d.pass = r.pass, d.causes = r.causes;
  auto row = [&d](const char* name, const cal::VerifyFigure& f, double unit, const char* u) {
    d.figures.push_back({name, u, f.value * unit, f.sigma * unit, f.limit * unit, f.exceeded});
  };
  row("length error of a move, max |E|", r.max_length_error_m, 1e6, "um");
  row("moves' scale error", r.scale_error_ppm, 1, "ppm");
  row("scale along minus across the view", r.along_minus_across_ppm, 1, "ppm");
  row("direction error", r.direction_error_rad, 1e3, "mrad");
  row("rotation read back by a translation, max", r.max_rotation_rad, 1e3, "mrad");
  row("circles' scale error", r.artefact_scale_ppm, 1, "ppm");
  row("circle distance error, max", r.max_artefact_error_m, 1e6, "um");
  row("circles' scale change per 100 mm of depth", r.artefact_depth_slope_ppm, 1, "ppm");
  row("rays' residual, RMS (u: the detector's)", r.ray_residual_px, 1, "px");
  for (size_t m = 0; m < r.length_m.size(); ++m) d.moves.push_back({r.length_m[m] * 1e3, r.length_error_m[m] * 1e6, r.length_sigma_m[m] * 1e6});
  for (const auto& c : r.artefact) d.circles.push_back({c.nominal_m * 1e3, (c.measured_m - c.nominal_m) * 1e6, c.sigma_m * 1e6});
  d.length_limit_um = r.max_length_error_m.limit * 1e6;
  d.circle_limit_um = r.max_artefact_error_m.limit * 1e6;
  return d;
}

int run(const Options& o) {
  if (o.camera != "sim")
    throw a::RunError("verify runs on the twin only so far (--camera sim); with the rig's cameras it is not built yet.");
  const v::StereoRig rig = v::load_rig(o.rig);  // a bad file: its sentence, exit 1 (main.cc)
  const v::Target target = v::load_target(o.target);
  const stiffscope::analysis::DeviceModel device = a::load_device_option(o.device);
  if (!o.session.empty()) stiffscope::recordings::check_verify_target(o.session);  // before the work: a SessionError, exit 1
  twin::TwinVerifyOptions t;
  t.seed = o.seed;
  t.threads = o.threads;
  t.render.illumination_gradient = {0.08, -0.05};
  if (o.half_span_mm) t.half_span_m = *o.half_span_mm * 1e-3;
  if (o.count_step) t.count_step = *o.count_step;
  cal::VerifyResult r;
  try {
    const twin::TwinVerifyCaptures c = twin::twin_verify_captures(device, v::load_default_sim_rig(), v::hiphad_four_circle_target(), t);
    r = cal::verify_captures(rig, target, c.captures, cal::verify_limits_of(rig, limits_of(o)));
  } catch (const std::invalid_argument& e) {
    throw a::RunError(e.what());
  }
  if (o.json != "-") print_summary(r, o.rig, o.target);
  nlohmann::json j = cal::verify_to_json(r);
  j["rig"] = stiffscope::analysis::portable_path(o.rig), j["rig_sha256"] = stiffscope::recordings::sha256_file(o.rig);
  j["target"] = stiffscope::analysis::portable_path(o.target), j["camera"] = o.camera, j["seed"] = o.seed;
  j["software_version"] = stiffscope::recordings::software_version();
  if (o.json == "-") std::printf("%s\n", j.dump(2).c_str());
  else if (!o.json.empty()) stiffscope::recordings::write_file_atomically(o.json, j.dump(2) + "\n");
  if (!o.session.empty()) {
    stiffscope::recordings::write_verify_record(o.session, j.dump(2) + "\n");
    if (o.json != "-") std::printf("recorded in the session folder %s (verify/verify.json) for its capture\n", o.session.c_str());
  }
  if (!o.report.empty()) a::write_report(stiffscope::report::verify_report(report_data(r, o)), o.report);
  if (!r.pass) throw a::RunError(r.causes.front());
  return 0;
}

stiffscope::app::Register reg(
    "verify",
    "The acceptance test of the measuring system as set up (VDI/VDE 2634 part 1 in spirit): the plate moved by the device over "
    "the measuring volume against the encoders, and the plate's circles against the target file; pass, or the cause",
    [](CLI::App& app, a::Files& io) {
      auto o = std::make_shared<Options>();
      o->rig = a::config_path("rig_sim.yaml");
      a::add_input(app, io, "--rig", o->rig, "rig file", "the rig file under test (default config/rig_sim.yaml)");
      a::add_target(app, io, o->target);
      a::add_device(app, io, o->device);
      a::add_choice(app, "--camera", o->camera, {"sim", "aravis"}, "sim (the twin; default) or aravis (not built yet)");
      a::add_seed(app, o->seed, "image noise seed of the twin");
      a::add_integer(app, "--threads", o->threads, 1, stiffscope::core::hardware_threads(), "rendering threads (default: all cores; the result does not depend on it)");
      a::add_real(app, "--half-span-mm", o->half_span_mm, {0, 100, true, false, "mm"},
                  "half side of the cube of positions about the centre node (default 50 mm)");
      a::add_real(app, "--count-step", o->count_step, {0, 1000, true, false, ""}, "the encoders' resolution, counts (default 1)");
      const char* k = " (default: the rig file's verify block, else 4 x the figure's own stated uncertainty)";
      a::add_real(app, "--max-length-error-um", o->max_length_error_um, {0, 10000, true, true, "um"},
                  std::string("limit on any move's length measurement error") + k);
      a::add_real(app, "--max-scale-error-ppm", o->max_scale_error_ppm, {0, 100000, true, true, "ppm"},
                  std::string("limit on the moves' and the circles' scale errors") + k);
      a::add_real(app, "--max-direction-error-mrad", o->max_direction_error_mrad, {0, 100, true, true, "mrad"},
                  std::string("limit on the turn between measured and encoder moves") + k);
      a::add_real(app, "--max-rotation-mrad", o->max_rotation_mrad, {0, 100, true, true, "mrad"},
                  std::string("limit on the rotation a pure translation reads back") + k);
      a::add_real(app, "--max-ray-residual-px", o->max_ray_residual_px, {0, 100, true, true, "px"},
                  std::string("limit on the RMS miss of the two cameras' rays") + k);
      a::add_real(app, "--max-artefact-error-um", o->max_artefact_error_um, {0, 10000, true, true, "um"},
                  std::string("limit on any circle distance's error against the target file") + k);
      a::add_json(app, io, o->json, "the record (format stiffscope-verify-1)");
      a::add_report(app, io, o->report);
      app.add_option("--session", o->session,
                     "a session folder before its capture (new, or holding nothing yet): the result is recorded in it as "
                     "verify/verify.json, so that reprocessing knows how the rig stood that day")
          ->type_name("DIR");
      io.output_dir("--session", [o] { return o->session; });
      app.footer(a::examples({"stiffscope verify --rig config/rig_sim.yaml --json verify.json --report verify.html",
                              "stiffscope verify --rig rig.yaml --target plate.yaml --max-length-error-um 120 --max-scale-error-ppm 300 --session s1"},
                             "Exit 0: it passes; 1: it fails, and the cause is the one sentence on stderr (the summary says every figure "
                             "with its uncertainty and limit). Run it before a session: a failing rig must be recalibrated first; with --session the "
                             "record goes into the session folder, and `stiffscope capture --session s1 ...` then records the session in it."));
      return [o] { return run(*o); };
    });

}  // namespace
