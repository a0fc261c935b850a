// recordings/session.hpp - a measurement session on disk (recordings/FORMAT.md): the one writer that the twin, the
// lab's capture and the tests use (crash-safe, append-only, resumable) and a validating reader that names the capture
// and field at fault.
#pragma once
#include <array>
#include <cstdint>
#include <filesystem>
#include <limits>
#include <opencv2/core.hpp>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

namespace stiffscope::recordings {

inline constexpr const char* kSessionFormat = "stiffscope-session-1";
inline constexpr const char* kCaptureFormat = "stiffscope-capture-1";
inline constexpr int kMaxCaptures = 100000;  // captures/NNNNN
// The acceptance test's record written into the session folder before the capture (`stiffscope verify --session`,
// FORMAT.md "The rig's acceptance test"): the writer starts a session in a folder that holds only this folder.
inline constexpr const char* kVerifyFolder = "verify";
inline constexpr const char* kVerifyRecord = "verify/verify.json";

// "stiffscope <version>" of this build (the manifest's software_version by default).
std::string software_version();

// A problem with a session folder: what() is one sentence naming the file, the capture (if any) and the field.
class SessionError : public std::runtime_error {
 public:
  enum class Kind {
    not_a_session,  // no session.json: an empty folder, another folder, or a session whose creation was interrupted
    incomplete,     // the one capture the writer was writing when it stopped (resuming redoes or completes it)
    invalid,        // anything else: missing file, checksum, schema version, path, symlink, truncated image, field
    refused,        // the writer refuses the request (bad capture data, another plan's session, folder not empty)
  };
  SessionError(Kind kind, int capture, std::string field, const std::string& message)
      : std::runtime_error(message), kind_(kind), capture_(capture), field_(std::move(field)) {}
  Kind kind() const { return kind_; }
  int capture() const { return capture_; }            // -1 when the problem is not in one capture
  const std::string& field() const { return field_; }  // e.g. "cameras[1].sha256"; empty when no one field

 private:
  Kind kind_;
  int capture_;
  std::string field_;
};

// ---- what is recorded ----

struct StreamStats {
  int64_t missing_packets = 0;  // packets the camera's stream lost in the frames kept (GigE Vision)
  int64_t resent_packets = 0;   // packets recovered by resend requests
  int64_t frames_dropped = 0;   // incomplete frames thrown away before this one was kept
};

// How one camera's image was taken (recorded with it).
struct CameraSettings {
  double full_scale_dn = 0;        // the sensor's full scale in the stored values (255, 4095, 65535; 0 = of the depth)
  std::string pixel_format;        // the camera's format, e.g. "Mono8", "Mono12", "Mono12Packed", "Mono16"
  double exposure_s = 0;           // > 0
  double gain_db = 0;
  int averaged_frames = 1;         // frames averaged into this image (>= 1)
  int64_t frame_id = -1;           // the camera's frame id of the (last) frame, -1 unknown
  int64_t timestamp_ns = -1;       // the camera's timestamp of the (last) frame, -1 unknown
  StreamStats stream;
};

// One camera's image of a capture, as handed to the writer.
struct CameraShot : CameraSettings {
  cv::Mat image;  // single channel, CV_8U or CV_16U (stored losslessly as PNG)
};

enum class Role { reference, loaded };  // reference = unloaded

// The commanded state of a capture (recorded with it).
struct CaptureState {
  Role role = Role::reference;
  int reference_capture = -1;        // loaded: the index of its unloaded reference capture (same node); reference: -1
  std::array<double, 3> node_mm{};   // the commanded node (device axes u1 u2 u3), mm
  int load_axis = 0;                 // 1, 2 or 3 (u1 u2 u3); 0 = none (allowed for a reference only)
  int load_sign = 0;                 // +1 or -1 (0 with load_axis 0)
  double load_level_n = 0;           // the nominal load magnitude, N (0 for a reference, > 0 when loaded)
  std::string branch = "loading";    // "loading" | "unloading"
  int repetition = 0;
  int plan_item = -1;                // index of the plan's expanded measurement it records, -1 none
  double time_s = std::numeric_limits<double>::quiet_NaN();  // seconds since the session start; NaN = now (writer)
  std::vector<int64_t> encoder_counts;  // the joint encoders' counts when the images were taken (may be empty)
  // The campaign label of the load, e.g. "+u1"; empty without an axis.
  std::string direction() const;
};

// What a capture driver hands to SessionWriter::append: the commanded state and the images of the cameras.
struct Capture : CaptureState {
  std::vector<CameraShot> cameras;  // one per camera of the session, in the manifest's order
};

struct FileRecord {
  std::string file;    // path relative to the session folder, '/'-separated
  std::string sha256;  // of the file's bytes
  uint64_t bytes = 0;
};

struct CameraRecord : CameraSettings {
  std::string name;
  FileRecord image;  // file relative to the session folder (FORMAT.md stores it relative to the capture)
  int width_px = 0, height_px = 0, bit_depth = 0;
};

struct CaptureRecord : CaptureState {
  int index = 0;
  std::string time_utc;
  std::vector<CameraRecord> cameras;
  FileRecord json;  // captures/NNNNN/capture.json, as listed in the manifest
};

struct InputRecord {
  std::string role;    // "device", "rig", "plan"
  FileRecord copy;     // inputs/<role>.yaml
  std::string source;  // the path as given when recorded (relative; only the file name if it was absolute)
};

struct SessionManifest {
  std::string format = kSessionFormat;
  std::string created_utc;       // ISO 8601, UTC, e.g. 2025-01-31T14:05:09.125Z
  std::string operator_name;
  std::string software_version;
  std::string notes;
  std::vector<std::string> cameras;  // camera names, in image order (cam0.png = cameras[0], the rig's camera 0)
  std::vector<InputRecord> inputs;   // device, rig, plan (this order)
  std::vector<CaptureRecord> captures;
  const InputRecord& input(const std::string& role) const;
};

// ---- reading ----

enum class Check {
  metadata,   // manifest, every capture.json (checksums), the input copies (checksums), and every image's existence,
              // size, path and symlinks; the images' own checksums are checked when they are read (image())
  checksums,  // also the SHA-256 of every image
  images,     // also decodes every image and checks its size and bit depth (a full validation)
};

class SessionReader {
 public:
  // Opens and validates a session folder; throws SessionError naming the file, capture and field at fault.
  // A folder whose writer stopped mid-capture is refused with Kind::incomplete naming that capture.
  static SessionReader open(const std::filesystem::path& dir, Check check = Check::metadata);

  const std::filesystem::path& dir() const { return dir_; }
  const SessionManifest& manifest() const { return m_; }
  const std::vector<CaptureRecord>& captures() const { return m_.captures; }
  // The copy of an input file inside the session ("device", "rig" or "plan").
  std::filesystem::path input_path(const std::string& role) const;
  // Throws SessionError (Kind::refused) if `file` is not byte for byte the input recorded as `role`
  // ("... the rig file changed since it was recorded").
  void check_same_input(const std::string& role, const std::filesystem::path& file) const;
  // Reads, checks (size, SHA-256, decoding, width, height, depth) and returns a capture's image.
  cv::Mat image(int capture, int camera) const;

 private:
  std::filesystem::path dir_;
  SessionManifest m_;
};

// Full validation: SessionReader::open(dir, Check::images). Throws SessionError.
void validate_session(const std::filesystem::path& dir);

// ---- writing ----

struct SessionInfo {
  std::filesystem::path device, rig, plan;  // the input files; copied into DIR/inputs/ with their SHA-256
  std::string operator_name;
  std::string notes;
  std::string software_version = recordings::software_version();
  std::vector<std::string> cameras = {"cam0", "cam1"};
};

// What resuming found and did.
struct ResumeReport {
  int complete_captures = 0;  // captures recorded before the stop (including an adopted one)
  int adopted = -1;           // a capture that was complete on disk but not yet in the manifest, now recorded
  int removed = -1;           // a half-written capture that was removed (to be captured again)
  bool created = false;       // the folder held no session (or an interrupted creation): a new one was started
};

// The one session writer. Every append() is durable when it returns: a crash at any moment leaves the session
// valid, or valid but for the one capture being written, which the next resume redoes (half-written) or records
// (complete but not in the manifest). Complete captures are never touched. A writer holds an exclusive lock on its
// folder (flock) for its lifetime, so a second writer (another `capture --resume`) is refused while it runs; a killed
// writer's lock goes with its process. Not thread-safe (one capture driver); movable, not copyable.
class SessionWriter {
 public:
  SessionWriter(SessionWriter&& o) noexcept;
  SessionWriter& operator=(SessionWriter&& o) noexcept;
  SessionWriter(const SessionWriter&) = delete;
  SessionWriter& operator=(const SessionWriter&) = delete;
  ~SessionWriter();

  // Starts a new session in `dir`, which must not exist (its parent must) or be empty.
  static SessionWriter create(const std::filesystem::path& dir, const SessionInfo& info);
  // Continues the session in `dir`: validates what is recorded, cleans up the one incomplete capture. The input
  // files of `info` must be the ones the session was recorded with (else: another plan's or rig's session).
  // A folder that is empty or whose creation was interrupted is created afresh (report.created).
  static SessionWriter resume(const std::filesystem::path& dir, const SessionInfo& info, ResumeReport* report = nullptr);

  const std::filesystem::path& dir() const { return dir_; }
  const SessionManifest& manifest() const { return m_; }
  const std::vector<CaptureRecord>& captures() const { return m_.captures; }
  int next_index() const { return static_cast<int>(m_.captures.size()); }

  // Validates `c` (SessionError Kind::refused naming the field), writes it as capture next_index() and records it in
  // the manifest. Returns its index.
  int append(const Capture& c);

 private:
  SessionWriter() = default;
  void lock();  // takes the folder's lock (SessionError Kind::refused if another writer holds it)
  int lock_fd_ = -1;
  std::filesystem::path dir_;
  SessionManifest m_;
  double start_unix_s_ = 0;
  bool broken_ = false;  // a write failed: the folder is as a crash leaves it, resume() first
};

// The acceptance test's record before a session (`stiffscope verify --session DIR`, FORMAT.md): check_verify_target
// throws SessionError (one sentence naming the folder) when DIR cannot take it: DIR is not a folder, already holds a
// session (the record belongs before the capture) or a record (never written over), or its parent is missing.
// write_verify_record checks the same, creates DIR if missing and DIR/verify/, and writes verify/verify.json durably
// (complete or not at all). The session writer then starts the session in that folder (SessionWriter::create).
void check_verify_target(const std::filesystem::path& dir);
void write_verify_record(const std::filesystem::path& dir, const std::string& json_text);

}  // namespace stiffscope::recordings
