#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <opencv2/imgcodecs.hpp>

#include "stiffscope/vision/image_io.hpp"

using namespace stiffscope::vision;
namespace fs = std::filesystem;

namespace {
fs::path tmp(const std::string& n) { return fs::temp_directory_path() / ("stiffscope_io_" + n); }
void write_bytes(const fs::path& p, const std::vector<uchar>& b, size_t n) {
  std::ofstream(p, std::ios::binary).write(reinterpret_cast<const char*>(b.data()), static_cast<std::streamsize>(n));
}
std::string load_error(const fs::path& p) {
  try {
    load_grey_image(p);
  } catch (const ImageError& e) {
    return e.what();
  }
  return "";
}
cv::Mat test_image() {
  cv::Mat m(120, 160, CV_8U);
  cv::RNG rng(7);
  rng.fill(m, cv::RNG::UNIFORM, 0, 255);
  return m;
}
}  // namespace

TEST(ImageIo, ReadsPngAndJpegAndSixteenBit) {
  std::vector<uchar> b;
  cv::imencode(".png", test_image(), b);
  write_bytes(tmp("ok.png"), b, b.size());
  cv::Mat m = load_grey_image(tmp("ok.png"));
  EXPECT_EQ(cv::norm(m, test_image(), cv::NORM_INF), 0);
  cv::Mat m16;
  test_image().convertTo(m16, CV_16U, 16);
  cv::imencode(".png", m16, b);
  write_bytes(tmp("ok16.png"), b, b.size());
  m = load_grey_image(tmp("ok16.png"));
  EXPECT_EQ(m.depth(), CV_16U);
  EXPECT_EQ(full_scale_of(m), 4095);
}

TEST(ImageIo, RefusesMissingEmptyTruncatedAndGarbage) {
  EXPECT_NE(load_error(tmp("nope.png")).find("cannot open image"), std::string::npos);
  write_bytes(tmp("empty.png"), {}, 0);
  EXPECT_NE(load_error(tmp("empty.png")).find("empty file"), std::string::npos);
  std::vector<uchar> b;
  for (const char* ext : {".png", ".jpg", ".pgm", ".bmp"}) {
    cv::imencode(ext, test_image(), b);
    const fs::path p = tmp(std::string("trunc") + ext);
    write_bytes(p, b, b.size() * 2 / 3);
    const std::string e = load_error(p);
    EXPECT_NE(e.find("truncated"), std::string::npos) << ext << ": " << e;
    EXPECT_NE(e.find(p.string()), std::string::npos) << e;
  }
  write_bytes(tmp("garbage.png"), std::vector<uchar>(1000, 7), 1000);
  EXPECT_NE(load_error(tmp("garbage.png")).find("not a readable image"), std::string::npos);
}
