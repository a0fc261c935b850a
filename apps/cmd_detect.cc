// stiffscope detect: find and identify the target's circles in images, with sub-pixel ellipses (JSON).
#include <cmath>
#include <iostream>
#include <nlohmann/json.hpp>

#include "command.hpp"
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
    const cv::Mat img = v::load_grey_image(file);
    d = v::detect_target(img, target);
  } catch (const std::exception& e) {  // unreadable, truncated, ... (the message names the file)
    rec["status"] = "error";
    rec["error"] = e.what();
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
    "detect", "Find and identify the target's circles in images (sub-pixel ellipses, covariance) and write JSON",
    [](CLI::App& app) {
      auto target = std::make_shared<std::string>(std::string(STIFFSCOPE_SOURCE_DIR) + "/config/four_circle.yaml");
      auto images = std::make_shared<std::vector<std::string>>();
      auto out = std::make_shared<std::string>("-");
      app.add_option("--target", *target, "target definition (YAML)")->capture_default_str();
      app.add_option("images", *images, "8- or 16-bit grey images (PNG, TIFF, PGM, JPEG ...)")->required();
      app.add_option("--json", *out, "output JSON file ('-' = standard output)")->capture_default_str();
      return [=]() {
        const v::Target t = v::load_target(*target);  // a bad target file: its sentence, exit 1 (main.cc)
        json all = json::array();
        int failed = 0;
        for (const auto& f : *images) {
          json rec = image_record(f, t);
          if (rec["status"] != "ok") {
            ++failed;
            std::cerr << "stiffscope detect: " << rec["error"].get<std::string>() << "\n";
          }
          all.push_back(std::move(rec));
        }
        stiffscope::recordings::write_file_atomically(*out, all.dump(2) + "\n");
        if (failed) {
          std::cerr << "stiffscope detect: " << failed << " of " << images->size() << " images failed.\n";
          return 1;
        }
        return 0;
      };
    });
}  // namespace
