// stiffscope encoders-sim / encoders / device-axes / encoders-read: a simulated run through the commands, the files
// they write, and one sentence for each kind of bad input.
#include <fcntl.h>
#include <gtest/gtest.h>
#include <sys/stat.h>

#include <chrono>
#include <fstream>
#include <nlohmann/json.hpp>

#include "cli_util.hpp"

using namespace stiffscope_test;
using nlohmann::json;

namespace {

const std::string kRigSim = std::string(STIFFSCOPE_SOURCE_DIR) + "/config/rig_sim.yaml";

std::filesystem::path dir() {
  static const std::filesystem::path d = [] {
    auto p = scratch_dir("encoders_cli");
    std::filesystem::remove_all(p);
    std::filesystem::create_directories(p);
    return p;
  }();
  return d;
}

std::string at(const std::string& name) { return (dir() / name).string(); }

// A simulated run (the default chosen errors) and its calibration, made once.
const json& calibrated() {
  static const json j = [] {
    const CliRun sim = run_stiffscope("encoders-sim --csv " + at("run.csv") + " --truth " + at("truth.json"), dir() / "sim");
    EXPECT_EQ(sim.code, 0) << sim.err;
    const CliRun enc = run_stiffscope("encoders --run " + at("run.csv") + " --rig " + kRigSim + " --rig-out " +
                                          at("rig_fit.yaml") + " --json " + at("enc.json"),
                                      dir() / "enc");
    EXPECT_EQ(enc.code, 0) << enc.err;
    EXPECT_NE(enc.out.find("least squares / thesis = "), std::string::npos) << enc.out;
    return json::parse(slurp(at("enc.json")));
  }();
  return j;
}

}  // namespace

// The commands end to end: the least-squares calibration recovers the twin's counts per turn (truth file) within its
// uncertainty, its held-out error is at most half the thesis method's, and the rig file carries the fitted axes.
TEST(EncodersCli, SimulatedRunCalibratesAndWritesTheRig) {
  const json& j = calibrated();
  const json truth = json::parse(slurp(at("truth.json")));
  ASSERT_EQ(j["format"], "stiffscope-encoders-1");
  for (int i = 0; i < 3; ++i) {
    const json& a = j["least_squares"]["axes"][i];
    const double true_cpt = truth["calibration"]["axes"][i]["counts_per_turn"];
    EXPECT_LT(std::abs(a["counts_per_turn"].get<double>() - true_cpt), 4 * a["counts_per_turn_sd"].get<double>()) << i;
    // The thesis's method reports its counts per turn against 4096 too.
    EXPECT_TRUE(j["thesis"]["axes"][i].contains("counts_per_turn_vs_4096_percent"));
  }
  EXPECT_LE(j["held_out"]["least_squares"]["rms_mm"].get<double>(), 0.5 * j["held_out"]["thesis"]["rms_mm"].get<double>());
  const std::string rig = slurp(at("rig_fit.yaml"));
  EXPECT_NE(rig.find("format: stiffscope-rig-1"), std::string::npos);
  EXPECT_NE(rig.find("measured_axes_in_rig:"), std::string::npos);
  EXPECT_NE(rig.find("covariance:  # rx ry rz (rad), tx ty tz (mm)"), std::string::npos);
  // The fitted rig is a rig file the other commands read: device-axes takes it, with the encoders' calibration.
  const CliRun axes = run_stiffscope("device-axes --run " + at("run.csv") + " --rig " + at("rig_fit.yaml") +
                                         " --calibration " + at("enc.json") + " --json " + at("axes.json"),
                                     dir() / "axes");
  ASSERT_EQ(axes.code, 0) << axes.err;
  const json d = json::parse(slurp(at("axes.json")));
  EXPECT_EQ(d["calibration_method"], "least-squares");
  for (int k = 0; k < 3; ++k) {
    const double scale = d["device_axes"]["axis_scale"][k], sd = d["device_axes"]["axis_scale_sd"][k];
    EXPECT_LT(std::abs(scale - 1), 4 * sd) << k;
  }
  EXPECT_NE(axes.out.find("non-orthogonality (angle - 90 deg)"), std::string::npos);
}

// Counts through the calibration the encoders command wrote: the wrist it prints is eq 3.1 of that calibration.
TEST(EncodersCli, ReadsCountsFromAPipeThroughTheCalibration) {
  const json& j = calibrated();
  std::ofstream(at("counts.txt")) << "# two readings\n787 781 793\n0.25, 900, 700, 850\n";
  const CliRun r = run_stiffscope("encoders-read --stream - --calibration " + at("enc.json") + " --json " +
                                      at("readings.json") + " < " + at("counts.txt"),
                                  dir() / "read");
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_EQ(r.err, "encoder stream (standard input) ended (end of file or closed pipe) after 2 readings.\n");
  const json out = json::parse(slurp(at("readings.json")));
  ASSERT_EQ(out["readings"].size(), 2u);
  const double c[3] = {900, 700, 850};
  for (int i = 0; i < 3; ++i) {
    const json& a = j["calibration"]["axes"][i];
    const double theta = a["gain_rad_per_count"].get<double>() * c[i] + a["offset_rad"].get<double>();
    // With orthogonal axes (the twin's), W_i = (S_i - E) + l_i sin(theta_i) up to the fitted axes' tiny shear.
    const double w = a["s_minus_e_mm"].get<double>() + a["crank_length_mm"].get<double>() * std::sin(theta);
    EXPECT_NEAR(out["readings"][1]["wrist_mm"][i].get<double>(), w, 0.02) << i;
    EXPECT_NEAR(out["readings"][1]["angles_deg"][i].get<double>(), theta * 180 / M_PI, 1e-9) << i;
  }
  EXPECT_EQ(out["readings"][1]["time_s"], 0.25);
}

// Bad input: one sentence naming the file, line and column (exit 1), or the option (exit 2); nothing written.
TEST(EncodersCli, BadInputIsOneSentence) {
  calibrated();
  // A run file with a missing column.
  std::string text = slurp(at("run.csv"));
  const size_t header = text.find("role,");
  text.replace(text.find(",cov_yz_mm2", header), 11, "");
  std::ofstream(at("missing.csv")) << text;
  CliRun r = run_stiffscope("encoders --run " + at("missing.csv") + " --json " + at("never.json"), dir() / "bad1");
  EXPECT_EQ(r.code, 1);
  EXPECT_EQ(r.err, "stiffscope encoders: run file " + at("missing.csv") + " line 4: column 'cov_yz_mm2' is missing from the header.\n");
  EXPECT_FALSE(std::filesystem::exists(at("never.json")));
  // Non-numeric counts.
  text = slurp(at("run.csv"));
  const size_t row = text.find("\nmid,") + 5;
  text.replace(row, text.find(',', row) - row, "7x8");
  std::ofstream(at("nonnumeric.csv")) << text;
  r = run_stiffscope("encoders --run " + at("nonnumeric.csv"), dir() / "bad2");
  EXPECT_EQ(r.code, 1);
  EXPECT_EQ(r.err, "stiffscope encoders: run file " + at("nonnumeric.csv") + " line 5: column c1: '7x8' is not a number.\n");
  // Too few positions.
  r = run_stiffscope("encoders-sim --csv " + at("few.csv") + " --points-per-axis 3 --random-points 0 --no-thesis-rows",
                     dir() / "bad3");
  ASSERT_EQ(r.code, 0) << r.err;
  r = run_stiffscope("encoders --run " + at("few.csv") + " --holdout-fraction 0", dir() / "bad3");
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.err.find("stiffscope encoders: run file " + at("few.csv") + ": too few positions for the least-squares fit: axis 1 has 3 distinct counts"),
            std::string::npos)
      << r.err;
  // An output that is an input; a rig output without a rig; a number that is not finite.
  r = run_stiffscope("encoders --run " + at("run.csv") + " --rig " + at("rig_fit.yaml") + " --rig-out " + at("rig_fit.yaml"),
                     dir() / "bad4");
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.err.find("an input is never overwritten"), std::string::npos) << r.err;
  r = run_stiffscope("encoders --run " + at("run.csv") + " --rig-out " + at("x.yaml"), dir() / "bad5");
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("--rig-out: needs --rig"), std::string::npos) << r.err;
  r = run_stiffscope("encoders-sim --csv " + at("y.csv") + " --offset-mrad 1,nan,2", dir() / "bad6");
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("--offset-mrad must be three finite numbers in mrad"), std::string::npos) << r.err;
  EXPECT_FALSE(std::filesystem::exists(at("y.csv")));
  // Rig files: keeping the axes of a rig without a device block; a device block in the wrong unit.
  std::string rig = slurp(kRigSim);
  const size_t dev = rig.find("\ndevice:"), plate = rig.find("\nplate:");
  std::ofstream(at("no_device.yaml")) << rig.substr(0, dev) + rig.substr(plate);
  r = run_stiffscope("encoders --run " + at("run.csv") + " --rig " + at("no_device.yaml") + " --keep-rig-axes", dir() / "bad7");
  EXPECT_EQ(r.code, 1);
  EXPECT_EQ(r.err, "stiffscope encoders: rig " + at("no_device.yaml") +
                       ": keeping the rig's device axes needs a rig file with a device block.\n");
  const size_t unit = rig.find("translation_mm: [77.");
  ASSERT_NE(unit, std::string::npos);
  rig.replace(unit, 14, "translation_m:");
  std::ofstream(at("metres.yaml")) << rig;
  r = run_stiffscope("encoders --run " + at("run.csv") + " --rig " + at("metres.yaml") + " --rig-out " + at("z.yaml"), dir() / "bad8");
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.err.find(at("metres.yaml")), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("device.device_from_rig"), std::string::npos) << r.err;
  EXPECT_FALSE(std::filesystem::exists(at("z.yaml")));
}

// An encoder stream that stops: fewer readings than asked (end of file), and a named pipe no DAQ writes to (the
// timeout, not a hang).
TEST(EncodersCli, AStreamThatStopsIsOneSentenceNeverAHang) {
  calibrated();
  std::ofstream(at("three.txt")) << "1 2 3\n4 5 6\n7 8 9\n";
  CliRun r = run_stiffscope("encoders-read --stream " + at("three.txt") + " --calibration " + at("enc.json") + " --count 5",
                            dir() / "stop1");
  EXPECT_EQ(r.code, 1);
  EXPECT_EQ(r.err, "stiffscope encoders-read: encoder stream " + at("three.txt") +
                       " ended (end of file or closed pipe) after 3 readings.\n");
  const std::string fifo = at("daq.fifo");
  std::filesystem::remove(fifo);
  ASSERT_EQ(::mkfifo(fifo.c_str(), 0600), 0);
  const auto t0 = std::chrono::steady_clock::now();
  r = run_stiffscope("encoders-read --stream " + fifo + " --calibration " + at("enc.json") + " --timeout-s 0.5", dir() / "stop2");
  const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  EXPECT_EQ(r.code, 1);
  EXPECT_EQ(r.err, "stiffscope encoders-read: encoder stream " + fifo +
                       " gave no reading within 0.5 s (after 0 readings): is the DAQ still writing?\n");
  EXPECT_LT(s, 5.0);
}
