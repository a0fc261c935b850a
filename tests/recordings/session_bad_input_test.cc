// The session reader on broken sessions: each problem is refused with one sentence naming the file, the capture and the
// field at fault, and reading modifies nothing (every file's SHA-256 is the same before and after).
#include <gtest/gtest.h>

#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>

#include "common/fuzz.hpp"
#include "session_fixture.hpp"
#include "stiffscope/recordings/atomic_file.hpp"

using namespace stiffscope::test;
using nlohmann::json;

namespace {

struct Case {
  std::string name;
  std::function<void(const fs::path& dir, const fs::path& outside)> spoil;
  int capture;        // expected SessionError::capture()
  std::string field;  // expected SessionError::field(), named in the message as 'field'
  std::string says;   // a phrase of the message
  SessionError::Kind kind = SessionError::Kind::invalid;
};

json read_json(const fs::path& p) { return json::parse(read_text_file(p)); }
void write_json(const fs::path& p, const json& j) {
  fs::remove(p);
  write_text(p, j.dump(1) + "\n");
}

// Edits capture k's capture.json and makes the manifest's record of it match, so that the edit itself is what the
// reader finds (not the checksum of capture.json).
void edit_capture(const fs::path& dir, int k, const std::function<void(json&)>& f) {
  char rel[64];
  std::snprintf(rel, sizeof rel, "captures/%05d/capture.json", k);
  json c = read_json(dir / rel);
  f(c);
  write_json(dir / rel, c);
  const std::string text = read_text_file(dir / rel);
  json m = read_json(dir / "session.json");
  m["captures"][k]["sha256"] = sha256_hex(text);
  m["captures"][k]["bytes"] = text.size();
  write_json(dir / "session.json", m);
}

void edit_manifest(const fs::path& dir, const std::function<void(json&)>& f) {
  json m = read_json(dir / "session.json");
  f(m);
  write_json(dir / "session.json", m);
}

void flip_byte(const fs::path& p, size_t at_fraction_percent) {
  std::string b = read_text_file(p);
  b[b.size() * at_fraction_percent / 100] ^= 0x01;
  fs::remove(p);
  write_text(p, b);
}

const std::vector<Case>& cases() {
  static const std::vector<Case> c = {
      {"truncated image",
       [](const fs::path& d, const fs::path&) {
         const fs::path p = d / "captures/00002/cam1.png";
         fs::resize_file(p, fs::file_size(p) * 6 / 10);
       },
       2, "cameras[1].bytes", "the image is truncated"},
      {"one flipped byte in an image",
       [](const fs::path& d, const fs::path&) { flip_byte(d / "captures/00001/cam0.png", 50); }, 1, "cameras[0].sha256",
       "the image changed since it was recorded"},
      {"missing manifest field", [](const fs::path& d, const fs::path&) { edit_manifest(d, [](json& m) { m.erase("operator"); }); },
       -1, "operator", "is missing"},
      {"missing capture field",
       [](const fs::path& d, const fs::path&) { edit_capture(d, 3, [](json& c) { c.erase("load_level_n"); }); }, 3,
       "load_level_n", "is missing"},
      {"unknown session schema version",
       [](const fs::path& d, const fs::path&) { edit_manifest(d, [](json& m) { m["format"] = "stiffscope-session-2"; }); }, -1,
       "format", "is an unknown schema version"},
      {"unknown capture schema version",
       [](const fs::path& d, const fs::path&) { edit_capture(d, 0, [](json& c) { c["format"] = "stiffscope-capture-7"; }); }, 0,
       "format", "is an unknown schema version"},
      {"../ in an image path",
       [](const fs::path& d, const fs::path&) {
         edit_capture(d, 1, [](json& c) { c["cameras"][0]["file"] = "../00000/cam0.png"; });
       },
       1, "cameras[0].file", "escapes the capture folder"},
      {"../ in a capture path",
       [](const fs::path& d, const fs::path&) {
         edit_manifest(d, [](json& m) { m["captures"][2]["file"] = "captures/../../elsewhere/capture.json"; });
       },
       2, "captures[2].file", "escapes the session folder"},
      {"an absolute input path",
       [](const fs::path& d, const fs::path&) { edit_manifest(d, [](json& m) { m["inputs"]["rig"]["file"] = "/etc/rig.yaml"; }); },
       -1, "inputs.rig.file", "must be 'inputs/rig.yaml'"},
      {"an image that is a symlink out of the folder",
       [](const fs::path& d, const fs::path& out) {
         const fs::path p = d / "captures/00001/cam1.png";
         fs::copy_file(p, out / "cam1.png");
         fs::remove(p);
         fs::create_symlink(out / "cam1.png", p);
       },
       1, "cameras[1].file", "is a symlink out of the session folder"},
      {"a capture folder that is a symlink out of the folder",
       [](const fs::path& d, const fs::path& out) {
         fs::copy(d / "captures/00003", out / "00003", fs::copy_options::recursive);
         fs::remove_all(d / "captures/00003");
         fs::create_directory_symlink(out / "00003", d / "captures/00003");
       },
       3, "captures[3].file", "is a symlink out of the session folder"},
      {"an empty folder",
       [](const fs::path& d, const fs::path&) {
         fs::remove_all(d);
         fs::create_directory(d);
       },
       -1, "", "the folder is empty", SessionError::Kind::not_a_session},
      {"the rig file changed since it was recorded",
       [](const fs::path& d, const fs::path&) { flip_byte(d / "inputs/rig.yaml", 30); }, -1, "inputs.rig.sha256",
       "the rig file changed since it was recorded"},
      {"the plan file grew since it was recorded",
       [](const fs::path& d, const fs::path&) { write_text(d / "inputs/plan.yaml", read_text_file(d / "inputs/plan.yaml") + "#"); },
       -1, "inputs.plan.bytes", "the plan file changed since it was recorded"},
      {"a missing image", [](const fs::path& d, const fs::path&) { fs::remove(d / "captures/00002/cam0.png"); }, 2,
       "cameras[0].file", "names a missing file"},
      {"a missing capture folder", [](const fs::path& d, const fs::path&) { fs::remove_all(d / "captures/00001"); }, 1,
       "captures[1].file", "names a missing file"},
      {"an image of another size with matching checksums",
       [](const fs::path& d, const fs::path&) {
         const fs::path p = d / "captures/00002/cam0.png";
         fs::remove(p);
         std::vector<uchar> png;
         cv::imencode(".png", synthetic_image(2, 0, 8, 6), png);
         write_text(p, std::string(png.begin(), png.end()));
         edit_capture(d, 2, [&](json& c) {
           c["cameras"][0]["sha256"] = sha256_file(p);
           c["cameras"][0]["bytes"] = fs::file_size(p);
         });
       },
       2, "cameras[0].file", "holds a 8x6 image, 32x24 was recorded"},
      {"a duplicated key",
       [](const fs::path& d, const fs::path&) {
         std::string m = read_text_file(d / "session.json");
         m.insert(m.find("\"operator\""), "\"operator\": \"someone else\",\n ");
         fs::remove(d / "session.json");
         write_text(d / "session.json", m);
       },
       -1, "operator", "appears twice"},
      {"a manifest that is not JSON",
       [](const fs::path& d, const fs::path&) { write_text(d / "session.json", "{\"format\": \"stiffscope-session-1\",\n  oops"); }, -1,
       "", "is not valid JSON (line 2)"},
      {"something foreign in captures/", [](const fs::path& d, const fs::path&) { write_text(d / "captures/notes.txt", "x"); }, -1,
       "", "captures/notes.txt: is not something the session writer makes"},
      {"a loaded capture measured against a loaded capture",
       [](const fs::path& d, const fs::path&) { edit_capture(d, 3, [](json& c) { c["reference_capture"] = 1; }); }, 3,
       "reference_capture", "is a loaded capture, not a reference"},
      {"a capture taken before the one before it",
       [](const fs::path& d, const fs::path&) { edit_capture(d, 2, [](json& c) { c["time_s"] = 0.5; }); }, 2, "time_s",
       "goes back in time"},
      {"an image's camera that is not the session's",
       [](const fs::path& d, const fs::path&) { edit_capture(d, 0, [](json& c) { c["cameras"][1]["name"] = "cam7"; }); }, 0,
       "cameras[1].name", "must be 'cam1'"},
  };
  return c;
}

}  // namespace

TEST(SessionBadInput, EachProblemIsOneSentenceNamingCaptureAndField) {
  const fs::path root = fresh_dir("session_bad");
  {
    SessionWriter w = SessionWriter::create(root / "good", test_inputs(root));
    for (int i = 0; i < 4; ++i) w.append(synthetic_capture(i, 32, 24));
  }
  for (const Case& k : cases()) {
    SCOPED_TRACE(k.name);
    const fs::path dir = root / "s", outside = root / "outside";
    fs::remove_all(dir);
    fs::remove_all(outside);
    fs::create_directories(outside);
    fs::copy(root / "good", dir, fs::copy_options::recursive);
    ASSERT_NO_THROW(validate_session(dir));
    k.spoil(dir, outside);
    const auto before = fingerprint(dir);
    try {
      validate_session(dir);
      ADD_FAILURE() << "accepted";
    } catch (const SessionError& e) {
      const std::string msg = e.what();
      EXPECT_EQ(e.kind(), k.kind) << msg;
      EXPECT_EQ(e.capture(), k.capture) << msg;
      EXPECT_EQ(e.field(), k.field) << msg;
      if (k.capture >= 0) EXPECT_NE(msg.find("capture " + std::to_string(k.capture)), std::string::npos) << msg;
      if (!k.field.empty()) EXPECT_NE(msg.find("field '" + k.field + "'"), std::string::npos) << msg;
      EXPECT_NE(msg.find(k.says), std::string::npos) << msg;
      EXPECT_TRUE(stiffscope::test::fuzz::is_one_sentence(msg, dir.string()));
      std::cout << k.name << ": " << msg.substr(root.string().size() + 1) << "\n";
    }
    EXPECT_EQ(fingerprint(dir), before) << "reading modified the session";
  }
  fs::remove_all(root);
}

TEST(SessionBadInput, ImageReadRefusesAChangedImage) {
  // Opening checks sizes only (Check::metadata); reading an image checks its SHA-256 too.
  const fs::path root = fresh_dir("session_bad_image");
  SessionWriter w = SessionWriter::create(root / "s", test_inputs(root));
  w.append(synthetic_capture(0));
  flip_byte(root / "s/captures/00000/cam1.png", 60);
  const SessionReader r = SessionReader::open(root / "s");
  EXPECT_NO_THROW(r.image(0, 0));
  try {
    r.image(0, 1);
    ADD_FAILURE() << "accepted";
  } catch (const SessionError& e) {
    EXPECT_EQ(e.capture(), 0);
    EXPECT_EQ(e.field(), "cameras[1].sha256");
  }
  fs::remove_all(root);
}
