// The Aravis backend against Aravis's own fake GigE Vision cameras, in this process, each in its own network namespace
// on 127.0.0.1: images arrive as the cameras drew them, sets are paired by trigger (both cameras' frames of a set were
// drawn for the same trigger), Mono8 and Mono16, a pixel format the camera lacks, an exposure out of its range, a camera
// that does not answer, a serial that does not match, lost packets (incomplete frames dropped, counted and grabbed
// again), and a camera that dies (reported lost, no call blocking).
#include <gtest/gtest.h>

#include <atomic>
#include <cmath>
#include <functional>
#include <chrono>
#include <thread>

#include "gige_fixture.hpp"
#include "stiffscope/acquisition/aravis_source.hpp"
#include "stiffscope/acquisition/fake_gige.hpp"

using namespace stiffscope;
using namespace stiffscope::acquisition;
using SourceClock = std::chrono::steady_clock;

namespace {

double since_start(SourceClock::time_point t) { return std::chrono::duration<double>(SourceClock::now() - t).count(); }

// A test pattern that tells the frame: pixel (x, y) = (x + 3 y + 11 n + 50 camera) mod 251, and the first row's first
// four pixels hold the frame's index n (base 256; Mono16: in the low bytes... stored as values).
void draw(cv::Mat& img, uint64_t n, int camera) {
  for (int y = 0; y < img.rows; ++y)
    for (int x = 0; x < img.cols; ++x) {
      const int v = static_cast<int>((x + 3 * y + 11 * n + 50 * camera) % 251);
      if (img.depth() == CV_8U)
        img.at<uint8_t>(y, x) = static_cast<uint8_t>(v);
      else
        img.at<uint16_t>(y, x) = static_cast<uint16_t>(v * 257);
    }
  for (int i = 0; i < 4; ++i) {
    const int byte = static_cast<int>((n >> (8 * i)) & 0xFF);
    if (img.depth() == CV_8U)
      img.at<uint8_t>(0, i) = static_cast<uint8_t>(byte);
    else
      img.at<uint16_t>(0, i) = static_cast<uint16_t>(byte);
  }
}

uint64_t index_of(const cv::Mat& img) {
  uint64_t n = 0;
  for (int i = 0; i < 4; ++i) n |= static_cast<uint64_t>(img.depth() == CV_8U ? img.at<uint8_t>(0, i) : img.at<uint16_t>(0, i)) << (8 * i);
  return n;
}

// The frame is exactly what draw() made for its index.
bool is_drawn(const cv::Mat& img, int camera) {
  cv::Mat want(img.size(), img.type());
  draw(want, index_of(img), camera);
  return cv::norm(img, want, cv::NORM_INF) == 0;
}

std::vector<GigECamera> specs(const test::GigENamespaces& ns, int w, int h) {
  std::vector<GigECamera> c(2);
  for (int k = 0; k < 2; ++k) {
    c[k].name = k ? "right" : "left";
    c[k].ip = "127.0.0.1";
    c[k].serial = k ? "FAKE-R" : "FAKE-L";
    c[k].width_px = w;
    c[k].height_px = h;
    c[k].netns = ns[static_cast<size_t>(k)];
  }
  return c;
}

std::unique_ptr<FakeGigECamera> fake(const test::GigENamespaces& ns, int k, double lost = 0) {
  FakeGigEOptions o;
  o.netns = ns[static_cast<size_t>(k)];
  o.serial = k ? "FAKE-R" : "FAKE-L";
  o.lost_packet_ratio = lost;
  return std::make_unique<FakeGigECamera>(o, [k](cv::Mat& img, const FakeFrameRequest& r) { draw(img, r.frame_index, k); });
}

}  // namespace

// Options check themselves: each unusable value is a phrase naming it, and the source refuses them before it opens a
// camera (no camera is running here, so any attempt to open one would fail with another message).
TEST(AravisSource, OptionsCheckThemselves) {
  EXPECT_EQ(AravisOptions{}.check(), "");
  struct Row {
    std::function<void(AravisOptions&)> set;
    std::string names;
  };
  const std::vector<Row> rows = {
      {[](AravisOptions& o) { o.buffers = 3; }, "buffers"},
      {[](AravisOptions& o) { o.sync_tolerance_s = 0; }, "sync_tolerance_s"},
      {[](AravisOptions& o) { o.sync_tolerance_s = std::nan(""); }, "sync_tolerance_s"},
      {[](AravisOptions& o) { o.max_command_failures = 0; }, "max_command_failures"},
      {[](AravisOptions& o) { o.frame_retention_s = -0.1; }, "frame_retention_s"},
      {[](AravisOptions& o) { o.frame_retention_s = 0.0001; }, "frame_retention_s"},
      {[](AravisOptions& o) { o.frame_retention_s = std::nan(""); }, "frame_retention_s"},
      {[](AravisOptions& o) {
         o.trigger = TriggerMode::hardware;
         o.trigger_line.clear();
       },
       "trigger_line"},
  };
  for (const Row& r : rows) {
    AravisOptions o;
    r.set(o);
    EXPECT_NE(o.check().find(r.names), std::string::npos) << o.check();
    GigECamera g;
    g.name = "left";
    g.ip = "127.0.0.1";
    try {
      AravisSource src({g}, o);
      ADD_FAILURE() << r.names << ": accepted";
    } catch (const AcquisitionError& e) {
      EXPECT_EQ(e.kind(), AcquisitionError::Kind::config);
      EXPECT_NE(std::string(e.what()).find("Aravis options: " + o.check()), std::string::npos) << e.what();
    }
  }
}

TEST(AravisSource, PairsFramesByTriggerAndDeliversThemAsDrawn) {
  test::GigENamespaces ns;
  ASSERT_TRUE(ns.ok()) << ns.error();
  auto l = fake(ns, 0), r = fake(ns, 1);
  AravisSource src(specs(ns, 640, 480));
  ASSERT_EQ(src.camera_count(), 2);
  EXPECT_EQ(src.camera_name(1), "right");
  CameraConfig c;
  c.pixel_format = PixelFormat::Mono8;
  c.exposure_s = 0.005;
  src.configure_all(c);
  EXPECT_NEAR(src.config(0).exposure_s, 0.005, 1e-6);
  for (int i = 0; i < 12; ++i) {
    const std::vector<Frame> set = grab_set(src);
    ASSERT_EQ(set.size(), 2u);
    for (int k = 0; k < 2; ++k) {
      ASSERT_EQ(set[k].status, FrameStatus::ok);
      ASSERT_EQ(set[k].image.type(), CV_8U);
      ASSERT_EQ(set[k].image.cols, 640);
      EXPECT_TRUE(is_drawn(set[k].image, k)) << "camera " << k << " set " << i;
      EXPECT_EQ(set[k].stream.frames_dropped, 0);
      EXPECT_GT(set[k].timestamp_ns, 0);
    }
    // Both frames of the set were drawn for the same trigger: the cameras drew the same number of frames before.
    EXPECT_EQ(index_of(set[0].image), index_of(set[1].image)) << "set " << i;
    EXPECT_EQ(set[0].trigger_id, set[1].trigger_id);
  }
  EXPECT_EQ(src.totals(0).incomplete, 0);
  EXPECT_EQ(src.totals(0).unmatched, 0);
}

TEST(AravisSource, Mono16AndAveraging) {
  test::GigENamespaces ns;
  ASSERT_TRUE(ns.ok()) << ns.error();
  // Frames alternate between two images: base and base + 1000 (odd frames), base = 100 x ((x + 3 y) mod 251); so the
  // mean of any 4 consecutive frames is base + 500, exactly.
  auto alternate = [](cv::Mat& img, const FakeFrameRequest& q) {
    for (int y = 0; y < img.rows; ++y)
      for (int x = 0; x < img.cols; ++x) img.at<uint16_t>(y, x) = static_cast<uint16_t>(100 * ((x + 3 * y) % 251) + 1000 * (q.frame_index % 2));
  };
  std::vector<std::unique_ptr<FakeGigECamera>> cams;
  for (int k = 0; k < 2; ++k) {
    FakeGigEOptions o;
    o.netns = ns[static_cast<size_t>(k)];
    o.serial = k ? "FAKE-R" : "FAKE-L";
    cams.push_back(std::make_unique<FakeGigECamera>(o, alternate));
  }
  AravisSource src(specs(ns, 320, 240));
  CameraConfig c;
  c.pixel_format = PixelFormat::Mono16;
  src.configure_all(c);
  const std::vector<Frame> one = grab_set(src);
  ASSERT_EQ(one[0].image.type(), CV_16U);
  EXPECT_EQ(one[0].full_scale_dn, 65535);
  EXPECT_EQ(one[0].image.at<uint16_t>(2, 7) % 1000, 100 * 13 % 1000);
  c.averaging = 4;
  src.configure_all(c);
  const std::vector<Frame> set = grab_set(src);
  for (int k = 0; k < 2; ++k) {
    ASSERT_EQ(set[k].averaged_frames, 4);
    cv::Mat want(240, 320, CV_16U);
    for (int y = 0; y < 240; ++y)
      for (int x = 0; x < 320; ++x) want.at<uint16_t>(y, x) = static_cast<uint16_t>(100 * ((x + 3 * y) % 251) + 500);
    EXPECT_EQ(cv::norm(set[k].image, want, cv::NORM_INF), 0) << "camera " << k << ": not the mean of four consecutive frames";
  }
}

TEST(AravisSource, RefusesWhatTheCameraLacks) {
  test::GigENamespaces ns;
  ASSERT_TRUE(ns.ok()) << ns.error();
  auto l = fake(ns, 0), r = fake(ns, 1);
  AravisSource src(specs(ns, 320, 240));
  CameraConfig c;
  c.pixel_format = PixelFormat::Mono12Packed;
  try {
    src.configure(1, c);
    FAIL() << "Mono12Packed was taken by a camera that lacks it";
  } catch (const AcquisitionError& e) {
    const std::string m = e.what();
    EXPECT_EQ(e.kind(), AcquisitionError::Kind::config);
    EXPECT_EQ(e.camera(), 1);
    EXPECT_NE(m.find("camera 'right' (127.0.0.1, serial FAKE-R) does not offer pixel format Mono12Packed"), std::string::npos) << m;
    EXPECT_NE(m.find("Mono16"), std::string::npos) << m;  // it says what the camera offers
  }
  c.pixel_format = PixelFormat::Mono8;
  c.exposure_s = 5e-6;  // the fake camera's exposure range is 10 us to 10 s
  try {
    src.configure(0, c);
    FAIL() << "an exposure outside the camera's range was taken";
  } catch (const AcquisitionError& e) {
    EXPECT_NE(std::string(e.what()).find("camera 'left' (127.0.0.1, serial FAKE-L): exposure_s 5e-06 s is outside the camera's 1e-05 to 10 s"),
              std::string::npos)
        << e.what();
  }
  c.exposure_s = 0.01;
  c.gain_db = 6;  // the fake camera has only GainRaw
  EXPECT_THROW(src.configure(0, c), AcquisitionError);
  // After refusals the camera still works.
  c.gain_db = 0;
  src.configure_all(c);
  EXPECT_EQ(grab_set(src)[0].status, FrameStatus::ok);
}

TEST(AravisSource, ACameraThatDoesNotAnswerOrIsAnotherOne) {
  test::GigENamespaces ns;
  ASSERT_TRUE(ns.ok()) << ns.error();
  auto l = fake(ns, 0);  // no camera in ns[1]
  auto cams = specs(ns, 320, 240);
  const auto t0 = SourceClock::now();
  try {
    AravisSource src(cams);
    FAIL() << "opened a camera that is not there";
  } catch (const AcquisitionError& e) {
    EXPECT_EQ(e.camera(), 1);
    EXPECT_NE(std::string(e.what()).find("camera 'right' (127.0.0.1, serial FAKE-R) does not answer at 127.0.0.1"), std::string::npos) << e.what();
  }
  EXPECT_LT(since_start(t0), 6.0);
  cams.resize(1);
  cams[0].serial = "SOMEONE-ELSE";
  try {
    AravisSource src(cams);
    FAIL() << "took a camera with another serial";
  } catch (const AcquisitionError& e) {
    EXPECT_NE(std::string(e.what()).find("has serial FAKE-L, not SOMEONE-ELSE"), std::string::npos) << e.what();
  }
}

TEST(AravisSource, LostPacketsMakeIncompleteFramesThatAreDroppedAndCounted) {
  test::GigENamespaces ns;
  ASSERT_TRUE(ns.ok()) << ns.error();
  // 5 % of the stream packets lost; the fake camera does not resend. 320 x 240 Mono8 in 8000-byte packets: 10 data
  // packets + leader + trailer, so a frame is whole with probability 0.95^12 = 0.54 and a set with 0.29.
  auto l = fake(ns, 0, 0.05), r = fake(ns, 1, 0.05);
  AravisSource src(specs(ns, 320, 240));
  CameraConfig c;
  c.pixel_format = PixelFormat::Mono8;
  c.packet_size_bytes = 8000;
  src.configure_all(c);
  GrabOptions g;
  g.timeout_s = 1.0;
  g.max_dropped = 60;
  int64_t dropped = 0, missing = 0;
  for (int i = 0; i < 10; ++i) {
    const std::vector<Frame> set = grab_set(src, g);
    for (int k = 0; k < 2; ++k) {
      ASSERT_EQ(set[k].status, FrameStatus::ok);
      EXPECT_TRUE(is_drawn(set[k].image, k)) << "an incomplete frame was kept (camera " << k << ")";
      missing += set[k].stream.missing_packets;
    }
    EXPECT_EQ(index_of(set[0].image), index_of(set[1].image));
    dropped += set[0].stream.frames_dropped;
  }
  EXPECT_EQ(missing, 0) << "the kept frames are whole";
  EXPECT_GT(dropped, 5) << "at 5 % packet loss most sets must have been dropped and grabbed again";
  const StreamTotals t0 = src.totals(0), t1 = src.totals(1);
  EXPECT_GT(t0.incomplete + t1.incomplete, 5);
  EXPECT_GT(t0.missing_packets + t1.missing_packets, 5);
  std::printf("[ numbers  ] 10 sets at 5 %% packet loss: %lld sets dropped, %lld + %lld incomplete frames, %lld + %lld packets missing\n",
              static_cast<long long>(dropped), static_cast<long long>(t0.incomplete), static_cast<long long>(t1.incomplete),
              static_cast<long long>(t0.missing_packets), static_cast<long long>(t1.missing_packets));
}

TEST(AravisSource, ACameraThatDiesIsLostAndNothingBlocks) {
  test::GigENamespaces ns;
  ASSERT_TRUE(ns.ok()) << ns.error();
  auto l = fake(ns, 0), r = fake(ns, 1);
  auto owned = std::make_unique<AravisSource>(specs(ns, 320, 240));
  AravisSource& src = *owned;
  CameraConfig c;
  c.pixel_format = PixelFormat::Mono8;
  src.configure_all(c);
  ASSERT_EQ(grab_set(src)[1].status, FrameStatus::ok);
  r.reset();  // the right camera is gone (its control and stream sockets close)
  const auto t0 = SourceClock::now();
  GrabOptions g;
  g.timeout_s = 1.0;
  g.max_dropped = 100;
  try {
    for (;;) {
      grab_set(src, g);
      ASSERT_LT(since_start(t0), 15.0) << "the dead camera was never reported";
    }
  } catch (const AcquisitionError& e) {
    EXPECT_EQ(e.kind(), AcquisitionError::Kind::lost) << e.what();
    EXPECT_EQ(e.camera(), 1);
    EXPECT_NE(std::string(e.what()).find("camera 'right' (127.0.0.1, serial FAKE-R) is lost"), std::string::npos) << e.what();
  }
  const double detect_s = since_start(t0);
  EXPECT_LT(detect_s, 10.0);
  // Once lost, nothing waits: a grab returns at once.
  const auto t1 = SourceClock::now();
  const uint64_t id = src.trigger();
  EXPECT_EQ(src.grab(1, id, 5.0).status, FrameStatus::lost);
  EXPECT_LT(since_start(t1), 0.5);
  // Closing the source does not wait for the dead camera's last commands to time out: they run in the background
  // (about 10 s), and opening cameras again waits until they are done.
  const auto t2 = SourceClock::now();
  owned.reset();
  const double close_s = since_start(t2);
  EXPECT_LT(close_s, 1.0);
  EXPECT_EQ(aravis_releases_pending(), 1) << "the dead camera's release runs in the background";
  r = fake(ns, 1);  // the camera is back
  const auto t3 = SourceClock::now();
  AravisSource again(specs(ns, 320, 240));
  const double reopen_s = since_start(t3);
  EXPECT_EQ(aravis_releases_pending(), 0) << "a new source waits for the old release";
  again.configure_all(c);
  EXPECT_EQ(grab_set(again)[1].status, FrameStatus::ok);
  std::printf("[ numbers  ] the dead camera was reported lost after %.2f s; its source closed in %.3f s; reopening waited %.2f s\n",
              detect_s, close_s, reopen_s);
}
