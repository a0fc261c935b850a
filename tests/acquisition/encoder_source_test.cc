// Encoder sources: the twin's encoders, and counts read from a file, a pipe and a named pipe; a source that stops (end
// of file, a closed pipe, a stalled writer, a dead simulated DAQ) gives one sentence within its timeout, never a hang.
#include <fcntl.h>
#include <gtest/gtest.h>

#include <limits>
#include <sys/stat.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <thread>

#include "common/fuzz.hpp"
#include "stiffscope/acquisition/encoder_source.hpp"
#include "stiffscope/analysis/kinematics.hpp"

using namespace stiffscope;
using namespace stiffscope::acquisition;
using namespace std::chrono_literals;

namespace {

std::filesystem::path temp_path(const std::string& name) {
  return std::filesystem::temp_directory_path() / ("stiffscope_enc_" + std::to_string(::getpid()) + "_" + name);
}

std::string message(EncoderSource& s, std::chrono::milliseconds timeout) {
  try {
    s.read(timeout);
  } catch (const EncoderStreamError& e) {
    return e.what();
  }
  return "";
}

double seconds_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

calibration::EncoderCalibration example_calibration() {
  calibration::EncoderCalibration c;
  for (int i = 0; i < 3; ++i) c.axes[i] = {1.53e-3 * (1 + 0.002 * i), -1.2 - 0.01 * i, 0.065, 0.220};
  return c;
}

}  // namespace

// The twin's encoders count the crank angles of the wrist's position; counts -> wrist through the same gain and
// offset gives the position back to within half a count (closed form: |dW| <= l g / 2 per axis).
TEST(EncoderSource, SimulatedSourceCountsTheTwinsCranks) {
  const analysis::DeviceModel device = analysis::load_device(analysis::default_device_path());
  calibration::EncoderCalibration truth = example_calibration();
  SimulatedEncoderSource src(device, truth);
  const Eigen::Vector3d w(0.175, 0.262, 0.231);
  src.move_to(w);
  const EncoderReading r = src.read(10ms);
  for (int i = 0; i < 3; ++i) {
    // theta_i1 = asin((W_i - S_i + E) / l) (eq 3.3, device file: S - E = 220 mm), counts = (theta - offset) / gain.
    const double theta = std::asin((w[i] - 0.220) / 0.065);
    EXPECT_EQ(r.counts[i], std::round((theta - truth.axes[i].offset_rad) / truth.axes[i].gain_rad_per_count));
  }
  const WristReading back = to_wrist(r, truth);
  for (int i = 0; i < 3; ++i) EXPECT_LE(std::abs(back.wrist_m[i] - w[i]), 0.065 * truth.axes[i].gain_rad_per_count / 2);
  EXPECT_EQ(src.read(10ms).index, 1u);
  src.stop_after(1);
  EXPECT_NO_THROW(src.read(10ms));
  EXPECT_EQ(message(src, 10ms), "encoder source simulated has stopped after 3 readings.");
  EXPECT_THROW(src.move_to(Eigen::Vector3d(0.4, 0.22, 0.22)), analysis::KinematicsError);
}

TEST(EncoderSource, FileGivesItsReadingsThenOneSentenceAtTheEnd) {
  const auto path = temp_path("counts.txt");
  {
    std::ofstream f(path);
    f << "# DAQ dump\n\n795 768 798\n0.5,800,770,801\n1.0\t810\t760\t790";  // the last line has no newline
  }
  StreamEncoderSource s(path.string());
  const EncoderReading a = s.read(100ms), b = s.read(100ms), c = s.read(100ms);
  EXPECT_EQ(a.counts, Eigen::Vector3d(795, 768, 798));
  EXPECT_FALSE(a.time_s.has_value());
  EXPECT_EQ(b.counts, Eigen::Vector3d(800, 770, 801));
  EXPECT_EQ(*b.time_s, 0.5);
  EXPECT_EQ(c.counts, Eigen::Vector3d(810, 760, 790));
  EXPECT_EQ(c.index, 2u);
  EXPECT_EQ(message(s, 100ms), "encoder stream " + path.string() + " ended (end of file or closed pipe) after 3 readings.");
  // Through a calibration: eq 3.65 then eq 3.1.
  const auto cal = example_calibration();
  const WristReading w = to_wrist(a, cal);
  for (int i = 0; i < 3; ++i) {
    const double gc = cal.axes[i].gain_rad_per_count * a.counts[i], theta = gc + cal.axes[i].offset_rad;
    // The same sum, rounded once or twice (a fused multiply-add in one build and not in another): within a few
    // rounding errors of its terms, which the cancellation between gain x counts and the offset makes many of theta's.
    const double tol = 4 * std::numeric_limits<double>::epsilon() * (std::abs(gc) + std::abs(cal.axes[i].offset_rad));
    EXPECT_NEAR(w.angles_rad[i], theta, tol);
    EXPECT_NEAR(w.wrist_m[i], 0.220 + 0.065 * std::sin(theta), 4 * std::numeric_limits<double>::epsilon() * 0.220 + 0.065 * tol);
  }
  std::filesystem::remove(path);
}

TEST(EncoderSource, MalformedLinesNameTheLineAndField) {
  const auto path = temp_path("bad.txt");
  auto first_error = [&](const std::string& text) {
    {
      std::ofstream f(path);
      f << text;
    }
    StreamEncoderSource s(path.string());
    for (int k = 0; k < 10; ++k) {
      const std::string m = message(s, 100ms);
      if (!m.empty()) return m;
    }
    return std::string();
  };
  const std::string p = path.string();
  EXPECT_EQ(first_error("1 2 3\n4 x 6\n"), "encoder stream " + p + " line 2 field c2: 'x' is not a number.");
  EXPECT_EQ(first_error("0.1 1 2 3y\n"), "encoder stream " + p + " line 1 field c3: '3y' is not a number.");
  EXPECT_EQ(first_error("nan 1 2 3\n"), "encoder stream " + p + " line 1 field time_s: 'nan' is not finite.");
  EXPECT_EQ(first_error("1 2\n"), "encoder stream " + p + " line 1 has 2 fields (3: c1 c2 c3, or 4: time_s c1 c2 c3).");
  std::filesystem::remove(path);
  try {
    StreamEncoderSource missing(p + ".missing");
    FAIL();
  } catch (const EncoderStreamError& e) {
    EXPECT_EQ(std::string(e.what()), "encoder stream " + p + ".missing cannot be opened (No such file or directory).");
  }
}

// A pipe whose writer stalls: the read gives up at its timeout with one sentence; once the writer closes, "ended".
TEST(EncoderSource, StalledAndClosedPipesNeverHang) {
  int fds[2];
  ASSERT_EQ(::pipe(fds), 0);
  const std::string dev = "/dev/fd/" + std::to_string(fds[0]);
  StreamEncoderSource s(dev);
  ASSERT_EQ(::write(fds[1], "1 2 3\n4 5", 9), 9);  // one line and half of the next
  EXPECT_EQ(s.read(200ms).counts, Eigen::Vector3d(1, 2, 3));
  auto t0 = std::chrono::steady_clock::now();
  EXPECT_EQ(message(s, 300ms), "encoder stream " + dev + " gave no reading within 0.3 s (after 1 reading): is the DAQ still writing?");
  EXPECT_GE(seconds_since(t0), 0.29);
  EXPECT_LT(seconds_since(t0), 1.3);
  // The writer finishes the line later, from another thread.
  std::thread writer([&] {
    std::this_thread::sleep_for(100ms);
    (void)!::write(fds[1], " 6\n", 3);
    ::close(fds[1]);
  });
  EXPECT_EQ(s.read(2000ms).counts, Eigen::Vector3d(4, 5, 6));
  t0 = std::chrono::steady_clock::now();
  EXPECT_EQ(message(s, 2000ms), "encoder stream " + dev + " ended (end of file or closed pipe) after 2 readings.");
  EXPECT_LT(seconds_since(t0), 1.0);  // the closed pipe is seen at once, not at the timeout
  writer.join();
  ::close(fds[0]);
}

// A named pipe that no DAQ has opened yet: opening does not wait for a writer, reading gives up at its timeout.
TEST(EncoderSource, NamedPipeWithoutWriterTimesOut) {
  const auto path = temp_path("fifo");
  std::filesystem::remove(path);
  ASSERT_EQ(::mkfifo(path.c_str(), 0600), 0);
  const auto t0 = std::chrono::steady_clock::now();
  StreamEncoderSource s(path.string());
  EXPECT_EQ(message(s, 250ms), "encoder stream " + path.string() +
                                   " gave no reading within 0.25 s (after 0 readings): is the DAQ still writing?");
  EXPECT_LT(seconds_since(t0), 1.2);
  // Then a writer comes, writes a reading and goes.
  std::thread writer([&] {
    const int w = ::open(path.c_str(), O_WRONLY);
    (void)!::write(w, "10 20 30\n", 9);
    ::close(w);
  });
  EXPECT_EQ(s.read(2000ms).counts, Eigen::Vector3d(10, 20, 30));
  EXPECT_NE(message(s, 2000ms).find("ended (end of file or closed pipe) after 1 reading."), std::string::npos);
  writer.join();
  std::filesystem::remove(path);
}

// Mutants of a stream file (common/fuzz.hpp): every read returns a reading or ends the stream with one sentence naming
// it; nothing hangs.
TEST(EncoderSource, FuzzedStreamsEndWithOneSentence) {
  const auto path = temp_path("fuzz.txt");
  const std::string seed = "# DAQ\n795 768 798\n0.5,800,770,801\n1.0\t810\t760\t790\n-3 1e3 7.5\n";
  const auto t = stiffscope::test::fuzz::run_file(path, seed, stiffscope::test::fuzz::Syntax::yaml, 1000, 9, [&] {
    StreamEncoderSource s(path.string());
    for (int k = 0; k < 100; ++k) s.read(200ms);
  });
  t.print("encoder stream");
  EXPECT_EQ(t.accepted, 0);  // every stream ends, with its sentence
  std::filesystem::remove(path);
}
