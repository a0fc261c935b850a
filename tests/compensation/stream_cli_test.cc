// `stiffscope compensate`: as a live loop (`--trajectory -`) each input line is answered by one flushed output line
// before the next is written (the test waits for each answer), and the numbers are the library's; encoder counts go
// through the encoder calibration.
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "stiffscope/compensation/compensator.hpp"

namespace {

using namespace stiffscope::compensation;

std::string read_line(FILE* f) {
  std::string s;
  for (int c; (c = std::fgetc(f)) != EOF && c != '\n';) s += static_cast<char>(c);
  return s;
}

TEST(CompensationStream, OneFlushedLineOutPerLineInWithTheLibrarysNumbers) {
  int to_child[2], from_child[2];
  ASSERT_EQ(pipe(to_child), 0);
  ASSERT_EQ(pipe(from_child), 0);
  const std::string bin = std::string(STIFFSCOPE_BIN_DIR) + "/stiffscope";
  const std::string device = std::string(STIFFSCOPE_SOURCE_DIR) + "/config/hiphad.yaml";
  const pid_t pid = fork();
  if (pid == 0) {
    dup2(to_child[0], 0);
    dup2(from_child[1], 1);
    close(to_child[1]);
    close(from_child[0]);
    execl(bin.c_str(), bin.c_str(), "compensate", "--device", device.c_str(), "--trajectory", "-", nullptr);
    _exit(127);
  }
  close(to_child[0]);
  close(from_child[1]);
  FILE* in = fdopen(to_child[1], "w");
  FILE* out = fdopen(from_child[0], "r");
  std::fputs("time_s,theta1_rad,theta2_rad,theta3_rad,tau1_nm,tau2_nm,tau3_nm\n", in);
  std::fflush(in);
  EXPECT_EQ(read_line(out).rfind("time_s,wrist_x_m", 0), 0u);
  const Compensator lib = Compensator::from_file(device);
  for (int k = 0; k < 5; ++k) {
    const std::array<double, 3> th{0.1 * k, -0.05 * k, 0.02 * k};
    const Vec3 tau(0.1, -0.2, 0.3 + 0.01 * k);
    std::fprintf(in, "%d,%.17g,%.17g,%.17g,%.17g,%.17g,%.17g\n", k, th[0], th[1], th[2], tau[0], tau[1], tau[2]);
    std::fflush(in);
    const std::string line = read_line(out);  // blocks until the command has answered this line
    std::vector<double> v;
    std::stringstream s(line);
    for (std::string f; std::getline(s, f, ',');) v.push_back(std::stod(f));
    ASSERT_EQ(v.size(), 14u) << line;
    const Compensation r = lib.compensate_torques(th, tau);
    for (int a = 0; a < 3; ++a) EXPECT_NEAR(v[10 + a], r.corrected_wrist_m[a], 1e-11) << line;
    EXPECT_NEAR(v[6], r.displacement[2], 1e-12 + 1e-8 * std::abs(r.displacement[2]));
    EXPECT_EQ(static_cast<unsigned>(v[13]), r.flags);
  }
  std::fclose(in);
  int status = 0;
  waitpid(pid, &status, 0);
  std::fclose(out);
  EXPECT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0);
}

}  // namespace

namespace {

TEST(CompensationStream, EncoderCountsGoThroughTheCalibration) {
  const std::string dir = (std::filesystem::temp_directory_path() / "compensation_counts_test").string();
  std::filesystem::create_directories(dir);
  const double gain = 2 * M_PI / 4096, zero = 2048;
  {
    std::ofstream cal(dir + "/enc.json");
    cal.precision(17);
    cal << "{\"format\": \"stiffscope-encoder-calibration-1\", \"method\": \"nominal\", \"axes\": [";
    for (int i = 0; i < 3; ++i)
      cal << (i ? "," : "") << "{\"axis\": " << i + 1 << ", \"gain_rad_per_count\": " << gain << ", \"offset_rad\": "
          << -gain * zero << ", \"crank_length_mm\": 65, \"s_minus_e_mm\": 220}";
    cal << "]}\n";
    std::ofstream t(dir + "/counts.csv");
    t << "time_s,counts1,counts2,counts3,fx_n,fy_n,fz_n,mx_nm,my_nm,mz_nm\n0,2100,2000,2048.5,1,-2,-6,0.01,0,0\n";
  }
  const std::string bin = std::string(STIFFSCOPE_BIN_DIR) + "/stiffscope";
  const std::string device = std::string(STIFFSCOPE_SOURCE_DIR) + "/config/hiphad.yaml";
  const std::string cmd = bin + " compensate --device " + device + " --trajectory " + dir + "/counts.csv --calibration " +
                          dir + "/enc.json --csv " + dir + "/out.csv > /dev/null";
  ASSERT_EQ(std::system(cmd.c_str()), 0) << cmd;
  std::ifstream out(dir + "/out.csv");
  std::string header, line;
  std::getline(out, header);
  std::getline(out, line);
  std::vector<double> v;
  std::stringstream s(line);
  for (std::string f; std::getline(s, f, ',');) v.push_back(std::stod(f));
  ASSERT_EQ(v.size(), 14u) << line;
  Vec6 w;
  w << 1, -2, -6, 0.01, 0, 0;
  const Compensation r = Compensator::from_file(device).compensate(
      {gain * (2100 - zero), gain * (2000 - zero), gain * (2048.5 - zero)}, w);
  for (int a = 0; a < 3; ++a) EXPECT_NEAR(v[10 + a], r.corrected_wrist_m[a], 1e-11);
  // Angles without a calibration, or counts with none, are refused with a sentence (exit 1).
  EXPECT_NE(std::system((bin + " compensate --device " + device + " --trajectory " + dir + "/counts.csv 2>/dev/null").c_str()), 0);
}

}  // namespace
