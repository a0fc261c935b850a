// stiffscope detect: find and identify the target's circles in images, with sub-pixel ellipses (JSON).
#include <cmath>
#include <cstdio>
#include <iostream>
#include <nlohmann/json.hpp>

#include "command.hpp"
#include "options.hpp"
#include "progress.hpp"
#include "stiffscope/recordings/atomic_file.hpp"
#include "stiffscope/vision/vision.hpp"

namespace {
using nlohmann::json;
namespace v = stiffscope::vision;

json image_record(const std::string& file, const v::Target& target) {
  json rec;
  rec["file"] = file;
  v::Detection d;
  try {
    stiffscope::app::check_input_file(file, "image", "");
    const cv::Mat img = v::load_grey_image(file);
    d = v::detect_target(img, target);
  } catch (const std::exception& e) {  // unreadable, truncated, ... (the message names the file)
    rec["status"] = "error";
    rec["error"] = stiffscope::app::user_sentence(e);
    return rec;
  }
  if (!d.ok) {
    rec["status"] = "error";
    std::string why = d.error;
    rec["error"] = "image " + file + ": " + why;
    return rec;
  }
  rec["status"] = "ok";
  json circles = json::array();
  for (const auto& c : d.circles) {
    const auto& f = c.fit;
    circles.push_back({{"id", c.id},
                       {"nominal_diameter_mm", c.nominal_diameter_m * 1e3},
                       {"measured_diameter_px", f.diameter_px},
                       {"center_px", {f.ellipse.center_px.x(), f.ellipse.center_px.y()}},
                       {"center_cov_px2", {f.center_cov_px2(0, 0), f.center_cov_px2(0, 1), f.center_cov_px2(1, 1)}},
                       {"ellipse",
                        {{"center_px", {f.ellipse.center_px.x(), f.ellipse.center_px.y()}},
                         {"axes_px", {f.ellipse.a_px, f.ellipse.b_px}},
                         {"angle_deg", f.ellipse.angle_rad * 180 / M_PI}}},
                       {"residual_px", f.residual_px}});
  }
  rec["circles"] = circles;
  rec["scale_mm_per_px"] = d.scale_m_per_px * 1e3;
  return rec;
}

stiffscope::app::Register reg(
    "detect", "Find and identify the target's circles in images (sub-pixel ellipses, covariance)",
    [](CLI::App& app, stiffscope::app::Files& io) {
      namespace a = stiffscope::app;
      auto target = std::make_shared<std::string>();
      auto images = std::make_shared<std::vector<std::string>>();
      auto out = std::make_shared<std::string>();
      a::add_target(app, io, *target);
      app.add_option("images", *images, "8- or 16-bit grey images (PNG, TIFF, PGM, JPEG ...)")->required()->type_name("FILE");
      io.batch_input("", [images] { return *images; });
      a::add_json(app, io, *out, "the detections of every image");
      app.footer(a::examples({"stiffscope detect image.png", "stiffscope detect captures/*.png --json detections.json"}));
      return [=, &io]() {
        const v::Target t = v::load_target(*target);  // a bad target file: its sentence, exit 1 (cli.cc)
        const bool quiet = io.stdout_taken();
        json all = json::array();
        int failed = 0;
        a::Progress progress = a::Progress::on_stderr("detect", "images");
        for (const auto& f : *images) {
          json rec = image_record(f, t);
          if (rec["status"] != "ok") {
            ++failed;
            std::cerr << "stiffscope detect: " << rec["error"].get<std::string>() << "\n";
          } else if (!quiet) {
            std::printf("%s: %zu circles, %.6f mm/px\n", f.c_str(), rec["circles"].size(), rec["scale_mm_per_px"].get<double>());
          }
          all.push_back(std::move(rec));
          progress.update(all.size(), images->size());
        }
        progress.finish();
        // the records of a batch in which some images failed say which and why; when none succeeded, nothing is written
        if (!out->empty() && failed < static_cast<int>(images->size()))
          stiffscope::recordings::write_file_atomically(*out, all.dump(2) + "\n");
        if (failed && images->size() > 1)
          std::cerr << "stiffscope detect: " << failed << " of " << images->size() << " images failed.\n";
        return failed ? 1 : 0;
      };
    });
}  // namespace
