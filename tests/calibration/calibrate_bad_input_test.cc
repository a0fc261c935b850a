// Bad input to a calibration (issue 9, "Bad input"): each is one sentence naming the view, camera or file, and no
// result. Real chessboard images (OpenCV's stereo sample) and images made here.
#include <gtest/gtest.h>

#include <opencv2/imgcodecs.hpp>

#include "stiffscope/calibration/calibrate_images.hpp"
#include "stiffscope/calibration/encoder_fit.hpp"
#include "stiffscope/calibration/encoder_report.hpp"
#include "stiffscope/calibration/plate_pose.hpp"

using namespace stiffscope;
using namespace stiffscope::calibration;
namespace fs = std::filesystem;

namespace {
const fs::path kBoardDir = fs::path(STIFFSCOPE_SHARED_DIR) / "data/real/opencv-stereo-chessboard";

std::vector<vision::RigCamera> cameras(int n) {
  std::vector<vision::RigCamera> c(n);
  c[0].name = "left";
  if (n > 1) c[1].name = "right";
  return c;
}
std::vector<fs::path> images(const std::string& side, std::vector<int> numbers) {
  std::vector<fs::path> out;
  for (int k : numbers) {
    char name[32];
    std::snprintf(name, sizeof name, "%s%02d.jpg", side.c_str(), k);
    out.push_back(kBoardDir / name);
  }
  return out;
}
// The message of the CalibrationError the call throws ("" if it returns).
std::string error_of(const TargetSpec& spec, int n, const std::vector<std::vector<fs::path>>& files) {
  ImageCalibrationOptions opt;
  opt.calibration.cross_validate = false;
  try {
    calibrate_images(spec, cameras(n), files, opt);
  } catch (const CalibrationError& e) {
    return e.what();
  }
  return "";
}
}  // namespace

TEST(CalibrateBadInput, EachIsOneSentenceNamingWhatIsWrong) {
  if (!fs::exists(kBoardDir)) GTEST_FAIL() << "missing real images in " << kBoardDir;
  const TargetSpec board = parse_target_spec("chessboard:9x6:25mm");
  const fs::path tmp = fs::temp_directory_path() / "stiffscope_calibrate_bad_input";
  fs::create_directories(tmp);
  // left/right counts differ
  EXPECT_EQ(error_of(board, 2, {images("left", {1, 2, 3}), images("right", {1, 2})}),
            "there are 3 left images but 2 right images; views are made of the images in sorted file-name order, so the counts must be equal.");
  // image sizes differ between the cameras
  const fs::path big = tmp / "big.png";
  cv::imwrite(big.string(), cv::Mat(600, 800, CV_8U, cv::Scalar(200)));
  std::string e = error_of(board, 2, {images("left", {1}), {big}});
  EXPECT_NE(e.find("right images are 800x600 px but left images are 640x480 px"), std::string::npos) << e;
  // a spec that does not match the images (a larger board; a smaller one can match part of the printed board, which
  // OpenCV's detector finds, and is not caught)
  e = error_of(parse_target_spec("chessboard:11x8:25mm"), 1, {images("left", {1, 2, 3, 4})});
  EXPECT_NE(e.find("the target chessboard:11x8:25mm"), std::string::npos) << e;
  EXPECT_NE(e.find("was found in none of the 4 left images (left01.jpg: no chessboard of 11x8 inner corners found)"), std::string::npos) << e;
  // too few views: 4 given, one without the target (a blank image), the calibration needs more
  const fs::path blank = tmp / "left99.png";
  cv::imwrite(blank.string(), cv::Mat(480, 640, CV_8U, cv::Scalar(200)));
  std::vector<fs::path> two = images("left", {1, 2});
  two.push_back(blank);
  e = error_of(board, 1, {two});
  EXPECT_NE(e.find("camera 'left' saw the target in only 2 of 3 views"), std::string::npos) << e;
  EXPECT_NE(e.find("left99.png"), std::string::npos) << e;  // the view without the target, with its reason
  // all views nearly parallel: one image given four times
  e = error_of(board, 1, {images("left", {1, 1, 1, 1})});
  EXPECT_NE(e.find("the target has nearly the same orientation in all 4 views"), std::string::npos) << e;
  // a view without the target is reported, not fatal, when enough others remain
  std::vector<fs::path> five = images("left", {1, 2, 3, 4, 5});
  five.push_back(blank);
  ImageCalibrationOptions opt;
  opt.calibration.cross_validate = false;
  const ImageCalibration c = calibrate_images(board, cameras(1), {five}, opt);
  ASSERT_EQ(c.result.views.size(), 6u);
  EXPECT_FALSE(c.result.views[5].used);
  EXPECT_EQ(c.result.views[5].reason, "left99.png: no chessboard of 9x6 inner corners found");
  EXPECT_EQ(c.result.views[5].unused, ViewResult::Unused::not_seen);
  for (int v = 0; v < 5; ++v) EXPECT_TRUE(c.result.views[v].used) << v;
  fs::remove_all(tmp);
}

namespace {
// The sentence an option check throws ("" when it does not throw).
template <typename O>
std::string refusal_of(const O& o) {
  try {
    o.check();
  } catch (const std::invalid_argument& e) {
    return e.what();
  }
  return "";
}
// The defaults pass; spoiled by `spoil`, the check throws `sentence`.
template <typename O, typename F>
void expect_refused(F spoil, const std::string& sentence) {
  O o;
  EXPECT_EQ(refusal_of(o), "");
  spoil(o);
  EXPECT_EQ(refusal_of(o), sentence);
}
}  // namespace

// Every option struct of the calibration checks itself the one way: check() throws one sentence naming the field.
TEST(CalibrationOptionChecks, ThrowOneSentenceNamingTheField) {
  EXPECT_EQ(refusal_of(ImageCalibrationOptions{}), "");
  ImageCalibrationOptions images;
  images.threads = 0;
  EXPECT_EQ(refusal_of(images), "calibration options: threads must be 1 to 256.");
  images.threads = 1;
  images.calibration.min_views = 1;
  EXPECT_EQ(refusal_of(images), "calibration options: min_views must be at least 2.");
  images.calibration.min_views = 2;
  images.detect.min_points = 3;
  EXPECT_EQ(refusal_of(images), "calibration options: min_points must be at least 4.");
  expect_refused<PlatePoseOptions>([](auto& o) { o.rim_points = 5; }, "plate pose options: rim_points must be 6 to 360.");
  expect_refused<EncoderReportOptions>([](auto& o) { o.holdout_fraction = 1; },
                                       "encoder calibration options: holdout_fraction must be in [0, 1).");
  expect_refused<EncoderFitOptions>([](auto& o) { o.max_iterations = 0; }, "encoder fit options: max_iterations must be at least 1.");
  expect_refused<DeviceAxesOptions>([](auto& o) { o.count_step = -1; },
                                    "device axes options: count_step must be finite and not negative.");
}
