// stiffscope track: the plate's compliant displacement between a before and an after stereo set (--rig: translation
// and rotation with their covariance, along u1 u2 u3 when the rig knows the device axes), or, with one image each,
// the per-circle image displacement (thesis Fig. 4.7b, the quick 2-D check).
#include <cmath>
#include <cstdio>
#include <iostream>
#include <nlohmann/json.hpp>

#include "command.hpp"
#include "options.hpp"
#include "stiffscope/calibration/stereo_track.hpp"
#include "stiffscope/recordings/atomic_file.hpp"
#include "stiffscope/vision/vision.hpp"

namespace {
using nlohmann::json;
namespace v = stiffscope::vision;
namespace cal = stiffscope::calibration;

// A displacement in the units of the campaign files: mm, mrad, covariance_mm_mrad row-major over (d mm, r mrad).
json images_json(const std::vector<std::filesystem::path>& files) {
  json j = json::array();
  for (const auto& f : files) j.push_back(f.string());
  return j;
}

json displacement_json(const cal::Displacement& d) {
  const cal::Vector6d x = d.vector(), sd = d.standard_deviation();
  const double unit[6] = {1e3, 1e3, 1e3, 1e3, 1e3, 1e3};  // m -> mm, rad -> mrad
  json cov = json::array();
  for (int i = 0; i < 6; ++i)
    for (int j = 0; j < 6; ++j) cov.push_back(d.covariance(i, j) * unit[i] * unit[j]);
  const bool dev = d.frame == cal::DisplacementFrame::Device;
  return {{"frame", dev ? "device" : "rig"},
          {"axes", dev ? json{"u1", "u2", "u3"} : json{"x", "y", "z"}},
          {"point", dev ? "W_r" : "plate origin (circle 0)"},
          {"point_mm", {d.point_m.x() * 1e3, d.point_m.y() * 1e3, d.point_m.z() * 1e3}},
          {"displacement_mm", {x[0] * 1e3, x[1] * 1e3, x[2] * 1e3}},
          {"sigma_mm", {sd[0] * 1e3, sd[1] * 1e3, sd[2] * 1e3}},
          {"rotation_mrad", {x[3] * 1e3, x[4] * 1e3, x[5] * 1e3}},
          {"sigma_mrad", {sd[3] * 1e3, sd[4] * 1e3, sd[5] * 1e3}},
          {"covariance_mm_mrad", cov}};
}

void print_displacement(const cal::Displacement& d) {
  const bool dev = d.frame == cal::DisplacementFrame::Device;
  const char* axes[2][3] = {{"x", "y", "z"}, {"u1", "u2", "u3"}};
  const cal::Vector6d x = d.vector(), sd = d.standard_deviation();
  std::printf("%s, %s frame:\n  axis  displacement_mm  sigma_mm   rotation_mrad  sigma_mrad\n",
              dev ? "at the wrist point W_r" : "at the plate origin (circle 0)", dev ? "device (u1 u2 u3)" : "rig (camera 0)");
  for (int i = 0; i < 3; ++i)
    std::printf("  %-4s  %+14.5f  %9.5f  %+13.4f  %10.4f\n", axes[dev][i], x[i] * 1e3, sd[i] * 1e3, x[3 + i] * 1e3, sd[3 + i] * 1e3);
}

// track --rig: one image per camera before, then one per camera after.
int track_stereo_set(const std::string& rig_file, const std::string& target_file, const std::vector<std::string>& images,
                     const std::string& out) {
  const v::StereoRig rig = v::load_rig(rig_file);  // a bad rig file: its sentence, exit 1 (main.cc)
  const v::Target t = v::load_target(target_file);
  const size_t n = rig.cameras.size();
  if (images.size() != 2 * n)
    throw CLI::ValidationError("images", "the rig " + rig_file + " has " + std::to_string(n) + " cameras, so track --rig takes " +
                                             std::to_string(2 * n) + " images (before, one per camera, then after), not " +
                                             std::to_string(images.size()));
  const std::vector<std::filesystem::path> before(images.begin(), images.begin() + n), after(images.begin() + n, images.end());
  cal::StereoTrack r;
  try {
    r = cal::track_stereo(rig, t, before, after);
  } catch (const std::exception& e) {
    throw stiffscope::app::RunError(e.what());
  }
  const cal::Displacement& head = r.displacement.wrist ? *r.displacement.wrist : r.displacement.plate;
  json poses = json::array();
  for (const auto* p : {&r.before, &r.after})
    poses.push_back({{"set", p == &r.before ? "before" : "after"},
                     {"rotation_vector_rad", {p->rig_from_plate.rotation_vector().x(), p->rig_from_plate.rotation_vector().y(),
                                              p->rig_from_plate.rotation_vector().z()}},
                     {"translation_mm", {p->rig_from_plate.t_m.x() * 1e3, p->rig_from_plate.t_m.y() * 1e3, p->rig_from_plate.t_m.z() * 1e3}},
                     {"rms_px", p->rms_px},
                     {"chi2", p->chi2},
                     {"dof", p->dof}});
  if (out != "-") {
    std::printf("plate displacement from %s (rig %s):\n", images[0].c_str(), rig.name.empty() ? rig_file.c_str() : rig.name.c_str());
    print_displacement(head);
    if (r.displacement.wrist) print_displacement(r.displacement.plate);
    else std::printf("(the rig does not know the device axes and the plate mount, so there is no displacement along u1 u2 u3)\n");
    std::printf("pose fits: before %.4f px RMS (chi2 %.1f, %d dof), after %.4f px RMS (chi2 %.1f, %d dof)\n", r.before.rms_px,
                r.before.chi2, r.before.dof, r.after.rms_px, r.after.chi2, r.after.dof);
  }
  if (!out.empty()) {
    json j = {{"status", "ok"}, {"rig", rig_file}, {"rig_name", rig.name}, {"before", images_json(before)}, {"after", images_json(after)}};
    j.update(displacement_json(head));
    j["plate"] = displacement_json(r.displacement.plate);
    if (r.displacement.wrist) j["wrist"] = displacement_json(*r.displacement.wrist);
    j["poses"] = poses;
    stiffscope::recordings::write_file_atomically(out, j.dump(2) + "\n");
  }
  return 0;
}

v::Detection detect_or_throw(const std::string& file, const v::Target& t) {
  cv::Mat img;
  try {
    img = v::load_grey_image(file);
  } catch (const std::exception& e) {
    throw stiffscope::app::RunError(e.what());
  }
  v::Detection d = v::detect_target(img, t);
  if (!d.ok) throw stiffscope::app::RunError("image " + file + ": " + d.error);
  return d;
}

stiffscope::app::Register reg(
    "track",
    "The plate's displacement from a BEFORE to an AFTER stereo set (--rig: mm and mrad with their uncertainty, along u1 u2 u3 "
    "when the rig knows the device axes), or per circle between two images of one camera (px and mm)",
    [](CLI::App& app, stiffscope::app::Files& io) {
      namespace a = stiffscope::app;
      auto target = std::make_shared<std::string>();
      auto images = std::make_shared<std::vector<std::string>>();
      auto rig = std::make_shared<std::string>();
      auto out = std::make_shared<std::string>();
      app.add_option("images", *images,
                     "BEFORE AFTER (one camera), or with --rig BEFORE_LEFT BEFORE_RIGHT AFTER_LEFT AFTER_RIGHT (one image per "
                     "camera in the rig's order, before then after)")
          ->required()
          ->type_name("FILE");
      io.input("", "image", [images] { return *images; });
      a::add_input(app, io, "--rig", *rig, "rig file", "rig file (rig.yaml): measure the plate's 6-DoF displacement from both cameras");
      a::add_target(app, io, *target);
      a::add_json(app, io, *out, "also write the result as JSON to this file");
      app.footer(a::examples({"stiffscope track unloaded.png loaded.png", "stiffscope track unloaded.png loaded.png --json track.json",
                              "stiffscope track --rig config/rig_sim.yaml b/left.png b/right.png a/left.png a/right.png"}));
      return [=, &io]() {
        if (!rig->empty()) return track_stereo_set(*rig, *target, *images, *out);
        if (images->size() != 2)
          throw CLI::ValidationError("images", "track takes two images (BEFORE AFTER), or with --rig one per camera before and after");
        const std::string* before = &(*images)[0];
        const std::string* after = &(*images)[1];
        const v::Target t = v::load_target(*target);  // a bad target file: its sentence, exit 1 (main.cc)
        const v::Detection b = detect_or_throw(*before, t), a = detect_or_throw(*after, t);
        const double scale_mm = 0.5 * (b.scale_m_per_px + a.scale_m_per_px) * 1e3;
        json circles = json::array();
        Eigen::Vector2d mean = Eigen::Vector2d::Zero();
        Eigen::Matrix2d mean_cov = Eigen::Matrix2d::Zero();
        const auto ds = v::displacements(b, a);
        const bool table = !io.stdout_taken();
        if (table) std::printf("circle  du_px      dv_px      sigma_u_px sigma_v_px  |d|_mm\n");
        for (const auto& d : ds) {
          const double su = std::sqrt(d.cov_px2(0, 0)), sv = std::sqrt(d.cov_px2(1, 1));
          if (table) std::printf("%6d  %+9.4f  %+9.4f  %9.4f  %9.4f  %8.5f\n", d.id, d.displacement_px.x(), d.displacement_px.y(), su, sv,
                      d.displacement_px.norm() * scale_mm);
          circles.push_back({{"id", d.id},
                             {"displacement_px", {d.displacement_px.x(), d.displacement_px.y()}},
                             {"displacement_cov_px2", {d.cov_px2(0, 0), d.cov_px2(0, 1), d.cov_px2(1, 1)}},
                             {"sigma_px", {su, sv}},
                             {"displacement_mm", {d.displacement_px.x() * scale_mm, d.displacement_px.y() * scale_mm}}});
          mean += d.displacement_px / ds.size();
          mean_cov += d.cov_px2 / double(ds.size() * ds.size());
        }
        if (table) std::printf("mean    %+9.4f  %+9.4f  %9.4f  %9.4f  %8.5f   (scale %.6f mm/px)\n", mean.x(), mean.y(),
                    std::sqrt(mean_cov(0, 0)), std::sqrt(mean_cov(1, 1)), mean.norm() * scale_mm, scale_mm);
        if (!out->empty()) {
          json j = {{"before", *before},
                    {"after", *after},
                    {"status", "ok"},
                    {"circles", circles},
                    {"mean_displacement_px", {mean.x(), mean.y()}},
                    {"mean_displacement_cov_px2", {mean_cov(0, 0), mean_cov(0, 1), mean_cov(1, 1)}},
                    {"scale_mm_per_px", scale_mm}};
          stiffscope::recordings::write_file_atomically(*out, j.dump(2) + "\n");
        }
        return 0;
      };
    });
}  // namespace
