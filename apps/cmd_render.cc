// stiffscope render: simulated camera images of the target with their ground truth (JSON), reproducibly.
#include <cmath>
#include <cstdio>
#include <iostream>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <random>

#include "command.hpp"
#include "stiffscope/acquisition/sim_camera.hpp"
#include "stiffscope/recordings/atomic_file.hpp"
#include "stiffscope/vision/rig.hpp"
#include "stiffscope/vision/target.hpp"

namespace {
using nlohmann::json;
namespace acq = stiffscope::acquisition;
constexpr double kDeg = M_PI / 180;

struct Args {
  std::string target = std::string(STIFFSCOPE_SOURCE_DIR) + "/config/four_circle.yaml";
  std::string out;
  int count = 1;
  uint64_t seed = 1;
  double distance_mm = 350, rx_deg = 0, ry_deg = 0, rz_deg = 0, x_mm = 0, y_mm = 0;
  bool random_poses = false;
  double max_tilt_deg = 20, min_distance_mm = 300, max_distance_mm = 400;
  double white = 220, contrast = 200, read_noise = 2, full_well = 0, blur = 1, vignetting = 1, gx = 0, gy = 0;
  int bits = 8, dust = 0;
  double motion_x = 0, motion_y = 0, k1 = -0.05;
  std::string rig, node = "220,220,220", rotation = "0,0,0";
};

// "X,Y,Z" -> three finite numbers; a usage error naming the option otherwise.
Eigen::Vector3d triple(const std::string& text, const std::string& option) {
  Eigen::Vector3d v;
  char tail = 0;
  if (std::sscanf(text.c_str(), "%lf,%lf,%lf%c", &v[0], &v[1], &v[2], &tail) != 3 || !v.allFinite())
    throw CLI::ValidationError(option, "must be three numbers X,Y,Z (got '" + text + "')");
  return v;
}

stiffscope::app::Register reg(
    "render", "Render simulated camera images of the target (PNG) with their ground truth (JSON)", [](CLI::App& app) {
      auto a = std::make_shared<Args>();
      app.add_option("--out", a->out, "output prefix: writes PREFIX.png + PREFIX.json (PREFIX_NNN.* if --count > 1)")->required();
      app.add_option("--target", a->target, "target definition (YAML)")->capture_default_str();
      app.add_option("--count", a->count, "number of images")->check(CLI::Range(1, 100000))->capture_default_str();
      app.add_option("--seed", a->seed, "seed of the noise (and of the random poses)")->capture_default_str();
      app.add_option("--distance-mm", a->distance_mm, "distance of the target's centre")->capture_default_str();
      app.add_option("--rx-deg", a->rx_deg, "tilt about the camera x axis")->capture_default_str();
      app.add_option("--ry-deg", a->ry_deg, "tilt about the camera y axis")->capture_default_str();
      app.add_option("--rz-deg", a->rz_deg, "rotation in the image plane")->capture_default_str();
      app.add_option("--x-mm", a->x_mm, "offset of the target's centre from the optical axis, x")->capture_default_str();
      app.add_option("--y-mm", a->y_mm, "offset of the target's centre from the optical axis, y")->capture_default_str();
      app.add_flag("--random-poses", a->random_poses, "draw each pose at random (tilt <= --max-tilt-deg, any rotation)");
      app.add_option("--max-tilt-deg", a->max_tilt_deg, "largest tilt of random poses")->capture_default_str();
      app.add_option("--min-distance-mm", a->min_distance_mm, "random poses: nearest distance")->capture_default_str();
      app.add_option("--max-distance-mm", a->max_distance_mm, "random poses: farthest distance")->capture_default_str();
      app.add_option("--white-dn", a->white, "white level at the image centre, 8-bit DN")->capture_default_str();
      app.add_option("--contrast-dn", a->contrast, "white - black at the image centre, 8-bit DN")->capture_default_str();
      app.add_option("--read-noise-dn", a->read_noise, "read noise sigma, 8-bit DN")->capture_default_str();
      app.add_option("--full-well-e", a->full_well, "electrons at full scale (shot noise); 0 = none")->capture_default_str();
      app.add_option("--blur-px", a->blur, "Gaussian optical blur sigma, px")->check(CLI::Range(0.0, 50.0))->capture_default_str();
      app.add_option("--bits", a->bits, "8, 12 or 16")->check(CLI::IsMember({8, 12, 16}))->capture_default_str();
      app.add_option("--vignetting", a->vignetting, "exponent of the cos^4 falloff (0 = none)")->capture_default_str();
      app.add_option("--gradient-x", a->gx, "relative illumination change across the width")->capture_default_str();
      app.add_option("--gradient-y", a->gy, "relative illumination change across the height")->capture_default_str();
      app.add_option("--dust", a->dust, "number of random dust specks (2-8 px)")->check(CLI::Range(0, 10000))->capture_default_str();
      app.add_option("--motion-x-px", a->motion_x, "linear smear during the exposure, x")->capture_default_str();
      app.add_option("--motion-y-px", a->motion_y, "linear smear during the exposure, y")->capture_default_str();
      app.add_option("--k1", a->k1, "radial distortion k1 of the lens")->capture_default_str();
      app.add_option("--rig", a->rig,
                     "render every camera of this rig (rig.yaml with device axes and plate mount) seeing the plate at --node: "
                     "writes PREFIX_CAMERA.png + .json per camera");
      app.add_option("--node", a->node, "with --rig: the wrist point W_r, X,Y,Z in the device axes, mm")->capture_default_str();
      app.add_option("--rotation-mrad", a->rotation, "with --rig: the platform's rotation about W_r, rotation vector in the device axes")
          ->capture_default_str();
      return [a]() {
        stiffscope::vision::Target t;
        try {
          t = stiffscope::vision::load_target(a->target);
        } catch (const std::exception& e) {
          throw stiffscope::app::RunError(e.what());
        }
        auto options = [&](uint64_t seed, const acq::CameraModel& cam, std::mt19937_64& g) {
          std::uniform_real_distribution<double> U(0, 1);
          acq::RenderOptions o;
          o.white_dn8 = a->white, o.contrast_dn8 = a->contrast, o.read_noise_dn8 = a->read_noise;
          o.full_well_e = a->full_well, o.blur_sigma_px = a->blur, o.bits = a->bits, o.vignetting = a->vignetting;
          o.illumination_gradient = {a->gx, a->gy};
          o.motion_px = {a->motion_x, a->motion_y};
          o.seed = seed;
          for (int s = 0; s < a->dust; ++s)
            o.specks.push_back({{U(g) * (cam.width_px - 1), U(g) * (cam.height_px - 1)}, 2 + 6 * U(g), 0.3 + 0.7 * U(g)});
          return o;
        };
        // Renders one image and writes PREFIX.png and its truth PREFIX.json.
        auto emit = [&](const std::string& prefix, const acq::Pose& pose, const acq::CameraModel& cam, const acq::RenderOptions& o,
                        const json& extra) {
          acq::Rendered r;
          try {
            r = acq::render(t, pose, cam, o);
          } catch (const std::exception& e) {
            throw stiffscope::app::RunError(e.what());
          }
          const std::string png = prefix + ".png", js = prefix + ".json";
          std::vector<uchar> bytes;
          cv::imencode(".png", r.image, bytes);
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
          json truth = {{"image", png},
                        {"target", a->target},
                        {"camera", {{"width", cam.width_px}, {"height", cam.height_px}, {"f_px", cam.fx()}, {"cx_px", cam.cx()},
                                    {"cy_px", cam.cy()}, {"k1", cam.params[4]}, {"k2", cam.params[5]}, {"p1", cam.params[6]}, {"p2", cam.params[7]}, {"k3", cam.params[8]}}},
                        {"pose", {{"R_plate_to_camera", R}, {"t_mm", {pose.t_m.x() * 1e3, pose.t_m.y() * 1e3, pose.t_m.z() * 1e3}}}},
                        {"imaging", {{"white_dn8", o.white_dn8}, {"contrast_dn8", o.contrast_dn8}, {"read_noise_dn8", o.read_noise_dn8},
                                     {"full_well_e", o.full_well_e}, {"blur_sigma_px", o.blur_sigma_px}, {"bits", o.bits},
                                     {"vignetting", o.vignetting}, {"gradient", {a->gx, a->gy}}, {"motion_px", {a->motion_x, a->motion_y}},
                                     {"seed", o.seed}, {"specks", specks}}},
                        {"circles", circles}};
          truth.update(extra);
          stiffscope::recordings::write_file_atomically(png, std::string_view(reinterpret_cast<const char*>(bytes.data()), bytes.size()));
          stiffscope::recordings::write_file_atomically(js, truth.dump(2) + "\n");
          std::cout << png << "\n";
        };
        std::mt19937_64 g(a->seed);
        if (!a->rig.empty()) {  // every camera of the rig, the plate at a node of the device
          if (a->count != 1 || a->random_poses)
            throw CLI::ValidationError("--rig", "renders one pose (--node, --rotation-mrad): --count and --random-poses do not apply");
          const Eigen::Vector3d node_m = triple(a->node, "--node") * 1e-3, rot_rad = triple(a->rotation, "--rotation-mrad") * 1e-3;
          if (rot_rad.norm() > 0.1) throw CLI::ValidationError("--rotation-mrad", "is a small compliant rotation (at most 100 mrad)");
          const stiffscope::vision::StereoRig rig = stiffscope::vision::load_rig(a->rig);
          if (!rig.device || !rig.plate || !rig.plate->device_from_plate_R)
            throw stiffscope::app::RunError(a->rig + ": render --rig needs the device axes (device) and the plate's mount with its "
                                            "rotation (plate.device_from_plate_rotation_vector_rad).");
          const auto dp = stiffscope::vision::device_from_plate(*rig.plate, node_m, rot_rad);
          const auto rig_from_plate = rig.device->device_from_rig.inverse() * dp;
          for (size_t c = 0; c < rig.cameras.size(); ++c) {
            const auto& cam = rig.cameras[c];
            const json extra = {{"rig", a->rig},
                                {"rig_camera", cam.name},
                                {"node_mm", {node_m.x() * 1e3, node_m.y() * 1e3, node_m.z() * 1e3}},
                                {"rotation_mrad", {rot_rad.x() * 1e3, rot_rad.y() * 1e3, rot_rad.z() * 1e3}},
                                {"rig_from_plate", {{"rotation_vector_rad", {rig_from_plate.rotation_vector().x(), rig_from_plate.rotation_vector().y(),
                                                                             rig_from_plate.rotation_vector().z()}},
                                                    {"translation_mm", {rig_from_plate.t_m.x() * 1e3, rig_from_plate.t_m.y() * 1e3,
                                                                        rig_from_plate.t_m.z() * 1e3}}}}};
            emit(a->out + "_" + cam.name, stiffscope::vision::cam_from_plate(rig, static_cast<int>(c), dp), cam.model,
                 options(a->seed * 1000003ULL + c, cam.model, g), extra);
          }
          return 0;
        }
        acq::CameraModel cam = stiffscope::vision::genie_c1600_16mm();
        cam.params[stiffscope::vision::BrownConrady::kK1] = a->k1;
        std::uniform_real_distribution<double> U(0, 1);
        for (int k = 0; k < a->count; ++k) {
          acq::Pose pose;
          json pose_j;
          if (a->random_poses) {
            const double tilt = a->max_tilt_deg * kDeg * std::sqrt(U(g)), az = 2 * M_PI * U(g);
            const double dist = (a->min_distance_mm + (a->max_distance_mm - a->min_distance_mm) * U(g)) * 1e-3;
            const double rz = M_PI * (2 * U(g) - 1);
            const double fov = dist / cam.fx();  // m per px
            const double ox = (2 * U(g) - 1) * 0.3 * cam.width_px * fov, oy = (2 * U(g) - 1) * 0.25 * cam.height_px * fov;
            pose = acq::make_pose(t, dist, tilt * std::cos(az), tilt * std::sin(az), rz, ox, oy);
          } else {
            pose = acq::make_pose(t, a->distance_mm * 1e-3, a->rx_deg * kDeg, a->ry_deg * kDeg, a->rz_deg * kDeg,
                                  a->x_mm * 1e-3, a->y_mm * 1e-3);
          }
          char suffix[32] = "";
          if (a->count > 1) std::snprintf(suffix, sizeof suffix, "_%03d", k);
          emit(a->out + suffix, pose, cam, options(a->seed * 1000003ULL + k, cam, g), json::object());
        }
        return 0;
      };
    });
}  // namespace
