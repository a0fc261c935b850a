// CLI tests of `stiffscope track --rig` (the plate's 6-DoF displacement from a before and an after stereo set) on
// stereo pairs rendered by `stiffscope render --rig`, against the render's truth; and the refusal of sets that do not
// belong to the rig given.
#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <regex>

#include "cli_util.hpp"

namespace fs = std::filesystem;
using nlohmann::json;

namespace {
const fs::path kDir = stiffscope_test::scratch_dir("stiffscope_track_stereo_cli");
const std::string kRig = std::string(STIFFSCOPE_SOURCE_DIR) + "/config/rig_sim.yaml";

stiffscope_test::CliRun run(const std::string& args) { return stiffscope_test::run_stiffscope(args, kDir); }
std::string p(const std::string& name) { return (kDir / name).string(); }
json read_json(const std::string& name) { return json::parse(stiffscope_test::slurp(p(name))); }

Eigen::Vector3d vec(const json& j) { return {j[0].get<double>(), j[1].get<double>(), j[2].get<double>()}; }

// The rig file with one line replaced (regex), written next to the images.
std::string rig_variant(const std::string& name, const std::string& pattern, const std::string& replacement) {
  const std::string text = std::regex_replace(stiffscope_test::slurp(kRig), std::regex(pattern), replacement);
  std::ofstream(p(name)) << text;
  return p(name);
}

class TrackStereoCli : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    fs::create_directories(kDir);
    // Before at a node, after 1.2 mm / -0.6 mm / 0.9 mm away with a 0.4 mrad turn (device axes).
    ASSERT_EQ(run("render --rig " + kRig + " --out " + p("b") + " --seed 3 --node 215,225,218").code, 0);
    ASSERT_EQ(run("render --rig " + kRig + " --out " + p("a") + " --seed 4 --node 216.2,224.4,218.9 --rotation-mrad 0.4,-0.2,0.1").code, 0);
  }
  static std::string images() { return p("b/left.png") + " " + p("b/right.png") + " " + p("a/left.png") + " " + p("a/right.png"); }
};

}  // namespace

TEST_F(TrackStereoCli, DisplacementAtTheWristAlongTheDeviceAxesWithItsUncertainty) {
  const auto r = run("track --rig " + kRig + " " + images() + " --json " + p("t.json"));
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_NE(r.out.find("u1"), std::string::npos) << r.out;
  const json t = read_json("t.json");
  EXPECT_EQ(t["status"], "ok");
  EXPECT_EQ(t["frame"], "device");
  const Eigen::Vector3d move(1.2, -0.6, 0.9), rot(0.4, -0.2, 0.1);  // mm, mrad
  const Eigen::Vector3d d = vec(t["displacement_mm"]), sd = vec(t["sigma_mm"]), w = vec(t["rotation_mrad"]), sw = vec(t["sigma_mrad"]);
  for (int i = 0; i < 3; ++i) {
    EXPECT_NEAR(d[i], move[i], 5 * sd[i]) << "u" << i + 1;
    EXPECT_GT(sd[i], 1e-5);   // some tenths of a micrometre at least
    EXPECT_LT(sd[i], 0.01);   // and far below the thesis's 25 um per pixel
    EXPECT_NEAR(w[i], rot[i], 5 * sw[i]) << "u" << i + 1;
  }
  EXPECT_NEAR(vec(t["point_mm"])[0], 215, 0.05);  // W_r before
  ASSERT_EQ(t["covariance_mm_mrad"].size(), 36u);
  EXPECT_NEAR(t["covariance_mm_mrad"][0].get<double>(), sd[0] * sd[0], 1e-12);
  ASSERT_TRUE(t.contains("plate") && t.contains("wrist") && t["poses"].size() == 2u);
  // The plate origin's motion in the rig frame against the render's truth (rig_from_plate of both renders).
  const json tb = read_json("b/left.json"), ta = read_json("a/left.json");
  const Eigen::Vector3d truth = vec(ta["rig_from_plate"]["translation_mm"]) - vec(tb["rig_from_plate"]["translation_mm"]);
  const Eigen::Vector3d pd = vec(t["plate"]["displacement_mm"]), psd = vec(t["plate"]["sigma_mm"]);
  for (int i = 0; i < 3; ++i) EXPECT_NEAR(pd[i], truth[i], 5 * psd[i]) << "rig axis " << i;
}

TEST_F(TrackStereoCli, WithoutDeviceAxesTheRigFrame) {
  // The rig file without its device block (and so without the plate mount's use): the plate origin in the rig frame.
  const std::string text = stiffscope_test::slurp(kRig);
  const auto a = text.find("\ndevice:"), b = text.find("\nplate:");
  ASSERT_NE(a, std::string::npos);
  ASSERT_NE(b, std::string::npos);
  std::ofstream(p("rig_no_device.yaml")) << text.substr(0, a + 1) + text.substr(b + 1);
  const auto r = run("track --rig " + p("rig_no_device.yaml") + " " + images() + " --json " + p("t_rig.json"));
  ASSERT_EQ(r.code, 0) << r.err;
  const json t = read_json("t_rig.json");
  EXPECT_EQ(t["frame"], "rig");
  EXPECT_FALSE(t.contains("wrist"));
  EXPECT_NE(r.out.find("does not know the device axes"), std::string::npos) << r.out;
  const json tb = read_json("b/left.json"), ta = read_json("a/left.json");
  const Eigen::Vector3d truth = vec(ta["rig_from_plate"]["translation_mm"]) - vec(tb["rig_from_plate"]["translation_mm"]);
  for (int i = 0; i < 3; ++i) EXPECT_NEAR(vec(t["displacement_mm"])[i], truth[i], 5 * vec(t["sigma_mm"])[i]);
}

TEST_F(TrackStereoCli, SetsFromAnotherRigAreRefusedAndNothingIsWritten) {
  // Images whose size is not the rig's cameras'.
  const std::string small = rig_variant("rig_small.yaml", "image_size_px: \\[1600, 1200\\]", "image_size_px: [1280, 1024]");
  fs::remove(p("never.json"));
  auto r = run("track --rig " + small + " " + images() + " --json " + p("never.json"));
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.err.find("b/left.png is 1600 x 1200 px, but camera 'left'"), std::string::npos) << r.err;
  EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << "one sentence: " << r.err;
  EXPECT_FALSE(fs::exists(p("never.json")));
  // A capture recorded in a session with another rig (the session's inputs/rig.yaml has another focal length).
  const fs::path session = kDir / "session";
  fs::create_directories(session / "inputs");
  fs::create_directories(session / "captures" / "00000");
  std::ofstream(session / "session.json") << "{\"format\": \"stiffscope-session-1\"}\n";
  fs::copy_file(rig_variant("rig_other.yaml", "fx_px: 3632.8", "fx_px: 3640.1"), session / "inputs" / "rig.yaml",
                fs::copy_options::overwrite_existing);
  std::ofstream(session / "captures" / "00000" / "capture.json") << "{\"format\": \"stiffscope-capture-1\"}\n";
  fs::copy_file(p("b/left.png"), session / "captures" / "00000" / "cam0.png", fs::copy_options::overwrite_existing);
  fs::copy_file(p("b/right.png"), session / "captures" / "00000" / "cam1.png", fs::copy_options::overwrite_existing);
  r = run("track --rig " + kRig + " " + (session / "captures" / "00000" / "cam0.png").string() + " " +
          (session / "captures" / "00000" / "cam1.png").string() + " " + p("a/left.png") + " " + p("a/right.png") + " --json " +
          p("never.json"));
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.err.find("was recorded with the rig"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("inputs/rig.yaml"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(p("never.json")));
  // The same session with the rig given is accepted.
  fs::copy_file(kRig, session / "inputs" / "rig.yaml", fs::copy_options::overwrite_existing);
  r = run("track --rig " + kRig + " " + (session / "captures" / "00000" / "cam0.png").string() + " " +
          (session / "captures" / "00000" / "cam1.png").string() + " " + p("a/left.png") + " " + p("a/right.png"));
  EXPECT_EQ(r.code, 0) << r.err;
  // Three images for a two-camera rig: a usage error naming the count.
  r = run("track --rig " + kRig + " " + p("b/left.png") + " " + p("b/right.png") + " " + p("a/left.png"));
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("takes 4 images"), std::string::npos) << r.err;
  // A rig file with a unit slip: its sentence, naming the field.
  const std::string slip = rig_variant("rig_slip.yaml", "translation_mm: \\[-275", "translation_m: [-275");
  r = run("track --rig " + slip + " " + images());
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.err.find("translation_m"), std::string::npos) << r.err;
}
