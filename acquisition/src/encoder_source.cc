#include "stiffscope/acquisition/encoder_source.hpp"
#include "stiffscope/core/text.hpp"

#include <fcntl.h>
#include <poll.h>
#include <unistd.h>

#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstring>
#include <sstream>
#include <vector>

#include "stiffscope/analysis/kinematics.hpp"

namespace stiffscope::acquisition {

namespace {

constexpr size_t kMaxLine = 4096;

std::string seconds(std::chrono::milliseconds t) {
  std::ostringstream o;
  o << t.count() / 1000.0 << " s";
  return o.str();
}

std::string shown(const std::string& v) { return core::quoted(v, 40, false); }

std::string readings(std::uint64_t n) { return std::to_string(n) + (n == 1 ? " reading" : " readings"); }

}  // namespace

// ---- simulated ----------------------------------------------------------------------------------------------------

SimulatedEncoderSource::SimulatedEncoderSource(analysis::DeviceModel device, calibration::EncoderCalibration encoders)
    : device_(std::move(device)), encoders_(std::move(encoders)) {
  move_to(Eigen::Vector3d::Constant(device_.geometry.home_m));
}

void SimulatedEncoderSource::move_to(const Eigen::Vector3d& wrist_m) {
  const analysis::DevicePose pose = analysis::inverse_kinematics(device_, wrist_m);
  for (int i = 0; i < 3; ++i) counts_[i] = std::round(encoders_.axes[i].counts_at(pose.legs[i].theta1));
}

EncoderReading SimulatedEncoderSource::read(std::chrono::milliseconds) {
  if (stop_at_ && index_ >= *stop_at_)
    throw EncoderStreamError(EncoderStreamError::Kind::Ended, "encoder source simulated has stopped after " + readings(index_) + ".");
  EncoderReading r;
  r.counts = counts_;
  r.index = index_++;
  return r;
}

// ---- stream -------------------------------------------------------------------------------------------------------

StreamEncoderSource::StreamEncoderSource(const std::string& path) : name_(path == "-" ? "(standard input)" : path) {
  if (path == "-") {
    fd_ = STDIN_FILENO;
    return;
  }
  // O_NONBLOCK: opening a named pipe does not wait for its writer; poll() then waits, within each read's timeout.
  fd_ = ::open(path.c_str(), O_RDONLY | O_NONBLOCK | O_CLOEXEC);
  if (fd_ < 0) throw EncoderStreamError(EncoderStreamError::Kind::Unreadable, "encoder stream " + name_ + " cannot be opened (" + std::strerror(errno) + ").");
  own_fd_ = true;
}

StreamEncoderSource::~StreamEncoderSource() {
  if (own_fd_) ::close(fd_);
}

std::optional<EncoderReading> StreamEncoderSource::parse_line(const std::string& raw) {
  ++line_no_;
  std::string line = raw;
  if (!line.empty() && line.back() == '\r') line.pop_back();
  const size_t first = line.find_first_not_of(" \t");
  if (first == std::string::npos || line[first] == '#') return std::nullopt;
  std::vector<std::string> fields;
  std::string cur;
  for (char ch : line) {
    if (ch == ' ' || ch == '\t' || ch == ',') {
      if (!cur.empty()) fields.push_back(cur), cur.clear();
    } else {
      cur += ch;
    }
  }
  if (!cur.empty()) fields.push_back(cur);
  const std::string where = "encoder stream " + name_ + " line " + std::to_string(line_no_);
  if (fields.size() != 3 && fields.size() != 4)
    throw EncoderStreamError(EncoderStreamError::Kind::Malformed, where + " has " + std::to_string(fields.size()) +
                             " fields (3: c1 c2 c3, or 4: time_s c1 c2 c3).");
  const bool timed = fields.size() == 4;
  const char* names[4] = {"time_s", "c1", "c2", "c3"};
  double v[4] = {0, 0, 0, 0};
  for (size_t k = 0; k < fields.size(); ++k) {
    const std::string& s = fields[k];
    const char* field = names[timed ? k : k + 1];
    double x = 0;
    const auto r = std::from_chars(s.data(), s.data() + s.size(), x);
    if (r.ec != std::errc() || r.ptr != s.data() + s.size())
      throw EncoderStreamError(EncoderStreamError::Kind::Malformed, where + " field " + field + ": '" + shown(s) + "' is not a number.");
    if (!std::isfinite(x)) throw EncoderStreamError(EncoderStreamError::Kind::Malformed, where + " field " + field + ": '" + shown(s) + "' is not finite.");
    v[timed ? k : k + 1] = x;
  }
  EncoderReading reading;
  if (timed) reading.time_s = v[0];
  reading.counts = {v[1], v[2], v[3]};
  reading.index = count_++;
  return reading;
}

EncoderReading StreamEncoderSource::read(std::chrono::milliseconds timeout) {
  const auto deadline = std::chrono::steady_clock::now() + timeout;
  for (;;) {
    // A complete line in the buffer?
    for (size_t nl; (nl = buffer_.find('\n')) != std::string::npos;) {
      const std::string line = buffer_.substr(0, nl);
      buffer_.erase(0, nl + 1);
      if (auto r = parse_line(line)) return *r;
    }
    if (buffer_.size() > kMaxLine)
      throw EncoderStreamError(EncoderStreamError::Kind::Malformed, "encoder stream " + name_ + " line " + std::to_string(line_no_ + 1) + " is longer than " +
                               std::to_string(kMaxLine) + " characters.");
    if (eof_) {
      if (!buffer_.empty()) {  // a last line without its newline
        const std::string line = buffer_;
        buffer_.clear();
        if (auto r = parse_line(line)) return *r;
      }
      throw EncoderStreamError(EncoderStreamError::Kind::Ended, "encoder stream " + name_ + " ended (end of file or closed pipe) after " +
                               readings(count_) + ".");
    }
    const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(deadline - std::chrono::steady_clock::now());
    if (left.count() <= 0)
      throw EncoderStreamError(EncoderStreamError::Kind::Timeout, "encoder stream " + name_ + " gave no reading within " + seconds(timeout) + " (after " +
                               readings(count_) + "): is the DAQ still writing?");
    pollfd p{fd_, POLLIN, 0};
    const int n = ::poll(&p, 1, static_cast<int>(left.count()));
    if (n < 0) {
      if (errno == EINTR) continue;
      throw EncoderStreamError(EncoderStreamError::Kind::Unreadable, "encoder stream " + name_ + " cannot be read (" + std::strerror(errno) + ").");
    }
    if (n == 0) continue;  // the deadline check above reports it
    char chunk[4096];
    const ssize_t got = ::read(fd_, chunk, sizeof chunk);
    if (got > 0) {
      buffer_.append(chunk, static_cast<size_t>(got));
    } else if (got == 0) {
      eof_ = true;
    } else if (errno != EAGAIN && errno != EINTR) {
      throw EncoderStreamError(EncoderStreamError::Kind::Unreadable, "encoder stream " + name_ + " cannot be read (" + std::strerror(errno) + ").");
    } else if (p.revents & POLLHUP) {
      eof_ = true;
    }
  }
}

WristReading to_wrist(const EncoderReading& reading, const calibration::EncoderCalibration& c) {
  WristReading w;
  w.raw = reading;
  w.angles_rad = c.angles_rad(reading.counts);
  w.wrist_m = c.wrist_m(reading.counts);
  return w;
}

}  // namespace stiffscope::acquisition
