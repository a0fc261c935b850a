// End to end from images (issue 10, "What must be shown"): a session of the twin (config/effects/realistic.yaml)
// rendered once per test process through simulate_session (the one session writer), processed into a campaign, held
// against the twin's truth (truth/campaign.json: the motions the twin gave the plate), and diagnosed against the
// twin's displacement-level campaign (simulate with the same plan, effects and seed, at the images' noise level).
//
// The plan: by default 8 nodes x (+u1, +u2, -u3) plus a -u3 load series at the centre (52 captures, within the 60 s
// of a test on one core). STIFFSCOPE_E2E_PLAN=thesis (or a plan file) runs the thesis's 27 x 3 plan (166 captures,
// ~70 s of one core): `STIFFSCOPE_E2E_PLAN=thesis build/bin/test_processing --gtest_filter=EndToEnd.*`.
#include <gtest/gtest.h>
#include <unistd.h>

#include <Eigen/Dense>
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <thread>

#include "stiffscope/analysis/diagnosis.hpp"
#include "stiffscope/analysis/hiphad.hpp"
#include "stiffscope/processing/process.hpp"
#include "stiffscope/recordings/atomic_file.hpp"
#include "stiffscope/recordings/sha256.hpp"
#include "stiffscope/twin/twin_session.hpp"
#include "stiffscope/vision/rig.hpp"
#include "../calibration/plate_study.hpp"

namespace {

namespace fs = std::filesystem;
namespace twin = stiffscope::twin;
namespace an = stiffscope::analysis;
namespace sv = stiffscope::vision;
namespace pr = stiffscope::processing;

constexpr std::uint64_t kSeed = 11;

std::string source(const std::string& rel) { return std::string(STIFFSCOPE_SOURCE_DIR) + "/" + rel; }
int threads() { return static_cast<int>(std::min(2u, std::max(1u, std::thread::hardware_concurrency()))); }

const an::DeviceModel& device() {
  static const an::DeviceModel m = an::load_device(an::default_device_path());
  return m;
}

// The mean viewing direction of the rig's cameras and two directions across it, as columns (across 1, across 2,
// along), in the device axes (tests/calibration's viewing_frame, in the rig frame).
Eigen::Matrix3d viewing_frame_in_device(const sv::StereoRig& rig) { return rig.device->device_from_rig.R * stiffscope_test::viewing_frame(rig); }

struct Fixture {
  fs::path dir, session, truth, plan;
  std::map<std::string, std::string> before, after;  // the session's files before and after processing
  double simulate_s = 0, process_s = 0;
  pr::ProcessResult result;
  an::Campaign truth_campaign;
};

// Rendered and processed once per test process.
// Every file of a folder: relative path -> size, modification time and SHA-256 of its bytes.
std::map<std::string, std::string> fingerprint(const fs::path& root) {
  std::map<std::string, std::string> m;
  for (const auto& e : fs::recursive_directory_iterator(root)) {
    const std::string rel = fs::relative(e.path(), root).string();
    if (e.is_directory()) {
      m[rel] = "dir";
      continue;
    }
    m[rel] = std::to_string(e.file_size()) + " " + std::to_string(fs::last_write_time(e.path()).time_since_epoch().count()) + " " +
             stiffscope::recordings::sha256_file(e.path());
  }
  return m;
}

fs::path plan_file(const fs::path& dir) {
  const char* env = std::getenv("STIFFSCOPE_E2E_PLAN");
  if (env && std::string(env) == "thesis") return source("config/plans/thesis.yaml");
  if (env && *env) return env;
  const fs::path p = dir / "e2e_plan.yaml";
  std::ofstream(p) << "name: e2e\nseries:\n"
                      "  - nodes: [[200, 200, 200], [240, 200, 200], [200, 240, 200], [200, 200, 240], [240, 240, 240],\n"
                      "            [220, 220, 220], [220, 200, 240], [200, 240, 240]]\n"
                      "    directions: [+u1, +u2, -u3]\n    loads_n: [6.867]\n"
                      "  - nodes: [[220, 220, 220]]\n    directions: [-u3]\n    loads_n: [0.981, 1.962, 4.905]\n";
  return p;
}

const Fixture& fixture() {
  static const Fixture f = [] {
    Fixture x;
    x.dir = fs::temp_directory_path() / ("stiffscope_e2e_" + std::to_string(::getpid()));
    fs::remove_all(x.dir);
    fs::create_directories(x.dir);
    x.plan = plan_file(x.dir);
    x.session = x.dir / "session";
    x.truth = x.dir / "truth";
    twin::TwinSessionOptions o;
    o.device_file = an::default_device_path();
    o.rig_file = sv::default_sim_rig_path();
    o.plan_file = x.plan;
    o.effects_file = source("config/effects/realistic.yaml");
    o.seed = kSeed;
    o.threads = threads();
    o.session_dir = x.session;
    o.truth_dir = x.truth;
    auto t0 = std::chrono::steady_clock::now();
    twin::simulate_session(o);
    auto t1 = std::chrono::steady_clock::now();
    pr::ProcessOptions p;
    p.threads = threads();
    x.before = fingerprint(x.session);
    x.result = pr::process_session(x.session, sv::default_sim_rig_path(), sv::hiphad_four_circle_target(), p);
    auto t2 = std::chrono::steady_clock::now();
    x.after = fingerprint(x.session);
    x.simulate_s = std::chrono::duration<double>(t1 - t0).count();
    x.process_s = std::chrono::duration<double>(t2 - t1).count();
    x.truth_campaign = an::load_campaign((x.truth / "campaign.json").string(), device());
    std::printf("[ e2e ] plan %s: %zu captures; simulate --session %.1f s, process %.1f s (%d threads)\n", x.plan.string().c_str(),
                x.result.captures.size(), x.simulate_s, x.process_s, threads());
    return x;
  }();
  return f;
}

const an::Measurement& truth_of(const an::Measurement& m) {
  for (const an::Measurement& t : fixture().truth_campaign.measurements)
    if (t.capture_index == m.capture_index) return t;
  throw std::logic_error("no truth for capture " + std::to_string(m.capture_index));
}

void EveryMeasurementOfTheCleanSessionIsUsedAndCorrelatedWhereReferencesAreShared() {
  const Fixture& f = fixture();
  const an::Campaign& c = f.result.campaign;
  const an::Plan plan = an::load_plan(f.plan.string(), device());
  const size_t grid = plan.items.size() - 3;  // the load series adds three levels
  EXPECT_EQ(c.measurements.size(), plan.items.size());
  EXPECT_TRUE(f.result.left_out.empty());
  EXPECT_EQ(f.result.captures.size(), plan.items.size() + grid + 1);  // + a reference per node and direction, and the series' one
  for (const auto& cap : f.result.captures) EXPECT_TRUE(cap.flags.empty()) << cap.flags.front().message;
  EXPECT_TRUE(f.result.rig_as_recorded);
  EXPECT_EQ(c.provenance.produced_by, "process");
  EXPECT_TRUE(c.has_time());
  // The centre node's -u3 load series (0.981, 1.962, 4.905 N) shares one reference: three pairs.
  EXPECT_EQ(c.cross_covariances.size(), 3u);
  // Provenance: the session's manifest and the rig by SHA-256, the algorithm and its options.
  EXPECT_EQ(c.provenance.session_sha256, stiffscope::recordings::sha256_file(f.session / "session.json"));
  EXPECT_EQ(c.provenance.rig_sha256, stiffscope::recordings::sha256_file(sv::default_sim_rig_path()));
  EXPECT_EQ(c.provenance.processing.at("algorithm"), pr::kAlgorithmVersion);
  EXPECT_EQ(c.provenance.processing.at("quality.scale_tolerance"), "0.002");
  EXPECT_EQ(c.provenance.processing.at("pose.rim_points"), "12");
  // ... and they survive the file: what diagnose --measured reads is what was written.
  const fs::path written = f.dir / "campaign.json";
  stiffscope::recordings::write_file_atomically(written, an::campaign_to_json(c));
  const an::Campaign back = an::load_campaign(written.string(), device());
  EXPECT_EQ(back.provenance.processing, c.provenance.processing);
  EXPECT_EQ(back.provenance.session_sha256, c.provenance.session_sha256);
  EXPECT_EQ(back.cross_covariances.size(), c.cross_covariances.size());
  ASSERT_EQ(back.measurements.size(), c.measurements.size());
  EXPECT_NEAR((back.measurements[5].covariance - c.measurements[5].covariance).norm(), 0, 1e-6 * c.measurements[5].covariance.norm());
  for (const an::CrossCovariance& x : c.cross_covariances) {
    EXPECT_EQ(c.measurements[x.a].reference_capture, c.measurements[x.b].reference_capture);
    // The shared reference's pixel noise is positive along every translation axis.
    for (int i = 0; i < 3; ++i) EXPECT_GT(x.covariance(i, i), 0);
  }
}

void DisplacementsWithinTwoMicrometresRmsPerAxisOfTheTwinsTruth() {
  const an::Campaign& c = fixture().result.campaign;
  Eigen::Vector3d se = Eigen::Vector3d::Zero(), sd = Eigen::Vector3d::Zero(), big = Eigen::Vector3d::Zero();
  for (const an::Measurement& m : c.measurements) {
    const an::Measurement& t = truth_of(m);
    se += (m.displacement_m - t.displacement_m).cwiseAbs2();
    sd += m.translation_covariance().diagonal();
    big = big.cwiseMax(t.displacement_m.cwiseAbs());
  }
  const Eigen::Vector3d rms = (se / c.measurements.size()).cwiseSqrt(), sigma = (sd / c.measurements.size()).cwiseSqrt();
  std::printf("[ e2e ] displacement error RMS u1 u2 u3: %.3f %.3f %.3f um (stated sigma %.3f %.3f %.3f um; largest true |d| %.2f %.2f %.2f mm)\n",
              rms[0] * 1e6, rms[1] * 1e6, rms[2] * 1e6, sigma[0] * 1e6, sigma[1] * 1e6, sigma[2] * 1e6, big[0] * 1e3,
              big[1] * 1e3, big[2] * 1e3);
  for (int a = 0; a < 3; ++a) {
    EXPECT_LE(rms[a], 2e-6) << "axis u" << a + 1;
    EXPECT_GT(big[a], 1e-3) << "the twin moves the plate by millimetres along u" << a + 1;
  }
}

void RotationsWithinTheMetrologyBounds() {
  const Fixture& f = fixture();
  const sv::StereoRig rig = sv::load_default_sim_rig();
  const Eigen::Matrix3d F = viewing_frame_in_device(rig);
  Eigen::Vector3d se = Eigen::Vector3d::Zero(), floor2 = Eigen::Vector3d::Zero();
  int n = 0;
  for (const pr::MeasuredDisplacement& md : f.result.measured) {
    if (!md.usable()) continue;
    const auto& w = *md.displacement->wrist;
    an::Measurement probe;
    probe.capture_index = md.capture;
    const an::Measurement& t = truth_of(probe);
    se += (F.transpose() * (w.rotation_rad - t.rotation_rad)).cwiseAbs2();
    // The floor four circle centres allow: the rotation's standard deviations from the pixels alone.
    floor2 += (F.transpose() * w.covariance_pixels.bottomRightCorner<3, 3>() * F).diagonal();
    ++n;
  }
  ASSERT_EQ(static_cast<size_t>(n), f.result.campaign.measurements.size());
  const Eigen::Vector3d rms = (se / n).cwiseSqrt(), floor = (floor2 / n).cwiseSqrt();
  std::printf("[ e2e ] rotation error RMS: tilts %.1f / %.1f urad (floor %.1f / %.1f, ratio %.2f / %.2f), about the view %.1f urad (floor %.1f)\n",
              rms[0] * 1e6, rms[1] * 1e6, floor[0] * 1e6, floor[1] * 1e6, rms[0] / floor[0], rms[1] / floor[1], rms[2] * 1e6,
              floor[2] * 1e6);
  EXPECT_LE(rms[2], 15e-6);
  EXPECT_LE(rms[0], 1.3 * floor[0]);
  EXPECT_LE(rms[1], 1.3 * floor[1]);
}

void NormalisedErrorsHaveUnitSpread() {
  const an::Campaign& c = fixture().result.campaign;
  double z2 = 0;
  int k = 0;
  for (const an::Measurement& m : c.measurements) {
    const an::Measurement& t = truth_of(m);
    an::Vec6 e;
    e << m.displacement_m - t.displacement_m, m.rotation_rad - t.rotation_rad;
    const Eigen::LLT<an::Mat6> llt(m.covariance);
    ASSERT_EQ(llt.info(), Eigen::Success);
    z2 += llt.matrixL().solve(e).squaredNorm();
    k += 6;
  }
  const double sd = std::sqrt(z2 / k);
  std::printf("[ e2e ] normalised errors' sd (full 6x6 covariance, %d components): %.3f\n", k, sd);
  EXPECT_GE(sd, 0.8);
  EXPECT_LE(sd, 1.25);
}

std::vector<std::string> selected(const an::Diagnosis& d) {
  std::vector<std::string> out;
  for (int c : d.final_fit().candidates) out.push_back(an::candidate_library()[static_cast<size_t>(c)].name);
  std::sort(out.begin(), out.end());
  return out;
}

void DiagnosisGivesTheVerdictOfTheTwinsDisplacementLevelCampaign() {
  const Fixture& f = fixture();
  // The twin's displacement-level campaign at the noise the images give (about 1 um and 40 urad; realistic.yaml's own
  // 10 um would hide its 30 um clearance, which the images resolve).
  an::Effects e = an::load_effects(source("config/effects/realistic.yaml"));
  e.noise_sigma_m = 1e-6;
  e.noise_sigma_rad = 40e-6;
  const an::Plan plan = an::load_plan(f.plan.string(), device());
  const an::Campaign twin = an::simulate(an::ModelKind::Vjm, device(), device().joint_set("thesis"), e, plan, kSeed);
  const an::JointSet joints = device().joint_set("thesis");
  const an::Diagnosis from_images = an::diagnose({an::ModelKind::Vjm, &device(), joints, &f.result.campaign});
  const an::Diagnosis from_twin = an::diagnose({an::ModelKind::Vjm, &device(), joints, &twin});
  std::printf("[ e2e ] verdict from the images: %s\n[ e2e ] verdict from simulate --json: %s\n", from_images.verdict.text.c_str(),
              from_twin.verdict.text.c_str());
  // realistic.yaml's effects: the j1 rz and j6 tilt joint scales and the clearance.
  EXPECT_EQ(selected(from_images), (std::vector<std::string>{"clearance", "j1_rz_all", "j6_tilt_all"}));
  EXPECT_EQ(selected(from_images), selected(from_twin));
  EXPECT_EQ(from_images.explained(), from_twin.explained());
}

void TheSessionIsNotModified() {
  const Fixture& f = fixture();
  ASSERT_GT(f.before.size(), 100u);
  EXPECT_EQ(f.before, f.after);
}

// One test, so that the session is rendered once (ctest runs every TEST in a process of its own).
TEST(EndToEnd, ATwinSessionFromImages) {
  {
    SCOPED_TRACE("TheSessionIsNotModified");
    TheSessionIsNotModified();
  }
  {
    SCOPED_TRACE("EveryMeasurementOfTheCleanSessionIsUsedAndCorrelatedWhereReferencesAreShared");
    EveryMeasurementOfTheCleanSessionIsUsedAndCorrelatedWhereReferencesAreShared();
  }
  {
    SCOPED_TRACE("DisplacementsWithinTwoMicrometresRmsPerAxisOfTheTwinsTruth");
    DisplacementsWithinTwoMicrometresRmsPerAxisOfTheTwinsTruth();
  }
  {
    SCOPED_TRACE("RotationsWithinTheMetrologyBounds");
    RotationsWithinTheMetrologyBounds();
  }
  {
    SCOPED_TRACE("NormalisedErrorsHaveUnitSpread");
    NormalisedErrorsHaveUnitSpread();
  }
  {
    SCOPED_TRACE("DiagnosisGivesTheVerdictOfTheTwinsDisplacementLevelCampaign");
    DiagnosisGivesTheVerdictOfTheTwinsDisplacementLevelCampaign();
  }
}

}  // namespace
