// acquisition/aravis_source.hpp - GigE Vision cameras through Aravis behind the frame-source interface: opened by IP or
// serial number (from the rig file's connection), Mono8 / Mono12 / Mono12Packed / Mono16, exposure, gain and packet
// size; a buffer pool and a grab thread per camera; a software trigger or a hardware trigger line for a synchronised
// pair; frames matched to triggers by time (the camera's timestamps mapped onto the host clock, never by frame id);
// any buffer whose status is not success is an incomplete frame; per-frame stream statistics; a camera whose control
// channel is lost ('control-lost', or a control channel that stops answering) is reported lost at once, and no call
// waits on a dead camera longer than the timeout it was given.
#pragma once
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "stiffscope/acquisition/frame_source.hpp"
#include "stiffscope/vision/rig.hpp"

namespace stiffscope::acquisition {

// How to reach one camera.
struct GigECamera {
  std::string name;    // the rig's camera name (messages, the session's camera list)
  std::string ip;      // IPv4 address; opened directly
  std::string serial;  // serial number: checked against the camera opened by IP, or looked up by discovery without one
  int width_px = 0, height_px = 0;  // the image size to set (the rig's image_size_px); 0: the camera's current size
  std::string netns;   // the network namespace to open it in (fake cameras in tests, fake_gige.hpp; a camera there
                       // without an IP is that namespace's 127.0.0.1, checked by serial); empty: ours
  std::string describe() const;  // "camera 'left' (127.0.0.1, serial GV01)"
};

// The rig's cameras as GigE cameras. Throws std::invalid_argument naming the rig file and the camera when one is not
// of kind gige or has neither an IP nor a serial, or when two cameras share a name, an IP or a serial.
// `netns`: one namespace per camera (or empty for none), e.g. from STIFFSCOPE_GIGE_NETNS (see gige_netns_from_env).
std::vector<GigECamera> gige_cameras(const vision::StereoRig& rig, const std::vector<std::string>& netns = {});

// STIFFSCOPE_GIGE_NETNS="stiffL,stiffR": the network namespaces of the rig's cameras, in order (tests with fake
// cameras); empty when unset.
std::vector<std::string> gige_netns_from_env();

// A lost camera's Aravis objects are released on a thread of their own (their last commands to the dead camera time
// out, about 10 s), so that closing a source whose camera died is immediate. Opening an AravisSource waits for them.
int aravis_releases_pending();                // releases still running
void wait_for_aravis_releases(double max_s);  // until none is running, or max_s has passed

enum class TriggerMode { software, hardware };

struct AravisOptions {
  TriggerMode trigger = TriggerMode::software;
  std::string trigger_line = "Line0";  // hardware: the input line the trigger pulse is wired to (TriggerSource)
  int buffers = 8;                     // the buffer pool per camera (4 to 64)
  // The frames of one trigger are one set only if their exposure times (camera timestamps on the host clock) lie
  // within this of each other: a software trigger reaches the cameras one command after the other (milliseconds
  // apart); a hardware line fires them together (microseconds).
  double sync_tolerance_s = 0.05;
  bool packet_resend = true;           // ask the camera to resend lost packets (a camera that cannot: frames incomplete)
  // How long a frame with missing packets is kept waiting for them before it is given up as incomplete; 0: Aravis's
  // own (0.1 s). Shorter on a loopback or a short link without resends, where nothing late is still coming.
  double frame_retention_s = 0;
  int max_command_failures = 1;        // trigger commands that time out in a row before the camera counts as lost (each is 5 tries of 0.5 s)
  std::string check() const;           // empty when usable, else one phrase naming the option
};

// What a camera's stream did since it was opened.
struct StreamTotals {
  int64_t frames = 0;            // buffers received (complete or not)
  int64_t incomplete = 0;        // buffers whose status was not success
  int64_t missing_packets = 0;
  int64_t resent_packets = 0;
  int64_t unmatched = 0;         // frames that answered no trigger (dropped)
};

class AravisSource : public FrameSource {
 public:
  // Opens every camera (in its namespace), takes control, sets the image size and the trigger, allocates the buffer
  // pool and starts the grab threads; configure() then sets exposure, gain, pixel format and packet size. Throws
  // AcquisitionError (Kind::config) naming the camera and its IP or serial: one that does not answer (within a few
  // seconds), a serial that does not match, an image size or trigger it cannot take.
  explicit AravisSource(std::vector<GigECamera> cameras, const AravisOptions& options = {});
  ~AravisSource() override;
  AravisSource(const AravisSource&) = delete;
  AravisSource& operator=(const AravisSource&) = delete;

  int camera_count() const override;
  std::string camera_name(int camera) const override;
  // Exposure (within the camera's bounds), gain in dB (a camera without a 'Gain' feature in dB takes only 0), pixel
  // format (one it offers; the message lists those it offers), packet size. Acquisition is stopped and restarted.
  void configure(int camera, const CameraConfig& c) override;
  CameraConfig config(int camera) const override;
  // Software: a TriggerSoftware command to every camera (sent by each camera's own thread, so this never blocks);
  // hardware: marks the moment from which the next pulse's frames answer this trigger.
  uint64_t trigger() override;
  Frame grab(int camera, uint64_t trigger_id, double timeout_s) override;

  const GigECamera& camera(int camera) const;
  bool lost(int camera) const;
  StreamTotals totals(int camera) const;

 private:
  void open_all(const std::vector<GigECamera>& cameras);
  void close_all();
  struct Cam;
  void check_camera(int camera) const;
  std::vector<std::unique_ptr<Cam>> cams_;
  AravisOptions opt_;
  uint64_t next_trigger_ = 1;
};

}  // namespace stiffscope::acquisition
