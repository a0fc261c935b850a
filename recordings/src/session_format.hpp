// recordings/src/session_format.hpp - private: the JSON of session.json and capture.json (FORMAT.md), the checks
// shared by the writer and the reader, and the safe resolution of paths inside a session folder.
#pragma once
#include <filesystem>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "stiffscope/recordings/session.hpp"

namespace stiffscope::recordings::detail {

namespace fs = std::filesystem;
using nlohmann::json;
using ojson = nlohmann::ordered_json;  // output keeps the order of FORMAT.md

// A value from a file, quoted for a message: at most 40 characters, control characters shown as '?'.
std::string quote(const std::string& s);

// "captures/00005"
std::string capture_folder(int index);
// "cam0.png"
std::string camera_file(int camera);

// Parses JSON text; refuses invalid JSON and duplicate keys with one sentence naming `file`.
json parse_json(const std::string& text, const std::string& file, int capture);

// The manifest, with its captures' index and capture.json file record only (the rest is filled from capture.json).
SessionManifest manifest_from_json(const json& j, const std::string& file);
ojson manifest_to_json(const SessionManifest& m);

// One capture.json. `index` is the capture's index from the manifest; `earlier` the captures before it (for the
// reference checks); `cameras` the manifest's camera names.
CaptureRecord capture_from_json(const json& j, const std::string& file, int index, const std::vector<CaptureRecord>& earlier,
                                const std::vector<std::string>& cameras);
ojson capture_to_json(const CaptureRecord& c);

// The checks of a capture's recorded state against the captures before it (both the writer and the reader).
// Throws SessionError(kind) naming `file`, the capture and the field.
void check_capture(const CaptureRecord& c, const std::vector<CaptureRecord>& earlier, const std::vector<std::string>& cameras,
                   const std::string& file, SessionError::Kind kind);

// The name checks of the manifest's camera list.
void check_camera_names(const std::vector<std::string>& names, const std::string& file, SessionError::Kind kind);

// Resolves `rel` (relative to `root`, '/'-separated) to a regular file inside the session folder: refuses an absolute
// path, "..", a symlink that leads out of the folder, and a missing or non-regular file. `canonical_root` is
// fs::canonical(root). `expected`, if not empty, is the only name the format allows (checked after the escapes).
// Errors name `file` (the file holding the path), the capture and `field`.
fs::path resolve_inside(const fs::path& root, const fs::path& canonical_root, const std::string& rel, const std::string& expected,
                        const std::string& file, int capture, const std::string& field);

// Reads a whole file into memory (the caller has resolved it); throws SessionError naming it.
std::string read_bytes(const fs::path& path, const std::string& file, int capture, const std::string& field);

// Checks a file's size against its record (truncated, or longer); `field` is the record's file field, e.g.
// "cameras[0].file": the error names its sibling "bytes".
void check_size(uint64_t size, const FileRecord& rec, const std::string& what, const std::string& file, int capture,
                const std::string& field);
// check_size and the SHA-256 of `bytes` (the contents of `rec.file`): "`what` changed since it was recorded".
void check_bytes(const std::string& bytes, const FileRecord& rec, const std::string& what, const std::string& file,
                 int capture, const std::string& field);

// Decodes a recorded PNG and checks it against its record; returns the image.
cv::Mat decode_image(const std::string& bytes, const CameraRecord& cam, const std::string& file, int capture,
                     const std::string& field);

// What lies in captures/ besides the listed captures 0..listed-1.
struct Leftover {
  enum class What { none, partial, unlisted } what = What::none;
  int index = -1;
  fs::path path;
};
inline constexpr const char* kPartialSuffix = ".partial";
// Lists captures/: the one leftover of an interrupted capture (its index must be `listed`); any other entry that the
// writer does not make is an error (SessionError::Kind::invalid naming it).
Leftover scan_captures(const fs::path& dir, int listed);

// ISO 8601 UTC with milliseconds of a time in seconds since the epoch; the current time; and the seconds since the
// epoch of such a string (NaN if malformed).
std::string utc_string(double unix_s);
std::string utc_now(double* unix_s = nullptr);
double parse_utc(const std::string& iso);

// The reader's parts that the writer uses: the listed part of a session (manifest, input copies, listed captures;
// throws SessionError), and one capture folder checked against `jr` (capture.json's record) to `check`.
SessionManifest read_listed_part(const fs::path& dir, Check check);
CaptureRecord read_capture(const fs::path& dir, const fs::path& canonical_root, int index, const FileRecord& jr,
                           const std::string& manifest_file, const std::vector<CaptureRecord>& earlier,
                           const std::vector<std::string>& cameras, Check check);

}  // namespace stiffscope::recordings::detail
