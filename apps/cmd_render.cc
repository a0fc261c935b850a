// stiffscope render: simulated camera images of the target with their ground truth (JSON), reproducibly.
#include <cmath>
#include <cstdio>
#include <iostream>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <filesystem>
#include <optional>
#include <random>

#include "command.hpp"
#include "options.hpp"
#include "progress.hpp"
#include "stiffscope/core/text.hpp"
#include "stiffscope/recordings/atomic_file.hpp"
#include "stiffscope/twin/sim_camera.hpp"
#include "stiffscope/vision/rig.hpp"
#include "stiffscope/vision/target.hpp"

namespace {
using nlohmann::json;
namespace twin = stiffscope::twin;
constexpr double kDeg = M_PI / 180;

struct Args {
  std::string target;
  std::string out;
  int count = 1;
  uint64_t seed = 1;
  double distance_mm = 350, rx_deg = 0, ry_deg = 0, rz_deg = 0, x_mm = 0, y_mm = 0;
  bool random_poses = false;
  double max_tilt_deg = 20, min_distance_mm = 300, max_distance_mm = 400;
  double white = 220, contrast = 200, read_noise = 2, blur = 1, vignetting = 1, gx = 0, gy = 0;
  std::optional<double> full_well;  // not given: no shot noise
  int bits = 8, dust = 0;
  std::string bits_text = "8";
  double motion_x = 0, motion_y = 0, k1 = -0.05;
  std::string rig, node = "220,220,220", rotation = "0,0,0";
  void check() const {
    if (min_distance_mm > max_distance_mm) throw std::invalid_argument("--min-distance-mm must not exceed --max-distance-mm");
    if (contrast > white) throw std::invalid_argument("--contrast-dn must not exceed --white-dn");
    if (!rig.empty() && (count != 1 || random_poses))
      throw std::invalid_argument("--rig: renders one pose (--node, --rotation-mrad): --count and --random-poses do not apply");
  }
};

// image_000.png, image_000.json, ... in the --out folder
std::string image_name(int k, const char* ext) {
  char b[32];
  std::snprintf(b, sizeof b, "image_%03d%s", k, ext);
  return b;
}
// "X,Y,Z" -> three finite numbers (a usage error naming the option otherwise).
Eigen::Vector3d triple(const std::string& text, const std::string& option, const std::string& unit) {
  const auto v = stiffscope::app::parse_triple(text, option, unit);
  return {v[0], v[1], v[2]};
}

// Every option of `render`, each checked where parsed.
void add_render_options(CLI::App& app, stiffscope::app::Files& io, const std::shared_ptr<Args>& a) {
  namespace o = stiffscope::app;
  auto real = [&](const char* name, double& v, double lo, double hi, const char* unit, const std::string& help) {
    o::add_real(app, name, v, {lo, hi, false, false, unit}, help + " (default " + stiffscope::core::general(v) + ")");
  };
  o::add_output_dir(app, io, "--out", a->out, "output folder: writes image_NNN.png and image_NNN.json there", [a] {
    std::vector<std::string> names;
    if (!a->rig.empty()) {  // CAMERA.png and CAMERA.json per camera of the rig (none if the rig cannot be read yet)
      try {
        for (const auto& c : stiffscope::vision::load_rig(a->rig).cameras) names.push_back(c.name + ".png"), names.push_back(c.name + ".json");
      } catch (const std::exception&) {
      }
      return names;
    }
    for (int k = 0; k < a->count; ++k) names.push_back(image_name(k, ".png")), names.push_back(image_name(k, ".json"));
    return names;
  })->required();
  o::add_target(app, io, a->target);
  o::add_integer(app, "--count", a->count, 1, 100000, "number of images (default 1)");
  o::add_seed(app, a->seed, "seed of the noise (and of the random poses)");
  real("--distance-mm", a->distance_mm, 50, 5000, "mm", "distance of the target's centre");
  real("--rx-deg", a->rx_deg, -80, 80, "deg", "tilt about the camera x axis");
  real("--ry-deg", a->ry_deg, -80, 80, "deg", "tilt about the camera y axis");
  real("--rz-deg", a->rz_deg, -360, 360, "deg", "rotation in the image plane");
  real("--x-mm", a->x_mm, -1000, 1000, "mm", "offset of the target's centre from the optical axis, x");
  real("--y-mm", a->y_mm, -1000, 1000, "mm", "offset of the target's centre from the optical axis, y");
  app.add_flag("--random-poses", a->random_poses, "draw each pose at random (tilt <= --max-tilt-deg, any rotation)");
  real("--max-tilt-deg", a->max_tilt_deg, 0, 80, "deg", "largest tilt of random poses");
  real("--min-distance-mm", a->min_distance_mm, 50, 5000, "mm", "random poses: nearest distance");
  real("--max-distance-mm", a->max_distance_mm, 50, 5000, "mm", "random poses: farthest distance");
  real("--white-dn", a->white, 0, 255, "DN", "white level at the image centre, 8-bit DN");
  real("--contrast-dn", a->contrast, 0, 255, "DN", "white - black at the image centre, 8-bit DN");
  real("--read-noise-dn", a->read_noise, 0, 100, "DN", "read noise sigma, 8-bit DN");
  o::add_real(app, "--full-well-e", a->full_well, {0, 1e9, true, false, "e"}, "electrons at full scale for shot noise (default: no shot noise)");
  real("--blur-px", a->blur, 0, 50, "px", "Gaussian optical blur sigma");
  o::add_choice(app, "--bits", a->bits_text, {"8", "12", "16"}, "bits per pixel (default 8)");
  real("--vignetting", a->vignetting, 0, 10, "", "exponent of the cos^4 falloff (0 = none)");
  real("--gradient-x", a->gx, -1, 1, "", "relative illumination change across the width");
  real("--gradient-y", a->gy, -1, 1, "", "relative illumination change across the height");
  o::add_integer(app, "--dust", a->dust, 0, 10000, "number of random dust specks, 2-8 px (default 0)");
  real("--motion-x-px", a->motion_x, -200, 200, "px", "linear smear during the exposure, x");
  real("--motion-y-px", a->motion_y, -200, 200, "px", "linear smear during the exposure, y");
  real("--k1", a->k1, -1, 1, "", "radial distortion k1 of the lens");
  o::add_input(app, io, "--rig", a->rig, "rig file",
               "render every camera of this rig (rig.yaml with device axes and plate mount) seeing the plate at --node: "
               "writes CAMERA.png and CAMERA.json per camera into --out");
  app.add_option("--node", a->node, "with --rig: the wrist point W_r, X,Y,Z in the device axes, mm (default 220,220,220)")
      ->type_name("X,Y,Z");
  app.add_option("--rotation-mrad", a->rotation,
                 "with --rig: the platform's rotation about W_r, rotation vector in the device axes, mrad (default 0,0,0)")
      ->type_name("X,Y,Z");
}

// The imaging options of one image; the dust specks are drawn from `g`.
twin::RenderOptions render_options(const Args& a, uint64_t seed, const twin::CameraModel& cam, std::mt19937_64& g) {
  std::uniform_real_distribution<double> U(0, 1);
  twin::RenderOptions o;
  o.white_dn8 = a.white, o.contrast_dn8 = a.contrast, o.read_noise_dn8 = a.read_noise;
  o.full_well_e = a.full_well.value_or(0), o.blur_sigma_px = a.blur, o.bits = a.bits, o.vignetting = a.vignetting;
  o.illumination_gradient = {a.gx, a.gy};
  o.motion_px = {a.motion_x, a.motion_y};
  o.seed = seed;
  for (int s = 0; s < a.dust; ++s)
    o.specks.push_back({{U(g) * (cam.width_px - 1), U(g) * (cam.height_px - 1)}, 2 + 6 * U(g), 0.3 + 0.7 * U(g)});
  return o;
}

// The ground truth of a rendered image: camera, pose, imaging options and every circle.
json truth_json(const Args& a, const std::string& png, const twin::Pose& pose, const twin::CameraModel& cam, const twin::RenderOptions& o,
                const twin::Rendered& r) {
  json circles = json::array();
  for (const auto& c : r.truth)
    circles.push_back({{"id", c.id},
                       {"center_px", {c.center_px.x(), c.center_px.y()}},
                       {"ellipse_center_px", {c.ellipse_center_px.x(), c.ellipse_center_px.y()}},
                       {"axes_px", {c.a_px, c.b_px}},
                       {"angle_deg", c.angle_rad * 180 / M_PI},
                       {"diameter_px", c.diameter_px}});
  json R = json::array();
  for (int i = 0; i < 3; ++i) R.push_back({pose.R(i, 0), pose.R(i, 1), pose.R(i, 2)});
  json specks = json::array();
  for (const auto& s : o.specks) specks.push_back({{"center_px", {s.center_px.x(), s.center_px.y()}}, {"diameter_px", s.diameter_px}});
  return {{"image", png},
          {"target", a.target},
          {"camera", {{"width", cam.width_px}, {"height", cam.height_px}, {"f_px", cam.fx()}, {"cx_px", cam.cx()},
                      {"cy_px", cam.cy()}, {"k1", cam.params[4]}, {"k2", cam.params[5]}, {"p1", cam.params[6]}, {"p2", cam.params[7]}, {"k3", cam.params[8]}}},
          {"pose", {{"R_plate_to_camera", R}, {"t_mm", {pose.t_m.x() * 1e3, pose.t_m.y() * 1e3, pose.t_m.z() * 1e3}}}},
          {"imaging", {{"white_dn8", o.white_dn8}, {"contrast_dn8", o.contrast_dn8}, {"read_noise_dn8", o.read_noise_dn8},
                       {"full_well_e", o.full_well_e}, {"blur_sigma_px", o.blur_sigma_px}, {"bits", o.bits},
                       {"vignetting", o.vignetting}, {"gradient", {a.gx, a.gy}}, {"motion_px", {a.motion_x, a.motion_y}},
                       {"seed", o.seed}, {"specks", specks}}},
          {"circles", circles}};
}

// Renders one image and writes NAME.png and its truth NAME.json into --out (the PNG's path on stdout unless taken).
void emit_image(const Args& a, const stiffscope::vision::Target& t, const std::string& name, const twin::Pose& pose,
                const twin::CameraModel& cam, const twin::RenderOptions& o, const json& extra, bool print) {
  twin::Rendered r;
  try {
    r = twin::render(t, pose, cam, o);
  } catch (const std::exception& e) {
    throw stiffscope::app::RunError(e.what());
  }
  const std::string png = (std::filesystem::path(a.out) / (name + ".png")).string();
  const std::string js = (std::filesystem::path(a.out) / (name + ".json")).string();
  std::vector<uchar> bytes;
  cv::imencode(".png", r.image, bytes);
  json truth = truth_json(a, png, pose, cam, o, r);
  truth.update(extra);
  stiffscope::recordings::write_file_atomically(png, std::string_view(reinterpret_cast<const char*>(bytes.data()), bytes.size()));
  stiffscope::recordings::write_file_atomically(js, truth.dump(2) + "\n");
  if (print) std::cout << png << "\n";
}

// Every camera of the rig, the plate at a node of the device.
void render_rig(const Args& a, const stiffscope::vision::Target& t, const stiffscope::vision::StereoRig& rig, const Eigen::Vector3d& node_m,
                const Eigen::Vector3d& rot_rad, std::mt19937_64& g, bool print) {
  const auto dp = stiffscope::vision::device_from_plate(*rig.plate, node_m, rot_rad);
  const auto rig_from_plate = rig.device->device_from_rig.inverse() * dp;
  for (size_t c = 0; c < rig.cameras.size(); ++c) {
    const auto& cam = rig.cameras[c];
    const json extra = {{"rig", a.rig},
                        {"rig_camera", cam.name},
                        {"node_mm", {node_m.x() * 1e3, node_m.y() * 1e3, node_m.z() * 1e3}},
                        {"rotation_mrad", {rot_rad.x() * 1e3, rot_rad.y() * 1e3, rot_rad.z() * 1e3}},
                        {"rig_from_plate", {{"rotation_vector_rad", {rig_from_plate.rotation_vector().x(), rig_from_plate.rotation_vector().y(),
                                                                     rig_from_plate.rotation_vector().z()}},
                                            {"translation_mm", {rig_from_plate.t_m.x() * 1e3, rig_from_plate.t_m.y() * 1e3,
                                                                rig_from_plate.t_m.z() * 1e3}}}}};
    emit_image(a, t, cam.name, stiffscope::vision::cam_from_plate(rig, static_cast<int>(c), dp), cam.model,
               render_options(a, a.seed * 1000003ULL + c, cam.model, g), extra, print);
  }
}

// --count images with one camera (the Genie C1600 with --k1), at the given pose or at random poses.
void render_poses(const Args& a, const stiffscope::vision::Target& t, std::mt19937_64& g, bool print) {
  stiffscope::app::Progress progress = stiffscope::app::Progress::on_stderr("render", "images");
  twin::CameraModel cam = stiffscope::vision::genie_c1600_16mm();
  cam.params[stiffscope::vision::BrownConrady::kK1] = a.k1;
  std::uniform_real_distribution<double> U(0, 1);
  for (int k = 0; k < a.count; ++k) {
    twin::Pose pose;
    if (a.random_poses) {
      const double tilt = a.max_tilt_deg * kDeg * std::sqrt(U(g)), az = 2 * M_PI * U(g);
      const double dist = (a.min_distance_mm + (a.max_distance_mm - a.min_distance_mm) * U(g)) * 1e-3;
      const double rz = M_PI * (2 * U(g) - 1);
      const double fov = dist / cam.fx();  // m per px
      const double ox = (2 * U(g) - 1) * 0.3 * cam.width_px * fov, oy = (2 * U(g) - 1) * 0.25 * cam.height_px * fov;
      pose = twin::make_pose(t, dist, tilt * std::cos(az), tilt * std::sin(az), rz, ox, oy);
    } else {
      pose = twin::make_pose(t, a.distance_mm * 1e-3, a.rx_deg * kDeg, a.ry_deg * kDeg, a.rz_deg * kDeg, a.x_mm * 1e-3, a.y_mm * 1e-3);
    }
    emit_image(a, t, image_name(k, ""), pose, cam, render_options(a, a.seed * 1000003ULL + k, cam, g), json::object(), print);
    progress.update(k + 1, a.count);
  }
}

// Checks what the parse cannot (option pairs, the rig's content) before the output folder is made, then renders.
int run_render(Args& a, bool print) {
  stiffscope::app::check_usage(a);
  a.bits = std::stoi(a.bits_text);
  stiffscope::vision::Target t;
  try {
    t = stiffscope::vision::load_target(a.target);
  } catch (const std::exception& e) {
    throw stiffscope::app::RunError(e.what());
  }
  std::optional<stiffscope::vision::StereoRig> rig;
  const Eigen::Vector3d node_m = triple(a.node, "--node", "mm") * 1e-3, rot_rad = triple(a.rotation, "--rotation-mrad", "mrad") * 1e-3;
  if (!a.rig.empty()) {
    if (rot_rad.norm() > 0.1) throw CLI::ValidationError("--rotation-mrad", "is a small compliant rotation (at most 100 mrad)");
    rig = stiffscope::vision::load_rig(a.rig);
    if (!rig->device || !rig->plate || !rig->plate->device_from_plate_R)
      throw stiffscope::app::RunError(a.rig + ": render --rig needs the device axes (device) and the plate's mount with its "
                                      "rotation (plate.device_from_plate_rotation_vector_rad).");
  }
  stiffscope::app::make_output_dir(a.out, "--out");
  std::mt19937_64 g(a.seed);
  if (rig) render_rig(a, t, *rig, node_m, rot_rad, g, print);
  else render_poses(a, t, g, print);
  return 0;
}

stiffscope::app::Register reg(
    "render", "Render simulated camera images of the target (PNG) with their ground truth (JSON)",
    [](CLI::App& app, stiffscope::app::Files& io) {
      auto a = std::make_shared<Args>();
      add_render_options(app, io, a);
      app.footer(stiffscope::app::examples({"stiffscope render --out frames --count 50 --random-poses --bits 12 --seed 3",
                                            "stiffscope render --rig config/rig_sim.yaml --node 215,225,218 --out pair"}));
      return [a, &io]() { return run_render(*a, !io.stdout_taken()); };
    });
}  // namespace
