// acquisition/frame_source.cc - what every frame source shares: pixel formats, settings checks, grab_set.
#include "stiffscope/acquisition/frame_source.hpp"

#include <cmath>
#include <sstream>

namespace stiffscope::acquisition {

const char* pixel_format_name(PixelFormat f) {
  switch (f) {
    case PixelFormat::Mono8: return "Mono8";
    case PixelFormat::Mono12: return "Mono12";
    case PixelFormat::Mono12Packed: return "Mono12Packed";
    case PixelFormat::Mono16: return "Mono16";
  }
  return "?";
}

std::optional<PixelFormat> parse_pixel_format(const std::string& name) {
  for (PixelFormat f : {PixelFormat::Mono8, PixelFormat::Mono12, PixelFormat::Mono12Packed, PixelFormat::Mono16})
    if (name == pixel_format_name(f)) return f;
  return std::nullopt;
}

double full_scale_dn(PixelFormat f) { return f == PixelFormat::Mono8 ? 255 : f == PixelFormat::Mono16 ? 65535 : 4095; }
int image_depth(PixelFormat f) { return f == PixelFormat::Mono8 ? CV_8U : CV_16U; }

const char* frame_status_name(FrameStatus s) {
  switch (s) {
    case FrameStatus::ok: return "ok";
    case FrameStatus::incomplete: return "incomplete";
    case FrameStatus::timeout: return "timeout";
    case FrameStatus::lost: return "lost";
  }
  return "?";
}

std::string CameraConfig::check() const {
  if (!(exposure_s >= 1e-6 && exposure_s <= 10)) return "exposure_s must be within 1 us and 10 s";
  if (!(std::abs(gain_db) <= 48)) return "gain_db must be within -48 and 48 dB";
  if (averaging < 1 || averaging > 1000) return "averaging must be 1 to 1000 frames";
  if (packet_size_bytes != 0 && (packet_size_bytes < 576 || packet_size_bytes > 65500))
    return "packet_size_bytes must be 0 (the camera's default) or 576 to 65500 (jumbo frames, or loopback)";
  return "";
}

void FrameSource::configure_all(const CameraConfig& c) {
  for (int k = 0; k < camera_count(); ++k) configure(k, c);
}

std::vector<Frame> grab_set(FrameSource& src, const GrabOptions& opt) {
  const int n = src.camera_count();
  const int averaging = opt.averaging > 0 ? opt.averaging : n ? src.config(0).averaging : 1;
  for (int k = 1; k < n && opt.averaging <= 0; ++k)
    if (src.config(k).averaging != averaging)
      throw AcquisitionError(AcquisitionError::Kind::config, k,
                             "camera '" + src.camera_name(k) + "': averaging must be the same for every camera (" +
                                 std::to_string(averaging) + " for '" + src.camera_name(0) + "')");
  std::vector<Frame> out(n);
  std::vector<cv::Mat> sum(n);
  int64_t dropped = 0;
  for (int got = 0; got < averaging;) {
    const uint64_t id = src.trigger();
    std::vector<Frame> set(n);
    bool complete = true;
    for (int k = 0; k < n; ++k) {
      set[k] = src.grab(k, id, opt.timeout_s);
      if (set[k].status == FrameStatus::lost)
        throw AcquisitionError(AcquisitionError::Kind::lost, k,
                               set[k].message.empty() ? "camera '" + src.camera_name(k) + "' is lost" : set[k].message);
      complete = complete && set[k].status == FrameStatus::ok && set[k].trigger_id == id && !set[k].image.empty();
    }
    if (!complete) {
      if (++dropped > opt.max_dropped) {
        std::string why;
        for (const Frame& f : set)
          if (f.status != FrameStatus::ok) why = f.message.empty() ? std::string(frame_status_name(f.status)) : f.message;
        throw AcquisitionError(AcquisitionError::Kind::incomplete, -1,
                               std::to_string(dropped) + " sets of frames in a row were incomplete or late (last: " + why + ")");
      }
      continue;
    }
    for (int k = 0; k < n; ++k) {
      Frame& f = set[k];
      if (got == 0) {
        out[k] = f;
        out[k].stream = {};
        if (averaging > 1) sum[k] = cv::Mat::zeros(f.image.size(), CV_32S);  // exact: 1000 x 65535 < 2^31
      }
      if (f.image.size() != out[k].image.size() || f.image.type() != out[k].image.type())
        throw AcquisitionError(AcquisitionError::Kind::config, k,
                               "camera '" + src.camera_name(k) + "' changed its image size or format while averaging");
      if (averaging > 1) cv::add(sum[k], f.image, sum[k], cv::noArray(), CV_32S);
      out[k].stream.missing_packets += f.stream.missing_packets;
      out[k].stream.resent_packets += f.stream.resent_packets;
      out[k].frame_id = f.frame_id;
      out[k].timestamp_ns = f.timestamp_ns;
      out[k].trigger_id = f.trigger_id;
    }
    ++got;
  }
  for (int k = 0; k < n; ++k) {
    if (averaging > 1) sum[k].convertTo(out[k].image, out[k].image.type(), 1.0 / averaging);  // rounds to nearest
    out[k].averaged_frames = averaging;
    out[k].stream.frames_dropped = dropped;
  }
  return out;
}

recordings::CameraShot camera_shot(const Frame& f, const CameraConfig& c) {
  recordings::CameraShot s;
  s.image = f.image;
  s.full_scale_dn = f.full_scale_dn;
  s.pixel_format = pixel_format_name(c.pixel_format);
  s.exposure_s = c.exposure_s;
  s.gain_db = c.gain_db;
  s.averaged_frames = f.averaged_frames;
  s.frame_id = f.frame_id;
  s.timestamp_ns = f.timestamp_ns;
  s.stream = f.stream;
  return s;
}

}  // namespace stiffscope::acquisition
