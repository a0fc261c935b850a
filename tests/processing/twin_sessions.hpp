// tests/processing/twin_sessions.hpp - small sessions of the twin's images for the processing tests, written through the
// one session writer like simulate --session, with a hook that can spoil a capture's images (blur, a covered edge, a
// plate that moved between the two exposures, no target at all).
#pragma once
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <functional>
#include <string>

#include "stiffscope/analysis/hiphad.hpp"
#include "stiffscope/recordings/session.hpp"
#include "stiffscope/twin/twin_session.hpp"
#include "stiffscope/vision/rig.hpp"

namespace stiffscope_test {

namespace fs = std::filesystem;

inline fs::path fresh_dir(const std::string& name) {
  const fs::path d = fs::temp_directory_path() / ("stiffscope_proc_" + name + "_" + std::to_string(::getpid()));
  fs::remove_all(d);
  fs::create_directories(d);
  return d;
}

inline const stiffscope::analysis::DeviceModel& device() {
  static const stiffscope::analysis::DeviceModel m = stiffscope::analysis::load_device(stiffscope::analysis::default_device_path());
  return m;
}

// Two nodes: (+u1, -u3) at the centre, then a -u3 load series of two levels at a corner (one shared reference).
inline fs::path small_plan(const fs::path& dir) {
  const fs::path p = dir / "small_plan.yaml";
  std::ofstream(p) << "name: small\nseries:\n  - nodes: [[220, 220, 220]]\n    directions: [+u1, -u3]\n    loads_n: [6.867]\n"
                      "  - nodes: [[160, 280, 200]]\n    directions: [-u3]\n    loads_n: [1.962, 4.905]\n";
  return p;
}

// What a spoiling hook may change: the capture's index, the plate pose per camera (device_from_plate) and the render
// options per camera, before rendering; or the images after.
struct Spoil {
  std::function<void(int capture, int camera, stiffscope::vision::Rigid3& device_from_plate,
                     stiffscope::twin::RenderOptions& options)> before;
  std::function<void(int capture, int camera, cv::Mat& image)> after;
};

// Writes the twin's session of `plan_file` (config/effects/realistic.yaml, config/rig_sim.yaml) into dir/name.
inline fs::path twin_session(const fs::path& dir, const std::string& name, const fs::path& plan_file, const Spoil& spoil = {},
                             std::uint64_t seed = 3) {
  namespace twin = stiffscope::twin;
  namespace an = stiffscope::analysis;
  namespace rec = stiffscope::recordings;
  const an::Effects e = an::load_effects(std::string(STIFFSCOPE_SOURCE_DIR) + "/config/effects/realistic.yaml");
  const stiffscope::vision::StereoRig rig = stiffscope::vision::load_default_sim_rig();
  const twin::TwinScene scene(an::ModelKind::Vjm, device(), device().joint_set("thesis"), e,
                             an::load_plan(plan_file.string(), device()), rig);
  rec::SessionInfo info;
  info.device = an::default_device_path();
  info.rig = stiffscope::vision::default_sim_rig_path();
  info.plan = plan_file;
  info.operator_name = "test";
  info.cameras = {"left", "right"};
  const fs::path out = dir / name;
  rec::SessionWriter w = rec::SessionWriter::create(out, info);
  const stiffscope::vision::Target target = stiffscope::vision::hiphad_four_circle_target();
  for (size_t k = 0; k < scene.captures().size(); ++k) {
    std::vector<rec::CameraShot> shots;
    if (!spoil.before && !spoil.after) {
      shots = twin::twin_shots(scene, target, static_cast<int>(k), twin::RenderOptions{}, twin::SimCameraSettings{}, seed);
    } else {  // rendered camera by camera, so that each may see something else
      for (int cam = 0; cam < 2; ++cam) {
        stiffscope::vision::Rigid3 dp = scene.truth()[k].device_from_plate;
        twin::RenderOptions o;
        if (spoil.before) spoil.before(static_cast<int>(k), cam, dp, o);
        o.seed = twin::image_seed(seed, static_cast<int>(k)) * 2 + static_cast<uint64_t>(cam);
        rec::CameraShot s;
        s.image = twin::render(target, stiffscope::vision::cam_from_plate(rig, cam, dp), rig.cameras[cam].model, o).image;
        if (spoil.after) spoil.after(static_cast<int>(k), cam, s.image);
        s.pixel_format = "Mono8";
        s.exposure_s = 0.01;
        shots.push_back(s);
      }
    }
    const rec::Capture c = twin::twin_capture(scene, static_cast<int>(k), std::move(shots));
    w.append(c);
  }
  return out;
}

}  // namespace stiffscope_test
