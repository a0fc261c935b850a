// The frame-source interface with the simulated pair behind it: images rendered through the rig's camera models at
// the plate's pose (checked against the projection of vision/rig.hpp and the detector), pixel formats, exposure and
// gain, averaging (noise falls as 1/sqrt(N)), incomplete frames dropped and counted, a camera that dies, and a small
// session written through the session writer and read back validated.
#include <gtest/gtest.h>

#include <chrono>
#include <cmath>

#include "stiffscope/acquisition/frame_source.hpp"
#include "stiffscope/recordings/session.hpp"
#include "stiffscope/twin/sim_stereo.hpp"
#include "stiffscope/vision/detector.hpp"

using namespace stiffscope;
using namespace stiffscope::acquisition;
using namespace stiffscope::twin;
namespace fs = std::filesystem;

namespace {

const vision::StereoRig& rig() {
  static const vision::StereoRig r = vision::load_default_sim_rig();
  return r;
}

vision::Target target() { return vision::load_target(std::string(STIFFSCOPE_SOURCE_DIR) + "/config/four_circle.yaml"); }

// The plate where the rig file mounts it, with the wrist point W_r at `wrist_mm` (device frame).
vision::Rigid3 plate_at(const Eigen::Vector3d& wrist_mm) { return vision::device_from_plate(*rig().plate, wrist_mm * 1e-3); }

// The noise of an image against the noise-free render of the same scene, over the whole image (DN, RMS).
double noise_rms(const cv::Mat& img, const cv::Mat& clean) {
  cv::Mat a, b;
  img.convertTo(a, CV_64F);
  clean.convertTo(b, CV_64F);
  return cv::norm(a, b, cv::NORM_L2) / std::sqrt(static_cast<double>(a.total()));
}

}  // namespace

TEST(FrameSource, RendersThePlateThroughTheRigsCameras) {
  SimStereoSource src(rig(), target());
  ASSERT_EQ(src.camera_count(), 2);
  EXPECT_EQ(src.camera_name(0), "left");
  const vision::Rigid3 at_home = plate_at({220, 220, 220});
  src.set_plate(at_home);
  const uint64_t id = src.trigger();
  src.set_plate(plate_at({250, 220, 220}));  // moved after the trigger: the trigger's frames show it at home
  for (int k = 0; k < 2; ++k) {
    const Frame f = src.grab(k, id, 1.0);
    ASSERT_EQ(f.status, FrameStatus::ok) << f.message;
    EXPECT_EQ(f.trigger_id, id);
    EXPECT_EQ(f.image.type(), CV_16U);  // Mono12 by default
    EXPECT_EQ(f.full_scale_dn, 4095);
    // The circles' centres: the rig's own projection of the plate's circles (an independent path through
    // rig_from_device and cam_from_rig) against what the detector finds in the rendered image.
    const vision::Detection d = vision::detect_target(f.image, target());
    ASSERT_TRUE(d.ok) << d.error;
    for (const vision::TargetCircle& c : target().circles) {
      const Eigen::Vector3d p_rig = rig().device->device_from_rig.inverse() * (at_home * Eigen::Vector3d(c.center_m.x(), c.center_m.y(), 0));
      const Eigen::Vector2d uv = vision::project_in_rig(rig(), k, p_rig);
      // The detector finds the ellipse centre, which perspective moves off the centre's projection by ~0.05 px.
      EXPECT_LT((d.circles[c.id].fit.ellipse.center_px - uv).norm(), 0.1) << "camera " << k << " circle " << c.id;
    }
  }
}

TEST(FrameSource, PixelFormatsExposureAndGain) {
  SimStereoOptions o;
  o.render.noise = false;
  SimStereoSource src(rig(), target(), o);
  src.set_plate(plate_at({220, 220, 220}));
  auto level = [&](const CameraConfig& c) {
    src.configure_all(c);
    const std::vector<Frame> set = grab_set(src);
    // The brightest part of the image: the white plate near the centre.
    double lo, hi;
    cv::minMaxLoc(set[0].image, &lo, &hi);
    return std::make_pair(set[0], hi);
  };
  CameraConfig c;
  c.pixel_format = PixelFormat::Mono8;
  c.exposure_s = 0.005;
  const auto [f8, w8] = level(c);
  EXPECT_EQ(f8.image.type(), CV_8U);
  EXPECT_EQ(f8.full_scale_dn, 255);
  c.pixel_format = PixelFormat::Mono16;
  const auto [f16, w16] = level(c);
  EXPECT_EQ(f16.image.type(), CV_16U);
  EXPECT_NEAR(w16 / w8, 65535.0 / 255, 0.01 * 65535 / 255);
  c.pixel_format = PixelFormat::Mono12;
  const auto [f12a, w12a] = level(c);
  c.exposure_s = 0.010;  // twice the exposure: twice the signal
  const auto [f12b, w12b] = level(c);
  EXPECT_NEAR(w12b / w12a, 2.0, 0.01);
  c.exposure_s = 0.005, c.gain_db = 20 * std::log10(2.0);  // +6.02 dB: twice the signal too
  const auto [f12c, w12c] = level(c);
  EXPECT_NEAR(w12c / w12a, 2.0, 0.01);
  EXPECT_LE(w12b, 4095);
}

TEST(FrameSource, RefusesSettingsTheCameraCannotTake) {
  SimStereoSource src(rig(), target());
  CameraConfig c;
  c.pixel_format = PixelFormat::Mono12Packed;
  try {
    src.configure(1, c);
    FAIL();
  } catch (const AcquisitionError& e) {
    EXPECT_EQ(e.kind(), AcquisitionError::Kind::config);
    EXPECT_EQ(e.camera(), 1);
    EXPECT_NE(std::string(e.what()).find("camera 'right' does not offer pixel format Mono12Packed"), std::string::npos) << e.what();
  }
  c = CameraConfig{};
  c.exposure_s = 0;
  try {
    src.configure(0, c);
    FAIL();
  } catch (const AcquisitionError& e) {
    EXPECT_NE(std::string(e.what()).find("camera 'left': exposure_s"), std::string::npos) << e.what();
  }
  EXPECT_EQ(src.config(0).exposure_s, CameraConfig{}.exposure_s);  // unchanged
  EXPECT_TRUE(parse_pixel_format("Mono12Packed") == PixelFormat::Mono12Packed);
  EXPECT_FALSE(parse_pixel_format("RGB8"));
  // A rig without device axes cannot be simulated.
  vision::StereoRig no_axes = rig();
  no_axes.device.reset();
  EXPECT_THROW(SimStereoSource(no_axes, target()), std::invalid_argument);
}

TEST(FrameSource, AveragingCutsTheNoiseBySqrtN) {
  SimStereoOptions o;
  o.render.read_noise_dn8 = 4;
  SimStereoSource src(rig(), target(), o);
  SimStereoOptions quiet = o;
  quiet.render.noise = false;
  SimStereoSource clean(rig(), target(), quiet);
  src.set_plate(plate_at({220, 220, 220}));
  clean.set_plate(plate_at({220, 220, 220}));
  const cv::Mat truth = grab_set(clean)[1].image;
  const std::vector<Frame> one = grab_set(src);
  CameraConfig c;
  c.averaging = 4;
  src.configure_all(c);
  const std::vector<Frame> four = grab_set(src);
  EXPECT_EQ(one[1].averaged_frames, 1);
  EXPECT_EQ(four[1].averaged_frames, 4);
  EXPECT_EQ(four[1].frame_id - one[1].frame_id, 4);  // four frames taken
  const double s1 = noise_rms(one[1].image, truth), s4 = noise_rms(four[1].image, truth);
  // Read noise 4 DN8 = 64 DN12; averaging 4 frames halves it (quantisation adds 1/12 DN^2, negligible).
  EXPECT_NEAR(s1, 4 * 4095.0 / 255, 0.03 * 4 * 4095.0 / 255);
  EXPECT_NEAR(s1 / s4, 2.0, 0.05);
}

TEST(FrameSource, IncompleteFramesAreDroppedAndCounted) {
  SimStereoOptions o;
  o.faults.incomplete_probability = 0.3;
  o.seed = 11;
  SimStereoSource src(rig(), target(), o);
  src.set_plate(plate_at({220, 220, 220}));
  int64_t dropped = 0;
  for (int i = 0; i < 4; ++i) {
    const std::vector<Frame> set = grab_set(src);
    for (const Frame& f : set) {
      EXPECT_EQ(f.status, FrameStatus::ok);
      EXPECT_EQ(f.stream.missing_packets, 0);  // only complete frames are kept
      EXPECT_FALSE(f.image.empty());
      EXPECT_EQ(f.stream.frames_dropped, set[0].stream.frames_dropped);
    }
    dropped += set[0].stream.frames_dropped;
  }
  // Every dropped set held one or two of the injected incomplete frames.
  EXPECT_GT(dropped, 0);
  EXPECT_GE(src.incomplete_injected(), dropped);
  EXPECT_LE(src.incomplete_injected(), 2 * dropped);
  // A stream that never delivers a complete set gives up after max_dropped, with one sentence.
  SimStereoOptions broken = o;
  broken.faults.incomplete_probability = 1;
  SimStereoSource bad(rig(), target(), broken);
  try {
    grab_set(bad, {.timeout_s = 1, .max_dropped = 5});
    FAIL();
  } catch (const AcquisitionError& e) {
    EXPECT_EQ(e.kind(), AcquisitionError::Kind::incomplete);
    EXPECT_NE(std::string(e.what()).find("6 sets of frames in a row were incomplete"), std::string::npos) << e.what();
  }
}

TEST(FrameSource, ACameraThatDiesEndsTheGrabAtOnce) {
  SimStereoOptions o;
  o.faults.dies_camera = 1;
  o.faults.dies_at_trigger = 3;
  SimStereoSource src(rig(), target(), o);
  src.set_plate(plate_at({220, 220, 220}));
  grab_set(src);
  grab_set(src);
  const auto t0 = std::chrono::steady_clock::now();
  try {
    grab_set(src, {.timeout_s = 5});
    FAIL();
  } catch (const AcquisitionError& e) {
    EXPECT_EQ(e.kind(), AcquisitionError::Kind::lost);
    EXPECT_EQ(e.camera(), 1);
    EXPECT_NE(std::string(e.what()).find("camera 'right' is lost"), std::string::npos) << e.what();
  }
  EXPECT_LT(std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count(), 5.0);
}

TEST(FrameSource, SessionOfSimulatedStereoFrames) {
  const fs::path root = fs::temp_directory_path() / ("stiffscope_sim_session_" + std::to_string(::getpid()));
  fs::remove_all(root);
  fs::create_directories(root);
  recordings::SessionInfo info;
  info.device = std::string(STIFFSCOPE_SOURCE_DIR) + "/config/hiphad.yaml";
  info.rig = vision::default_sim_rig_path();
  info.plan = std::string(STIFFSCOPE_SOURCE_DIR) + "/config/plans/thesis.yaml";
  info.cameras = {rig().cameras[0].name, rig().cameras[1].name};
  recordings::SessionWriter w = recordings::SessionWriter::create(root / "s", info);
  SimStereoOptions o;
  o.faults.incomplete_probability = 0.2;
  SimStereoSource src(rig(), target(), o);
  CameraConfig cfg;
  cfg.averaging = 2;
  src.configure_all(cfg);
  std::vector<std::vector<Frame>> taken;
  // Two nodes, each an unloaded reference and a loaded capture (+u1, the plate moved 0.1 mm along u1).
  for (int node = 0; node < 2; ++node) {
    const Eigen::Vector3d wrist(200 + 40 * node, 220, 220);
    for (int loaded = 0; loaded < 2; ++loaded) {
      src.set_plate(plate_at(wrist + Eigen::Vector3d(0.1 * loaded, 0, 0)));
      taken.push_back(grab_set(src));
      recordings::Capture c;
      c.role = loaded ? recordings::Role::loaded : recordings::Role::reference;
      c.reference_capture = loaded ? w.next_index() - 1 : -1;
      c.node_mm = {wrist.x(), wrist.y(), wrist.z()};
      c.load_axis = 1, c.load_sign = 1, c.load_level_n = loaded ? 6.867 : 0;
      c.time_s = taken.back()[0].timestamp_ns * 1e-9;
      for (const Frame& f : taken.back()) c.cameras.push_back(camera_shot(f, src.config(f.camera)));
      w.append(c);
    }
  }
  const recordings::SessionReader r = recordings::SessionReader::open(root / "s", recordings::Check::images);
  ASSERT_EQ(r.captures().size(), 4u);
  EXPECT_EQ(r.manifest().cameras, (std::vector<std::string>{"left", "right"}));
  r.check_same_input("rig", vision::default_sim_rig_path());
  int64_t dropped = 0;
  for (int i = 0; i < 4; ++i)
    for (int k = 0; k < 2; ++k) {
      const recordings::CameraRecord& cam = r.captures()[i].cameras[k];
      EXPECT_EQ(cv::norm(r.image(i, k), taken[i][k].image, cv::NORM_INF), 0) << "capture " << i << " camera " << k;
      EXPECT_EQ(cam.pixel_format, "Mono12");
      EXPECT_EQ(cam.full_scale_dn, 4095);
      EXPECT_EQ(cam.averaged_frames, 2);
      EXPECT_EQ(cam.frame_id, taken[i][k].frame_id);
      EXPECT_EQ(cam.stream.frames_dropped, taken[i][k].stream.frames_dropped);
      dropped += k == 0 ? cam.stream.frames_dropped : 0;
    }
  EXPECT_GE(src.incomplete_injected(), dropped);
  EXPECT_EQ(r.captures()[3].reference_capture, 2);
  EXPECT_EQ(r.captures()[3].direction(), "+u1");
  fs::remove_all(root);
}
