// acquisition/pixel_unpack.hpp - GenICam monochrome pixel buffers as images: Mono8, Mono12 (12 bits in 16-bit little-
// endian words), Mono12Packed (GigE Vision: two pixels in three bytes) and Mono16 (16-bit little-endian words).
#pragma once
#include <cstddef>
#include <cstdint>
#include <opencv2/core.hpp>
#include <string>

#include "stiffscope/acquisition/frame_source.hpp"

namespace stiffscope::acquisition {

// Bytes of a width x height image in format `f` (Mono12Packed: 3 bytes per 2 pixels, the last odd pixel in 2 bytes).
size_t payload_bytes(PixelFormat f, int width_px, int height_px);

// The image in `data` (as the camera sent it, rows without padding) as CV_8U (Mono8) or CV_16U (the others; Mono12
// and Mono12Packed hold 0..4095). Throws std::invalid_argument naming the format when `size` is smaller than
// payload_bytes(), or when a Mono12 word exceeds 4095 (the buffer is not Mono12).
cv::Mat unpack_image(const uint8_t* data, size_t size, int width_px, int height_px, PixelFormat f);

// The inverse (what a camera sends for `image`): for the tests and the fake cameras. `image` must be CV_8U for Mono8
// and CV_16U otherwise (values above 4095 are refused for the 12-bit formats).
std::string pack_image(const cv::Mat& image, PixelFormat f);

// GenICam's PixelFormat numbers (PFNC / GigE Vision): Mono8 0x01080001, Mono12 0x01100005, Mono12Packed 0x010C0006,
// Mono16 0x01100007.
uint32_t genicam_pixel_format(PixelFormat f);

}  // namespace stiffscope::acquisition
