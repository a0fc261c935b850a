// The session writer and reader: a round trip checked against the generator of the images and read back without our
// code (plain JSON, OpenCV's PNG decoder, coreutils' sha256sum); the writer's refusals; resuming from each state a
// crash can leave (made by hand here; session_crash_test.cc kills a real writer).
#include <gtest/gtest.h>

#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>

#include "session_fixture.hpp"
#include "stiffscope/recordings/atomic_file.hpp"

using namespace stiffscope::test;
using nlohmann::json;

namespace {

bool same_image(const cv::Mat& a, const cv::Mat& b) {
  return a.size() == b.size() && a.type() == b.type() && cv::norm(a, b, cv::NORM_INF) == 0;
}

SessionError::Kind kind_of(const std::function<void()>& f, std::string* msg = nullptr, int* capture = nullptr,
                           std::string* field = nullptr) {
  try {
    f();
  } catch (const SessionError& e) {
    if (msg) *msg = e.what();
    if (capture) *capture = e.capture();
    if (field) *field = e.field();
    return e.kind();
  }
  ADD_FAILURE() << "no SessionError";
  return SessionError::Kind::invalid;
}

fs::path write_session(const fs::path& root, int n, SessionInfo* info_out = nullptr) {
  const SessionInfo info = test_inputs(root);
  if (info_out) *info_out = info;
  SessionWriter w = SessionWriter::create(root / "session", info);
  for (int i = 0; i < n; ++i) EXPECT_EQ(w.append(synthetic_capture(i)), i);
  return root / "session";
}

}  // namespace

TEST(Session, RoundTripThroughTheReader) {
  const fs::path root = fresh_dir("session_roundtrip");
  SessionInfo info;
  const fs::path dir = write_session(root, 6, &info);
  const SessionReader r = SessionReader::open(dir, Check::images);
  ASSERT_EQ(r.captures().size(), 6u);
  EXPECT_EQ(r.manifest().operator_name, "test");
  EXPECT_EQ(r.manifest().software_version, software_version());
  EXPECT_EQ(r.manifest().cameras, (std::vector<std::string>{"cam0", "cam1"}));
  EXPECT_EQ(r.manifest().input("rig").source, info.rig.filename().string());  // absolute: the file name only
  EXPECT_EQ(read_text_file(r.input_path("plan")), read_text_file(info.plan));
  for (int i = 0; i < 6; ++i) {
    const Capture want = synthetic_capture(i);
    const CaptureRecord& c = r.captures()[i];
    EXPECT_EQ(c.index, i);
    EXPECT_EQ(c.role, want.role);
    EXPECT_EQ(c.reference_capture, want.reference_capture);
    EXPECT_EQ(c.node_mm, want.node_mm);
    EXPECT_EQ(c.load_axis, want.load_axis);
    EXPECT_EQ(c.load_sign, want.load_sign);
    EXPECT_EQ(c.load_level_n, want.load_level_n);
    EXPECT_EQ(c.plan_item, want.plan_item);
    EXPECT_EQ(c.time_s, want.time_s);
    EXPECT_EQ(c.encoder_counts, want.encoder_counts);
    EXPECT_EQ(c.direction(), std::string(want.load_sign > 0 ? "+u" : "-u") + std::to_string(want.load_axis));
    for (int k = 0; k < 2; ++k) {
      const CameraRecord& cam = c.cameras[k];
      EXPECT_EQ(cam.frame_id, want.cameras[k].frame_id);
      EXPECT_EQ(cam.timestamp_ns, want.cameras[k].timestamp_ns);
      EXPECT_EQ(cam.stream.missing_packets, want.cameras[k].stream.missing_packets);
      EXPECT_EQ(cam.stream.frames_dropped, want.cameras[k].stream.frames_dropped);
      EXPECT_EQ(cam.full_scale_dn, 4095);
      EXPECT_EQ(cam.bit_depth, 16);
      EXPECT_TRUE(same_image(r.image(i, k), synthetic_image(i, k))) << "capture " << i << " camera " << k;
    }
  }
  fs::remove_all(root);
}

TEST(Session, ReadableWithoutOurCode) {
  // Plain JSON, OpenCV's imread and coreutils' sha256sum are enough to read a session (FORMAT.md).
  const fs::path root = fresh_dir("session_plain");
  const fs::path dir = write_session(root, 4);
  const json m = json::parse(read_text_file(dir / "session.json"));
  EXPECT_EQ(m["format"], "stiffscope-session-1");
  for (const char* role : {"device", "rig", "plan"})
    EXPECT_EQ(coreutils_sha256(dir / m["inputs"][role]["file"].get<std::string>()), m["inputs"][role]["sha256"]);
  ASSERT_EQ(m["captures"].size(), 4u);
  for (int i = 0; i < 4; ++i) {
    const json& e = m["captures"][i];
    const fs::path cj = dir / e["file"].get<std::string>();
    EXPECT_EQ(coreutils_sha256(cj), e["sha256"]);
    const json c = json::parse(read_text_file(cj));
    EXPECT_EQ(c["index"], i);
    EXPECT_EQ(c["role"], i % 2 ? "loaded" : "reference");
    for (int k = 0; k < 2; ++k) {
      const fs::path img = cj.parent_path() / c["cameras"][k]["file"].get<std::string>();
      EXPECT_EQ(coreutils_sha256(img), c["cameras"][k]["sha256"]);
      EXPECT_EQ(fs::file_size(img), c["cameras"][k]["bytes"].get<uint64_t>());
      EXPECT_TRUE(same_image(cv::imread(img.string(), cv::IMREAD_UNCHANGED), synthetic_image(i, k)));
    }
  }
  fs::remove_all(root);
}

TEST(Session, EightBitImagesAndWallClockTimes) {
  const fs::path root = fresh_dir("session_8bit");
  SessionWriter w = SessionWriter::create(root / "s", test_inputs(root));
  Capture c = synthetic_capture(0);
  c.time_s = NAN;  // the writer takes the time
  for (int k = 0; k < 2; ++k) c.cameras[k].image = synthetic_image(0, k, 40, 30, CV_8U), c.cameras[k].full_scale_dn = 0;
  w.append(c);
  const SessionReader r = SessionReader::open(root / "s", Check::images);
  EXPECT_EQ(r.captures()[0].cameras[0].bit_depth, 8);
  EXPECT_EQ(r.captures()[0].cameras[0].full_scale_dn, 255);
  EXPECT_GE(r.captures()[0].time_s, 0);
  EXPECT_LT(r.captures()[0].time_s, 60);
  EXPECT_TRUE(same_image(r.image(0, 1), synthetic_image(0, 1, 40, 30, CV_8U)));
  fs::remove_all(root);
}

TEST(Session, WriterRefusesBadCapturesNamingTheField) {
  const fs::path root = fresh_dir("session_refuse");
  SessionWriter w = SessionWriter::create(root / "s", test_inputs(root));
  struct Case {
    std::string field;
    std::function<void(Capture&)> spoil;
  };
  const std::vector<Case> cases = {
      {"reference_capture", [](Capture& c) { c.role = Role::loaded, c.reference_capture = 0, c.load_level_n = 1; }},
      {"load_sign", [](Capture& c) { c.load_sign = 0; }},
      {"load_axis", [](Capture& c) { c.load_axis = 4; }},
      {"load_level_n", [](Capture& c) { c.load_level_n = 6.867; }},  // a reference carries no load
      {"branch", [](Capture& c) { c.branch = "sideways"; }},
      {"node_mm", [](Capture& c) { c.node_mm[1] = NAN; }},
      {"time_s", [](Capture& c) { c.time_s = -1; }},
      {"cameras", [](Capture& c) { c.cameras.pop_back(); }},
      {"cameras[1].image", [](Capture& c) { c.cameras[1].image = cv::Mat(4, 4, CV_32F, 0.0); }},
      {"cameras[0].image", [](Capture& c) { c.cameras[0].full_scale_dn = 1000; }},  // values up to 4095
      {"cameras[0].exposure_s", [](Capture& c) { c.cameras[0].exposure_s = 0; }},
      {"cameras[1].averaged_frames", [](Capture& c) { c.cameras[1].averaged_frames = 0; }},
      {"cameras[0].pixel_format", [](Capture& c) { c.cameras[0].pixel_format = ""; }},
  };
  for (const Case& k : cases) {
    Capture c = synthetic_capture(0);
    k.spoil(c);
    std::string msg, field;
    int cap = -2;
    EXPECT_EQ(kind_of([&] { w.append(c); }, &msg, &cap, &field), SessionError::Kind::refused) << k.field;
    EXPECT_EQ(field, k.field) << msg;
    EXPECT_EQ(cap, 0) << msg;
    EXPECT_NE(msg.find("capture 0"), std::string::npos) << msg;
    EXPECT_NE(msg.find("'" + k.field + "'"), std::string::npos) << msg;
  }
  // Nothing was written by the refused captures; a good one still goes in as capture 0.
  EXPECT_EQ(w.next_index(), 0);
  EXPECT_EQ(w.append(synthetic_capture(0)), 0);
  // A loaded capture against a reference at another node.
  Capture far = synthetic_capture(1);
  far.node_mm[0] += 1;
  std::string field;
  kind_of([&] { w.append(far); }, nullptr, nullptr, &field);
  EXPECT_EQ(field, "reference_capture");
  validate_session(root / "s");
  fs::remove_all(root);
}

TEST(Session, WriterRefusesFoldersThatAreNotItsOwn) {
  const fs::path root = fresh_dir("session_folders");
  const SessionInfo info = test_inputs(root);
  std::string msg;
  // An existing session is not overwritten.
  SessionWriter::create(root / "s", info);
  EXPECT_EQ(kind_of([&] { SessionWriter::create(root / "s", info); }, &msg), SessionError::Kind::refused);
  EXPECT_NE(msg.find("already holds a session"), std::string::npos) << msg;
  // A folder with other things in it is not taken over, neither by create nor by resume.
  fs::create_directories(root / "other");
  write_text(root / "other" / "notes.txt", "mine");
  EXPECT_EQ(kind_of([&] { SessionWriter::create(root / "other", info); }, &msg), SessionError::Kind::refused);
  EXPECT_EQ(kind_of([&] { SessionWriter::resume(root / "other", info); }, &msg), SessionError::Kind::refused);
  EXPECT_EQ(read_text_file(root / "other" / "notes.txt"), "mine");
  // Parent folders are not created.
  EXPECT_EQ(kind_of([&] { SessionWriter::create(root / "no" / "such" / "s", info); }, &msg), SessionError::Kind::refused);
  EXPECT_FALSE(fs::exists(root / "no"));
  // A missing input file.
  SessionInfo bad = info;
  bad.rig = root / "missing_rig.yaml";
  EXPECT_EQ(kind_of([&] { SessionWriter::create(root / "t", bad); }, &msg), SessionError::Kind::refused);
  EXPECT_NE(msg.find("rig file"), std::string::npos) << msg;
  EXPECT_FALSE(fs::exists(root / "t"));
  fs::remove_all(root);
}

TEST(Session, TheAcceptanceTestsRecordGoesBeforeTheCaptureAndIsNeverWrittenOver) {
  const fs::path root = fresh_dir("session_verify_record");
  const SessionInfo info = test_inputs(root);
  std::string msg;
  // verify --session into a new folder, then the session starts in it and keeps the record; a reader ignores it.
  write_verify_record(root / "s", "{\"format\": \"stiffscope-verify-1\", \"pass\": true, \"causes\": []}\n");
  ASSERT_TRUE(fs::is_regular_file(root / "s" / kVerifyRecord));
  SessionWriter w = SessionWriter::create(root / "s", info);
  EXPECT_EQ(w.append(synthetic_capture(0)), 0);
  EXPECT_EQ(SessionReader::open(root / "s", Check::images).captures().size(), 1u);
  EXPECT_NE(read_text_file(root / "s" / kVerifyRecord).find("stiffscope-verify-1"), std::string::npos);
  // Not into a session that holds captures, not over a record, not beside other files, not without a parent.
  EXPECT_EQ(kind_of([&] { write_verify_record(root / "s", "{}"); }, &msg), SessionError::Kind::refused);
  EXPECT_NE(msg.find("already holds a session"), std::string::npos) << msg;
  write_verify_record(root / "v", "{}");
  EXPECT_EQ(kind_of([&] { write_verify_record(root / "v", "{\"x\": 1}"); }, &msg), SessionError::Kind::refused);
  EXPECT_NE(msg.find("already holds an acceptance test's record"), std::string::npos) << msg;
  EXPECT_EQ(read_text_file(root / "v" / kVerifyRecord), "{}");
  EXPECT_EQ(kind_of([&] { write_verify_record(root / "no" / "such", "{}"); }, &msg), SessionError::Kind::refused);
  EXPECT_FALSE(fs::exists(root / "no"));
  // A verify/ folder beside other files does not make a folder the writer's.
  fs::create_directories(root / "other" / "verify");
  write_text(root / "other" / "notes.txt", "mine");
  EXPECT_EQ(kind_of([&] { SessionWriter::create(root / "other", info); }, &msg), SessionError::Kind::refused);
  fs::remove_all(root);
}

TEST(Session, ResumeRefusesAnotherPlan) {
  const fs::path root = fresh_dir("session_other_plan");
  SessionInfo info;
  const fs::path dir = write_session(root, 2, &info);
  const auto before = fingerprint(dir);
  write_text(root / "plan2.yaml", "name: another plan\n");
  SessionInfo other = info;
  other.plan = root / "plan2.yaml";
  std::string msg, field;
  EXPECT_EQ(kind_of([&] { SessionWriter::resume(dir, other); }, &msg, nullptr, &field), SessionError::Kind::refused);
  EXPECT_EQ(field, "inputs.plan");
  EXPECT_NE(msg.find("another plan"), std::string::npos) << msg;
  EXPECT_EQ(fingerprint(dir), before);
  // The reader's check of an outside file against the recorded input says the same.
  const SessionReader r = SessionReader::open(dir);
  EXPECT_NO_THROW(r.check_same_input("plan", info.plan));
  EXPECT_EQ(kind_of([&] { r.check_same_input("plan", other.plan); }, &msg), SessionError::Kind::refused);
  EXPECT_NE(msg.find("changed since it was recorded"), std::string::npos) << msg;
  fs::remove_all(root);
}

TEST(Session, ResumeContinuesAfterTheLastCompleteCapture) {
  const fs::path root = fresh_dir("session_resume");
  SessionInfo info;
  const fs::path dir = write_session(root, 3, &info);
  ResumeReport rep;
  SessionWriter w = SessionWriter::resume(dir, info, &rep);
  EXPECT_EQ(rep.complete_captures, 3);
  EXPECT_EQ(rep.removed, -1);
  EXPECT_EQ(rep.adopted, -1);
  EXPECT_FALSE(rep.created);
  EXPECT_EQ(w.next_index(), 3);
  EXPECT_EQ(w.append(synthetic_capture(3)), 3);
  EXPECT_EQ(SessionReader::open(dir, Check::images).captures().size(), 4u);
  fs::remove_all(root);
}

TEST(Session, ResumeRemovesAHalfWrittenCaptureAndKeepsTheRest) {
  const fs::path root = fresh_dir("session_partial");
  SessionInfo info;
  const fs::path dir = write_session(root, 3, &info);
  // What a crash while writing capture 3's files leaves: a .partial folder with some of them.
  fs::create_directory(dir / "captures" / "00003.partial");
  write_text(dir / "captures" / "00003.partial" / "cam0.png", "half a png");
  std::string msg;
  int cap = -1;
  EXPECT_EQ(kind_of([&] { SessionReader::open(dir); }, &msg, &cap), SessionError::Kind::incomplete);
  EXPECT_EQ(cap, 3);
  EXPECT_NE(msg.find("capture 3 is incomplete"), std::string::npos) << msg;
  auto before = fingerprint(dir);
  for (auto it = before.begin(); it != before.end();) it = it->first.find("00003") != std::string::npos ? before.erase(it) : ++it;
  ResumeReport rep;
  SessionWriter w = SessionWriter::resume(dir, info, &rep);
  EXPECT_EQ(rep.removed, 3);
  EXPECT_EQ(w.next_index(), 3);
  EXPECT_EQ(fingerprint(dir), before);  // the complete captures are untouched
  w.append(synthetic_capture(3));
  validate_session(dir);
  fs::remove_all(root);
}

TEST(Session, ResumeRecordsACompleteButUnlistedCapture) {
  const fs::path root = fresh_dir("session_unlisted");
  SessionInfo info;
  const fs::path dir = write_session(root, 3, &info);
  // What a crash between the rename into captures/00002 and the manifest's update leaves: the manifest of 2 captures.
  const std::string manifest3 = read_text_file(dir / "session.json");
  json m = json::parse(read_text_file(dir / "session.json"));
  m["captures"].erase(2);
  write_file_durably(dir / "session.json", m.dump(1) + "\n");
  std::string msg;
  int cap = -1;
  EXPECT_EQ(kind_of([&] { SessionReader::open(dir); }, &msg, &cap), SessionError::Kind::incomplete);
  EXPECT_EQ(cap, 2);
  EXPECT_NE(msg.find("not yet in session.json"), std::string::npos) << msg;
  ResumeReport rep;
  SessionWriter w = SessionWriter::resume(dir, info, &rep);
  EXPECT_EQ(rep.adopted, 2);
  EXPECT_EQ(w.next_index(), 3);
  EXPECT_EQ(json::parse(read_text_file(dir / "session.json")), json::parse(manifest3));  // as if never interrupted
  validate_session(dir);
  fs::remove_all(root);
}

TEST(Session, ResumeStartsAnInterruptedCreationAfresh) {
  const fs::path root = fresh_dir("session_creation");
  const SessionInfo info = test_inputs(root);
  const fs::path dir = root / "s";
  fs::create_directories(dir / "inputs");
  write_text(dir / "inputs" / "device.yaml", "name: test device\n");
  write_text(dir / "inputs" / ".rig.yaml.tmp123", "form");
  std::string msg;
  EXPECT_EQ(kind_of([&] { SessionReader::open(dir); }, &msg), SessionError::Kind::not_a_session);
  EXPECT_NE(msg.find("holds no session.json"), std::string::npos) << msg;
  ResumeReport rep;
  SessionWriter w = SessionWriter::resume(dir, info, &rep);
  EXPECT_TRUE(rep.created);
  EXPECT_EQ(w.next_index(), 0);
  EXPECT_FALSE(fs::exists(dir / "inputs" / ".rig.yaml.tmp123"));
  validate_session(dir);
  fs::remove_all(root);
}

TEST(Session, OneWriterAtATime) {
  const fs::path root = fresh_dir("session_lock");
  const SessionInfo info = test_inputs(root);
  SessionWriter w = SessionWriter::create(root / "s", info);
  w.append(synthetic_capture(0));
  std::string msg;
  EXPECT_EQ(kind_of([&] { SessionWriter::resume(root / "s", info); }, &msg), SessionError::Kind::refused);
  EXPECT_NE(msg.find("is being written by another session writer"), std::string::npos) << msg;
  SessionWriter moved = std::move(w);  // the lock moves with the writer
  EXPECT_EQ(kind_of([&] { SessionWriter::resume(root / "s", info); }), SessionError::Kind::refused);
  moved.append(synthetic_capture(1));
  { SessionWriter gone = std::move(moved); }  // released when the writer goes
  SessionWriter again = SessionWriter::resume(root / "s", info);
  EXPECT_EQ(again.next_index(), 2);
  fs::remove_all(root);
}
