// GenICam pixel buffers -> images on synthetic buffers written byte by byte from the formats' definitions (the fake
// GigE camera offers neither Mono12 nor Mono12Packed): every 12-bit value in both pixel positions of Mono12Packed,
// odd pixel counts, little-endian Mono12/Mono16 words, short buffers and out-of-range Mono12 words refused.
#include <gtest/gtest.h>

#include <random>

#include "stiffscope/acquisition/pixel_unpack.hpp"

using namespace stiffscope::acquisition;

namespace {

// Mono12Packed by the GigE Vision definition, pixel pair by pair: B0 = a[11:4], B1 = b[3:0] << 4 | a[3:0], B2 = b[11:4].
std::vector<uint8_t> packed12(const std::vector<int>& v) {
  std::vector<uint8_t> out;
  for (size_t i = 0; i < v.size(); i += 2) {
    const int a = v[i], b = i + 1 < v.size() ? v[i + 1] : 0;
    out.push_back(static_cast<uint8_t>(a / 16));
    out.push_back(static_cast<uint8_t>((b % 16) * 16 + a % 16));
    if (i + 1 < v.size()) out.push_back(static_cast<uint8_t>(b / 16));
  }
  return out;
}

std::vector<uint8_t> words_le(const std::vector<int>& v) {
  std::vector<uint8_t> out;
  for (int x : v) {
    out.push_back(static_cast<uint8_t>(x % 256));
    out.push_back(static_cast<uint8_t>(x / 256));
  }
  return out;
}

}  // namespace

TEST(PixelUnpack, Mono12PackedEveryValueInBothPositions) {
  // 4096 x 2 pixels: pixel 2i holds i, pixel 2i+1 holds 4095 - i, so every value sits in both halves of a triple.
  std::vector<int> v;
  for (int i = 0; i < 4096; ++i) {
    v.push_back(i);
    v.push_back(4095 - i);
  }
  const auto buf = packed12(v);
  ASSERT_EQ(buf.size(), payload_bytes(PixelFormat::Mono12Packed, 128, 64));
  const cv::Mat m = unpack_image(buf.data(), buf.size(), 128, 64, PixelFormat::Mono12Packed);
  ASSERT_EQ(m.type(), CV_16U);
  for (int i = 0; i < 8192; ++i) ASSERT_EQ(m.at<uint16_t>(i / 128, i % 128), v[static_cast<size_t>(i)]) << "pixel " << i;
  // And a hand-checked triple: 0xABC, 0x123 -> AB 3C 12.
  const uint8_t t[3] = {0xAB, 0x3C, 0x12};
  const cv::Mat two = unpack_image(t, 3, 2, 1, PixelFormat::Mono12Packed);
  EXPECT_EQ(two.at<uint16_t>(0, 0), 0xABC);
  EXPECT_EQ(two.at<uint16_t>(0, 1), 0x123);
}

TEST(PixelUnpack, Mono12PackedOddPixelCountAndRoundTrip) {
  std::mt19937 rng(7);
  std::vector<int> v(5 * 3);  // 15 pixels: the last one alone in two bytes
  for (int& x : v) x = static_cast<int>(rng() % 4096);
  const auto buf = packed12(v);
  ASSERT_EQ(buf.size(), 7u * 3 + 2);
  ASSERT_EQ(payload_bytes(PixelFormat::Mono12Packed, 5, 3), buf.size());
  const cv::Mat m = unpack_image(buf.data(), buf.size(), 5, 3, PixelFormat::Mono12Packed);
  for (int i = 0; i < 15; ++i) EXPECT_EQ(m.at<uint16_t>(i / 5, i % 5), v[static_cast<size_t>(i)]);
  const std::string back = pack_image(m, PixelFormat::Mono12Packed);
  EXPECT_EQ(std::vector<uint8_t>(back.begin(), back.end()), buf);
}

TEST(PixelUnpack, Mono12AndMono16AreLittleEndianWords) {
  std::vector<int> v12 = {0, 1, 255, 256, 4095, 0x0ABC}, v16 = {0, 1, 255, 256, 4096, 65535};
  const auto b12 = words_le(v12), b16 = words_le(v16);
  const cv::Mat m12 = unpack_image(b12.data(), b12.size(), 3, 2, PixelFormat::Mono12);
  const cv::Mat m16 = unpack_image(b16.data(), b16.size(), 3, 2, PixelFormat::Mono16);
  for (int i = 0; i < 6; ++i) {
    EXPECT_EQ(m12.at<uint16_t>(i / 3, i % 3), v12[static_cast<size_t>(i)]);
    EXPECT_EQ(m16.at<uint16_t>(i / 3, i % 3), v16[static_cast<size_t>(i)]);
  }
  EXPECT_EQ(pack_image(m16, PixelFormat::Mono16), std::string(b16.begin(), b16.end()));
  // Mono8 is the bytes.
  const uint8_t b8[4] = {0, 7, 128, 255};
  const cv::Mat m8 = unpack_image(b8, 4, 2, 2, PixelFormat::Mono8);
  EXPECT_EQ(m8.type(), CV_8U);
  EXPECT_EQ(m8.at<uint8_t>(1, 0), 128);
}

TEST(PixelUnpack, RefusesShortBuffersAndWordsAbove12Bits) {
  const std::vector<uint8_t> b(100, 0);
  try {
    unpack_image(b.data(), b.size(), 10, 10, PixelFormat::Mono16);
    FAIL() << "a short buffer was read";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("needs 200 bytes, the buffer holds 100"), std::string::npos) << e.what();
  }
  const auto w = words_le({0, 4096});
  try {
    unpack_image(w.data(), w.size(), 2, 1, PixelFormat::Mono12);
    FAIL() << "a 13-bit word was taken for Mono12";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("above the 12-bit full scale"), std::string::npos) << e.what();
  }
  EXPECT_EQ(genicam_pixel_format(PixelFormat::Mono12Packed), 0x010C0006u);
}
