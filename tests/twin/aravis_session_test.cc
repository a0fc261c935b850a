// The real Aravis code path without hardware: the twin's 27-node session captured through two fake GigE cameras
// (Aravis's own, in this process, each in its own network namespace on 127.0.0.1) whose frames are the twin's rendered
// plate as it moves and swings in real time, and the same session through the simulated backend; both sessions,
// reprocessed from their recorded images by `process` (processing::process_session), give the same displacements
// within noise and the twin's within noise. And
// with 5 % of the stream packets lost (the fake camera never resends), every incomplete frame is rejected and grabbed
// again, the counts are in the session, and the session is complete and correct.
#include <gtest/gtest.h>

#include "acquisition/gige_fixture.hpp"
#include "stiffscope/acquisition/aravis_source.hpp"
#include "stiffscope/acquisition/capture_driver.hpp"
#include "stiffscope/analysis/hiphad.hpp"
#include "stiffscope/processing/process.hpp"
#include "stiffscope/recordings/session.hpp"
#include "stiffscope/twin/twin_bench.hpp"

using namespace stiffscope;
using namespace stiffscope::acquisition;
using namespace stiffscope::twin;
namespace fs = std::filesystem;
using WallClock = std::chrono::steady_clock;

namespace {

const std::string kSessionSrc = STIFFSCOPE_SOURCE_DIR;

struct Bench {
  analysis::DeviceModel device = analysis::load_device(analysis::default_device_path());
  vision::StereoRig rig = vision::load_default_sim_rig();
  vision::Target target = vision::hiphad_four_circle_target();
  std::string plan_file;
  std::vector<recordings::CaptureState> steps;
  explicit Bench(const std::string& plan) : plan_file(kSessionSrc + "/tests/acquisition/data/" + plan) {
    analysis::Plan p = analysis::load_plan(plan_file, device);
    analysis::number_captures(p);
    steps = capture_steps(p);
  }
  recordings::SessionInfo info() const {
    recordings::SessionInfo i;
    i.device = analysis::default_device_path();
    i.rig = vision::default_sim_rig_path();
    i.plan = plan_file;
    i.cameras = {"left", "right"};
    return i;
  }
};

// Quicker hands than an operator's (real time is spent here): the wrist reaches a node in 0.2 s, a swing dies in 0.4 s.
TwinBenchOptions quick_twin() {
  TwinBenchOptions o;
  o.motion.approach_s = 0.2;
  o.motion.swing_decay_s = 0.05;
  return o;
}

struct TempDir {
  fs::path dir;
  explicit TempDir(const std::string& n) : dir(fs::temp_directory_path() / ("stiffscope-gige-" + n + "-" + std::to_string(::getpid()))) { fs::remove_all(dir); }
  ~TempDir() { fs::remove_all(dir); }
};

// What `process` measures of one loaded capture: W_r's displacement along u1 u2 u3 and its standard deviation from
// the images alone (the rig's calibration is the same for every session here, and the true one).
struct Reprocessed {
  bool ok = false;
  std::string why;
  Eigen::Vector3d displacement_m = Eigen::Vector3d::Zero(), sigma_m = Eigen::Vector3d::Zero();
};

// The session reprocessed from its recorded images, as `stiffscope process` does (processing::process_session, with
// the rig the session recorded): every loaded capture.
std::map<int, Reprocessed> reprocess(const fs::path& dir, const Bench& b) {
  processing::ProcessOptions po;
  po.threads = 2;
  const processing::ProcessResult pr = processing::process_session(dir, vision::default_sim_rig_path(), b.target, po);
  EXPECT_TRUE(pr.rig_as_recorded);
  std::map<int, Reprocessed> out;
  for (const processing::MeasuredDisplacement& m : pr.measured) {
    Reprocessed& r = out[m.capture];
    r.ok = m.usable();
    for (const auto& f : m.flags) r.why += f.message + " ";
    if (!r.ok) continue;
    const calibration::Displacement& w = *m.displacement->wrist;
    r.displacement_m = w.translation_m;
    r.sigma_m = w.covariance_pixels.diagonal().head<3>().cwiseSqrt();
  }
  return out;
}

struct GigERun {
  CaptureResult result;
  std::vector<TwinState> truth;
  StreamTotals totals[2];
};

// The session through Aravis: fake cameras serving the twin in real time.
GigERun capture_through_aravis(const Bench& b, const test::GigENamespaces& ns, const fs::path& dir, double lost_ratio, int packet_size,
                               const CaptureOptions& opt, const AravisOptions& aravis = {}) {
  TwinBench bench(analysis::ModelKind::Vjm, b.device, b.device.joint_set("thesis"), analysis::Effects{}, b.steps, b.rig, b.target, quick_twin());
  SteadyClock clock;
  std::vector<std::unique_ptr<FakeGigECamera>> fakes;
  std::vector<GigECamera> specs;
  for (int k = 0; k < 2; ++k) {
    FakeGigEOptions o;
    o.netns = ns[static_cast<size_t>(k)];
    o.serial = k ? "TWIN-R" : "TWIN-L";
    o.lost_packet_ratio = lost_ratio;
    fakes.push_back(std::make_unique<FakeGigECamera>(o, bench.fake_fill(k, clock, 99)));
    GigECamera g;
    g.name = b.rig.cameras[static_cast<size_t>(k)].name;
    g.serial = o.serial;
    g.netns = o.netns;
    g.width_px = 1600;
    g.height_px = 1200;
    specs.push_back(g);
  }
  AravisSource cams(specs, aravis);
  CaptureEnvironment env;
  env.cameras = &cams;
  env.clock = &clock;
  env.rig = b.rig;
  env.target = b.target;
  env.read_encoders = [&](double) { return bench.read_encoders(clock.now_s()); };
  env.act = [&](int k, double t) { bench.act(k, t); };
  recordings::SessionWriter w = recordings::SessionWriter::create(dir, b.info());
  CaptureOptions o = opt;
  o.camera.packet_size_bytes = packet_size;
  GigERun run;
  run.result = run_capture(w, b.steps, env, o);
  run.truth = bench.states();
  run.totals[0] = cams.totals(0);
  run.totals[1] = cams.totals(1);
  return run;
}

// The twin's true motion of the wrist point W_r (the point the displacement is measured at): W_r of the reference,
// carried rigidly with the plate to the loaded capture's pose.
Eigen::Vector3d wrist_motion(const Bench& b, const std::vector<TwinState>& truth, int k) {
  const TwinState& loaded = truth[static_cast<size_t>(k)];
  const TwinState& ref = truth[static_cast<size_t>(b.steps[static_cast<size_t>(k)].reference_capture)];
  return loaded.device_from_plate * (ref.device_from_plate.inverse() * ref.wrist_m) - ref.wrist_m;
}

}  // namespace

TEST(AravisSession, TheTwinsFullGridThroughFakeGigECamerasMatchesTheSimulatedBackend) {
  test::GigENamespaces ns;
  ASSERT_TRUE(ns.ok()) << ns.error();
  Bench b("plan_grid_u3.yaml");
  ASSERT_EQ(b.steps.size(), 54u);
  CaptureOptions opt;
  opt.camera.pixel_format = PixelFormat::Mono8;
  opt.camera.averaging = 2;
  TempDir gige("grid"), sim("grid-sim");
  const auto t0 = WallClock::now();
  const GigERun g = capture_through_aravis(b, ns, gige.dir, 0, 8000, opt);
  const double gige_s = std::chrono::duration<double>(WallClock::now() - t0).count();
  ASSERT_TRUE(g.result.stopped.empty()) << g.result.stopped;
  ASSERT_TRUE(g.result.complete);
  // The same session through the simulated backend (the twin's own frame source, simulated clock).
  {
    TwinBench bench(analysis::ModelKind::Vjm, b.device, b.device.joint_set("thesis"), analysis::Effects{}, b.steps, b.rig, b.target, quick_twin());
    SimulatedClock clock;
    TwinCameras cams(bench.imager(), bench.device(), clock);
    CaptureEnvironment env;
    env.cameras = &cams;
    env.clock = &clock;
    env.rig = b.rig;
    env.target = b.target;
    env.read_encoders = [&](double) { return bench.read_encoders(clock.now_s()); };
    env.act = [&](int k, double t) { bench.act(k, t); };
    recordings::SessionWriter w = recordings::SessionWriter::create(sim.dir, b.info());
    const CaptureResult r = run_capture(w, b.steps, env, opt);
    ASSERT_TRUE(r.complete) << r.stopped;
  }
  // The GigE session records what the cameras said.
  const recordings::SessionReader gr = recordings::SessionReader::open(gige.dir);
  EXPECT_EQ(gr.captures()[0].cameras[0].pixel_format, "Mono8");
  EXPECT_EQ(gr.captures()[0].cameras[0].averaged_frames, 2);
  EXPECT_GT(gr.captures()[0].cameras[0].timestamp_ns, 0);
  EXPECT_GE(gr.captures()[0].cameras[1].frame_id, 0);
  // Reprocessed from the recorded images: the same displacements within noise, and the twin's.
  const auto dg = reprocess(gige.dir, b), ds = reprocess(sim.dir, b);
  ASSERT_EQ(dg.size(), 27u);
  ASSERT_EQ(ds.size(), 27u);
  double max_z = 0, rms_um = 0;
  for (const auto& [k, fg] : dg) {
    const Reprocessed& fs = ds.at(k);
    ASSERT_TRUE(fg.ok) << "capture " << k << ": " << fg.why;
    ASSERT_TRUE(fs.ok) << "capture " << k << ": " << fs.why;
    const Eigen::Vector3d truth = wrist_motion(b, g.truth, k);
    for (int a = 0; a < 3; ++a) {
      const double sg = fg.sigma_m[a], ss = fs.sigma_m[a];
      const double z = std::abs(fg.displacement_m[a] - fs.displacement_m[a]) / std::sqrt(sg * sg + ss * ss);
      max_z = std::max(max_z, z);
      EXPECT_LT(z, 5.0) << "capture " << k << " u" << a + 1 << ": GigE " << fg.displacement_m[a] * 1e6 << " um, sim " << fs.displacement_m[a] * 1e6 << " um";
      EXPECT_NEAR(fg.displacement_m[a], truth[a], 5 * sg + 0.3e-6) << "capture " << k << " u" << a + 1;
      rms_um += std::pow((fg.displacement_m[a] - fs.displacement_m[a]) * 1e6, 2);
    }
  }
  rms_um = std::sqrt(rms_um / (27 * 3));
  std::printf("[ numbers  ] 54 captures through Aravis in %.1f s; GigE vs simulated backend: RMS %.2f um, max |z| %.2f; %lld + %lld frames\n", gige_s,
              rms_um, max_z, static_cast<long long>(g.totals[0].frames), static_cast<long long>(g.totals[1].frames));
}

TEST(AravisSession, FivePercentPacketLossDropsEveryIncompleteFrameAndTheSessionIsCorrect) {
  test::GigENamespaces ns;
  ASSERT_TRUE(ns.ok()) << ns.error();
  Bench b("plan_kill.yaml");
  CaptureOptions opt;
  opt.camera.pixel_format = PixelFormat::Mono8;
  opt.camera.averaging = 1;
  opt.grab.max_dropped = 400;
  opt.grab.timeout_s = 1.0;
  opt.settle.still_frames = 2;
  TempDir dir("loss");
  // 65000-byte packets on loopback: 31 per 1600 x 1200 frame, so a frame is whole with probability 0.95^32 = 0.19 and
  // a pair with 0.036: about 28 triggers per whole pair. On loopback nothing late is still coming, so a frame with
  // missing packets is given up after 20 ms instead of Aravis's 100 ms.
  AravisOptions aravis;
  aravis.frame_retention_s = 0.02;
  const GigERun g = capture_through_aravis(b, ns, dir.dir, 0.05, 65000, opt, aravis);
  ASSERT_TRUE(g.result.stopped.empty()) << g.result.stopped;
  ASSERT_TRUE(g.result.complete);
  ASSERT_NO_THROW(recordings::validate_session(dir.dir));
  // Dropped and grabbed again, counted in the session; the kept frames are whole.
  const recordings::SessionReader r = recordings::SessionReader::open(dir.dir);
  int64_t recorded_drops = 0;
  for (const auto& c : r.captures())
    for (const auto& cam : c.cameras) {
      EXPECT_EQ(cam.stream.missing_packets, 0) << "capture " << c.index << ": an incomplete frame was kept";
      recorded_drops += cam.stream.frames_dropped;
    }
  EXPECT_GT(recorded_drops, 0);
  EXPECT_GT(g.result.frames_dropped, 20);
  EXPECT_GT(g.totals[0].incomplete + g.totals[1].incomplete, 20);
  // Correct: the displacements from the recorded images are the twin's.
  const auto d = reprocess(dir.dir, b);
  ASSERT_EQ(d.size(), 2u);
  for (const auto& [k, f] : d) {
    ASSERT_TRUE(f.ok) << f.why;
    const Eigen::Vector3d truth = wrist_motion(b, g.truth, k);
    for (int a = 0; a < 3; ++a) EXPECT_NEAR(f.displacement_m[a], truth[a], 5 * f.sigma_m[a] + 0.3e-6) << "capture " << k << " u" << a + 1;
  }
  std::printf("[ numbers  ] 5 %% packet loss: %lld sets dropped in the run (%lld recorded with the captures), %lld + %lld incomplete frames of %lld + %lld\n",
              static_cast<long long>(g.result.frames_dropped), static_cast<long long>(recorded_drops), static_cast<long long>(g.totals[0].incomplete),
              static_cast<long long>(g.totals[1].incomplete), static_cast<long long>(g.totals[0].frames), static_cast<long long>(g.totals[1].frames));
}
