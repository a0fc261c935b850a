// The capture driver on the twin (simulated cameras and clock): a two-node plan captured into a session that validates,
// with the operator's prompts ("hang 700 g on the +u1 pulley"), guidance from the encoders, a settle wait that outlasts
// the swing (no loaded set is grabbed while the plate still moves), and the displacement shown at once against the
// twin's truth; a camera that dies stops the run cleanly and resuming completes the session; encoders that stop end
// the run with one sentence.
#include <gtest/gtest.h>

#include <filesystem>

#include "stiffscope/acquisition/capture_driver.hpp"
#include "stiffscope/analysis/hiphad.hpp"
#include "stiffscope/recordings/session.hpp"
#include "stiffscope/twin/twin_bench.hpp"

using namespace stiffscope;
using namespace stiffscope::acquisition;
using namespace stiffscope::twin;
namespace fs = std::filesystem;

namespace {

const std::string kDriverSrc = STIFFSCOPE_SOURCE_DIR;
const std::string kTwoNodePlan = kDriverSrc + "/tests/acquisition/data/plan_two_nodes.yaml";

struct Fixture {
  analysis::DeviceModel device = analysis::load_device(analysis::default_device_path());
  vision::StereoRig rig = vision::load_default_sim_rig();
  vision::Target target = vision::hiphad_four_circle_target();
  std::vector<recordings::CaptureState> steps;
  fs::path dir;
  Fixture() {
    analysis::Plan p = analysis::load_plan(kTwoNodePlan, device);
    analysis::number_captures(p);
    steps = capture_steps(p);
    dir = fs::temp_directory_path() / ("stiffscope-driver-" + std::to_string(::getpid()) + "-" +
                                       ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(dir);
  }
  ~Fixture() { fs::remove_all(dir); }
  recordings::SessionInfo info() const {
    recordings::SessionInfo i;
    i.device = analysis::default_device_path();
    i.rig = vision::default_sim_rig_path();
    i.plan = kTwoNodePlan;
    i.cameras = {"left", "right"};
    return i;
  }
};

// The driver's environment on the twin: its cameras, the simulated clock, its encoders and hands.
CaptureEnvironment twin_environment(const Fixture& f, TwinBench& bench, SimulatedClock& clock, FrameSource* cams) {
  CaptureEnvironment env;
  env.cameras = cams;
  env.clock = &clock;
  env.rig = f.rig;
  env.target = f.target;
  env.read_encoders = [&bench, &clock](double) { return bench.read_encoders(clock.now_s()); };
  env.act = [&bench](int k, double t) { bench.act(k, t); };
  return env;
}

CaptureOptions fast_options() {
  CaptureOptions o;
  o.camera.pixel_format = PixelFormat::Mono12;
  o.camera.averaging = 2;
  o.guidance_period_s = 0.1;
  return o;
}

}  // namespace

TEST(CaptureDriver, StepsOfAPlanHaveTheirReferencesFirst) {
  Fixture f;
  // Two nodes x two directions, references per node (analysis::number_captures): R L L R L L.
  ASSERT_EQ(f.steps.size(), 6u);
  EXPECT_EQ(f.steps[0].role, recordings::Role::reference);
  EXPECT_EQ(f.steps[1].reference_capture, 0);
  EXPECT_EQ(f.steps[2].reference_capture, 0);
  EXPECT_EQ(f.steps[3].role, recordings::Role::reference);
  EXPECT_EQ(f.steps[5].reference_capture, 3);
  EXPECT_EQ(f.steps[1].direction(), "+u1");
  EXPECT_EQ(load_instruction(nullptr, f.steps[1], 9.81), "hang 700 g on the +u1 pulley");
  EXPECT_EQ(load_instruction(&f.steps[1], f.steps[2], 9.81), "remove the weights (700 g) from the +u1 pulley and hang 700 g on the -u3 pulley");
  EXPECT_EQ(load_instruction(&f.steps[2], f.steps[3], 9.81), "remove the weights (700 g) from the -u3 pulley");
  recordings::CaptureState a = f.steps[1], b = a;
  a.load_level_n = 1.962;
  b.load_level_n = 4.905;
  EXPECT_EQ(load_instruction(&a, b, 9.81), "add 300 g on the +u1 pulley (500 g in all)");
  EXPECT_EQ(load_instruction(&b, a, 9.81), "remove 300 g from the +u1 pulley (leaving 200 g)");
}

TEST(CaptureDriver, ASessionOnTheTwinWithPromptsSettleAndFeedback) {
  Fixture f;
  TwinBench bench(analysis::ModelKind::Vjm, f.device, f.device.joint_set("thesis"), analysis::Effects{}, f.steps, f.rig, f.target);
  SimulatedClock clock;
  TwinCameras cams(bench.imager(), bench.device(), clock);
  CaptureEnvironment env = twin_environment(f, bench, clock, &cams);
  std::vector<std::string> prompts, lines;
  env.confirm = [&](const std::string& p) {
    prompts.push_back(p);
    return true;
  };
  int settle_frames_loaded = 0, guidance_lines = 0;
  double max_swing_at_grab = 0;
  env.on_status = [&](const CaptureStatus& s) {
    lines.push_back(s.line);
    if (s.phase == CaptureStatus::Phase::positioning) ++guidance_lines;
    if (s.phase == CaptureStatus::Phase::settling && s.state.role == recordings::Role::loaded) ++settle_frames_loaded;
    if (s.phase == CaptureStatus::Phase::grabbing) max_swing_at_grab = std::max(max_swing_at_grab, bench.device().swing_m(clock.now_s()));
  };
  recordings::SessionWriter w = recordings::SessionWriter::create(f.dir, f.info());
  const CaptureResult r = run_capture(w, f.steps, env, fast_options());
  ASSERT_TRUE(r.stopped.empty()) << r.stopped;
  EXPECT_TRUE(r.complete);
  EXPECT_EQ(r.captured, 6);
  ASSERT_NO_THROW(recordings::validate_session(f.dir));
  // The prompts: the loads in the thesis's words.
  ASSERT_GE(prompts.size(), 4u);
  EXPECT_EQ(prompts[0], "capture 2/6: hang 700 g on the +u1 pulley, then press Enter");
  // Guidance: the wrist was shown approaching, then within tolerance.
  EXPECT_GT(guidance_lines, 4);
  // The settle wait outlasted the swing: no loaded set was grabbed while the plate moved.
  EXPECT_EQ(max_swing_at_grab, 0.0);
  EXPECT_GT(settle_frames_loaded, 4 * 4) << "the swing (about 1 s at 15 frames/s) must hold each loaded capture back";
  // The displacement shown at once (the plate pose of calibration::measure_capture on the files written, at W_r along
  // u1 u2 u3), against the twin's truth.
  ASSERT_EQ(r.feedback.size(), 4u);
  for (const auto& [k, fb] : r.feedback) {
    ASSERT_TRUE(fb.ok) << fb.message;
    EXPECT_TRUE(fb.device_axes);
    const TwinState& loaded = bench.states()[static_cast<size_t>(k)];
    const TwinState& ref = bench.states()[static_cast<size_t>(f.steps[static_cast<size_t>(k)].reference_capture)];
    // W_r of the reference carried rigidly with the plate to the loaded pose (the displacement is measured at W_r)
    const Eigen::Vector3d truth = loaded.device_from_plate * (ref.device_from_plate.inverse() * ref.wrist_m) - ref.wrist_m;
    EXPECT_GT(truth.norm(), 5e-6) << "the twin moved the plate";
    for (int a = 0; a < 3; ++a)
      EXPECT_NEAR(fb.displacement_m[a], truth[a], 4 * fb.sigma_m()[a] + 0.5e-6) << "capture " << k << " axis u" << a + 1;
  }
  // The session records the encoders' counts and the cameras' settings.
  const recordings::SessionReader s = recordings::SessionReader::open(f.dir);
  EXPECT_EQ(s.captures()[1].encoder_counts.size(), 3u);
  EXPECT_EQ(s.captures()[1].cameras[0].averaged_frames, 2);
  EXPECT_EQ(s.captures()[1].cameras[0].pixel_format, "Mono12");
}

TEST(CaptureDriver, ACameraThatDiesStopsTheRunAndResumingCompletesIt) {
  Fixture f;
  TwinBench bench(analysis::ModelKind::Vjm, f.device, f.device.joint_set("thesis"), analysis::Effects{}, f.steps, f.rig, f.target);
  SimulatedClock clock;
  TwinCamerasOptions dying;
  dying.faults.dies_camera = 1;
  dying.faults.dies_at_trigger = 60;  // somewhere in the middle of the session
  CaptureEnvironment env = twin_environment(f, bench, clock, nullptr);
  int first_run = 0;
  {
    TwinCameras cams(bench.imager(), bench.device(), clock, dying);
    env.cameras = &cams;
    recordings::SessionWriter w = recordings::SessionWriter::create(f.dir, f.info());
    const CaptureResult r = run_capture(w, f.steps, env, fast_options());
    EXPECT_FALSE(r.complete);
    EXPECT_NE(r.stopped.find("camera 'right' is lost"), std::string::npos) << r.stopped;
    first_run = r.captured;
    ASSERT_GT(first_run, 0);
    ASSERT_LT(first_run, 6);
  }
  ASSERT_NO_THROW(recordings::validate_session(f.dir));
  EXPECT_EQ(static_cast<int>(recordings::SessionReader::open(f.dir).captures().size()), first_run);
  TwinCameras cams(bench.imager(), bench.device(), clock);
  env.cameras = &cams;
  recordings::ResumeReport rep;
  recordings::SessionWriter w = recordings::SessionWriter::resume(f.dir, f.info(), &rep);
  EXPECT_EQ(rep.complete_captures, first_run);
  const CaptureResult r = run_capture(w, f.steps, env, fast_options());
  ASSERT_TRUE(r.stopped.empty()) << r.stopped;
  EXPECT_EQ(r.first, first_run);
  EXPECT_TRUE(r.complete);
  ASSERT_NO_THROW(recordings::validate_session(f.dir));
}

TEST(CaptureDriver, EncodersThatStopEndTheRunWithOneSentence) {
  Fixture f;
  TwinBench bench(analysis::ModelKind::Vjm, f.device, f.device.joint_set("thesis"), analysis::Effects{}, f.steps, f.rig, f.target);
  SimulatedClock clock;
  TwinCameras cams(bench.imager(), bench.device(), clock);
  CaptureEnvironment env = twin_environment(f, bench, clock, &cams);
  bench.stop_encoders_after(2);  // the two readings that find the wrist at the first node; the third (the capture's counts) fails
  recordings::SessionWriter w = recordings::SessionWriter::create(f.dir, f.info());
  const CaptureResult r = run_capture(w, f.steps, env, fast_options());
  EXPECT_EQ(r.captured, 0);
  EXPECT_EQ(r.stopped, "the encoders stopped: encoder source simulated has stopped after 2 readings.");
  ASSERT_NO_THROW(recordings::SessionReader::open(f.dir));
}
