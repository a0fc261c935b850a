// stiffscope track: per-circle image displacement between two images (thesis Fig. 4.7b), with uncertainty.
#include <cmath>
#include <cstdio>
#include <iostream>
#include <nlohmann/json.hpp>

#include "command.hpp"
#include "options.hpp"
#include "stiffscope/recordings/atomic_file.hpp"
#include "stiffscope/vision/vision.hpp"

namespace {
using nlohmann::json;
namespace v = stiffscope::vision;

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
    "track", "Per-circle image displacement from BEFORE to AFTER (px and mm) with its uncertainty",
    [](CLI::App& app, stiffscope::app::Files& io) {
      namespace a = stiffscope::app;
      auto target = std::make_shared<std::string>();
      auto before = std::make_shared<std::string>();
      auto after = std::make_shared<std::string>();
      auto out = std::make_shared<std::string>();
      app.add_option("before", *before, "image without load")->required()->type_name("FILE");
      app.add_option("after", *after, "image under load")->required()->type_name("FILE");
      io.input("", "image", [before, after] { return std::vector<std::string>{*before, *after}; });
      a::add_target(app, io, *target);
      a::add_json(app, io, *out, "also write the result as JSON to this file");
      app.footer(a::examples({"stiffscope track unloaded.png loaded.png", "stiffscope track unloaded.png loaded.png --json track.json"}));
      return [=, &io]() {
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
