// Sessions of images from the twin (twin/twin_session.hpp): the plate is where the twin says, seen through the
// rig's truth; the session validates and records what the plan asked; the truth stays out of it; the images do not
// depend on the thread count.
#include <gtest/gtest.h>
#include <unistd.h>

#include <Eigen/Dense>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>

#include "stiffscope/analysis/hiphad.hpp"
#include "stiffscope/recordings/atomic_file.hpp"
#include "stiffscope/twin/sim_stereo.hpp"
#include "stiffscope/twin/twin_bench.hpp"
#include "stiffscope/twin/twin_session.hpp"
#include "stiffscope/vision/rig.hpp"

namespace {

namespace fs = std::filesystem;
namespace acq = stiffscope::acquisition;
namespace twin = stiffscope::twin;
namespace an = stiffscope::analysis;
namespace sv = stiffscope::vision;
namespace rec = stiffscope::recordings;

fs::path fresh_dir(const std::string& name) {
  const fs::path d = fs::temp_directory_path() / ("stiffscope_twin_" + name + "_" + std::to_string(::getpid()));
  fs::remove_all(d);
  fs::create_directories(d);
  return d;
}

std::string source(const std::string& rel) { return std::string(STIFFSCOPE_SOURCE_DIR) + "/" + rel; }

const an::DeviceModel& device() {
  static const an::DeviceModel m = an::load_device(an::default_device_path());
  return m;
}

// Two nodes x two directions, then two more levels at the last node and direction: they continue its run (the same
// reference, as the campaign's load path has it). Captures: 0 ref, 1 | 2 ref, 3 | 4 ref, 5 | 6 ref, 7, 8, 9.
const char* kSmallPlan = R"(name: small
series:
  - nodes: [[220, 220, 220], [160, 280, 200]]
    directions: [+u1, -u3]
    loads_n: [6.867]
  - nodes: [[160, 280, 200]]
    directions: [-u3]
    loads_n: [1.962, 4.905]
)";

fs::path small_plan(const fs::path& dir) {
  const fs::path p = dir / "small.yaml";
  std::ofstream(p) << kSmallPlan;
  return p;
}

TEST(CapturePlan, AReferenceBeforeEveryRunAtOneNodeAndDirection) {
  const fs::path dir = fresh_dir("plan");
  const an::Plan plan = acq::session_plan(an::load_plan(small_plan(dir).string(), device()));
  const auto caps = acq::planned_captures(plan);
  ASSERT_EQ(plan.items.size(), 6u);
  ASSERT_EQ(caps.size(), 10u);
  int refs = 0;
  for (size_t k = 0; k < caps.size(); ++k) {
    const rec::CaptureState& s = caps[k].state;
    if (s.role == rec::Role::reference) {
      ++refs;
      EXPECT_EQ(s.load_level_n, 0);
      continue;
    }
    const rec::CaptureState& r = caps[static_cast<size_t>(s.reference_capture)].state;
    EXPECT_EQ(r.role, rec::Role::reference);
    EXPECT_EQ(r.node_mm, s.node_mm);
    EXPECT_EQ(r.direction(), s.direction());
    EXPECT_EQ(plan.items[static_cast<size_t>(caps[k].plan_item)].capture_index, static_cast<int>(k));
    EXPECT_GT(s.time_s, r.time_s);
  }
  EXPECT_EQ(refs, 4);
  for (int k : {7, 8, 9}) EXPECT_EQ(caps[k].state.reference_capture, 6);  // the load series shares one reference
}

// The scene against an independent path: the circles' true image positions (the renderer's ground truth) of both
// cameras, triangulated through the rig, move by what analysis::twin_wrist_motion gives for that node and load.
TEST(TwinScene, TriangulatedCirclesMoveByTheTwinsMotionAtTheWrist) {
  const fs::path dir = fresh_dir("scene");
  const an::Effects e = an::load_effects(source("config/effects/realistic.yaml"));
  const an::Plan plan = an::load_plan(small_plan(dir).string(), device());
  const sv::StereoRig rig = sv::load_default_sim_rig();
  const twin::TwinScene scene(an::ModelKind::Vjm, device(), device().joint_set("thesis"), e, plan, rig);
  const sv::Target t = sv::hiphad_four_circle_target();
  auto circles_in_device = [&](int capture) {
    std::vector<Eigen::Vector3d> out;
    std::vector<std::vector<twin::CircleTruth>> truth;
    for (int k = 0; k < 2; ++k)
      truth.push_back(twin::project_truth(t, sv::cam_from_plate(rig, k, scene.truth()[capture].device_from_plate), rig.cameras[k].model));
    for (size_t i = 0; i < t.circles.size(); ++i) {
      std::vector<sv::PixelObservation> obs;
      for (int k = 0; k < 2; ++k) obs.push_back({k, truth[k][i].center_px, Eigen::Matrix2d::Identity() * 1e-6});
      out.push_back(rig.device->device_from_rig * sv::triangulate(rig, obs).p_rig_m);
    }
    return out;
  };
  int checked = 0;
  for (const acq::PlannedCapture& pc : scene.captures()) {
    if (pc.state.role != rec::Role::loaded) continue;
    const int k = &pc - scene.captures().data();
    const an::PlannedMeasurement& item = scene.plan().items[static_cast<size_t>(pc.plan_item)];
    const an::WristMotion w = an::twin_wrist_motion(an::ModelKind::Vjm, an::apply_modulus(device(), e.modulus_scale),
                                                    device().joint_set("thesis"), e, item.node_m, item.load_n(),
                                                    item.time_s - item.reference_time_s);
    const auto before = circles_in_device(pc.state.reference_capture), after = circles_in_device(k);
    // Rigid motion of the circles about W_r: after_i - W_after = R (before_i - W_before).
    const Eigen::Vector3d wb = scene.truth()[pc.state.reference_capture].wrist_m;
    const Eigen::Matrix3d R = sv::rotation_from_vector(w.measured.tail<3>());
    for (size_t i = 0; i < before.size(); ++i) {
      const Eigen::Vector3d predicted = wb + w.measured.head<3>() + R * (before[i] - wb);
      EXPECT_LT((after[i] - predicted).norm(), 1e-8) << "capture " << k << " circle " << i;
    }
    EXPECT_GT(w.measured.head<3>().norm(), 1e-4);  // a real motion (0.1 mm or more), not a trivial pass
    ++checked;
  }
  EXPECT_EQ(checked, 6);
}

// One motion model for both twins: the capture twin (TwinBench's states, what `capture --camera sim` and the demo
// image) and the session twin (TwinScene, what `simulate --session twin` renders) put the plate at the same pose for
// every capture of a plan, with friction along the load path (history-dependent), drift over the time stamps and the
// realistic effects. The friction makes it a real check: a path-free motion differs by micrometres.
TEST(TwinBench, TheCaptureTwinPlacesThePlateAsTheSessionTwinDoes) {
  const fs::path dir = fresh_dir("bench_scene");
  const fs::path effects = dir / "effects.yaml";
  std::ofstream(effects) << rec::read_text_file(source("config/effects/realistic.yaml"))
                         << "friction_n: [0.8, 0.6, 0.7]\ndrift_um_per_min: [3, -2, 1.5]\n";
  const an::Effects e = an::load_effects(effects.string());
  const an::Plan plan = an::load_plan(small_plan(dir).string(), device());
  const sv::StereoRig rig = sv::load_default_sim_rig();
  const an::JointSet& joints = device().joint_set("thesis");
  const twin::TwinScene scene(an::ModelKind::Vjm, device(), joints, e, plan, rig);
  std::vector<rec::CaptureState> steps;
  for (const acq::PlannedCapture& pc : scene.captures()) steps.push_back(pc.state);
  const std::vector<twin::TwinState> states = twin::twin_states(an::ModelKind::Vjm, device(), joints, e, steps, rig);
  ASSERT_EQ(states.size(), scene.truth().size());
  double path_effect_m = 0;
  for (size_t k = 0; k < states.size(); ++k) {
    const sv::Rigid3& a = states[k].device_from_plate;
    const sv::Rigid3& b = scene.truth()[k].device_from_plate;
    EXPECT_LT((a.t_m - b.t_m).norm(), 1e-12) << "capture " << k;
    EXPECT_LT((a.R - b.R).norm(), 1e-12) << "capture " << k;
    EXPECT_LT((states[k].wrist_m - scene.truth()[k].wrist_m).norm(), 1e-12) << "capture " << k;
    if (steps[k].role != rec::Role::loaded) continue;
    const an::PlannedMeasurement& item = scene.plan().items[static_cast<size_t>(scene.captures()[k].plan_item)];
    const an::WristMotion free_path = an::twin_wrist_motion(an::ModelKind::Vjm, an::apply_modulus(device(), e.modulus_scale), joints, e,
                                                            item.node_m, item.load_n(), item.time_s - item.reference_time_s);
    const Eigen::Vector3d ref = states[static_cast<size_t>(steps[k].reference_capture)].wrist_m;
    path_effect_m = std::max(path_effect_m, (states[k].wrist_m - ref - free_path.measured.head<3>()).norm());
  }
  EXPECT_GT(path_effect_m, 1e-6);  // the friction along the path moved some capture by more than 1 um
}

// The capture twin's clock decides when a capture happens, so its drift comes through the device: the plate the
// cameras see moves by drift x elapsed time, while the wrist and the encoders do not.
TEST(TwinBench, TheCamerasDriftOverTheBenchClock) {
  const fs::path dir = fresh_dir("bench_drift");
  const fs::path effects = dir / "effects.yaml";
  std::ofstream(effects) << "drift_um_per_min: [6, -3, 1.2]\n";
  const an::Effects e = an::load_effects(effects.string());
  const an::Plan plan = acq::session_plan(an::load_plan(small_plan(dir).string(), device()));
  std::vector<rec::CaptureState> steps;
  for (const acq::PlannedCapture& pc : acq::planned_captures(plan)) steps.push_back(pc.state);
  twin::TwinBench bench(an::ModelKind::Vjm, device(), device().joint_set("thesis"), e, steps, sv::load_default_sim_rig(),
                       sv::hiphad_four_circle_target());
  // The states carry no drift (the bench's clock, not the plan's time stamps, says when a capture is taken).
  const twin::TwinState& s0 = bench.states()[0];
  EXPECT_LT((s0.wrist_m - s0.sensed_wrist_m).norm(), 1e-15);
  bench.act(0, 0.0);
  const double t1 = 100, t2 = 400;  // well after the approach and any swing
  const twin::PlateView a = bench.device().plate(t1), b = bench.device().plate(t2);
  const Eigen::Vector3d expected = e.drift_m_per_s * (t2 - t1);
  EXPECT_NEAR(expected.norm(), std::sqrt(36 + 9 + 1.44) * 1e-6 / 60 * 300, 1e-15);  // 6.8 um/min for 5 min: 34 um
  EXPECT_LT(((b.offset_m - a.offset_m) - expected).norm(), 1e-15);
  EXPECT_LT((bench.device().wrist(t2) - bench.device().wrist(t1)).norm(), 1e-15);
  EXPECT_LT((bench.device().sensed_wrist(t2) - bench.device().sensed_wrist(t1)).norm(), 1e-15);
}

// A capture at a node the device cannot reach is named, and a loaded capture without an earlier reference is refused.
TEST(TwinBench, AnUnreachableNodeOrAMissingReferenceNamesTheCapture) {
  const fs::path dir = fresh_dir("bench_refuse");
  const an::Plan plan = acq::session_plan(an::load_plan(small_plan(dir).string(), device()));
  std::vector<rec::CaptureState> steps;
  for (const acq::PlannedCapture& pc : acq::planned_captures(plan)) steps.push_back(pc.state);
  const sv::StereoRig rig = sv::load_default_sim_rig();
  auto message = [&](const std::vector<rec::CaptureState>& st) {
    try {
      twin::twin_states(an::ModelKind::Vjm, device(), device().joint_set("thesis"), an::Effects{}, st, rig);
    } catch (const std::invalid_argument& e) {
      return std::string(e.what());
    }
    return std::string();
  };
  ASSERT_EQ(message(steps), "");
  std::vector<rec::CaptureState> far = steps;
  far[2].node_mm = far[3].node_mm = {900, 900, 900};  // capture 2 is the reference of capture 3
  EXPECT_NE(message(far).find("capture 2 at node (900"), std::string::npos) << message(far);
  std::vector<rec::CaptureState> orphan = steps;
  orphan[1].reference_capture = 1;  // capture 1 (loaded) names itself
  EXPECT_NE(message(orphan).find("capture 1: its reference capture 1 is not an earlier reference capture"), std::string::npos)
      << message(orphan);
}

// The session's twin and the bench's place the plate in one place: a rig without the device axes or the plate's mount
// is refused by both in the same sentence, naming the rig file and the field.
TEST(TwinBench, TheSessionAndTheBenchRefuseAnUnplaceableRigAlike) {
  const fs::path dir = fresh_dir("bench_rig_refuse");
  const an::Plan plan = an::load_plan(small_plan(dir).string(), device());
  std::vector<rec::CaptureState> steps;
  for (const acq::PlannedCapture& pc : acq::planned_captures(acq::session_plan(plan))) steps.push_back(pc.state);
  auto refusals = [&](const sv::StereoRig& rig) {
    std::string scene, bench;
    try {
      twin::TwinScene(an::ModelKind::Vjm, device(), device().joint_set("thesis"), an::Effects{}, plan, rig);
    } catch (const std::invalid_argument& e) {
      scene = e.what();
    }
    try {
      twin::TwinBench(an::ModelKind::Vjm, device(), device().joint_set("thesis"), an::Effects{}, steps, rig,
                      sv::hiphad_four_circle_target());
    } catch (const std::invalid_argument& e) {
      bench = e.what();
    }
    return std::make_pair(scene, bench);
  };
  sv::StereoRig no_axes = sv::load_default_sim_rig();
  no_axes.device.reset();
  const auto [axes_scene, axes_bench] = refusals(no_axes);
  EXPECT_EQ(axes_scene, axes_bench);
  EXPECT_NE(axes_scene.find(no_axes.source + ": "), std::string::npos) << axes_scene;
  EXPECT_NE(axes_scene.find("'device'"), std::string::npos) << axes_scene;
  sv::StereoRig no_plate = sv::load_default_sim_rig();
  no_plate.plate.reset();
  const auto [plate_scene, plate_bench] = refusals(no_plate);
  EXPECT_EQ(plate_scene, plate_bench);
  EXPECT_NE(plate_scene.find("plate.device_from_plate_rotation_vector_rad"), std::string::npos) << plate_scene;
}

// The small plan on the shipped device and the twin's rig, into dir/session.
twin::TwinSessionOptions small_session(const fs::path& dir) {
  twin::TwinSessionOptions o;
  o.device_file = an::default_device_path();
  o.rig_file = sv::default_sim_rig_path();
  o.plan_file = small_plan(dir);
  o.session_dir = dir / "session";
  return o;
}

TEST(TwinSession, WritesAValidSessionAndKeepsTheTruthApart) {
  const fs::path dir = fresh_dir("session");
  twin::TwinSessionOptions o = small_session(dir);
  o.effects_file = source("config/effects/realistic.yaml");
  o.seed = 5;
  o.threads = 2;
  o.truth_dir = dir / "truth";
  size_t calls = 0, last = 0;
  o.progress = [&](size_t done, size_t total) {
    ++calls;
    last = done;
    EXPECT_EQ(total, 10u);
  };
  const twin::TwinSessionResult r = twin::simulate_session(o);
  EXPECT_EQ(r.captures, 10);
  EXPECT_EQ(r.loaded, 6);
  EXPECT_EQ(calls, 10u);
  EXPECT_EQ(last, 10u);
  ASSERT_NO_THROW(rec::validate_session(o.session_dir));
  const rec::SessionReader s = rec::SessionReader::open(o.session_dir);
  EXPECT_EQ(s.manifest().cameras, (std::vector<std::string>{"left", "right"}));
  EXPECT_NO_THROW(s.check_same_input("rig", o.rig_file));
  ASSERT_EQ(s.captures().size(), 10u);
  for (const rec::CaptureRecord& c : s.captures()) {
    EXPECT_EQ(c.encoder_counts.size(), 3u);
    for (const rec::CameraRecord& cam : c.cameras) {
      EXPECT_EQ(cam.pixel_format, "Mono8");
      EXPECT_EQ(cam.bit_depth, 8);
      EXPECT_EQ(cam.width_px, 1600);
      EXPECT_GT(cam.exposure_s, 0);
      EXPECT_EQ(cam.frame_id, c.index);
      EXPECT_EQ(cam.averaged_frames, 4);
      EXPECT_EQ(cam.timestamp_ns, std::llround(c.time_s * 1e9));
    }
  }
  // Nothing of the truth in the session folder.
  for (const auto& f : fs::recursive_directory_iterator(o.session_dir)) {
    EXPECT_NE(f.path().filename(), "truth.json");
    EXPECT_NE(f.path().filename(), "effects.yaml");
  }
  // The truth: the effects used, per capture where the plate was, and the true campaign (which validates).
  ASSERT_TRUE(fs::exists(o.truth_dir / "effects.yaml"));
  EXPECT_EQ(rec::read_text_file(o.truth_dir / "effects.yaml"), rec::read_text_file(o.effects_file));
  const nlohmann::json truth = nlohmann::json::parse(rec::read_text_file(o.truth_dir / "truth.json"));
  EXPECT_EQ(truth["format"], "stiffscope-twin-truth-1");
  ASSERT_EQ(truth["captures"].size(), 10u);
  const an::Campaign tc = an::load_campaign((o.truth_dir / "campaign.json").string(), device());
  ASSERT_EQ(tc.measurements.size(), 6u);
  for (const an::Measurement& m : tc.measurements) {
    const rec::CaptureRecord& c = s.captures()[static_cast<size_t>(m.capture_index)];
    EXPECT_EQ(c.role, rec::Role::loaded);
    EXPECT_EQ(c.reference_capture, m.reference_capture);
    EXPECT_EQ(c.direction(), m.direction);
    const nlohmann::json& t = truth["captures"][m.capture_index];
    EXPECT_NEAR(t["measured"]["translation_mm"][0].get<double>(), m.displacement_m.x() * 1e3, 1e-9);
  }
}

TEST(TwinSession, ImagesDoNotDependOnTheThreadCount) {
  const fs::path dir = fresh_dir("threads");
  auto run = [&](int threads) {
    twin::TwinSessionOptions o = small_session(dir);
    o.seed = 9;
    o.threads = threads;
    o.session_dir = dir / ("s" + std::to_string(threads));
    twin::simulate_session(o);
    std::vector<std::string> sha;
    const rec::SessionReader reader = rec::SessionReader::open(o.session_dir);
    for (const auto& c : reader.captures())
      for (const auto& cam : c.cameras) sha.push_back(cam.image.sha256);
    return sha;
  };
  const auto one = run(1), three = run(3);
  EXPECT_EQ(one, three);
  ASSERT_EQ(one.size(), 20u);
  EXPECT_NE(one[0], one[1]);  // the two cameras see different images
}

// The session's images are the mean of 4 frames rendered at once: their noise must be what averaging 4 frames through
// the frame source (grab_set with averaging 4) gives.
TEST(TwinSession, AnAveragedImageHasTheNoiseOfFourAveragedFrames) {
  const fs::path dir = fresh_dir("average");
  const an::Plan plan = an::load_plan(small_plan(dir).string(), device());
  const sv::StereoRig rig = sv::load_default_sim_rig();
  const twin::TwinScene scene(an::ModelKind::Vjm, device(), device().joint_set("thesis"), an::Effects{}, plan, rig);
  const sv::Target t = sv::hiphad_four_circle_target();
  twin::RenderOptions imaging;
  imaging.full_well_e = 10000;  // shot noise too
  twin::SimCameraSettings one;
  one.averaged_frames = 1;
  // The noise of an image: the difference of two independent renderings of the same scene, in a patch of background.
  auto noise_sd = [](const cv::Mat& a, const cv::Mat& b) {
    cv::Mat d;
    cv::subtract(a(cv::Rect(40, 40, 300, 200)), b(cv::Rect(40, 40, 300, 200)), d, cv::noArray(), CV_32F);
    cv::Scalar mean, sd;
    cv::meanStdDev(d, mean, sd);
    return sd[0] / std::sqrt(2.0);
  };
  const double mean_of_4 = noise_sd(twin::twin_shots(scene, t, 0, imaging, {}, 1)[0].image, twin::twin_shots(scene, t, 0, imaging, {}, 2)[0].image);
  const double single = noise_sd(twin::twin_shots(scene, t, 0, imaging, one, 1)[0].image, twin::twin_shots(scene, t, 0, imaging, one, 2)[0].image);
  auto averaged = [&](uint64_t seed) {
    twin::SimStereoOptions so;
    so.render = imaging;
    so.seed = seed;
    twin::SimStereoSource src(rig, t, so);
    acq::CameraConfig c;
    c.pixel_format = acq::PixelFormat::Mono8;
    c.averaging = 4;
    src.configure_all(c);
    src.set_plate(scene.truth()[0].device_from_plate);
    return acq::grab_set(src)[0].image;
  };
  const double four_frames = noise_sd(averaged(1), averaged(2));
  std::printf("background noise: one frame %.3f DN, the mean of 4 rendered at once %.3f DN, 4 frames averaged %.3f DN\n", single,
              mean_of_4, four_frames);
  EXPECT_NEAR(mean_of_4 / four_frames, 1, 0.08);
  EXPECT_NEAR(single / mean_of_4, 2, 0.2);
}

TEST(TwinSession, RefusesTheTruthInsideTheSessionAndARigWithoutDeviceAxes) {
  const fs::path dir = fresh_dir("refuse");
  twin::TwinSessionOptions o = small_session(dir);
  o.truth_dir = dir / "session" / "truth";
  EXPECT_NE(o.check().find("inside the session folder"), std::string::npos) << o.check();
  o.truth_dir = dir;
  EXPECT_NE(o.check().find("inside the truth folder"), std::string::npos) << o.check();
  o.truth_dir.clear();
  sv::StereoRig rig = sv::load_default_sim_rig();
  rig.device.reset();
  const fs::path bare = dir / "bare_rig.yaml";
  rec::write_file_atomically(bare, sv::rig_to_yaml(rig));
  o.rig_file = bare;
  try {
    twin::simulate_session(o);
    FAIL() << "a rig without device axes was accepted";
  } catch (const std::exception& e) {
    EXPECT_NE(std::string(e.what()).find("device axes"), std::string::npos) << e.what();
  }
  EXPECT_FALSE(fs::exists(o.session_dir));  // nothing written
}

}  // namespace
