// Mutation fuzzing of the session reader: mutants of session.json, of a capture.json (with the manifest's checksum of it
// made to match, so that the parser is reached) and of a PNG image (with its checksums made to match, so that the
// decoder is reached). No crash, no hang, every refusal one sentence naming the session folder (common/fuzz.hpp).
#include <gtest/gtest.h>

#include <nlohmann/json.hpp>

#include "common/fuzz.hpp"
#include "session_fixture.hpp"
#include "stiffscope/recordings/atomic_file.hpp"

using namespace stiffscope::test;
namespace fz = stiffscope::test::fuzz;
using nlohmann::json;

namespace {

struct SmallSession {
  fs::path root, dir;
  SmallSession(const std::string& name) : root(fresh_dir(name)), dir(root / "s") {
    SessionWriter w = SessionWriter::create(dir, test_inputs(root));
    for (int i = 0; i < 3; ++i) w.append(synthetic_capture(i, 16, 12));
  }
  ~SmallSession() { fs::remove_all(root); }
  void read() const { SessionReader::open(dir, Check::images); }
  // Writes `bytes` as `rel` and makes the checksums that cover it match (capture.json's record of an image, the
  // manifest's record of a capture.json), so that the mutant reaches the parser or the decoder.
  void put(const std::string& rel, const std::string& bytes, const std::string& manifest, const std::string& capture_json) const {
    fs::remove(dir / rel);
    write_text(dir / rel, bytes);
    json c = json::parse(capture_json), m = json::parse(manifest);
    std::string cj = capture_json;
    if (rel.find(".png") != std::string::npos) {
      c["cameras"][0]["sha256"] = sha256_hex(bytes), c["cameras"][0]["bytes"] = bytes.size();
      cj = c.dump(1);
      fs::remove(dir / "captures/00002/capture.json");
      write_text(dir / "captures/00002/capture.json", cj);
    } else {
      cj = bytes;
    }
    m["captures"][2]["sha256"] = sha256_hex(cj), m["captures"][2]["bytes"] = cj.size();
    fs::remove(dir / "session.json");
    write_text(dir / "session.json", m.dump(1));
  }
};

}  // namespace

TEST(SessionFuzz, Manifest) {
  const SmallSession s("fuzz_manifest");
  ASSERT_NO_THROW(s.read());
  const std::string seed = read_text_file(s.dir / "session.json");
  const auto t = fz::run(
      seed, fz::Syntax::json, 1500, 7,
      [&](const std::string& m) {
        fs::remove(s.dir / "session.json");
        write_text(s.dir / "session.json", m);
      },
      [&] { s.read(); }, s.dir.string());
  t.print("session.json");
  EXPECT_GT(t.refused, t.inputs * 9 / 10);
}

TEST(SessionFuzz, CaptureJson) {
  const SmallSession s("fuzz_capture");
  const std::string manifest = read_text_file(s.dir / "session.json");
  const std::string seed = read_text_file(s.dir / "captures/00002/capture.json");
  const auto t = fz::run(
      seed, fz::Syntax::json, 1500, 8, [&](const std::string& c) { s.put("captures/00002/capture.json", c, manifest, seed); },
      [&] { s.read(); }, s.dir.string());
  t.print("capture.json");
  EXPECT_GT(t.refused, t.inputs * 9 / 10);
}

TEST(SessionFuzz, Image) {
  const SmallSession s("fuzz_image");
  const std::string manifest = read_text_file(s.dir / "session.json");
  const std::string capture = read_text_file(s.dir / "captures/00002/capture.json");
  const std::string seed = read_text_file(s.dir / "captures/00002/cam0.png");
  const auto t = fz::run(
      seed, fz::Syntax::json, 500, 9, [&](const std::string& png) { s.put("captures/00002/cam0.png", png, manifest, capture); },
      [&] { s.read(); }, s.dir.string());
  t.print("cam0.png");
  EXPECT_GT(t.refused, t.inputs * 9 / 10);
}
