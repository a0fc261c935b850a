// acquisition/pixel_unpack.cc - GenICam monochrome buffers <-> images (pixel_unpack.hpp).
#include "stiffscope/acquisition/pixel_unpack.hpp"

#include <stdexcept>

namespace stiffscope::acquisition {

size_t payload_bytes(PixelFormat f, int w, int h) {
  const size_t n = static_cast<size_t>(w) * static_cast<size_t>(h);
  switch (f) {
    case PixelFormat::Mono8: return n;
    case PixelFormat::Mono12:
    case PixelFormat::Mono16: return 2 * n;
    case PixelFormat::Mono12Packed: return n / 2 * 3 + (n % 2) * 2;
  }
  return 0;
}

uint32_t genicam_pixel_format(PixelFormat f) {
  switch (f) {
    case PixelFormat::Mono8: return 0x01080001u;
    case PixelFormat::Mono12: return 0x01100005u;
    case PixelFormat::Mono12Packed: return 0x010C0006u;
    case PixelFormat::Mono16: return 0x01100007u;
  }
  return 0;
}

cv::Mat unpack_image(const uint8_t* data, size_t size, int w, int h, PixelFormat f) {
  if (w <= 0 || h <= 0) throw std::invalid_argument(std::string(pixel_format_name(f)) + " image of " + std::to_string(w) + " x " + std::to_string(h) + " px: no pixels");
  const size_t need = payload_bytes(f, w, h);
  if (size < need)
    throw std::invalid_argument(std::string(pixel_format_name(f)) + " image of " + std::to_string(w) + " x " +
                                std::to_string(h) + " px needs " + std::to_string(need) + " bytes, the buffer holds " +
                                std::to_string(size));
  const size_t n = static_cast<size_t>(w) * static_cast<size_t>(h);
  if (f == PixelFormat::Mono8) {
    cv::Mat m(h, w, CV_8U);
    std::copy(data, data + n, m.ptr<uint8_t>());
    return m;
  }
  cv::Mat m(h, w, CV_16U);
  uint16_t* out = m.ptr<uint16_t>();  // continuous
  if (f == PixelFormat::Mono12Packed) {
    // GigE Vision Mono12Packed: byte 0 = p0 bits 11..4, byte 1 = p1 bits 3..0 << 4 | p0 bits 3..0, byte 2 = p1 11..4.
    size_t i = 0;
    const uint8_t* p = data;
    for (; i + 1 < n; i += 2, p += 3) {
      out[i] = static_cast<uint16_t>(p[0] << 4 | (p[1] & 0x0F));
      out[i + 1] = static_cast<uint16_t>(p[2] << 4 | p[1] >> 4);
    }
    if (i < n) out[i] = static_cast<uint16_t>(p[0] << 4 | (p[1] & 0x0F));
    return m;
  }
  for (size_t i = 0; i < n; ++i) out[i] = static_cast<uint16_t>(data[2 * i] | data[2 * i + 1] << 8);  // little-endian
  if (f == PixelFormat::Mono12)
    for (size_t i = 0; i < n; ++i)
      if (out[i] > 4095)
        throw std::invalid_argument("Mono12 image: pixel " + std::to_string(i % static_cast<size_t>(w)) + ", " +
                                    std::to_string(i / static_cast<size_t>(w)) + " holds " + std::to_string(out[i]) +
                                    ", above the 12-bit full scale 4095 (the buffer is not Mono12)");
  return m;
}

std::string pack_image(const cv::Mat& image, PixelFormat f) {
  const int want = f == PixelFormat::Mono8 ? CV_8U : CV_16U;
  if (image.type() != want || image.empty())
    throw std::invalid_argument(std::string("pack_image: a ") + pixel_format_name(f) + " image must be " +
                                (want == CV_8U ? "CV_8U" : "CV_16U") + " and not empty");
  const cv::Mat m = image.isContinuous() ? image : image.clone();
  const size_t n = m.total();
  std::string out(payload_bytes(f, m.cols, m.rows), '\0');
  auto* o = reinterpret_cast<uint8_t*>(out.data());
  if (f == PixelFormat::Mono8) {
    std::copy(m.ptr<uint8_t>(), m.ptr<uint8_t>() + n, o);
    return out;
  }
  const uint16_t* in = m.ptr<uint16_t>();
  if (f != PixelFormat::Mono16)
    for (size_t i = 0; i < n; ++i)
      if (in[i] > 4095) throw std::invalid_argument(std::string("pack_image: ") + pixel_format_name(f) + " holds 0..4095, got " + std::to_string(in[i]));
  if (f == PixelFormat::Mono12Packed) {
    size_t i = 0;
    for (; i + 1 < n; i += 2, o += 3) {
      o[0] = static_cast<uint8_t>(in[i] >> 4);
      o[1] = static_cast<uint8_t>((in[i + 1] & 0x0F) << 4 | (in[i] & 0x0F));
      o[2] = static_cast<uint8_t>(in[i + 1] >> 4);
    }
    if (i < n) {
      o[0] = static_cast<uint8_t>(in[i] >> 4);
      o[1] = static_cast<uint8_t>(in[i] & 0x0F);
    }
    return out;
  }
  for (size_t i = 0; i < n; ++i) {
    o[2 * i] = static_cast<uint8_t>(in[i] & 0xFF);
    o[2 * i + 1] = static_cast<uint8_t>(in[i] >> 8);
  }
  return out;
}

}  // namespace stiffscope::acquisition
