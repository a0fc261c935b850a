// acquisition/encoder_source.hpp - the three joint encoders of HIPHAD (thesis 3.1.1: quadrature encoders read by a
// Quanser Q8 card, 4096 counts per turn): an interface, a simulated source driven by the twin, and a source that reads
// counts from a file, a named pipe or standard input (the line format in acquisition/README.md) so that a lab can feed
// its own DAQ. Counts become crank angles and the wrist position through an encoder calibration
// (calibration/encoder.hpp: eq 3.65, eq 3.1).
#pragma once
#include <Eigen/Core>
#include <chrono>
#include <cstdint>
#include <optional>
#include <stdexcept>
#include <string>

#include "stiffscope/analysis/device.hpp"
#include "stiffscope/calibration/encoder.hpp"

namespace stiffscope::acquisition {

struct EncoderReading {
  Eigen::Vector3d counts = Eigen::Vector3d::Zero();  // c1 c2 c3
  std::optional<double> time_s;                      // as the source stamps it (a stream line's optional first field)
  std::uint64_t index = 0;                           // 0, 1, 2, ... per source
};

// A source that has stopped (end of file, a closed pipe, nothing within the timeout) or sent a malformed line: one
// sentence naming the source (and the line).
struct EncoderStreamError : std::runtime_error {
  enum class Kind { Ended, Timeout, Malformed, Unreadable };
  EncoderStreamError(Kind k, const std::string& sentence) : std::runtime_error(sentence), kind(k) {}
  Kind kind;
};

class EncoderSource {
 public:
  virtual ~EncoderSource() = default;
  // The next reading. Returns or throws EncoderStreamError within `timeout` (never waits longer).
  virtual EncoderReading read(std::chrono::milliseconds timeout) = 0;
  virtual std::string name() const = 0;
};

// The twin's encoders: the crank angles where the twin's wrist stands (inverse kinematics of the device model, eqs
// 3.3-3.5), counted by encoders with the given gain and offset (the calibration's EncoderAxisModel; its crank length
// and S_i - E are not used: the device model's are), rounded to whole counts.
class SimulatedEncoderSource : public EncoderSource {
 public:
  SimulatedEncoderSource(analysis::DeviceModel device, calibration::EncoderCalibration encoders);
  // Where the twin's wrist is (device frame). Throws analysis::KinematicsError when it is out of reach.
  void move_to(const Eigen::Vector3d& wrist_m);
  // After n more readings the source stops (its next read throws, as a DAQ that dies would).
  void stop_after(std::uint64_t n) { stop_at_ = index_ + n; }
  EncoderReading read(std::chrono::milliseconds timeout) override;
  std::string name() const override { return "simulated"; }

 private:
  analysis::DeviceModel device_;
  calibration::EncoderCalibration encoders_;
  Eigen::Vector3d counts_ = Eigen::Vector3d::Zero();
  std::uint64_t index_ = 0;
  std::optional<std::uint64_t> stop_at_;
};

// Counts from a file, a named pipe or standard input ("-"). One reading per line: "c1 c2 c3" or "time_s c1 c2 c3",
// fields separated by spaces, tabs or commas; blank lines and lines starting with '#' are skipped. Reads through
// poll(2), so that read() returns or throws within its timeout: at the end of the file or when the pipe's writer
// closes it ("ended"), when no complete line comes in time ("no reading within"), or at a malformed line.
class StreamEncoderSource : public EncoderSource {
 public:
  // Throws EncoderStreamError if the path cannot be opened. A named pipe is opened without waiting for its writer.
  explicit StreamEncoderSource(const std::string& path);
  ~StreamEncoderSource() override;
  StreamEncoderSource(const StreamEncoderSource&) = delete;
  StreamEncoderSource& operator=(const StreamEncoderSource&) = delete;
  EncoderReading read(std::chrono::milliseconds timeout) override;
  std::string name() const override { return name_; }

 private:
  std::optional<EncoderReading> parse_line(const std::string& line);
  std::string name_;
  int fd_ = -1;
  bool own_fd_ = false;
  bool eof_ = false;
  std::string buffer_;
  int line_no_ = 0;
  std::uint64_t count_ = 0;
};

// One reading through an encoder calibration: crank angles (eq 3.65) and the wrist (eq 3.1), device frame.
struct WristReading {
  EncoderReading raw;
  Eigen::Vector3d angles_rad = Eigen::Vector3d::Zero();
  Eigen::Vector3d wrist_m = Eigen::Vector3d::Zero();
};
WristReading to_wrist(const EncoderReading& reading, const calibration::EncoderCalibration& calibration);

}  // namespace stiffscope::acquisition
