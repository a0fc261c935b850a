// stiffscope encoders-read: encoder counts from a file, a named pipe or standard input (acquisition/README.md) through
// an encoder calibration: crank angles and the wrist position, one line per reading.
#include <chrono>
#include <cstdio>
#include <iostream>
#include <nlohmann/json.hpp>

#include "command.hpp"
#include "encoder_options.hpp"
#include "stiffscope/acquisition/encoder_source.hpp"
#include "stiffscope/recordings/atomic_file.hpp"

namespace {

namespace acq = stiffscope::acquisition;

struct Options {
  std::string stream, calibration, json;
  double timeout_s = 2;
  std::uint64_t count = 0;
};
auto opts = std::make_shared<Options>();

int run(const Options& o) {
  const auto cal = stiffscope::calibration::load_encoder_calibration(o.calibration);
  acq::StreamEncoderSource src(o.stream);
  const auto timeout = std::chrono::milliseconds(static_cast<long>(o.timeout_s * 1000));
  const bool table = o.json != "-";
  nlohmann::json rows = nlohmann::json::array();
  for (std::uint64_t n = 0; o.count == 0 || n < o.count; ++n) {
    acq::WristReading w;
    try {
      w = acq::to_wrist(src.read(timeout), cal);
    } catch (const acq::EncoderStreamError& e) {
      // The end of a file or pipe ends the reading; with --count it is short of what was asked, and a stream that
      // ends before its first reading gave nothing.
      if (e.kind != acq::EncoderStreamError::Kind::Ended || o.count || n == 0) throw stiffscope::app::RunError(e.what());
      std::cerr << e.what() << "\n";
      break;
    }
    const auto& c = w.raw.counts;
    const Eigen::Vector3d deg = w.angles_rad * 180 / M_PI, mm = w.wrist_m * 1e3;
    if (table && n == 0)  // the header with the first reading: nothing on stdout when nothing can be read
      std::printf("index  c1        c2        c3        theta1_deg theta2_deg theta3_deg  W1_mm     W2_mm     W3_mm\n");
    if (table)
      std::printf("%5llu  %8.2f  %8.2f  %8.2f  %9.4f  %9.4f  %9.4f  %8.4f  %8.4f  %8.4f\n",
                  static_cast<unsigned long long>(w.raw.index), c[0], c[1], c[2], deg[0], deg[1], deg[2], mm[0], mm[1], mm[2]);
    nlohmann::json row = {{"index", w.raw.index},
                          {"counts", {c[0], c[1], c[2]}},
                          {"angles_deg", {deg[0], deg[1], deg[2]}},
                          {"wrist_mm", {mm[0], mm[1], mm[2]}}};
    if (w.raw.time_s) row["time_s"] = *w.raw.time_s;
    rows.push_back(row);
  }
  if (!o.json.empty())
    stiffscope::recordings::write_file_atomically(
        o.json, nlohmann::json{{"format", "stiffscope-encoder-readings-1"}, {"calibration", o.calibration}, {"readings", rows}}
                        .dump(2) + "\n");
  return 0;
}

stiffscope::app::Register reg(
    "encoders-read", "Encoder counts from a file, a pipe or standard input -> crank angles and wrist positions",
    [](CLI::App& app, stiffscope::app::Files&) {
      app.add_option("--stream", opts->stream, "counts: a file, a named pipe or '-' (standard input)")->required();
      app.add_option("--calibration", opts->calibration, "encoder calibration JSON (from `stiffscope encoders --json`)")->required();
      app.add_option("--timeout-s", opts->timeout_s, "longest wait for a reading")
          ->check(stiffscope::app::finite_in(0.001, 3600, "s"))->capture_default_str();
      app.add_option("--count", opts->count, "stop after this many readings (fewer is an error); 0 = until the stream ends")
          ->capture_default_str();
      app.add_option("--json", opts->json, "the readings as JSON ('-' = standard output)");
      return [] { return run(*opts); };
    });

}  // namespace
