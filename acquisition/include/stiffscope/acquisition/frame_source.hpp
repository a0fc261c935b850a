// acquisition/frame_source.hpp - the cameras of the rig as one interface: configure (exposure, gain, pixel format,
// averaging), trigger all cameras at once, grab each camera's frame of that trigger. The simulated pair (rendering the
// plate through the rig's camera models, sim_stereo.hpp) and GigE cameras through Aravis sit behind it;
// grab_set() does what every backend shares: pairing by trigger, dropping incomplete sets, averaging.
#pragma once
#include <cstdint>
#include <opencv2/core.hpp>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include "stiffscope/recordings/session.hpp"

namespace stiffscope::acquisition {

// GenICam pixel formats of monochrome cameras. Mono12 and Mono12Packed arrive as 16-bit words holding 0..4095.
enum class PixelFormat { Mono8, Mono12, Mono12Packed, Mono16 };
const char* pixel_format_name(PixelFormat f);  // "Mono8", ... (GenICam's names)
std::optional<PixelFormat> parse_pixel_format(const std::string& name);
double full_scale_dn(PixelFormat f);  // 255, 4095, 4095, 65535
int image_depth(PixelFormat f);       // CV_8U or CV_16U

// How one camera takes its images.
struct CameraConfig {
  double exposure_s = 0.01;
  double gain_db = 0;
  PixelFormat pixel_format = PixelFormat::Mono12;
  int averaging = 1;          // frames averaged into one image by grab_set (one trigger each), >= 1
  int packet_size_bytes = 0;  // GigE Vision stream packet size; 0 = the camera's default (ignored by the simulation)
  // Empty when usable; else one phrase naming the setting ("exposure_s must be within 1 us and 10 s").
  std::string check() const;
};

enum class FrameStatus {
  ok,
  incomplete,  // the buffer did not arrive whole (missing packets): never use its image
  timeout,     // no frame for this trigger within the timeout
  lost,        // the camera is gone (GigE control lost, unplugged): nothing more will come from it
};
const char* frame_status_name(FrameStatus s);

// One camera's frame of one trigger.
struct Frame {
  int camera = 0;               // index in the source (= the rig's camera index)
  FrameStatus status = FrameStatus::ok;
  uint64_t trigger_id = 0;      // the trigger it answers (sets are paired by trigger, never by frame id)
  int64_t frame_id = -1;        // the camera's own frame (block) id, -1 unknown
  int64_t timestamp_ns = -1;    // the camera's timestamp, -1 unknown
  cv::Mat image;                // CV_8U (Mono8) or CV_16U (the others); empty unless status is ok
  double full_scale_dn = 255;
  int averaged_frames = 1;
  recordings::StreamStats stream;  // packets missing / resent in this frame; frames_dropped: incomplete sets before it
  std::string message;          // status != ok: one sentence naming the camera
};

// Configuration and acquisition errors: one sentence naming the camera and the setting.
class AcquisitionError : public std::runtime_error {
 public:
  enum class Kind { config, lost, incomplete };  // a setting refused, a camera gone, too many incomplete sets
  AcquisitionError(Kind kind, int camera, const std::string& message) : std::runtime_error(message), kind_(kind), camera_(camera) {}
  Kind kind() const { return kind_; }
  int camera() const { return camera_; }

 private:
  Kind kind_;
  int camera_;
};

// A set of cameras triggered together. Implementations never block longer than the timeout they are given, even on a
// camera that died.
class FrameSource {
 public:
  virtual ~FrameSource() = default;
  virtual int camera_count() const = 0;
  virtual std::string camera_name(int camera) const = 0;
  // Applies `c` to one camera. Throws AcquisitionError (Kind::config) naming the camera and the setting if the camera
  // cannot take it (a pixel format it lacks, an exposure outside its range).
  virtual void configure(int camera, const CameraConfig& c) = 0;
  virtual CameraConfig config(int camera) const = 0;
  // Fires one trigger for every camera (a software trigger, or arming for a hardware trigger line) and returns its id.
  virtual uint64_t trigger() = 0;
  // `camera`'s frame of trigger `trigger_id`, waiting at most `timeout_s`; a frame whose status is not ok is returned as
  // such (never thrown).
  virtual Frame grab(int camera, uint64_t trigger_id, double timeout_s) = 0;

  // configure() for every camera.
  void configure_all(const CameraConfig& c);
};

struct GrabOptions {
  double timeout_s = 2.0;   // per frame
  int max_dropped = 20;     // incomplete or timed-out sets tolerated for one grab_set before it gives up
  int averaging = 0;        // sets averaged; 0: the cameras' own setting (CameraConfig::averaging)
};

// One synchronised set of images, one per camera: trigger, take every camera's frame of that trigger; a set with any
// frame that is not ok is dropped, counted and triggered again. With averaging N (every camera must have the same),
// N complete sets are averaged (the mean, rounded). The frames returned hold the averaged images, averaged_frames = N,
// the packets of the kept frames summed, frames_dropped = sets dropped, and the frame id and timestamp of the last
// frame. Throws AcquisitionError: Kind::lost at once when a camera is gone, Kind::incomplete after max_dropped sets.
std::vector<Frame> grab_set(FrameSource& source, const GrabOptions& options = {});

// A frame as the session writer records it (recordings::SessionWriter::append).
recordings::CameraShot camera_shot(const Frame& frame, const CameraConfig& config);

}  // namespace stiffscope::acquisition
