#include "stiffscope/vision/image_io.hpp"

#include <algorithm>
#include <cctype>
#include <fstream>
#include <iterator>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <vector>

namespace stiffscope::vision {
namespace {

// Truncation checks for the formats whose decoders silently fill missing data.
void check_complete(const std::vector<unsigned char>& b, const std::string& name) {
  auto starts = [&](std::initializer_list<unsigned char> sig) {
    return b.size() >= sig.size() && std::equal(sig.begin(), sig.end(), b.begin());
  };
  if (starts({0x89, 'P', 'N', 'G'})) {
    static const unsigned char iend[] = {'I', 'E', 'N', 'D'};
    if (b.size() < 12 || !std::equal(iend, iend + 4, b.end() - 8))
      throw ImageError("image " + name + " is a truncated PNG file (no IEND chunk at the end).");
  } else if (starts({0xFF, 0xD8})) {
    size_t n = b.size();
    while (n > 2 && b[n - 1] == 0) --n;  // some writers pad with zeros
    if (n < 4 || b[n - 2] != 0xFF || b[n - 1] != 0xD9)
      throw ImageError("image " + name + " is a truncated JPEG file (no end-of-image marker).");
  } else if (b.size() > 2 && b[0] == 'P' && (b[1] == '5' || b[1] == '6')) {
    // Binary PGM/PPM: header "P5 W H MAX" then W*H*channels*bytes.
    size_t pos = 2;
    long vals[3] = {0, 0, 0};
    for (int k = 0; k < 3; ++k) {
      while (pos < b.size() && (std::isspace(b[pos]) || b[pos] == '#')) {
        if (b[pos] == '#')
          while (pos < b.size() && b[pos] != '\n') ++pos;
        else
          ++pos;
      }
      long v = 0;
      bool any = false;
      while (pos < b.size() && std::isdigit(b[pos])) v = v * 10 + (b[pos++] - '0'), any = true;
      if (!any) throw ImageError("image " + name + " has a broken PGM/PPM header.");
      vals[k] = v;
    }
    ++pos;  // single whitespace after maxval
    const size_t need = static_cast<size_t>(vals[0]) * vals[1] * (b[1] == '6' ? 3 : 1) * (vals[2] > 255 ? 2 : 1);
    if (b.size() < pos + need) throw ImageError("image " + name + " is a truncated PGM/PPM file.");
  } else if (starts({'B', 'M'}) && b.size() >= 6) {
    const size_t declared = b[2] | (b[3] << 8) | (b[4] << 16) | (static_cast<size_t>(b[5]) << 24);
    if (declared > b.size()) throw ImageError("image " + name + " is a truncated BMP file.");
  }
}
}  // namespace

cv::Mat load_grey_image(const std::filesystem::path& path) {
  const std::string name = path.string();
  std::ifstream in(path, std::ios::binary);
  if (!in) throw ImageError("cannot open image " + name + " (missing or unreadable).");
  std::vector<unsigned char> bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  if (in.bad()) throw ImageError("cannot read image " + name + ".");
  if (bytes.empty()) throw ImageError("image " + name + " is an empty file.");
  check_complete(bytes, name);
  cv::Mat img;
  try {
    img = cv::imdecode(bytes, cv::IMREAD_ANYDEPTH | cv::IMREAD_ANYCOLOR);
  } catch (const cv::Exception&) {
    img.release();
  }
  if (img.empty()) throw ImageError("image " + name + " is not a readable image file (corrupt or unknown format).");
  if (img.channels() == 3) cv::cvtColor(img, img, cv::COLOR_BGR2GRAY);
  else if (img.channels() == 4) cv::cvtColor(img, img, cv::COLOR_BGRA2GRAY);
  if (img.depth() != CV_8U && img.depth() != CV_16U)
    throw ImageError("image " + name + " has an unsupported pixel type (need 8- or 16-bit grey).");
  return img;
}

double full_scale_of(const cv::Mat& grey) {
  if (grey.depth() == CV_8U) return 255.0;
  double mn, mx;
  cv::minMaxLoc(grey, &mn, &mx);
  for (double fs : {4095.0, 16383.0, 65535.0})
    if (mx <= fs) return fs;
  return 65535.0;
}

}  // namespace stiffscope::vision
