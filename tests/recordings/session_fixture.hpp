// tests/recordings/session_fixture.hpp - small synthetic sessions for the session tests (also used by the crash-test
// helper program): deterministic images and captures from their index, and a fingerprint of a whole folder.
#pragma once
#include <unistd.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <opencv2/core.hpp>
#include <string>

#include "stiffscope/recordings/session.hpp"
#include "stiffscope/recordings/sha256.hpp"

namespace stiffscope::test {

namespace fs = std::filesystem;
using namespace stiffscope::recordings;

// A fresh empty folder under the system's temporary folder (removed first if it exists).
inline fs::path fresh_dir(const std::string& name) {
  const fs::path d = fs::temp_directory_path() / ("stiffscope_" + name + "_" + std::to_string(::getpid()));
  fs::remove_all(d);
  fs::create_directories(d);
  return d;
}

inline void write_text(const fs::path& p, const std::string& s) {
  std::ofstream(p, std::ios::binary) << s;
}

// The three input files of a session, written into `dir`.
inline SessionInfo test_inputs(const fs::path& dir) {
  write_text(dir / "device.yaml", "name: test device\n");
  write_text(dir / "rig.yaml", "format: stiffscope-rig-1\ncameras: []\n");
  write_text(dir / "plan.yaml", "name: test plan\nseries: []\n");
  SessionInfo info;
  info.device = dir / "device.yaml";
  info.rig = dir / "rig.yaml";
  info.plan = dir / "plan.yaml";
  info.operator_name = "test";
  return info;
}

// Capture `index`'s image of camera `camera`: noise seeded by both (16-bit, 12-bit values, or 8-bit).
inline cv::Mat synthetic_image(int index, int camera, int width = 64, int height = 48, int depth = CV_16U) {
  cv::Mat m(height, width, depth);
  cv::RNG rng(static_cast<uint64_t>(1000 * index + camera + 1));
  rng.fill(m, cv::RNG::UNIFORM, 0, depth == CV_16U ? 4096 : 256);
  if (depth == CV_16U) m.at<uint16_t>(0, 0) = static_cast<uint16_t>(index);  // the index, readable in the image
  else m.at<uint8_t>(0, 0) = static_cast<uint8_t>(index % 256);
  return m;
}

// A plan-like sequence: even captures are references at a node, odd ones loaded against the reference before them.
inline Capture synthetic_capture(int index, int width = 64, int height = 48) {
  Capture c;
  const int node = index / 2;
  c.node_mm = {160.0 + 10 * (node % 7), 170.0 + 5 * (node % 3), 220.0};
  c.role = index % 2 == 0 ? Role::reference : Role::loaded;
  c.load_axis = 1 + node % 3;
  c.load_sign = node % 2 ? -1 : 1;
  if (c.role == Role::loaded) {
    c.reference_capture = index - 1;
    c.load_level_n = 6.867;
    c.plan_item = node;
  }
  c.time_s = 1.5 * index;
  c.encoder_counts = {1000 + index, 2000 - index, 3000};
  for (int k = 0; k < 2; ++k) {
    CameraShot s;
    s.image = synthetic_image(index, k, width, height);
    s.full_scale_dn = 4095;
    s.pixel_format = "Mono12";
    s.exposure_s = 0.012;
    s.gain_db = 1.5;
    s.averaged_frames = 2;
    s.frame_id = 10 * index + k;
    s.timestamp_ns = 1000000000LL * index + k;
    s.stream = {index % 3, index % 2, index % 5 == 0 ? 1 : 0};
    c.cameras.push_back(s);
  }
  return c;
}

// The SHA-256 of a file by coreutils' sha256sum (an implementation independent of ours).
inline std::string coreutils_sha256(const fs::path& p) {
  FILE* f = ::popen(("sha256sum '" + p.string() + "' 2>/dev/null").c_str(), "r");
  if (!f) return "";
  char out[65] = {};
  const size_t n = std::fread(out, 1, 64, f);
  ::pclose(f);
  return n == 64 ? std::string(out) : "";
}

// Every file below `dir` (relative path -> SHA-256; a symlink -> "-> target"), to show that nothing was modified.
inline std::map<std::string, std::string> fingerprint(const fs::path& dir) {
  std::map<std::string, std::string> f;
  for (auto it = fs::recursive_directory_iterator(dir); it != fs::recursive_directory_iterator(); ++it) {
    const std::string rel = fs::relative(it->path(), dir).generic_string();
    if (it->is_symlink()) f[rel] = "-> " + fs::read_symlink(it->path()).string();
    else if (it->is_regular_file()) f[rel] = sha256_file(it->path());
    else f[rel] = "dir";
  }
  return f;
}

}  // namespace stiffscope::test
