// Quality flags and bad input of the processing (issue 10 section 3): each spoiled capture is flagged with a sentence
// naming it and its camera, left out of the campaign (its reference too takes its loaded captures out), and the rest is
// processed; a session that does not validate and a rig that does not fit it are refused with one sentence.
#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <fstream>
#include <opencv2/imgproc.hpp>

#include "stiffscope/processing/process.hpp"
#include "stiffscope/recordings/atomic_file.hpp"
#include "twin_sessions.hpp"

namespace {

using namespace stiffscope_test;
namespace pr = stiffscope::processing;
namespace sv = stiffscope::vision;
namespace twin = stiffscope::twin;
namespace rec = stiffscope::recordings;

// The small plan's captures: 0 ref, 1 +u1 (centre); 2 ref, 3 -u3 (centre); 4 ref, 5 -u3 1.962 N, 6 -u3 4.905 N (corner).
pr::ProcessResult process(const fs::path& session, const fs::path& rig = sv::default_sim_rig_path()) {
  pr::ProcessOptions o;
  o.threads = 2;
  return pr::process_session(session, rig, sv::hiphad_four_circle_target(), o);
}

std::vector<std::string> flag_names(const pr::CaptureResult& c) {
  std::vector<std::string> out;
  for (const auto& f : c.flags) out.push_back(f.name);
  return out;
}

bool used(const pr::ProcessResult& r, int capture) {
  for (const auto& m : r.campaign.measurements)
    if (m.capture_index == capture) return true;
  return false;
}

struct Spoiled {
  fs::path dir = fresh_dir("flags");
  fs::path plan = small_plan(dir);
};
Spoiled& spoiled() {
  static Spoiled s;
  return s;
}

TEST(QualityFlags, ACleanSessionHasNoFlag) {
  const pr::ProcessResult r = process(twin_session(spoiled().dir, "clean", spoiled().plan));
  ASSERT_EQ(r.captures.size(), 7u);
  for (const auto& c : r.captures) EXPECT_TRUE(c.flags.empty()) << c.flags.front().message;
  EXPECT_EQ(r.campaign.measurements.size(), 4u);
  EXPECT_EQ(r.campaign.cross_covariances.size(), 1u);  // captures 5 and 6 share reference 4
  for (const auto& c : r.captures) EXPECT_NEAR(c.scale_ratio, 1, 5e-4);
}

TEST(QualityFlags, TheCampaignDoesNotDependOnTheThreadCount) {
  const fs::path session = spoiled().dir / "clean";
  if (!fs::exists(session)) twin_session(spoiled().dir, "clean", spoiled().plan);
  std::string first;
  for (int threads : {1, 3}) {
    pr::ProcessOptions o;
    o.threads = threads;
    const std::string json =
        stiffscope::analysis::campaign_to_json(pr::process_session(session, sv::default_sim_rig_path(), sv::hiphad_four_circle_target(), o).campaign);
    if (first.empty()) first = json;
    EXPECT_EQ(json, first) << threads << " threads";
  }
}

TEST(QualityFlags, MotionBlurIsFlaggedAsBlur) {
  Spoil s;
  s.before = [](int k, int cam, sv::Rigid3&, twin::RenderOptions& o) {
    if (k == 1 && cam == 1) o.motion_px = {4, 1};
  };
  const pr::ProcessResult r = process(twin_session(spoiled().dir, "blur", spoiled().plan, s));
  EXPECT_EQ(flag_names(r.captures[1]), std::vector<std::string>{"blur"});
  EXPECT_NE(r.captures[1].flags[0].message.find("capture 1: camera 'right' has motion blur"), std::string::npos)
      << r.captures[1].flags[0].message;
  EXPECT_FALSE(used(r, 1));
  EXPECT_TRUE(used(r, 3));
  EXPECT_EQ(r.left_out, std::vector<int>{1});
}

TEST(QualityFlags, ACoveredEdgeIsNotElliptic) {
  Spoil s;
  s.after = [](int k, int cam, cv::Mat& image) {
    if (k != 3 || cam != 0) return;
    // Find the largest circle's blob roughly (the darkest region) and put a dark speck on its edge: a dirty edge.
    cv::Mat dark;
    cv::threshold(image, dark, 100, 255, cv::THRESH_BINARY_INV);
    std::vector<std::vector<cv::Point>> contours;
    cv::findContours(dark, contours, cv::RETR_EXTERNAL, cv::CHAIN_APPROX_NONE);
    ASSERT_FALSE(contours.empty());
    const auto& biggest = *std::max_element(contours.begin(), contours.end(),
                                            [](const auto& a, const auto& b) { return cv::contourArea(a) < cv::contourArea(b); });
    const cv::Point edge = *std::max_element(biggest.begin(), biggest.end(), [](cv::Point a, cv::Point b) { return a.x < b.x; });
    cv::circle(image, edge, 2, cv::Scalar(20), cv::FILLED);
  };
  const pr::ProcessResult r = process(twin_session(spoiled().dir, "edge", spoiled().plan, s));
  ASSERT_EQ(flag_names(r.captures[3]), std::vector<std::string>{"edge_not_elliptic"});
  EXPECT_NE(r.captures[3].flags[0].message.find("capture 3: camera 'left': the edge of circle 3 is not an ellipse"), std::string::npos)
      << r.captures[3].flags[0].message;
  EXPECT_FALSE(used(r, 3));
  EXPECT_TRUE(used(r, 1));
}

TEST(QualityFlags, APlateThatMovedBetweenTheTwoExposuresIsNotSettled) {
  Spoil s;
  // The right camera's exposure sees the plate 10 um further along u3 than the left's (a weight still swinging). u3 is
  // across the epipolar lines (the baseline is horizontal): a shift along them would be taken for depth instead.
  s.before = [](int k, int cam, sv::Rigid3& dp, twin::RenderOptions&) {
    if (k == 5 && cam == 1) dp.t_m += Eigen::Vector3d(0, 0, 10e-6);
  };
  const pr::ProcessResult r = process(twin_session(spoiled().dir, "swing", spoiled().plan, s));
  ASSERT_EQ(flag_names(r.captures[5]), std::vector<std::string>{"not_settled"});
  EXPECT_NE(r.captures[5].flags[0].message.find("capture 5: the cameras disagree"), std::string::npos) << r.captures[5].flags[0].message;
  EXPECT_FALSE(used(r, 5));
  EXPECT_TRUE(used(r, 6));  // the same reference, its other load is still used
}

TEST(QualityFlags, AReferenceWithoutTargetTakesItsLoadedCapturesOut) {
  Spoil s;
  s.after = [](int k, int cam, cv::Mat& image) {
    if (k == 4 && cam == 0) image.setTo(cv::Scalar(30));  // the lens cap was on
  };
  const pr::ProcessResult r = process(twin_session(spoiled().dir, "nocap", spoiled().plan, s));
  ASSERT_EQ(flag_names(r.captures[4]), std::vector<std::string>{"target_not_found"});
  EXPECT_NE(r.captures[4].flags[0].message.find("capture 4: camera 'left' does not find the target"), std::string::npos)
      << r.captures[4].flags[0].message;
  EXPECT_EQ(r.left_out, (std::vector<int>{5, 6}));
  bool named = false;
  for (const auto& m : r.measured)
    for (const auto& f : m.flags) named = named || (f.name == "reference_flagged" && f.message.find("capture 5: its reference capture 4 is flagged (target_not_found)") != std::string::npos);
  EXPECT_TRUE(named);
  EXPECT_EQ(r.campaign.measurements.size(), 2u);
  EXPECT_TRUE(r.campaign.cross_covariances.empty());
}

TEST(QualityFlags, ARigWhoseScaleIsOffFailsTheScaleCheck) {
  const fs::path session = twin_session(spoiled().dir, "scale", spoiled().plan);
  const rec::SessionReader reader = rec::SessionReader::open(session);
  // The same rig with the baseline 1 % longer: the triangulated plate is 1 % too big.
  sv::StereoRig rig = sv::load_default_sim_rig();
  rig.cameras[1].cam_from_rig.t_m *= 1.01;
  for (int k : {0, 3}) {
    const pr::CaptureResult good = pr::measure_capture(sv::load_default_sim_rig(), sv::hiphad_four_circle_target(),
                                                       {reader.image(k, 0), reader.image(k, 1)}, k);
    EXPECT_TRUE(good.usable());
    EXPECT_NEAR(good.scale_ratio, 1, 5e-4);
    const pr::CaptureResult bad = pr::measure_capture(rig, sv::hiphad_four_circle_target(), {reader.image(k, 0), reader.image(k, 1)}, k);
    EXPECT_TRUE(bad.has_flag("scale")) << "capture " << k;
    EXPECT_NEAR(bad.scale_ratio, 1.01, 0.002);
    for (const auto& f : bad.flags)
      if (f.name == "scale")
        EXPECT_TRUE(f.message.find("capture " + std::to_string(k) + ": the circles triangulated one by one lie ") != std::string::npos &&
                    f.message.find(" % further apart than the target's spacing") != std::string::npos)
            << f.message;
  }
}

}  // namespace

// The processing's options check themselves and their parts: one sentence naming the field.
TEST(ProcessOptions, CheckThrowsOneSentenceNamingTheField) {
  auto refusal_of = [](const stiffscope::processing::ProcessOptions& o) {
    try {
      o.check();
    } catch (const std::invalid_argument& e) {
      return std::string(e.what());
    }
    return std::string();
  };
  stiffscope::processing::ProcessOptions o;
  EXPECT_EQ(refusal_of(o), "");
  o.threads = 0;
  EXPECT_EQ(refusal_of(o), "--threads must be 1 to 256 (got 0).");
  o.threads = 1;
  o.quality.max_blur_px = 0;
  EXPECT_EQ(refusal_of(o), "quality limits: max_blur_px must be a positive number of pixels.");
  o.quality = {};
  o.pose.max_iterations = 0;
  EXPECT_EQ(refusal_of(o), "plate pose options: max_iterations must be at least 1.");
  o.pose = {};
  o.detector.refine.sectors = 0;
  EXPECT_EQ(refusal_of(o), "dot refinement options: sectors must be at least 1.");
}
