// vision/image_io.hpp - reading camera images safely (truncated files are refused, not half-decoded).
#pragma once
#include <filesystem>
#include <opencv2/core.hpp>
#include <stdexcept>

namespace stiffscope::vision {

// Thrown for an image that cannot be used; what() is one sentence naming the file.
struct ImageError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

// Reads a grey image as CV_8U or CV_16U (colour is converted to grey). Refuses missing, empty, unreadable
// and truncated files (PNG without IEND, JPEG without its end marker, PGM/PPM shorter than the header says).
cv::Mat load_grey_image(const std::filesystem::path& path);

// The full-scale value of an image's pixel format: 255 for 8-bit; for 16-bit the smallest of 4095, 16383,
// 65535 that is >= the image's maximum (12- and 14-bit cameras store their data in 16-bit words).
double full_scale_of(const cv::Mat& grey);

}  // namespace stiffscope::vision
