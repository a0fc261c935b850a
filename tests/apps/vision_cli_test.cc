// CLI tests of `stiffscope render`, `detect` and `track` (run the built binary).
#include <gtest/gtest.h>

#include "cli_util.hpp"

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <sys/wait.h>

namespace fs = std::filesystem;
using nlohmann::json;

namespace {
const fs::path kDir = stiffscope_test::scratch_dir("stiffscope_vision_cli");

using stiffscope_test::CliRun;
using stiffscope_test::slurp;
CliRun run(const std::string& args) { return stiffscope_test::run_stiffscope(args, kDir); }
std::string p(const std::string& name) { return (kDir / name).string(); }
// `render --out DIR` writes DIR/image_NNN.png and DIR/image_NNN.json
std::string png(const std::string& dir, int k = 0) { return p(dir + "/image_00" + std::to_string(k) + ".png"); }
std::string truth_of(const std::string& dir, int k = 0) { return p(dir + "/image_00" + std::to_string(k) + ".json"); }

class VisionCli : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    fs::create_directories(kDir);
    ASSERT_EQ(run("render --out " + p("a") + " --seed 5 --rx-deg 8 --ry-deg -5 --rz-deg 20").code, 0);
    ASSERT_EQ(run("render --out " + p("b") + " --seed 6 --rx-deg 8 --ry-deg -5 --rz-deg 20 --x-mm 0.08 --y-mm -0.03").code, 0);
    // bad files
    const std::string a = slurp(png("a"));
    std::ofstream(p("truncated.png"), std::ios::binary) << a.substr(0, a.size() / 2);
    std::ofstream(p("empty.png"), std::ios::binary);
    std::ofstream(p("garbage.png"), std::ios::binary) << std::string(5000, 'x');
    ASSERT_EQ(run("render --out " + p("black") + " --white-dn 3 --contrast-dn 2 --read-noise-dn 0.5").code, 0);
    ASSERT_EQ(run("render --out " + p("blurred") + " --motion-x-px 7 --motion-y-px 3").code, 0);
  }
};
}  // namespace

TEST_F(VisionCli, DetectMatchesRenderTruthAndUsesTheSchema) {
  const CliRun r = run("detect " + png("a") + " --json " + p("det.json"));
  ASSERT_EQ(r.code, 0) << r.err;
  const json d = json::parse(slurp(p("det.json")));
  const json truth = json::parse(slurp(truth_of("a")));
  ASSERT_EQ(d.size(), 1u);
  EXPECT_EQ(d[0]["file"], png("a"));
  EXPECT_EQ(d[0]["status"], "ok");
  ASSERT_EQ(d[0]["circles"].size(), 4u);
  const double nominal[] = {3.03, 3.08, 3.5, 4.0};
  for (int i = 0; i < 4; ++i) {
    const json& c = d[0]["circles"][i];
    EXPECT_EQ(c["id"], i);
    EXPECT_DOUBLE_EQ(c["nominal_diameter_mm"].get<double>(), nominal[i]);
    const double du = c["center_px"][0].get<double>() - truth["circles"][i]["ellipse_center_px"][0].get<double>();
    const double dv = c["center_px"][1].get<double>() - truth["circles"][i]["ellipse_center_px"][1].get<double>();
    EXPECT_LT(std::hypot(du, dv), 0.02);
    EXPECT_NEAR(c["measured_diameter_px"].get<double>(), truth["circles"][i]["diameter_px"].get<double>(), 0.05);
    EXPECT_EQ(c["center_cov_px2"].size(), 3u);
    EXPECT_GT(c["center_cov_px2"][0].get<double>(), 0);
    EXPECT_EQ(c["ellipse"]["center_px"].size(), 2u);
    EXPECT_EQ(c["ellipse"]["axes_px"].size(), 2u);
    EXPECT_TRUE(c["ellipse"]["angle_deg"].is_number());
    EXPECT_LT(c["residual_px"].get<double>(), 0.03);
  }
  EXPECT_NEAR(d[0]["scale_mm_per_px"].get<double>(), 350.0 / (16.0 / 0.0044), 0.002);
}

TEST_F(VisionCli, BadImagesInABatchAreReportedAndTheOthersStillProcessed) {
  const CliRun r = run("detect " + png("a") + " " + p("missing.png") + " " + p("truncated.png") + " " + p("empty.png") + " " +
                    p("garbage.png") + " " + png("black") + " " + png("blurred") + " " + png("b") + " --json " + p("batch.json"));
  EXPECT_EQ(r.code, 1);
  const json d = json::parse(slurp(p("batch.json")));
  ASSERT_EQ(d.size(), 8u);
  EXPECT_EQ(d[0]["status"], "ok");
  EXPECT_EQ(d[7]["status"], "ok");
  const char* expect[] = {"does not exist", "truncated PNG", "is empty", "not a readable image", "black", "motion blur"};
  for (int i = 1; i <= 6; ++i) {
    EXPECT_EQ(d[i]["status"], "error") << i;
    const std::string e = d[i]["error"];
    EXPECT_NE(e.find(expect[i - 1]), std::string::npos) << e;
    EXPECT_NE(e.find(d[i]["file"].get<std::string>()), std::string::npos) << "the error must name the file: " << e;
    EXPECT_FALSE(d[i].contains("circles"));
  }
  EXPECT_NE(r.err.find("6 of 8 images failed"), std::string::npos) << r.err;
}

TEST_F(VisionCli, BadTargetOrOutputPathFailsCleanly) {
  std::ofstream(p("bad_target.yaml")) << "circles:\n  - {id: 0, x_mm: 0, y_mm: 0}\n";
  fs::remove(p("never.json"));
  CliRun r = run("detect --target " + p("bad_target.yaml") + " " + png("a") + " --json " + p("never.json"));
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.err.find("bad_target.yaml"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("diameter_mm"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(p("never.json")));
  r = run("detect " + png("a") + " --json " + p("no_such_dir/out.json"));
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.err.find("no_such_dir"), std::string::npos) << r.err;
  EXPECT_EQ(run("detect").code, 2);  // usage error: no image
}

TEST_F(VisionCli, RenderIsReproducible) {
  ASSERT_EQ(run("render --out " + p("again") + " --seed 5 --rx-deg 8 --ry-deg -5 --rz-deg 20").code, 0);
  EXPECT_EQ(slurp(png("again")), slurp(png("a")));
  ASSERT_EQ(run("render --out " + p("multi") + " --count 2 --random-poses --seed 9 --bits 12").code, 0);
  EXPECT_TRUE(fs::exists(png("multi", 0)) && fs::exists(truth_of("multi", 1)));
  EXPECT_NE(slurp(png("multi", 0)), slurp(png("multi", 1)));
  EXPECT_EQ(run("render --out " + p("x") + " --bits 10").code, 2);
}

TEST_F(VisionCli, TrackGivesTheDisplacementWithItsUncertainty) {
  const CliRun r = run("track " + png("a") + " " + png("b") + " --json " + p("track.json"));
  ASSERT_EQ(r.code, 0) << r.err;
  const json t = json::parse(slurp(p("track.json")));
  const json ta = json::parse(slurp(truth_of("a"))), tb = json::parse(slurp(truth_of("b")));
  ASSERT_EQ(t["circles"].size(), 4u);
  for (int i = 0; i < 4; ++i) {
    const json& c = t["circles"][i];
    for (int k = 0; k < 2; ++k) {
      const double truth = tb["circles"][i]["ellipse_center_px"][k].get<double>() - ta["circles"][i]["ellipse_center_px"][k].get<double>();
      const double sigma = c["sigma_px"][k].get<double>();
      EXPECT_GT(sigma, 0.001);
      EXPECT_LT(sigma, 0.02);
      EXPECT_NEAR(c["displacement_px"][k].get<double>(), truth, 5 * sigma) << "id " << i << " axis " << k;
    }
  }
  // the plate moved by (0.08, -0.03) mm in the camera frame
  EXPECT_NEAR(t["circles"][0]["displacement_mm"][0].get<double>(), 0.08, 0.005);
  EXPECT_NEAR(t["circles"][0]["displacement_mm"][1].get<double>(), -0.03, 0.005);
  const CliRun bad = run("track " + png("a") + " " + p("truncated.png"));
  EXPECT_EQ(bad.code, 1);
  EXPECT_NE(bad.err.find("truncated.png"), std::string::npos) << bad.err;
}
