// recordings/src/session_writer.cc - the one session writer: crash-safe, append-only, resumable (FORMAT.md).
//
// A capture is written into captures/NNNNN.partial/ (every file fsync'ed, then the folder), renamed to captures/NNNNN
// (then captures/ fsync'ed) and only then recorded in session.json (temporary file, fsync, rename, fsync of the
// folder). So at any moment the folder holds the complete listed captures plus at most one leftover of the capture
// being written: a .partial folder (half-written: resuming removes it) or a complete folder not yet listed (resuming
// checks it in full and records it).
#include <fcntl.h>
#include <sys/file.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <utility>
#include <opencv2/imgcodecs.hpp>

#include "session_format.hpp"
#include "stiffscope/recordings/atomic_file.hpp"
#include "stiffscope/recordings/sha256.hpp"

namespace stiffscope::recordings {

using namespace detail;
using Kind = SessionError::Kind;

namespace {

[[noreturn]] void refuse(const fs::path& dir, const std::string& why, int capture = -1, const std::string& field = "") {
  throw SessionError(Kind::refused, capture, field, dir.string() + ": " + why);
}

const char* kRoles[3] = {"device", "rig", "plan"};

const fs::path& input_of(const SessionInfo& info, int k) { return k == 0 ? info.device : k == 1 ? info.rig : info.plan; }

void check_info(const fs::path& dir, const SessionInfo& info) {
  for (int k = 0; k < 3; ++k) {
    std::error_code ec;
    if (input_of(info, k).empty()) refuse(dir, std::string("a session needs its ") + kRoles[k] + " file");
    if (!fs::is_regular_file(input_of(info, k), ec))
      refuse(dir, std::string("the ") + kRoles[k] + " file " + input_of(info, k).string() + " is not a readable file");
  }
  check_camera_names(info.cameras, dir.string(), Kind::refused);
  if (info.operator_name.size() > 200) refuse(dir, "the operator's name is longer than 200 characters");
  if (info.software_version.empty() || info.software_version.size() > 200) refuse(dir, "the software version must be 1 to 200 characters");
  if (info.notes.size() > 100000) refuse(dir, "the notes are longer than 100000 characters");
  for (const std::string* s : {&info.operator_name, &info.software_version})
    for (char ch : *s)
      if (static_cast<unsigned char>(ch) < 0x20) refuse(dir, "the operator's name and the software version must be printable");
}

bool starts_with(const std::string& s, const std::string& p) { return s.rfind(p, 0) == 0; }

// A verify/ folder of regular files (the acceptance test's record, written before the session; kVerifyFolder).
bool is_verify_folder(const fs::directory_entry& e) {
  std::error_code ec;
  if (e.path().filename() != kVerifyFolder || e.is_symlink(ec) || !e.is_directory(ec)) return false;
  for (const auto& f : fs::directory_iterator(e.path(), ec))
    if (f.is_symlink(ec) || !f.is_regular_file(ec)) return false;
  return !ec;
}

// True if `dir` holds nothing but a verify/ record written before the session (or nothing at all).
bool only_verify_record(const fs::path& dir) {
  std::error_code ec;
  for (const auto& e : fs::directory_iterator(dir, ec))
    if (!is_verify_folder(e)) return false;
  return !ec;
}

// True if `dir` holds nothing but what an interrupted creation leaves (inputs/ with input copies or their temporary
// files, an empty captures/, temporary manifests) and the acceptance test's verify/: no capture can have been taken.
bool only_creation_leftovers(const fs::path& dir) {
  std::error_code ec;
  for (const auto& e : fs::directory_iterator(dir, ec)) {
    const std::string n = e.path().filename().string();
    if (is_verify_folder(e)) continue;
    if (e.is_symlink(ec)) return false;
    if (n == "captures" && e.is_directory(ec) && fs::is_empty(e.path(), ec)) continue;
    if (starts_with(n, ".session.json.tmp") && e.is_regular_file(ec)) continue;
    if (n != "inputs" || !e.is_directory(ec)) return false;
    for (const auto& f : fs::directory_iterator(e.path(), ec)) {
      const std::string m = f.path().filename().string();
      bool known = false;
      for (const char* r : kRoles)
        known |= m == std::string(r) + ".yaml" || starts_with(m, "." + std::string(r) + ".yaml.tmp");
      if (!known || f.is_symlink(ec) || !f.is_regular_file(ec)) return false;
    }
  }
  return !ec;
}

void remove_creation_leftovers(const fs::path& dir) {
  std::error_code ec;
  for (const char* r : kRoles) {
    fs::remove(dir / "inputs" / (std::string(r) + ".yaml"), ec);
    for (const auto& f : fs::directory_iterator(dir / "inputs", ec))
      if (starts_with(f.path().filename().string(), "." + std::string(r) + ".yaml.tmp")) fs::remove(f.path(), ec);
  }
  fs::remove(dir / "inputs", ec);
  fs::remove(dir / "captures", ec);
  for (const auto& f : fs::directory_iterator(dir, ec))
    if (starts_with(f.path().filename().string(), ".session.json.tmp")) fs::remove(f.path(), ec);
  sync_folder(dir);
}

void make_folder(const fs::path& p) {
  std::error_code ec;
  if (!fs::create_directory(p, ec) || ec) refuse(p, "cannot create the folder (" + (ec ? ec.message() : "it exists") + ")");
}

std::string source_name(const fs::path& p) { return (p.is_absolute() ? p.filename() : p).generic_string(); }

}  // namespace

SessionWriter::SessionWriter(SessionWriter&& o) noexcept
    : lock_fd_(std::exchange(o.lock_fd_, -1)), dir_(std::move(o.dir_)), m_(std::move(o.m_)), start_unix_s_(o.start_unix_s_),
      broken_(o.broken_) {}

SessionWriter& SessionWriter::operator=(SessionWriter&& o) noexcept {
  if (this != &o) {
    if (lock_fd_ >= 0) ::close(lock_fd_);
    lock_fd_ = std::exchange(o.lock_fd_, -1);
    dir_ = std::move(o.dir_);
    m_ = std::move(o.m_);
    start_unix_s_ = o.start_unix_s_;
    broken_ = o.broken_;
  }
  return *this;
}

SessionWriter::~SessionWriter() {
  if (lock_fd_ >= 0) ::close(lock_fd_);
}

void SessionWriter::lock() {
  lock_fd_ = ::open(dir_.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
  if (lock_fd_ < 0) refuse(dir_, "cannot be opened to lock it");
  if (::flock(lock_fd_, LOCK_EX | LOCK_NB) != 0) {
    ::close(lock_fd_);
    lock_fd_ = -1;
    refuse(dir_, "is being written by another session writer (another capture or simulation is running on it)");
  }
}

SessionWriter SessionWriter::create(const fs::path& dir, const SessionInfo& info) {
  check_info(dir, info);
  std::error_code ec;
  if (fs::exists(fs::symlink_status(dir, ec))) {
    if (!fs::is_directory(dir, ec)) refuse(dir, "exists and is not a folder");
    if (fs::exists(dir / "session.json", ec)) refuse(dir, "already holds a session: resume it, or choose another folder");
    if (!only_verify_record(dir)) {
      if (!only_creation_leftovers(dir)) refuse(dir, "is not empty and holds no session: choose an empty or a new folder");
      remove_creation_leftovers(dir);
    }
  } else {
    const fs::path parent = dir.has_parent_path() ? dir.parent_path() : fs::path(".");
    if (!fs::is_directory(parent, ec)) refuse(dir, "cannot be created: its parent folder " + parent.string() + " does not exist");
    make_folder(dir);
    sync_folder(parent);
  }
  SessionWriter w;
  w.dir_ = dir;
  w.lock();
  if (!only_verify_record(dir)) refuse(dir, "changed while the session was being started");
  SessionManifest& m = w.m_;
  m.created_utc = utc_now(&w.start_unix_s_);
  m.operator_name = info.operator_name;
  m.software_version = info.software_version;
  m.notes = info.notes;
  m.cameras = info.cameras;
  make_folder(dir / "inputs");
  for (int k = 0; k < 3; ++k) {
    std::string bytes;
    try {
      bytes = read_text_file(input_of(info, k));
    } catch (const std::runtime_error&) {
      refuse(dir, std::string("the ") + kRoles[k] + " file " + input_of(info, k).string() + " cannot be read");
    }
    InputRecord r;
    r.role = kRoles[k];
    r.copy = {std::string("inputs/") + kRoles[k] + ".yaml", sha256_hex(bytes), bytes.size()};
    r.source = source_name(input_of(info, k));
    write_file_durably(dir / r.copy.file, bytes);
    m.inputs.push_back(r);
  }
  make_folder(dir / "captures");
  sync_folder(dir);
  write_file_durably(dir / "session.json", manifest_to_json(m).dump(1) + "\n");
  return w;
}

SessionWriter SessionWriter::resume(const fs::path& dir, const SessionInfo& info, ResumeReport* report) {
  check_info(dir, info);
  ResumeReport rep;
  std::error_code ec;
  if (!fs::exists(fs::symlink_status(dir, ec)) ||
      (fs::is_directory(dir, ec) && !fs::exists(fs::symlink_status(dir / "session.json", ec)) && only_creation_leftovers(dir))) {
    rep.created = true;
    if (report) *report = rep;
    return create(dir, info);
  }
  if (!fs::is_directory(dir, ec)) refuse(dir, "exists and is not a folder");
  if (!fs::exists(fs::symlink_status(dir / "session.json", ec)))
    refuse(dir, "is not empty and holds no session.json: it is not a session");
  SessionWriter w;
  w.dir_ = dir;
  w.lock();
  w.m_ = read_listed_part(dir, Check::checksums);
  SessionManifest& m = w.m_;
  for (int k = 0; k < 3; ++k) {
    std::string sha;
    try {
      sha = sha256_file(input_of(info, k));
    } catch (const std::runtime_error&) {
      refuse(dir, std::string("the ") + kRoles[k] + " file " + input_of(info, k).string() + " cannot be read");
    }
    if (sha != m.inputs[k].copy.sha256)
      refuse(dir, std::string("cannot resume: the ") + kRoles[k] + " file " + input_of(info, k).string() +
                      " is not the one this session was recorded with (" + m.inputs[k].copy.file +
                      "), so the folder belongs to another " + kRoles[k] + " or the file changed",
             -1, std::string("inputs.") + kRoles[k]);
  }
  if (info.cameras != m.cameras) refuse(dir, "cannot resume: the session was recorded with other cameras", -1, "cameras");
  const int n = static_cast<int>(m.captures.size());
  const Leftover left = scan_captures(dir, n);
  if (left.what == Leftover::What::unlisted) {
    // Complete on disk (renamed into place only once every file was synced), not yet in the manifest: check it in
    // full against itself and record it.
    try {
      const fs::path json = left.path / "capture.json";
      const std::string text = read_text_file(json);
      const FileRecord jr{capture_folder(left.index) + "/capture.json", sha256_hex(text), text.size()};
      m.captures.push_back(read_capture(dir, fs::canonical(dir), left.index, jr, (dir / "session.json").string(), m.captures,
                                        m.cameras, Check::images));
      write_file_durably(dir / "session.json", manifest_to_json(m).dump(1) + "\n");
      rep.adopted = left.index;
    } catch (const std::runtime_error&) {
      if (static_cast<int>(m.captures.size()) > n) m.captures.pop_back();
      fs::remove_all(left.path, ec);
      sync_folder(dir / "captures");
      rep.removed = left.index;
    }
  } else if (left.what == Leftover::What::partial) {
    fs::remove_all(left.path, ec);
    if (ec) refuse(dir, "cannot remove the incomplete capture " + left.path.string() + " (" + ec.message() + ")", left.index);
    sync_folder(dir / "captures");
    rep.removed = left.index;
  }
  for (const auto& f : fs::directory_iterator(dir, ec))
    if (starts_with(f.path().filename().string(), ".session.json.tmp")) fs::remove(f.path(), ec);
  w.start_unix_s_ = parse_utc(m.created_utc);
  rep.complete_captures = w.next_index();
  if (report) *report = rep;
  return w;
}

int SessionWriter::append(const Capture& c) {
  const int k = next_index();
  if (broken_) refuse(dir_, "an earlier capture failed to be written: resume the session before capturing again", k);
  if (k >= kMaxCaptures) refuse(dir_, "a session holds at most " + std::to_string(kMaxCaptures) + " captures", k);
  CaptureRecord r;
  static_cast<CaptureState&>(r) = c;
  r.index = k;
  if (std::isnan(c.time_s)) {
    double now = 0;
    utc_now(&now);
    r.time_s = std::max(now - start_unix_s_, m_.captures.empty() ? 0.0 : m_.captures.back().time_s);
  } else {
    r.time_s = c.time_s;
  }
  r.time_utc = utc_string(start_unix_s_ + (std::isfinite(r.time_s) ? r.time_s : 0));
  if (r.encoder_counts.size() > 16)
    refuse(dir_, "capture " + std::to_string(k) + " field 'encoder_counts' holds more than 16 counts", k, "encoder_counts");
  if (c.cameras.size() != m_.cameras.size())
    refuse(dir_, "capture " + std::to_string(k) + " field 'cameras' holds " + std::to_string(c.cameras.size()) +
                     " images, the session has " + std::to_string(m_.cameras.size()) + " cameras",
           k, "cameras");
  std::vector<std::vector<uchar>> png(c.cameras.size());
  for (size_t q = 0; q < c.cameras.size(); ++q) {
    const CameraShot& s = c.cameras[q];
    const std::string f = "cameras[" + std::to_string(q) + "]";
    auto bad = [&](const std::string& field, const std::string& why) {
      refuse(dir_, "capture " + std::to_string(k) + " field '" + f + "." + field + "' " + why, k, f + "." + field);
    };
    if (s.image.empty() || s.image.channels() != 1 || (s.image.depth() != CV_8U && s.image.depth() != CV_16U))
      bad("image", "must be a 1-channel 8- or 16-bit image");
    CameraRecord cr;
    static_cast<CameraSettings&>(cr) = s;
    cr.name = m_.cameras[q];
    cr.width_px = s.image.cols;
    cr.height_px = s.image.rows;
    cr.bit_depth = s.image.depth() == CV_8U ? 8 : 16;
    const double max_dn = cr.bit_depth == 8 ? 255 : 65535;
    cr.full_scale_dn = s.full_scale_dn == 0 ? max_dn : s.full_scale_dn;
    if (!(cr.full_scale_dn >= 1 && cr.full_scale_dn <= max_dn)) bad("full_scale_dn", "must be within 1 to " + std::to_string(int(max_dn)) + " DN");
    double lo = 0, hi = 0;
    cv::minMaxLoc(s.image, &lo, &hi);
    if (hi > cr.full_scale_dn) bad("image", "holds values above its full scale " + std::to_string(cr.full_scale_dn) + " DN");
    // Lossless PNG; level 1 of zlib: the images are noisy, so more effort buys little and costs time.
    if (!cv::imencode(".png", s.image, png[q], {cv::IMWRITE_PNG_COMPRESSION, 1})) bad("image", "could not be encoded as PNG");
    const std::string_view bytes(reinterpret_cast<const char*>(png[q].data()), png[q].size());
    cr.image = {capture_folder(k) + "/" + camera_file(static_cast<int>(q)), sha256_hex(bytes), bytes.size()};
    r.cameras.push_back(cr);
  }
  check_capture(r, m_.captures, m_.cameras, dir_.string(), Kind::refused);

  const fs::path caps = dir_ / "captures", final_dir = dir_ / capture_folder(k);
  const fs::path staging = caps / (fs::path(capture_folder(k)).filename().string() + kPartialSuffix);
  std::error_code ec;
  if (fs::exists(fs::symlink_status(staging, ec)) || fs::exists(fs::symlink_status(final_dir, ec)))
    refuse(dir_, "capture " + std::to_string(k) + " already has a folder: resume the session to clean it up", k);
  try {
    make_folder(staging);
    for (size_t q = 0; q < png.size(); ++q)
      write_new_file_synced(staging / camera_file(static_cast<int>(q)),
                            std::string_view(reinterpret_cast<const char*>(png[q].data()), png[q].size()));
    const std::string json = capture_to_json(r).dump(1) + "\n";
    write_new_file_synced(staging / "capture.json", json);
    sync_folder(staging);
    fs::rename(staging, final_dir, ec);
    if (ec) refuse(dir_, "cannot move capture " + std::to_string(k) + " into place (" + ec.message() + ")", k);
    sync_folder(caps);
    r.json = {capture_folder(k) + "/capture.json", sha256_hex(json), json.size()};
    m_.captures.push_back(r);
    write_file_durably(dir_ / "session.json", manifest_to_json(m_).dump(1) + "\n");
  } catch (...) {
    broken_ = true;  // the folder is left as a crash would leave it: resume() cleans it up or records the capture
    throw;
  }
  return k;
}

void check_verify_target(const fs::path& dir) {
  std::error_code ec;
  if (fs::exists(fs::symlink_status(dir, ec))) {
    if (!fs::is_directory(dir, ec)) refuse(dir, "exists and is not a folder");
    if (fs::exists(fs::symlink_status(dir / "session.json", ec)))
      refuse(dir, "already holds a session: the acceptance test is written into a session folder before its capture");
    if (fs::exists(fs::symlink_status(dir / kVerifyRecord, ec))) refuse(dir, "already holds an acceptance test's record (verify/verify.json)");
    if (fs::exists(fs::symlink_status(dir / kVerifyFolder, ec)) && !fs::is_directory(fs::symlink_status(dir / kVerifyFolder, ec)))
      refuse(dir, "holds a verify that is not a folder");
  } else {
    const fs::path parent = dir.has_parent_path() ? dir.parent_path() : fs::path(".");
    if (!fs::is_directory(parent, ec)) refuse(dir, "cannot be created: its parent folder " + parent.string() + " does not exist");
  }
}

void write_verify_record(const fs::path& dir, const std::string& json_text) {
  check_verify_target(dir);
  std::error_code ec;
  if (!fs::exists(dir, ec)) {
    make_folder(dir);
    sync_folder(dir.has_parent_path() ? dir.parent_path() : fs::path("."));
  }
  if (!fs::exists(dir / kVerifyFolder, ec)) {
    make_folder(dir / kVerifyFolder);
    sync_folder(dir);
  }
  write_file_durably(dir / kVerifyRecord, json_text);
}

}  // namespace stiffscope::recordings
