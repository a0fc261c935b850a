// recordings/src/session_reader.cc - the validating reader of a session folder (FORMAT.md).
#include <system_error>

#include "session_format.hpp"
#include "stiffscope/recordings/sha256.hpp"

#ifndef STIFFSCOPE_VERSION
#define STIFFSCOPE_VERSION "unknown"
#endif

namespace stiffscope::recordings {

using namespace detail;
using Kind = SessionError::Kind;

std::string software_version() { return std::string("stiffscope ") + STIFFSCOPE_VERSION; }

std::string CaptureState::direction() const {
  if (load_axis < 1 || load_axis > 3 || (load_sign != 1 && load_sign != -1)) return "";
  return std::string(load_sign > 0 ? "+" : "-") + "u" + std::to_string(load_axis);
}

const InputRecord& SessionManifest::input(const std::string& role) const {
  for (const InputRecord& r : inputs)
    if (r.role == role) return r;
  throw std::invalid_argument("a session has no input '" + role + "' (only device, rig and plan)");
}

namespace {

struct Opened {
  fs::path canonical_root;
  SessionManifest m;
};

// The listed part of a session: the manifest, the input copies and every listed capture, checked to `check`.
Opened read_listed(const fs::path& dir, Check check) {
  const std::string d = dir.string();
  std::error_code ec;
  if (!fs::exists(dir, ec)) throw SessionError(Kind::not_a_session, -1, "", d + ": there is no such session folder");
  if (!fs::is_directory(dir, ec)) throw SessionError(Kind::not_a_session, -1, "", d + ": is not a folder");
  Opened o;
  o.canonical_root = fs::canonical(dir, ec);
  if (ec) throw SessionError(Kind::not_a_session, -1, "", d + ": the folder cannot be resolved (" + ec.message() + ")");
  const fs::path man = dir / "session.json";
  if (!fs::exists(fs::symlink_status(man, ec))) {
    if (fs::is_empty(dir, ec))
      throw SessionError(Kind::not_a_session, -1, "", d + ": the folder is empty (a session holds session.json)");
    throw SessionError(Kind::not_a_session, -1, "",
                       d + ": holds no session.json (it is not a session, or its writer stopped while creating it)");
  }
  const std::string mf = man.string();
  resolve_inside(dir, o.canonical_root, "session.json", "", mf, -1, "");
  const json j = parse_json(read_bytes(man, mf, -1, ""), mf, -1);
  SessionManifest& m = o.m;
  m = manifest_from_json(j, mf);
  for (const InputRecord& in : m.inputs) {
    const std::string field = "inputs." + in.role + ".file";
    const fs::path p = resolve_inside(dir, o.canonical_root, in.copy.file, "", mf, -1, field);
    check_bytes(read_bytes(p, mf, -1, field), in.copy, "the " + in.role + " file", mf, -1, field);
  }
  std::vector<CaptureRecord> caps;
  for (size_t i = 0; i < m.captures.size(); ++i)
    caps.push_back(read_capture(dir, o.canonical_root, static_cast<int>(i), m.captures[i].json, mf, caps, m.cameras, check));
  m.captures = std::move(caps);
  return o;
}

}  // namespace

namespace detail {

SessionManifest read_listed_part(const fs::path& dir, Check check) { return read_listed(dir, check).m; }

CaptureRecord read_capture(const fs::path& dir, const fs::path& canonical_root, int ci, const FileRecord& jr,
                           const std::string& mf, const std::vector<CaptureRecord>& earlier,
                           const std::vector<std::string>& cameras, Check check) {
  const std::string field = "captures[" + std::to_string(ci) + "].file";
  const fs::path p = resolve_inside(dir, canonical_root, jr.file, capture_folder(ci) + "/capture.json", mf, ci, field);
  const std::string text = read_bytes(p, mf, ci, field);
  check_bytes(text, jr, "capture.json", mf, ci, field);
  const std::string cf = p.string();
  CaptureRecord c = capture_from_json(parse_json(text, cf, ci), cf, ci, earlier, cameras);
  c.json = jr;
  for (size_t k = 0; k < c.cameras.size(); ++k) {
    const CameraRecord& cam = c.cameras[k];
    const std::string cfield = "cameras[" + std::to_string(k) + "].file";
    const fs::path ip = resolve_inside(dir, canonical_root, cam.image.file, "", cf, ci, cfield);
    if (check == Check::metadata) {
      std::error_code ec;
      check_size(fs::file_size(ip, ec), cam.image, "the image", cf, ci, cfield);
      continue;
    }
    const std::string bytes = read_bytes(ip, cf, ci, cfield);
    check_bytes(bytes, cam.image, "the image", cf, ci, cfield);
    if (check == Check::images) decode_image(bytes, cam, cf, ci, cfield);
  }
  return c;
}

}  // namespace detail

SessionReader SessionReader::open(const fs::path& dir, Check check) {
  Opened o = read_listed(dir, check);
  const int n = static_cast<int>(o.m.captures.size());
  const Leftover left = scan_captures(dir, n);
  if (left.what == Leftover::What::partial)
    throw SessionError(Kind::incomplete, left.index, "",
                       left.path.string() + ": capture " + std::to_string(left.index) +
                           " is incomplete: the writer stopped while writing it (resuming the session captures it again)");
  if (left.what == Leftover::What::unlisted)
    throw SessionError(Kind::incomplete, left.index, "",
                       left.path.string() + ": capture " + std::to_string(left.index) +
                           " is not yet in session.json: the writer stopped before recording it (resuming the session records it)");
  SessionReader r;
  r.dir_ = dir;
  r.m_ = std::move(o.m);
  return r;
}

void validate_session(const fs::path& dir) { SessionReader::open(dir, Check::images); }

fs::path SessionReader::input_path(const std::string& role) const { return dir_ / m_.input(role).copy.file; }

void SessionReader::check_same_input(const std::string& role, const fs::path& file) const {
  const InputRecord& in = m_.input(role);
  std::string sha;
  try {
    sha = sha256_file(file);
  } catch (const std::runtime_error& e) {
    throw SessionError(Kind::refused, -1, "", e.what());
  }
  if (sha != in.copy.sha256)
    throw SessionError(Kind::refused, -1, "inputs." + role,
                       file.string() + ": is not the " + role + " file that the session " + dir_.string() +
                           " was recorded with (its SHA-256 differs from " + in.copy.file + "): the " + role +
                           " file changed since it was recorded, or the session belongs to another " + role);
}

cv::Mat SessionReader::image(int capture, int camera) const {
  if (capture < 0 || capture >= static_cast<int>(m_.captures.size()))
    throw std::out_of_range("session " + dir_.string() + " has no capture " + std::to_string(capture));
  const CaptureRecord& c = m_.captures[static_cast<size_t>(capture)];
  if (camera < 0 || camera >= static_cast<int>(c.cameras.size()))
    throw std::out_of_range("session " + dir_.string() + " has no camera " + std::to_string(camera));
  const CameraRecord& cam = c.cameras[static_cast<size_t>(camera)];
  std::error_code ec;
  const std::string cf = (dir_ / c.json.file).string();
  const std::string field = "cameras[" + std::to_string(camera) + "].file";
  const fs::path p = resolve_inside(dir_, fs::canonical(dir_, ec), cam.image.file, "", cf, capture, field);
  const std::string bytes = read_bytes(p, cf, capture, field);
  check_bytes(bytes, cam.image, "the image", cf, capture, field);
  return decode_image(bytes, cam, cf, capture, field);
}

}  // namespace stiffscope::recordings
