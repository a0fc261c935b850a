// recordings/src/session_format.cc - the JSON of session.json and capture.json and the checks on them (FORMAT.md).
#include "session_format.hpp"

#include <sys/stat.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <cctype>
#include <ctime>
#include <fstream>
#include <opencv2/imgcodecs.hpp>
#include <set>
#include <sstream>

#include "stiffscope/recordings/sha256.hpp"

namespace stiffscope::recordings::detail {
namespace {

using Kind = SessionError::Kind;

std::string where(const std::string& file, int capture, const std::string& field) {
  std::string s = file + ":";
  if (capture >= 0) s += " capture " + std::to_string(capture);
  if (!field.empty()) s += " field '" + field + "'";
  return s;
}

[[noreturn]] void fail(Kind kind, const std::string& file, int capture, const std::string& field, const std::string& why) {
  throw SessionError(kind, capture, field, where(file, capture, field) + " " + why);
}

bool printable(const std::string& s) {
  return std::none_of(s.begin(), s.end(), [](char ch) { return static_cast<unsigned char>(ch) < 0x20 || ch == 0x7f; });
}

// The fields of one JSON object, each checked for presence, type and range; errors name the file, capture and field.
class Obj {
 public:
  Obj(const json& j, const std::string& file, int capture, std::string prefix, Kind kind = Kind::invalid)
      : j_(j), file_(file), capture_(capture), prefix_(std::move(prefix)), kind_(kind) {}

  [[noreturn]] void fail(const std::string& key, const std::string& why) const {
    detail::fail(kind_, file_, capture_, prefix_ + key, why);
  }
  // Refuses keys that the format does not have (a typo, or a newer format under an old name).
  void only(std::initializer_list<const char*> keys) const {
    for (auto it = j_.begin(); it != j_.end(); ++it)
      if (std::none_of(keys.begin(), keys.end(), [&](const char* k) { return it.key() == k; }))
        fail(it.key(), "is not a field of this format");
  }
  const json& at(const std::string& key) const {
    const auto it = j_.find(key);
    if (it == j_.end()) fail(key, "is missing");
    return *it;
  }
  bool is_null(const std::string& key) const { return at(key).is_null(); }
  std::string str(const std::string& key, size_t max_len, bool allow_empty = false) const {
    const json& v = at(key);
    if (!v.is_string()) fail(key, "must be a string");
    const std::string s = v.get<std::string>();
    if (s.empty() && !allow_empty) fail(key, "must not be empty");
    if (s.size() > max_len) fail(key, "is longer than " + std::to_string(max_len) + " characters");
    if (!printable(s)) fail(key, "holds control characters");
    return s;
  }
  double number(const std::string& key, double lo, double hi, const std::string& unit) const {
    const json& v = at(key);
    if (!v.is_number()) fail(key, "must be a number (" + unit + ")");
    const double x = v.get<double>();
    if (!std::isfinite(x) || x < lo || x > hi) {
      std::ostringstream s;
      s << "must be within " << lo << " to " << hi << " " << unit;
      fail(key, s.str());
    }
    return x;
  }
  int64_t integer(const std::string& key, int64_t lo, int64_t hi) const { return integer_value(at(key), key, lo, hi); }
  // An integer or null (null gives `null_value`).
  int64_t integer_or_null(const std::string& key, int64_t lo, int64_t hi, int64_t null_value) const {
    return is_null(key) ? null_value : integer(key, lo, hi);
  }
  int64_t integer_value(const json& v, const std::string& key, int64_t lo, int64_t hi) const {
    if (!v.is_number_integer()) fail(key, "must be an integer");
    if (v.is_number_unsigned() && v.get<uint64_t>() > static_cast<uint64_t>(INT64_MAX))
      fail(key, "must be within " + std::to_string(lo) + " to " + std::to_string(hi));
    const int64_t x = v.get<int64_t>();
    if (x < lo || x > hi) fail(key, "must be within " + std::to_string(lo) + " to " + std::to_string(hi));
    return x;
  }
  const json& array(const std::string& key, size_t min_n, size_t max_n) const {
    const json& v = at(key);
    if (!v.is_array()) fail(key, "must be an array");
    if (v.size() < min_n || v.size() > max_n)
      fail(key, min_n == max_n ? "must hold " + std::to_string(min_n) + " entries"
                               : "must hold " + std::to_string(min_n) + " to " + std::to_string(max_n) + " entries");
    return v;
  }
  Obj object(const std::string& key) const { return object_value(at(key), key); }
  Obj object_value(const json& v, const std::string& key) const {
    if (!v.is_object()) fail(key, "must be an object");
    return Obj(v, file_, capture_, prefix_ + key + ".", kind_);
  }
  const std::string& file() const { return file_; }

 private:
  const json& j_;
  const std::string& file_;
  int capture_;
  std::string prefix_;
  Kind kind_;
};

FileRecord file_record(const Obj& o, const std::string& file_key, int64_t max_bytes) {
  FileRecord r;
  r.file = o.str(file_key, 4096);
  r.sha256 = o.str("sha256", 64);
  if (!is_sha256_hex(r.sha256)) o.fail("sha256", "must be 64 lower-case hex digits");
  r.bytes = static_cast<uint64_t>(o.integer("bytes", 0, max_bytes));
  return r;
}

std::string axis_name(int axis) { return "u" + std::to_string(axis); }

constexpr int64_t kMaxFileBytes = int64_t(1) << 32;  // 4 GiB
constexpr const char* kUtcExample = "YYYY-MM-DDThh:mm:ss.sssZ";

void check_utc(const Obj& o, const std::string& key, const std::string& s) {
  if (!std::isfinite(parse_utc(s))) o.fail(key, "= " + quote(s) + " is not an ISO 8601 UTC time " + kUtcExample);
}

const char* role_name(Role r) { return r == Role::reference ? "reference" : "loaded"; }

}  // namespace

std::string quote(const std::string& s) {
  std::string o = "'";
  for (size_t i = 0; i < s.size() && i < 40; ++i) {
    const unsigned char ch = static_cast<unsigned char>(s[i]);
    o += (ch < 0x20 || ch == 0x7f || ch >= 0x80) ? '?' : static_cast<char>(ch);
  }
  if (s.size() > 40) o += "...";
  return o + "'";
}

std::string capture_folder(int index) {
  char b[32];
  std::snprintf(b, sizeof b, "captures/%05d", index);
  return b;
}

std::string camera_file(int camera) { return "cam" + std::to_string(camera) + ".png"; }

json parse_json(const std::string& text, const std::string& file, int capture) {
  // Duplicate keys are refused (nlohmann keeps the last one silently): a set of keys per open object.
  std::vector<std::set<std::string>> keys;
  std::string dup;
  const json::parser_callback_t cb = [&](int, json::parse_event_t ev, json& parsed) {
    if (ev == json::parse_event_t::object_start) keys.emplace_back();
    else if (ev == json::parse_event_t::object_end && !keys.empty()) keys.pop_back();
    else if (ev == json::parse_event_t::key && !keys.empty() && parsed.is_string() && dup.empty() &&
             !keys.back().insert(parsed.get<std::string>()).second)
      dup = parsed.get<std::string>();
    return true;
  };
  json j;
  try {
    j = json::parse(text, cb);
  } catch (const json::parse_error& e) {
    const size_t at = std::min<size_t>(e.byte ? e.byte - 1 : 0, text.size());
    const size_t line = 1 + static_cast<size_t>(std::count(text.begin(), text.begin() + static_cast<long>(at), '\n'));
    fail(Kind::invalid, file, capture, "", "is not valid JSON (line " + std::to_string(line) + ")");
  } catch (const json::exception&) {
    fail(Kind::invalid, file, capture, "", "is not valid JSON (a number is out of range)");
  }
  if (!dup.empty()) fail(Kind::invalid, file, capture, dup, "appears twice in one object");
  if (!j.is_object()) fail(Kind::invalid, file, capture, "", "must hold a JSON object");
  return j;
}

// ---- session.json ----

SessionManifest manifest_from_json(const json& j, const std::string& file) {
  const Obj o(j, file, -1, "");
  SessionManifest m;
  m.format = o.str("format", 64);
  if (m.format != kSessionFormat)
    o.fail("format", "= " + quote(m.format) + " is an unknown schema version (this reader knows " + kSessionFormat + ")");
  o.only({"format", "created_utc", "operator", "software_version", "notes", "cameras", "inputs", "captures"});
  m.created_utc = o.str("created_utc", 64);
  check_utc(o, "created_utc", m.created_utc);
  m.operator_name = o.str("operator", 200, true);
  m.software_version = o.str("software_version", 200);
  m.notes = o.str("notes", 100000, true);
  const json& cams = o.array("cameras", 1, 8);
  for (size_t i = 0; i < cams.size(); ++i) {
    if (!cams[i].is_string()) o.fail("cameras[" + std::to_string(i) + "]", "must be a string");
    m.cameras.push_back(cams[i].get<std::string>());
  }
  check_camera_names(m.cameras, file, Kind::invalid);
  const Obj in = o.object("inputs");
  in.only({"device", "rig", "plan"});
  for (const char* role : {"device", "rig", "plan"}) {
    const Obj f = in.object(role);
    f.only({"file", "source", "sha256", "bytes"});
    InputRecord r;
    r.role = role;
    r.copy = file_record(f, "file", kMaxFileBytes);
    r.source = f.str("source", 4096);
    const std::string expected = std::string("inputs/") + role + ".yaml";
    if (r.copy.file != expected) f.fail("file", "= " + quote(r.copy.file) + " must be '" + expected + "'");
    m.inputs.push_back(r);
  }
  const json& caps = o.array("captures", 0, kMaxCaptures);
  for (size_t i = 0; i < caps.size(); ++i) {
    const std::string key = "captures[" + std::to_string(i) + "]";
    const Obj c = o.object_value(caps[i], key);
    c.only({"index", "file", "sha256", "bytes"});
    CaptureRecord r;
    r.index = static_cast<int>(c.integer("index", 0, kMaxCaptures - 1));
    if (r.index != static_cast<int>(i)) c.fail("index", "= " + std::to_string(r.index) + " must be " + std::to_string(i) + " (captures are numbered in order from 0)");
    r.json = file_record(c, "file", kMaxFileBytes);
    m.captures.push_back(r);
  }
  return m;
}

ojson manifest_to_json(const SessionManifest& m) {
  ojson j;
  j["format"] = m.format;
  j["created_utc"] = m.created_utc;
  j["operator"] = m.operator_name;
  j["software_version"] = m.software_version;
  j["notes"] = m.notes;
  j["cameras"] = m.cameras;
  ojson in = ojson::object();
  for (const InputRecord& r : m.inputs)
    in[r.role] = {{"file", r.copy.file}, {"source", r.source}, {"sha256", r.copy.sha256}, {"bytes", r.copy.bytes}};
  j["inputs"] = in;
  ojson caps = ojson::array();
  for (const CaptureRecord& c : m.captures)
    caps.push_back({{"index", c.index}, {"file", c.json.file}, {"sha256", c.json.sha256}, {"bytes", c.json.bytes}});
  j["captures"] = caps;
  return j;
}

// ---- capture.json ----

CaptureRecord capture_from_json(const json& j, const std::string& file, int index, const std::vector<CaptureRecord>& earlier,
                                const std::vector<std::string>& cameras) {
  const Obj o(j, file, index, "");
  const std::string format = o.str("format", 64);
  if (format != kCaptureFormat)
    o.fail("format", "= " + quote(format) + " is an unknown schema version (this reader knows " + kCaptureFormat + ")");
  o.only({"format", "index", "role", "reference_capture", "node_mm", "load_axis", "load_sign", "load_level_n", "branch",
          "repetition", "plan_item", "time_s", "time_utc", "encoder_counts", "cameras"});
  CaptureRecord c;
  c.index = static_cast<int>(o.integer("index", 0, kMaxCaptures - 1));
  if (c.index != index) o.fail("index", "= " + std::to_string(c.index) + " but the manifest lists this file as capture " + std::to_string(index));
  const std::string role = o.str("role", 16);
  if (role == "reference") c.role = Role::reference;
  else if (role == "loaded") c.role = Role::loaded;
  else o.fail("role", "= " + quote(role) + " must be \"reference\" or \"loaded\"");
  c.reference_capture = static_cast<int>(o.integer_or_null("reference_capture", 0, kMaxCaptures - 1, -1));
  const json& node = o.array("node_mm", 3, 3);
  for (int k = 0; k < 3; ++k) {
    if (!node[k].is_number()) o.fail("node_mm", "must hold 3 numbers (mm)");
    c.node_mm[k] = node[k].get<double>();
  }
  if (!o.is_null("load_axis")) {
    const std::string a = o.str("load_axis", 8);
    if (a != "u1" && a != "u2" && a != "u3") o.fail("load_axis", "= " + quote(a) + " must be \"u1\", \"u2\", \"u3\" or null");
    c.load_axis = a[1] - '0';
  }
  c.load_sign = static_cast<int>(o.integer_or_null("load_sign", -1, 1, 0));
  c.load_level_n = o.number("load_level_n", 0, 1e4, "N");
  c.branch = o.str("branch", 16);
  c.repetition = static_cast<int>(o.integer("repetition", 0, 1000000));
  c.plan_item = static_cast<int>(o.integer_or_null("plan_item", 0, 100000000, -1));
  c.time_s = o.number("time_s", 0, 1e9, "s");
  c.time_utc = o.str("time_utc", 64);
  check_utc(o, "time_utc", c.time_utc);
  const json& enc = o.array("encoder_counts", 0, 16);
  for (size_t k = 0; k < enc.size(); ++k)
    c.encoder_counts.push_back(o.integer_value(enc[k], "encoder_counts[" + std::to_string(k) + "]", INT64_MIN, INT64_MAX));
  const json& cams = o.array("cameras", cameras.size(), cameras.size());
  const std::string folder = capture_folder(index);
  for (size_t k = 0; k < cams.size(); ++k) {
    const Obj q = o.object_value(cams[k], "cameras[" + std::to_string(k) + "]");
    q.only({"name", "file", "sha256", "bytes", "width_px", "height_px", "bit_depth", "full_scale_dn", "pixel_format",
            "exposure_s", "gain_db", "averaged_frames", "frame_id", "timestamp_ns", "stream"});
    CameraRecord r;
    r.name = q.str("name", 64);
    r.image = file_record(q, "file", kMaxFileBytes);
    // The file is named relative to the capture folder: a plain name, never a path out of it.
    if (r.image.file.find("..") != std::string::npos || r.image.file.find('/') != std::string::npos)
      q.fail("file", "= " + quote(r.image.file) + " escapes the capture folder " + folder);
    if (r.image.file != camera_file(static_cast<int>(k)))
      q.fail("file", "= " + quote(r.image.file) + " must be '" + camera_file(static_cast<int>(k)) + "'");
    r.image.file = folder + "/" + r.image.file;
    r.width_px = static_cast<int>(q.integer("width_px", 1, 65535));
    r.height_px = static_cast<int>(q.integer("height_px", 1, 65535));
    r.bit_depth = static_cast<int>(q.integer("bit_depth", 8, 16));
    if (r.bit_depth != 8 && r.bit_depth != 16) q.fail("bit_depth", "must be 8 or 16");
    r.full_scale_dn = q.number("full_scale_dn", 1, r.bit_depth == 8 ? 255 : 65535, "DN");
    r.pixel_format = q.str("pixel_format", 32);
    r.exposure_s = q.number("exposure_s", 1e-9, 1e3, "s");
    if (!(r.exposure_s > 0)) q.fail("exposure_s", "must be positive (s)");
    r.gain_db = q.number("gain_db", -100, 100, "dB");
    r.averaged_frames = static_cast<int>(q.integer("averaged_frames", 1, 100000));
    r.frame_id = q.integer_or_null("frame_id", 0, INT64_MAX, -1);
    r.timestamp_ns = q.integer_or_null("timestamp_ns", 0, INT64_MAX, -1);
    const Obj s = q.object("stream");
    s.only({"missing_packets", "resent_packets", "frames_dropped"});
    r.stream.missing_packets = s.integer("missing_packets", 0, INT64_MAX);
    r.stream.resent_packets = s.integer("resent_packets", 0, INT64_MAX);
    r.stream.frames_dropped = s.integer("frames_dropped", 0, INT64_MAX);
    c.cameras.push_back(r);
  }
  check_capture(c, earlier, cameras, file, Kind::invalid);
  return c;
}

ojson capture_to_json(const CaptureRecord& c) {
  ojson j;
  j["format"] = kCaptureFormat;
  j["index"] = c.index;
  j["role"] = role_name(c.role);
  j["reference_capture"] = c.reference_capture >= 0 ? ojson(c.reference_capture) : ojson(nullptr);
  j["node_mm"] = c.node_mm;
  j["load_axis"] = c.load_axis ? ojson(axis_name(c.load_axis)) : ojson(nullptr);
  j["load_sign"] = c.load_sign ? ojson(c.load_sign) : ojson(nullptr);
  j["load_level_n"] = c.load_level_n;
  j["branch"] = c.branch;
  j["repetition"] = c.repetition;
  j["plan_item"] = c.plan_item >= 0 ? ojson(c.plan_item) : ojson(nullptr);
  j["time_s"] = c.time_s;
  j["time_utc"] = c.time_utc;
  j["encoder_counts"] = c.encoder_counts;
  ojson cams = ojson::array();
  for (const CameraRecord& r : c.cameras) {
    ojson q;
    q["name"] = r.name;
    q["file"] = fs::path(r.image.file).filename().string();
    q["sha256"] = r.image.sha256;
    q["bytes"] = r.image.bytes;
    q["width_px"] = r.width_px;
    q["height_px"] = r.height_px;
    q["bit_depth"] = r.bit_depth;
    q["full_scale_dn"] = r.full_scale_dn;
    q["pixel_format"] = r.pixel_format;
    q["exposure_s"] = r.exposure_s;
    q["gain_db"] = r.gain_db;
    q["averaged_frames"] = r.averaged_frames;
    q["frame_id"] = r.frame_id >= 0 ? ojson(r.frame_id) : ojson(nullptr);
    q["timestamp_ns"] = r.timestamp_ns >= 0 ? ojson(r.timestamp_ns) : ojson(nullptr);
    q["stream"] = {{"missing_packets", r.stream.missing_packets},
                   {"resent_packets", r.stream.resent_packets},
                   {"frames_dropped", r.stream.frames_dropped}};
    cams.push_back(q);
  }
  j["cameras"] = cams;
  return j;
}

void check_camera_names(const std::vector<std::string>& names, const std::string& file, Kind kind) {
  if (names.empty() || names.size() > 8) fail(kind, file, -1, "cameras", "must name 1 to 8 cameras");
  for (size_t i = 0; i < names.size(); ++i) {
    const std::string f = "cameras[" + std::to_string(i) + "]";
    if (names[i].empty() || names[i].size() > 64 || !printable(names[i]))
      fail(kind, file, -1, f, "must be a name of 1 to 64 printable characters");
    for (size_t k = 0; k < i; ++k)
      if (names[k] == names[i]) fail(kind, file, -1, f, "= " + quote(names[i]) + " names the same camera as cameras[" + std::to_string(k) + "]");
  }
}

void check_capture(const CaptureRecord& c, const std::vector<CaptureRecord>& earlier, const std::vector<std::string>& cameras,
                   const std::string& file, Kind kind) {
  const int i = c.index;
  auto bad = [&](const std::string& field, const std::string& why) { fail(kind, file, i, field, why); };
  for (double v : c.node_mm)
    if (!std::isfinite(v) || std::abs(v) > 1e4) bad("node_mm", "must hold 3 finite coordinates within +-10 m (mm)");
  if (c.load_axis < 0 || c.load_axis > 3) bad("load_axis", "must be u1, u2, u3 or none");
  if ((c.load_axis == 0) != (c.load_sign == 0)) bad("load_sign", "must be +1 or -1 with a load axis, and null without one");
  if (c.load_sign != 0 && c.load_sign != 1 && c.load_sign != -1) bad("load_sign", "must be +1 or -1");
  if (!std::isfinite(c.load_level_n) || c.load_level_n < 0 || c.load_level_n > 1e4)
    bad("load_level_n", "must be within 0 to 10000 N");
  if (c.branch != "loading" && c.branch != "unloading") bad("branch", "= " + quote(c.branch) + " must be \"loading\" or \"unloading\"");
  if (c.repetition < 0) bad("repetition", "must not be negative");
  if (c.plan_item < -1) bad("plan_item", "must be an index into the plan, or none");
  if (!std::isfinite(c.time_s) || c.time_s < 0) bad("time_s", "must be a time in seconds since the session start");
  if (!earlier.empty() && c.time_s < earlier.back().time_s)
    bad("time_s", "goes back in time (capture " + std::to_string(earlier.back().index) + " was taken later)");
  if (c.role == Role::reference) {
    if (c.reference_capture != -1) bad("reference_capture", "must be null for a reference (unloaded) capture");
    if (c.load_level_n != 0) bad("load_level_n", "must be 0 for a reference (unloaded) capture");
  } else {
    if (c.load_axis == 0) bad("load_axis", "must be u1, u2 or u3 for a loaded capture");
    if (!(c.load_level_n > 0)) bad("load_level_n", "must be positive for a loaded capture (N)");
    if (c.reference_capture < 0 || c.reference_capture >= i || c.reference_capture >= static_cast<int>(earlier.size()))
      bad("reference_capture", "must be the index of an earlier reference capture");
    const CaptureRecord& r = earlier[static_cast<size_t>(c.reference_capture)];
    if (r.role != Role::reference)
      bad("reference_capture", "= " + std::to_string(c.reference_capture) + " is a loaded capture, not a reference");
    for (int k = 0; k < 3; ++k)
      if (std::abs(r.node_mm[k] - c.node_mm[k]) > 1e-6)
        bad("reference_capture", "= " + std::to_string(c.reference_capture) + " was taken at another node");
  }
  if (c.cameras.size() != cameras.size())
    bad("cameras", "must hold " + std::to_string(cameras.size()) + " cameras (the session's cameras)");
  for (size_t k = 0; k < c.cameras.size(); ++k) {
    const CameraRecord& r = c.cameras[k];
    const std::string f = "cameras[" + std::to_string(k) + "].";
    if (r.name != cameras[k]) bad(f + "name", "= " + quote(r.name) + " must be " + quote(cameras[k]) + " (the session's camera " + std::to_string(k) + ")");
    if (r.pixel_format.empty() || r.pixel_format.size() > 32 || !printable(r.pixel_format))
      bad(f + "pixel_format", "must be a pixel format name such as Mono12");
    if (!(r.exposure_s > 0 && r.exposure_s <= 1e3)) bad(f + "exposure_s", "must be within 0 to 1000 s");
    if (!(std::abs(r.gain_db) <= 100)) bad(f + "gain_db", "must be within -100 to 100 dB");
    if (r.averaged_frames < 1) bad(f + "averaged_frames", "must be 1 or more");
    if (r.stream.missing_packets < 0 || r.stream.resent_packets < 0 || r.stream.frames_dropped < 0)
      bad(f + "stream", "counts must not be negative");
  }
}

// ---- paths ----

fs::path resolve_inside(const fs::path& root, const fs::path& canonical_root, const std::string& rel, const std::string& expected,
                        const std::string& file, int capture, const std::string& field) {
  auto bad = [&](const std::string& why) { fail(Kind::invalid, file, capture, field, "= " + quote(rel) + " " + why); };
  if (rel.empty()) bad("is empty");
  if (!printable(rel)) bad("holds control characters");
  if (rel[0] == '/') bad("is an absolute path: paths are relative to the session folder");
  std::vector<std::string> parts;
  std::stringstream ss(rel);
  for (std::string p; std::getline(ss, p, '/');) parts.push_back(p);
  if (rel.back() == '/') parts.emplace_back();
  for (const std::string& p : parts)
    if (p == "..") bad("escapes the session folder");
  for (const std::string& p : parts)
    if (p.empty() || p == ".") bad("is not a plain relative path");
  if (!expected.empty() && rel != expected) bad("must be '" + expected + "'");
  fs::path p = root;
  for (const std::string& part : parts) {
    p /= part;
    std::error_code ec;
    const fs::file_status st = fs::symlink_status(p, ec);
    if (ec || !fs::exists(st)) bad("names a missing file");
    if (fs::is_symlink(st)) {
      const fs::path target = fs::canonical(p, ec);
      if (ec) bad("is a symlink to nothing");
      const auto [a, b] = std::mismatch(canonical_root.begin(), canonical_root.end(), target.begin(), target.end());
      if (a != canonical_root.end()) bad("is a symlink out of the session folder");
    }
  }
  std::error_code ec;
  if (!fs::is_regular_file(p, ec)) bad("is not a regular file");
  return p;
}

std::string read_bytes(const fs::path& path, const std::string& file, int capture, const std::string& field) {
  std::error_code ec;
  const uintmax_t n = fs::file_size(path, ec);
  if (ec) fail(Kind::invalid, file, capture, field, "names " + path.filename().string() + ", which cannot be read");
  if (n > static_cast<uintmax_t>(kMaxFileBytes)) fail(Kind::invalid, file, capture, field, "names a file larger than 4 GiB");
  std::ifstream in(path, std::ios::binary);
  std::string s(static_cast<size_t>(n), '\0');
  if (!in || !in.read(s.data(), static_cast<std::streamsize>(n)))
    fail(Kind::invalid, file, capture, field, "names " + path.filename().string() + ", which cannot be read");
  return s;
}

namespace {
std::string sibling(const std::string& field, const std::string& name) {
  const size_t dot = field.rfind('.');
  return (dot == std::string::npos ? std::string() : field.substr(0, dot + 1)) + name;
}
}  // namespace

void check_size(uint64_t size, const FileRecord& rec, const std::string& what, const std::string& file, int capture,
                const std::string& field) {
  if (size != rec.bytes)
    fail(Kind::invalid, file, capture, sibling(field, "bytes"),
         "= " + std::to_string(rec.bytes) + " but " + rec.file + " has " + std::to_string(size) + " bytes: " + what +
             (size < rec.bytes ? " is truncated" : " changed since it was recorded"));
}

void check_bytes(const std::string& bytes, const FileRecord& rec, const std::string& what, const std::string& file,
                 int capture, const std::string& field) {
  check_size(bytes.size(), rec, what, file, capture, field);
  if (sha256_hex(bytes) != rec.sha256)
    fail(Kind::invalid, file, capture, sibling(field, "sha256"),
         "does not match " + rec.file + ": " + what + " changed since it was recorded");
}

cv::Mat decode_image(const std::string& bytes, const CameraRecord& cam, const std::string& file, int capture,
                     const std::string& field) {
  static const unsigned char sig[8] = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1a, '\n'};
  static const unsigned char iend[12] = {0, 0, 0, 0, 'I', 'E', 'N', 'D', 0xae, 0x42, 0x60, 0x82};
  auto bad = [&](const std::string& why) { fail(Kind::invalid, file, capture, field, "= " + quote(fs::path(cam.image.file).filename().string()) + " " + why); };
  if (bytes.size() < 8 + 25 + 12 || std::memcmp(bytes.data(), sig, 8) != 0) bad("is not a PNG image");
  if (std::memcmp(bytes.data() + bytes.size() - 12, iend, 12) != 0) bad("is a truncated PNG image (it does not end with IEND)");
  cv::Mat img;
  try {
    const cv::Mat raw(1, static_cast<int>(bytes.size()), CV_8U, const_cast<char*>(bytes.data()));
    img = cv::imdecode(raw, cv::IMREAD_UNCHANGED);
  } catch (const cv::Exception&) {
    img.release();
  }
  if (img.empty()) bad("is not a readable PNG image");
  const int depth = img.depth() == CV_8U ? 8 : img.depth() == CV_16U ? 16 : 0;
  if (img.channels() != 1 || depth != cam.bit_depth)
    bad("holds a " + std::to_string(img.channels()) + "-channel image of depth " + std::to_string(depth) + ", a 1-channel " +
        std::to_string(cam.bit_depth) + "-bit image was recorded");
  if (img.cols != cam.width_px || img.rows != cam.height_px)
    bad("holds a " + std::to_string(img.cols) + "x" + std::to_string(img.rows) + " image, " + std::to_string(cam.width_px) +
        "x" + std::to_string(cam.height_px) + " was recorded");
  return img;
}

// ---- the captures folder ----

Leftover scan_captures(const fs::path& dir, int listed) {
  const fs::path caps = dir / "captures";
  const std::string file = caps.string();
  std::error_code ec;
  Leftover found;
  auto odd = [&](const std::string& name, const std::string& why) {
    fail(Kind::invalid, (caps / name).string(), -1, "", why);
  };
  fs::directory_iterator it(caps, ec), end;
  if (ec) fail(Kind::invalid, file, -1, "", "is missing or cannot be listed");
  for (; it != end; it.increment(ec)) {
    if (ec) fail(Kind::invalid, file, -1, "", "cannot be listed");
    const std::string name = it->path().filename().string();
    const bool digits = name.size() >= 5 && std::all_of(name.begin(), name.begin() + 5, [](char ch) { return ch >= '0' && ch <= '9'; });
    const int idx = digits ? std::stoi(name.substr(0, 5)) : -1;
    const bool plain = digits && name.size() == 5;
    const bool partial = digits && name.substr(5) == kPartialSuffix;
    if (!plain && !partial) odd(name, "is not something the session writer makes (only captures/NNNNN folders)");
    if (plain && idx < listed) continue;
    if (idx != listed)
      odd(name, "is not in the manifest and is not the capture after the last one recorded (" + std::to_string(listed) + ")");
    if (found.what != Leftover::What::none) odd(name, "is a second unfinished version of capture " + std::to_string(idx));
    if (fs::is_symlink(it->symlink_status(ec)) || !fs::is_directory(it->status(ec)))
      odd(name, "is not a folder the session writer made");
    found = {partial ? Leftover::What::partial : Leftover::What::unlisted, idx, it->path()};
  }
  return found;
}

// ---- times ----

std::string utc_string(double unix_s) {
  const auto ms = static_cast<int64_t>(std::llround(unix_s * 1000.0));
  const std::time_t t = static_cast<std::time_t>(ms / 1000);
  std::tm tm{};
  gmtime_r(&t, &tm);
  char b[64];
  std::snprintf(b, sizeof b, "%04d-%02d-%02dT%02d:%02d:%02d.%03dZ", tm.tm_year + 1900, tm.tm_mon + 1, tm.tm_mday, tm.tm_hour,
                tm.tm_min, tm.tm_sec, static_cast<int>(ms % 1000));
  return b;
}

std::string utc_now(double* unix_s) {
  const auto now = std::chrono::system_clock::now();
  const double s = static_cast<double>(std::chrono::duration_cast<std::chrono::milliseconds>(now.time_since_epoch()).count()) / 1000.0;
  if (unix_s) *unix_s = s;
  return utc_string(s);
}

double parse_utc(const std::string& s) {
  // YYYY-MM-DDThh:mm:ss[.f...]Z, every position checked.
  static const char* shape = "dddd-dd-ddTdd:dd:dd";
  if (s.size() < 20 || s.size() > 40 || s.back() != 'Z') return NAN;
  for (size_t i = 0; i < 19; ++i)
    if (shape[i] == 'd' ? !std::isdigit(static_cast<unsigned char>(s[i])) : s[i] != shape[i]) return NAN;
  auto num = [&](size_t at, size_t n) { return std::stoi(s.substr(at, n)); };
  const int y = num(0, 4), mo = num(5, 2), d = num(8, 2), h = num(11, 2), mi = num(14, 2), sec = num(17, 2);
  if (y < 1970 || mo < 1 || mo > 12 || d < 1 || d > 31 || h > 23 || mi > 59 || sec > 60) return NAN;
  double frac = 0;
  const std::string rest = s.substr(19, s.size() - 20);
  if (!rest.empty()) {
    if (rest[0] != '.' || rest.size() < 2 || rest.size() > 10 ||
        !std::all_of(rest.begin() + 1, rest.end(), [](char ch) { return std::isdigit(static_cast<unsigned char>(ch)); }))
      return NAN;
    frac = std::stod("0" + rest);
  }
  std::tm tm{};
  tm.tm_year = y - 1900, tm.tm_mon = mo - 1, tm.tm_mday = d, tm.tm_hour = h, tm.tm_min = mi, tm.tm_sec = sec;
  return static_cast<double>(timegm(&tm)) + frac;
}

}  // namespace stiffscope::recordings::detail
