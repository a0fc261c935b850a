// The hostile-input table (issue 8): every subcommand is run with a shared list of hostile inputs, and each run must
// end with exit code 2 (a bad option value) or 1 (a bad file), exactly one sentence on stderr that names the option or
// the path at fault and no library jargon, nothing on stdout, no signal, every input byte-identical afterwards, and
// no file or folder created.
//
// HOW TO ADD A COMMAND (calibrate, encoders, capture, process, track-stereo, ...): append one Row to rows() below.
//   {"calibrate", {"calibrate", "--rig-out", "%rig.yaml", "--left", "@image0.png", "--work", "%work/"},
//    {{"--square-mm", 0, 100, kOpen, kClosed, kReal, "mm"}},      // numeric options and their valid range
//    {{"--camera", {"", "usb"}}}}                                  // other values that must be refused
//   - args is a valid invocation: "@NAME" is an input file made by make_inputs() (device.yaml, plan.yaml,
//     effects.yaml, campaign.json, target.yaml, thesis.csv, image0.png, image1.png, rig.yaml, b_left.png, b_right.png,
//     a_left.png, a_right.png, run.csv, enc.json, counts.txt, session_plan.yaml, plan1.yaml (one node, one load), trajectory.csv, h.map; add a new kind there), "#session" an
//     input folder (a recorded session of the twin, made only for the rows that use it),
//     "%NAME" an output file and "%NAME/" an output folder (both in out/). The option before a token names it
//     (none for a positional).
//   - numbers: every numeric option (given in args or not) with its range, integer or real, and its unit.
//   - values: options whose listed values must be refused (candidate lists, enumerations, triples).
//   The cases are derived from the row: each input replaced by a missing, empty, folder, binary, truncated and
//   unreadable file; each output replaced by each input (same path, another path to it, a hard link, a symbolic
//   link), a file in an unwritable folder, in a folder that does not exist, and an existing folder; each number by
//   nan, inf, garbage, a value just outside its range (and for integers a sign, a fraction and overflow); plus an
//   unknown option. HostileTable.CoversEveryCommand fails until the new command has its row; each row's test first
//   runs the valid invocation with the real binary and requires exit 0 and every declared output written.
// The hostile runs are forks of this process running the command line in-process (stiffscope_cli), so that a table
// of hundreds of runs costs seconds; the valid runs exec the binary.
#include <gtest/gtest.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <functional>
#include <limits>
#include <map>
#include <random>
#include <set>
#include <sstream>
#include <thread>

#include <opencv2/imgcodecs.hpp>

#include "cli_util.hpp"
#include "command.hpp"

namespace fs = std::filesystem;
using stiffscope_test::CliRun;
using stiffscope_test::slurp;

namespace {

constexpr bool kOpen = true, kClosed = false, kInteger = true, kReal = false;

struct Number {
  std::string option;
  double lo, hi;
  bool lo_open, hi_open;
  bool integer;
  std::string unit;  // must appear in the message of an out-of-range value (empty: dimensionless)
};
struct Values {
  std::string option;
  std::vector<std::string> bad;
};
struct Row {
  std::string label;                // the test's name (the command, or command_variant)
  std::vector<std::string> args;    // a valid invocation, see the header
  std::vector<Number> numbers;
  std::vector<Values> values;
};

const double kU64Max = 18446744073709551615.0;
const std::vector<std::string> kBadCandidates = {"", ",", "j1_rz_all,j1_rz_all", "no_such_candidate", "j1_rz_all,", ",j1_rz_all"};

std::vector<Row> rows() {
  const double threads = std::max(1u, std::thread::hardware_concurrency());
  return {
      {"predict",
       {"predict", "--device", "@device.yaml", "--node", "220,220,220", "--json", "%p.json", "--csv", "%p.csv"},
       {{"--force-n", 0, 1e4, kOpen, kClosed, kReal, "N"}},
       {{"--node", {"nan,220,220", "220,220", "220,,220", "a,b,c", "", "220,220,220,", "inf,1,1"}},
        {"--model", {"fem", "", "VJM"}},
        {"--joints", {""}}}},
      {"simulate",
       {"simulate", "--device", "@device.yaml", "--plan", "@plan.yaml", "--effects", "@effects.yaml", "--seed", "3", "--json",
        "%c.json"},
       {{"--seed", 0, kU64Max, kClosed, kClosed, kInteger, ""}},
       {{"--model", {"vjm-thesis", "foo", ""}}, {"--plan", {"no_such_plan", ""}}, {"--effects", {"no_such_effects", ""}}}},
      {"diagnose",
       {"diagnose", "--measured", "@campaign.json", "--device", "@device.yaml", "--candidates", "j1_rz_all,clearance", "--no-cv",
        "--no-design", "--json", "%d.json", "--report", "%r.html", "--device-out", "%dev.yaml"},
       {{"--max-effects", 1, 10, kClosed, kClosed, kInteger, ""}, {"--whiteness-alpha", 0, 1, kOpen, kOpen, kReal, ""}},
       {{"--candidates", kBadCandidates}, {"--sigma-mm", {"0.05"}} /* only with --thesis-extremes */, {"--model", {"vjm-thesis"}}}},
      {"diagnose_thesis_extremes",
       {"diagnose", "--thesis-extremes", "@thesis.csv", "--candidates", "compliance_scale,j1_rz_all", "--no-cv", "--no-design",
        "--json", "%t.json"},
       {{"--sigma-mm", 0, 10, kOpen, kClosed, kReal, "mm"}},
       {}},
      {"identify",
       {"identify", "--measured", "@campaign.json", "--device", "@device.yaml", "--candidates", "j1_rz_all", "--json", "%i.json"},
       {},
       {{"--candidates", kBadCandidates}, {"--effects", {"j1_rz_all"}} /* retired name */}},
      {"candidates", {"candidates", "--json", "%cand.json"}, {}, {}},
      {"blindtest",
       {"blindtest", "--trials", "1", "--seed", "2", "--plan", "@plan.yaml", "--device", "@device.yaml", "--sigma-mm", "0.01",
        "--threads", "1", "--json", "%b.json", "--keys", "%k.json", "--work", "%work/", "--keep"},
       {{"--trials", 1, 10000, kClosed, kClosed, kInteger, ""},
        {"--seed", 0, kU64Max, kClosed, kClosed, kInteger, ""},
        {"--sigma-mm", 0, 0.999, kOpen, kClosed, kReal, "mm"},
        {"--threads", 1, threads, kClosed, kClosed, kInteger, ""}},
       {{"--plan", {"no_such_plan"}}, {"--shard", {"0/4", "5/4", "a/b", "3", "1/0", "-1/4"}}}},
      {"design",
       {"design", "--plan", "@plan.yaml", "--device", "@device.yaml", "--sigma-mm", "0.01", "--candidates", "j1_rz_all,clearance",
        "--json", "%des.json"},
       {{"--sigma-mm", 0, 1, kOpen, kClosed, kReal, "mm"}},
       {{"--candidates", kBadCandidates}, {"--noise-sigma-mm", {"0.01"}} /* retired name */}},
      {"demo",
       {"demo", "--quick", "--out", "%demo/", "--seed", "1", "--device", "@device.yaml", "--plan", "@plan.yaml", "--effects",
        "@effects.yaml"},
       {{"--seed", 0, kU64Max, kClosed, kClosed, kInteger, ""}},
       {}},
      {"detect", {"detect", "@image0.png", "--target", "@target.yaml", "--json", "%det.json"}, {}, {{"--target", {"", "no_such_target"}}}},
      {"render",
       {"render", "--out", "%frames/", "--target", "@target.yaml", "--count", "1"},
       {{"--count", 1, 100000, kClosed, kClosed, kInteger, ""},
        {"--seed", 0, kU64Max, kClosed, kClosed, kInteger, ""},
        {"--distance-mm", 50, 5000, kClosed, kClosed, kReal, "mm"},
        {"--rx-deg", -80, 80, kClosed, kClosed, kReal, "deg"},
        {"--ry-deg", -80, 80, kClosed, kClosed, kReal, "deg"},
        {"--rz-deg", -360, 360, kClosed, kClosed, kReal, "deg"},
        {"--x-mm", -1000, 1000, kClosed, kClosed, kReal, "mm"},
        {"--y-mm", -1000, 1000, kClosed, kClosed, kReal, "mm"},
        {"--max-tilt-deg", 0, 80, kClosed, kClosed, kReal, "deg"},
        {"--min-distance-mm", 50, 5000, kClosed, kClosed, kReal, "mm"},
        {"--max-distance-mm", 50, 5000, kClosed, kClosed, kReal, "mm"},
        {"--white-dn", 0, 255, kClosed, kClosed, kReal, "DN"},
        {"--contrast-dn", 0, 255, kClosed, kClosed, kReal, "DN"},
        {"--read-noise-dn", 0, 100, kClosed, kClosed, kReal, "DN"},
        {"--full-well-e", 0, 1e9, kOpen, kClosed, kReal, "e"},
        {"--blur-px", 0, 50, kClosed, kClosed, kReal, "px"},
        {"--vignetting", 0, 10, kClosed, kClosed, kReal, ""},
        {"--gradient-x", -1, 1, kClosed, kClosed, kReal, ""},
        {"--gradient-y", -1, 1, kClosed, kClosed, kReal, ""},
        {"--dust", 0, 10000, kClosed, kClosed, kInteger, ""},
        {"--motion-x-px", -200, 200, kClosed, kClosed, kReal, "px"},
        {"--motion-y-px", -200, 200, kClosed, kClosed, kReal, "px"},
        {"--k1", -1, 1, kClosed, kClosed, kReal, ""}},
       {{"--bits", {"10", "", "8.0"}}, {"--min-distance-mm", {"450"}} /* above the default --max-distance-mm 400 */}},
      {"track", {"track", "@image0.png", "@image1.png", "--target", "@target.yaml", "--json", "%trk.json"}, {}, {}},
      {"track_rig", {"track", "--rig", "@rig.yaml", "@b_left.png", "@b_right.png", "@a_left.png", "@a_right.png", "--json", "%trs.json"}, {}, {}},
      {"render_rig",
       {"render", "--rig", "@rig.yaml", "--node", "215,225,218", "--rotation-mrad", "0.4,0,0", "--out", "%pair/"},
       {{"--seed", 0, kU64Max, kClosed, kClosed, kInteger, ""}},
       {{"--node", {"nan,220,220", "220,220", "a,b,c", ""}}, {"--rotation-mrad", {"200,0,0", "inf,0,0", "1,2"}}}},
      {"encoders_sim",
       {"encoders-sim", "--csv", "%run.csv", "--truth", "%truth.json", "--rig", "@rig.yaml", "--device", "@device.yaml",
        "--points-per-axis", "4", "--random-points", "6"},
       {{"--points-per-axis", 0, 10000, kClosed, kClosed, kInteger, ""},
        {"--random-points", 0, 100000, kClosed, kClosed, kInteger, ""},
        {"--pixel-sigma-px", 0, 10, kOpen, kClosed, kReal, "px"},
        {"--seed", 0, kU64Max, kClosed, kClosed, kInteger, ""}},
       {{"--gain-error-percent", {"nan,0,0", "1,2", "30,0,0", ""}}, {"--crank-mm", {"10,65,65", "65,65,65,"}},
        {"--offset-mrad", {"300,0,0"}}}},
      {"encoders",
       {"encoders", "--run", "@run.csv", "--rig", "@rig.yaml", "--device", "@device.yaml", "--rig-out", "%rig_fit.yaml", "--json",
        "%enc.json"},
       {{"--holdout-fraction", 0, 0.9, kClosed, kClosed, kReal, ""},
        {"--count-step", 0, 1000, kClosed, kClosed, kReal, ""},
        {"--seed", 0, kU64Max, kClosed, kClosed, kInteger, ""}},
       {}},
      {"device_axes",
       {"device-axes", "--run", "@run.csv", "--rig", "@rig.yaml", "--calibration", "@enc.json", "--rig-out", "%rig_axes.yaml",
        "--json", "%axes.json"},
       {{"--count-step", 0, 1000, kClosed, kClosed, kReal, ""}},
       {}},
      {"encoders_read",
       {"encoders-read", "--stream", "@counts.txt", "--calibration", "@enc.json", "--json", "%readings.json"},
       {{"--timeout-s", 0.001, 3600, kClosed, kClosed, kReal, "s"}, {"--count", 0, 1e9, kClosed, kClosed, kInteger, ""}},
       {}},
      {"calibrate",
       {"calibrate", "--target", "chessboard:9x6:25mm", "--left", "@left1.png", "--left", "@left2.png", "--left", "@left3.png", "--left",
        "@left4.png", "--right", "@right1.png", "--right", "@right2.png", "--right", "@right3.png", "--right", "@right4.png", "--quick",
        "--threads", "1", "--rig-out", "%rig.yaml", "--json", "%cal.json"},
       {{"--threads", 1, threads, kClosed, kClosed, kInteger, ""}},
       {{"--target", {"", "chessboard:9x6", "chessboard:0x6:25mm", "dots:10x8:-3mm", "chessboard:9x6:25mm:extra", "dots:10x8:nanmm"}}}},
      {"verify",
       {"verify", "--rig", "@rig.yaml", "--target", "@target.yaml", "--device", "@device.yaml", "--threads", "1", "--json", "%verify.json",
        "--report", "%verify.html", "--session", "%vsession/"},
       {{"--seed", 0, kU64Max, kClosed, kClosed, kInteger, ""},
        {"--threads", 1, threads, kClosed, kClosed, kInteger, ""},
        {"--half-span-mm", 0, 100, kOpen, kClosed, kReal, "mm"},
        {"--count-step", 0, 1000, kOpen, kClosed, kReal, ""},
        {"--max-length-error-um", 0, 10000, kOpen, kOpen, kReal, "um"},
        {"--max-scale-error-ppm", 0, 100000, kOpen, kOpen, kReal, "ppm"},
        {"--max-direction-error-mrad", 0, 100, kOpen, kOpen, kReal, "mrad"},
        {"--max-rotation-mrad", 0, 100, kOpen, kOpen, kReal, "mrad"},
        {"--max-ray-residual-px", 0, 100, kOpen, kOpen, kReal, "px"},
        {"--max-artefact-error-um", 0, 10000, kOpen, kOpen, kReal, "um"}},
       {{"--camera", {"", "usb"}}, {"--target", {"", "no_such_target"}}}},
      {"simulate_session",
       {"simulate", "--plan", "@session_plan.yaml", "--effects", "@effects.yaml", "--seed", "3", "--rig", "@rig.yaml", "--session",
        "%session/", "--truth-out", "%truth/", "--threads", "1", "--bits", "8"},
       {{"--seed", 0, kU64Max, kClosed, kClosed, kInteger, ""}, {"--threads", 1, threads, kClosed, kClosed, kInteger, ""}},
       {{"--bits", {"12", "", "8.0"}}, {"--plan", {"no_such_plan"}}}},
      {"process",
       {"process", "--session", "#session", "--rig", "@rig.yaml", "--device", "@device.yaml", "--target", "@target.yaml",
        "--threads", "1", "--json", "%campaign.json"},
       {{"--threads", 1, threads, kClosed, kClosed, kInteger, ""}},
       {{"--target", {"", "no_such_target"}}}},
      {"capture",
       {"capture", "--plan", "@plan1.yaml", "--session", "%sess/", "--device", "@device.yaml", "--yes", "--averaging", "1",
        "--pixel-format", "Mono8"},
       {{"--exposure-s", 1e-6, 10, kClosed, kClosed, kReal, "s"},
        {"--gain-db", -48, 48, kClosed, kClosed, kReal, "dB"},
        {"--averaging", 1, 1000, kClosed, kClosed, kInteger, ""},
        {"--packet-size-bytes", 0, 65500, kClosed, kClosed, kInteger, ""},
        {"--tolerance-mm", 0, 10, kOpen, kClosed, kReal, "mm"},
        {"--settle-timeout-s", 0.1, 3600, kClosed, kClosed, kReal, "s"},
        {"--seed", 0, kU64Max, kClosed, kClosed, kInteger, ""}},
       {{"--camera", {"", "usb", "Sim"}}, {"--pixel-format", {"", "Mono10", "mono8"}}, {"--plan", {"no_such_plan", ""}},
        {"--model", {"vjm-thesis", ""}}}},
      {"compensate",
       {"compensate", "--device", "@device.yaml", "--map", "@h.map", "--trajectory", "@trajectory.csv", "--csv", "%corrected.csv",
        "--json", "%compensation.json"},
       {{"--map-nodes", 4, 200, kClosed, kClosed, kInteger, ""}},
       {{"--model", {"vjm-thesis", ""}}, {"--joints", {""}}, {"--clearance-mm", {"", "1,2", "nan,0,0", "-1,0,0", "20,0,0"}}}},
      {"compensate_build_map",
       {"compensate", "--build-map", "--device", "@device.yaml", "--map-nodes", "4", "--map-out", "%built.map", "--json", "%map.json"},
       {{"--map-nodes", 4, 200, kClosed, kClosed, kInteger, ""}},
       {{"--model", {"vjm-thesis"}}}},
      {"version", {"version"}, {}, {}},
  };
}

// ---- the fixture: valid inputs, hostile files, and a snapshot of everything ----------------------------------------

// The valid inputs of every row, written into `in` (small: one-line flow YAML, so that half of a file is never a
// valid file by accident).
void make_inputs(const fs::path& in, const fs::path& capture, bool session) {
  fs::create_directories(in);
  std::ofstream(in / "session_plan.yaml") << "{name: one, series: [{nodes: [[220, 220, 220]], directions: [-u3], loads_n: [6.867]}]}\n";
  fs::copy_file(std::string(STIFFSCOPE_SOURCE_DIR) + "/config/hiphad.yaml", in / "device.yaml");
  std::ofstream(in / "plan.yaml") << "{name: small, series: [{nodes: [[200, 200, 200], [240, 200, 200], [200, 240, 200], "
                                     "[200, 200, 240], [240, 240, 240], [220, 220, 220]], directions: [+u1, +u2, -u3], loads_n: [6.867]}]}\n";
  std::ofstream(in / "plan1.yaml") << "{name: one, series: [{nodes: [[220, 220, 220]], directions: [-u3], loads_n: [6.867]}]}\n";
  std::ofstream(in / "effects.yaml") << "{joint_stiffness: [{joint: j1, dof: rz, scale: 0.5}], noise_sigma_mm: 0.01}\n";
  std::ofstream(in / "target.yaml") << "{name: t, circles: [{id: 0, x_mm: 0.0, y_mm: 0.0, diameter_mm: 3.03}, {id: 1, x_mm: 30.0, "
                                       "y_mm: 0.0, diameter_mm: 3.08}, {id: 2, x_mm: 0.0, y_mm: 20.0, diameter_mm: 3.5}, {id: 3, "
                                       "x_mm: 30.0, y_mm: 20.0, diameter_mm: 4.0}]}\n";
  fs::copy_file(std::string(STIFFSCOPE_SHARED_DIR) + "/data/thesis/measured_extremes.csv", in / "thesis.csv");
  const CliRun s = stiffscope_test::run_in_fork({"simulate", "--plan", (in / "plan.yaml").string(), "--effects",
                                                 (in / "effects.yaml").string(), "--json", (in / "campaign.json").string()},
                                                capture);
  ASSERT_EQ(s.code, 0) << s.err;
  const fs::path frames = capture / "frames";
  fs::remove_all(frames);
  const CliRun r = stiffscope_test::run_in_fork({"render", "--out", frames.string(), "--count", "2", "--rx-deg", "5"}, capture);
  ASSERT_EQ(r.code, 0) << r.err;
  fs::copy_file(frames / "image_000.png", in / "image0.png");
  fs::copy_file(frames / "image_001.png", in / "image1.png");
  // The stereo and encoder inputs: the simulated rig, a before/after stereo pair, a small encoder run, its calibration
  // and a one-line counts stream.
  const std::string rig = std::string(STIFFSCOPE_SOURCE_DIR) + "/config/rig_sim.yaml";
  fs::copy_file(rig, in / "rig.yaml");
  for (const auto& [set, node] : {std::pair<std::string, std::string>{"b", "215,225,218"}, {"a", "216,224,219"}}) {
    const CliRun q = stiffscope_test::run_in_fork({"render", "--rig", rig, "--node", node, "--out", (capture / set).string()}, capture);
    ASSERT_EQ(q.code, 0) << q.err;
    fs::copy_file(capture / set / "left.png", in / (set + "_left.png"));
    fs::copy_file(capture / set / "right.png", in / (set + "_right.png"));
    fs::remove_all(capture / set);
  }
  const CliRun e = stiffscope_test::run_in_fork(
      {"encoders-sim", "--csv", (in / "run.csv").string(), "--rig", rig, "--points-per-axis", "4", "--random-points", "6"}, capture);
  ASSERT_EQ(e.code, 0) << e.err;
  const CliRun c = stiffscope_test::run_in_fork(
      {"encoders", "--run", (in / "run.csv").string(), "--rig", rig, "--json", (in / "enc.json").string()}, capture);
  ASSERT_EQ(c.code, 0) << c.err;
  std::ofstream(in / "counts.txt") << "795 768 798\n";
  // compensate: a trajectory whose header is longer than its row (half of it is no trajectory), and a small map.
  std::ofstream(in / "trajectory.csv") << "time_s,theta1_rad,theta2_rad,theta3_rad,fx_n,fy_n,fz_n,mx_nm,my_nm,mz_nm\n"
                                          "0,0.1,0,0,0,0,-6.867,0,0,0\n";
  const CliRun m = stiffscope_test::run_in_fork({"compensate", "--build-map", "--device", (in / "device.yaml").string(),
                                                 "--map-nodes", "4", "--map-out", (in / "h.map").string()},
                                                capture);
  ASSERT_EQ(m.code, 0) << m.err;
  // calibrate: four stereo pairs of OpenCV's chessboard sample (as PNG: a truncated PNG is refused without a warning)
  for (int k = 1; k <= 4; ++k)
    for (const std::string side : {"left", "right"}) {
      const std::string src = std::string(STIFFSCOPE_SHARED_DIR) + "/data/real/opencv-stereo-chessboard/" + side + "0" + std::to_string(k) + ".jpg";
      const cv::Mat img = cv::imread(src, cv::IMREAD_GRAYSCALE);
      ASSERT_FALSE(img.empty()) << src;
      ASSERT_TRUE(cv::imwrite((in / (side + std::to_string(k) + ".png")).string(), img));
    }
  if (!session) return;
  // A recorded session (two captures of the twin; outside `in`, whose entries must all be files).
  const fs::path dir = in.parent_path() / "sessions" / "session";
  fs::create_directories(dir.parent_path());
  const CliRun t = stiffscope_test::run_in_fork({"simulate", "--plan", (in / "session_plan.yaml").string(), "--seed", "2",
                                                 "--session", dir.string(), "--threads", "1"},
                                                capture);
  ASSERT_EQ(t.code, 0) << t.err;
}

// Every file and folder below `root`: path -> "dir", the link target of a symlink, or for a file its inode, size and
// modification time in ns (an atomic replacement changes the inode, a write the time) and, with `content`, a hash
// of its bytes.
std::map<std::string, std::string> snapshot(const fs::path& root, bool content) {
  std::map<std::string, std::string> m;
  for (auto it = fs::recursive_directory_iterator(root); it != fs::recursive_directory_iterator(); ++it) {
    const std::string rel = fs::relative(it->path(), root).string();
    struct stat st {};
    ::lstat(it->path().c_str(), &st);
    if (it->is_symlink()) m[rel] = "link " + fs::read_symlink(it->path()).string();
    else if (it->is_directory()) m[rel] = "dir";
    else
      m[rel] = std::to_string(st.st_ino) + " " + std::to_string(st.st_size) + " " + std::to_string(st.st_mtim.tv_sec) + "." +
               std::to_string(st.st_mtim.tv_nsec) +
               (content && (st.st_mode & 0444) ? " " + std::to_string(std::hash<std::string>{}(slurp(it->path()))) : "");
  }
  return m;
}

std::string describe_diff(const std::map<std::string, std::string>& a, const std::map<std::string, std::string>& b) {
  std::string s;
  for (const auto& [k, v] : b)
    if (!a.count(k)) s += " created " + k + ";";
    else if (a.at(k) != v) s += " changed " + k + ";";
  for (const auto& [k, v] : a)
    if (!b.count(k)) s += " deleted " + k + ";";
  return s;
}

struct Case {
  std::string what;                // for the failure message
  std::vector<std::string> args;   // resolved
  int code;                        // expected exit code
  std::vector<std::string> names;  // the sentence must contain one of these (the option or the path)
  std::string unit;                // ... and this unit, if not empty
};

// Words of library messages that must never reach the user.
const std::vector<std::string> kJargon = {"basic_filebuf", "bad file", "yaml-cpp", "json.exception", "parse_error", "stod",
                                          "filesystem error", "Success", "what()", "std::", "terminate", "bad conversion",
                                          "bad_alloc", "invalid BOM", "Run with --help"};

class Hostile : public ::testing::TestWithParam<Row> {
 protected:
  fs::path root, in, hostile, out, capture;
  std::map<std::string, std::string> inputs;   // fixture name -> path
  std::map<std::string, std::string> folders;  // input folders ("#NAME") -> path
  void SetUp() override {
    const fs::path base = stiffscope_test::scratch_dir("stiffscope_hostile_" + GetParam().label);
    fs::remove_all(base);
    root = base / "root";
    in = root / "in";
    hostile = root / "hostile";
    out = root / "out";
    capture = base / "capture";
    const auto& a = GetParam().args;
    make_inputs(in, capture, std::find(a.begin(), a.end(), "#session") != a.end());
    if (fs::exists(root / "sessions")) folders["session"] = (root / "sessions" / "session").string();
    fs::create_directories(hostile / "folder");
    fs::create_directories(out);
    std::ofstream(hostile / "empty");
    std::mt19937 g(7);
    std::string bytes(4096, '\0');
    for (char& c : bytes) c = static_cast<char>(g() & 0xff);
    std::ofstream(hostile / "binary", std::ios::binary) << bytes;
    for (const auto& f : fs::directory_iterator(in)) inputs[f.path().filename().string()] = f.path().string();
  }
  void TearDown() override {
    std::error_code ec;
    fs::remove_all(root.parent_path(), ec);
  }

  // The valid invocation with its markers resolved (outputs into `out_dir`).
  std::vector<std::string> resolve(const std::vector<std::string>& args, const fs::path& out_dir) const {
    std::vector<std::string> r;
    for (const std::string& a : args) {
      if (a.rfind("@", 0) == 0) r.push_back(inputs.at(a.substr(1)));
      else if (a.rfind("#", 0) == 0) r.push_back(folders.at(a.substr(1)));
      else if (a.rfind("%", 0) == 0) r.push_back((out_dir / (a.back() == '/' ? a.substr(1, a.size() - 2) : a.substr(1))).string());
      else r.push_back(a);
    }
    return r;
  }
  // The args with option `opt` set to `value` (appended when the valid invocation does not give it).
  static std::vector<std::string> with(std::vector<std::string> args, const std::string& opt, const std::string& value) {
    for (size_t i = 0; i + 1 < args.size(); ++i)
      if (args[i] == opt) {
        args[i + 1] = value;
        return args;
      }
    args.push_back(opt);
    args.push_back(value);
    return args;
  }

  std::vector<Case> cases() {
    const Row& row = GetParam();
    const std::vector<std::string> valid = resolve(row.args, out);
    std::vector<Case> cs;
    // numbers
    for (const Number& n : row.numbers) {
      std::vector<std::pair<std::string, bool>> bad = {{"nan", false}, {"inf", false}, {"-inf", false}, {"", false},
                                                       {"abc", false}, {"1e999", false}, {"0x10", false}, {"5 5", false}};
      auto num = [](double v) {
        std::ostringstream s;
        s.precision(17);
        s << v;
        return s.str();
      };
      if (n.integer) {
        bad.push_back({"1.5", false});
        bad.push_back({"18446744073709551616", false});
        bad.push_back({"99999999999999999999999", false});
        if (n.lo >= 0) bad.push_back({"-1", false});
        if (n.lo > 0) bad.push_back({num(n.lo - 1), true});
        if (n.hi < kU64Max) bad.push_back({num(n.hi + 1), true});
      } else {
        const double step = std::max(1e-6, 1e-3 * (n.hi - n.lo));
        bad.push_back({num(n.lo_open ? n.lo : n.lo - step), true});
        bad.push_back({num(n.hi_open ? n.hi : n.hi + step), true});
        bad.push_back({num(-1e300), true});
      }
      for (const auto& [v, range] : bad)
        cs.push_back({n.option + " " + v, with(valid, n.option, v), 2, {n.option}, range ? n.unit : ""});
    }
    for (const Values& vs : row.values)
      for (const std::string& v : vs.bad) cs.push_back({vs.option + " '" + v + "'", with(valid, vs.option, v), 2, {vs.option}, ""});
    cs.push_back({"unknown option", [&] { auto a = valid; a.push_back("--no-such-option"); return a; }(), 2, {"--no-such-option"}, ""});
    // inputs and outputs
    std::vector<std::string> input_paths;
    for (size_t i = 0; i < row.args.size(); ++i)
      if (row.args[i].rfind("@", 0) == 0) input_paths.push_back(valid[i]);
    const bool root_user = ::geteuid() == 0;
    for (size_t i = 0; i < row.args.size(); ++i) {
      const std::string& marker = row.args[i];
      const std::string opt = i > 0 && row.args[i - 1].rfind("--", 0) == 0 ? row.args[i - 1] : "";
      auto replaced = [&](const std::string& v) {
        auto a = valid;
        a[i] = v;
        return a;
      };
      const std::string who = opt.empty() ? "positional " + std::to_string(i) : opt;
      if (marker.rfind("#", 0) == 0) {
        // an input folder: missing, a file, an empty folder, a file of bytes; and an output inside it
        for (const std::string& bad : {(hostile / "missing_folder").string(), (hostile / "empty").string(),
                                       (hostile / "folder").string(), (hostile / "binary").string()})
          cs.push_back({who + " = " + bad, replaced(bad), 1, {bad}, ""});
        for (size_t j = 0; j < row.args.size(); ++j)
          if (row.args[j].rfind("%", 0) == 0 && row.args[j].back() != '/') {
            auto a = valid;
            a[j] = (fs::path(valid[i]) / "inside.json").string();
            cs.push_back({row.args[j - 1] + " inside " + who, a, 1, {a[j], row.args[j - 1]}, ""});
          }
      } else if (marker.rfind("@", 0) == 0) {
        const std::string name = marker.substr(1), src = valid[i];
        const std::string ext = fs::path(name).extension().string();
        const fs::path trunc = hostile / ("truncated_" + name), missing = hostile / ("missing" + ext);
        if (!fs::exists(trunc)) {
          const std::string text = slurp(src);
          std::ofstream(trunc, std::ios::binary) << text.substr(0, text.size() / 2);
        }
        std::string unreadable = "/proc/self/mem";  // root reads any file; this one fails at the first byte
        if (!root_user) {
          unreadable = (hostile / ("unreadable_" + name)).string();
          if (!fs::exists(unreadable)) {
            fs::copy_file(src, unreadable);
            ::chmod(unreadable.c_str(), 0);
          }
        }
        for (const std::string& bad : {missing.string(), (hostile / "empty").string(), (hostile / "folder").string(),
                                       (hostile / "binary").string(), trunc.string(), unreadable})
          cs.push_back({who + " = " + bad, replaced(bad), 1, {bad}, ""});
      } else if (marker.rfind("%", 0) == 0) {
        const bool dir = marker.back() == '/';
        std::vector<std::string> bad;
        for (const std::string& p : input_paths) {
          const std::string stem = fs::path(p).filename().string();
          const fs::path hard = hostile / ("hard_" + stem), sym = hostile / ("sym_" + stem);
          if (!fs::exists(hard)) fs::create_hard_link(p, hard);
          if (!fs::exists(fs::symlink_status(sym))) fs::create_symlink(p, sym);
          bad.push_back(p);                                                      // the same path
          bad.push_back((fs::path(p).parent_path() / "." / stem).string());      // another path to it
          bad.push_back((fs::path(p).parent_path() / ".." / "in" / stem).string());
          bad.push_back(hard.string());
          bad.push_back(sym.string());
        }
        bad.push_back(dir ? "/proc/stiffscope_hostile_dir" : "/proc/stiffscope_hostile_out");  // an unwritable folder
        bad.push_back((out / "no_such_folder" / (dir ? "sub" : "x.out")).string());             // a folder that does not exist
        if (!dir) bad.push_back((hostile / "folder").string());                                 // an existing folder
        if (dir) bad.push_back((hostile / "empty").string());                                   // an existing file
        for (const std::string& b : bad) cs.push_back({opt + " = " + b, replaced(b), 1, {b, opt}, ""});
      }
    }
    return cs;
  }
};

// First the row's valid invocation with the real binary (exit 0, every declared output written: the table is
// right), then every hostile variant of it in-process.
TEST_P(Hostile, ValidRunWorksAndEveryHostileVariantIsOneSentenceAndChangesNothing) {
  {
    const Row& row = GetParam();
    const fs::path valid_out = root.parent_path() / "valid_out";
    fs::create_directories(valid_out);
    const std::vector<std::string> args = resolve(row.args, valid_out);
    const CliRun r = stiffscope_test::run_binary(args, capture);
    ASSERT_EQ(r.code, 0) << row.label << " (the valid invocation): " << r.err;
    for (size_t i = 0; i < row.args.size(); ++i)
      if (row.args[i].rfind("%", 0) == 0) {
        if (row.args[i].back() == '/') EXPECT_FALSE(fs::is_empty(args[i])) << args[i];
        else EXPECT_GT(fs::file_size(args[i]), 0u) << args[i];
      }
  }

  const std::vector<Case> cs = cases();
  ASSERT_GT(cs.size(), 0u);
  const std::string prefix = "stiffscope " + GetParam().args[0] + ": ";
  const auto bytes_before = snapshot(root, true);
  for (const Case& c : cs) {
    const auto before = snapshot(root, false);
    const CliRun r = stiffscope_test::run_in_fork(c.args, capture);
    const auto after = snapshot(root, false);
    const std::string ctx = GetParam().label + " with " + c.what + ": stderr '" + r.err + "'";
    EXPECT_EQ(r.signal, 0) << ctx;
    EXPECT_EQ(r.code, c.code) << ctx;
    EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << ctx;
    EXPECT_EQ(r.err.rfind(prefix, 0), 0u) << ctx;
    EXPECT_TRUE(r.err.size() > 2 && r.err[r.err.size() - 2] == '.') << ctx;
    bool named = false;
    for (const std::string& n : c.names) named = named || (!n.empty() && r.err.find(n) != std::string::npos);
    EXPECT_TRUE(named) << ctx;
    if (!c.unit.empty()) {
      EXPECT_NE(r.err.find(" " + c.unit), std::string::npos) << ctx << " (the unit " << c.unit << ")";
    }
    for (const std::string& j : kJargon) EXPECT_EQ(r.err.find(j), std::string::npos) << ctx << " (library text '" << j << "')";
    EXPECT_EQ(r.out, "") << ctx;
    EXPECT_EQ(before, after) << ctx << ":" << describe_diff(before, after);
    EXPECT_FALSE(fs::exists("/proc/stiffscope_hostile_dir") || fs::exists("/proc/stiffscope_hostile_out"));
  }
  // and every byte of every input is what it was
  const auto bytes_after = snapshot(root, true);
  EXPECT_EQ(bytes_before, bytes_after) << describe_diff(bytes_before, bytes_after);
  RecordProperty("cases", static_cast<int>(cs.size()));
  std::printf("%s: %zu hostile cases\n", GetParam().label.c_str(), cs.size());
}

std::string label(const ::testing::TestParamInfo<Row>& info) { return info.param.label; }
void PrintTo(const Row& r, std::ostream* os) { *os << r.label; }
INSTANTIATE_TEST_SUITE_P(Table, Hostile, ::testing::ValuesIn(rows()), label);

TEST(HostileTable, CoversEveryCommand) {
  std::set<std::string> in_table;
  for (const Row& r : rows()) in_table.insert(r.args[0]);
  for (const auto& cmd : stiffscope::app::command_table())
    EXPECT_TRUE(in_table.count(cmd.name)) << "stiffscope " << cmd.name << " has no row in the hostile-input table (see the header)";
  EXPECT_GE(stiffscope::app::command_table().size(), 12u);
}

}  // namespace
