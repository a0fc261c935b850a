// The workspace map: its error against the exact model over 10,000 random reachable poses (the targets: <= 1 um
// and <= 1 % of the deflection at the thesis load), the file round trip, the stale-map and damaged-file refusals.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <random>

#include "stiffscope/analysis/hiphad.hpp"
#include "stiffscope/compensation/compliance_map.hpp"

namespace {

using namespace stiffscope::compensation;
namespace an = stiffscope::analysis;
namespace fs = std::filesystem;

std::string slurp(const std::string& p) {
  std::ifstream in(p, std::ios::binary);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

TEST(CompensationMap, MeetsTheTargetsOverTenThousandRandomPosesAndReportsIt) {
  const Compensator exact = Compensator::from_file(an::default_device_path());
  const ComplianceMap map = ComplianceMap::build(exact, {});  // the defaults are the ones the command uses
  const MapError& e = map.error();
  std::printf("map %s, %d nodes per crank axis (%.2f deg, %.1f MB): max %.4f um, rms %.4f um, worst direction %.4f um, "
              "max %.4f %%, rms %.4f %% of a mean deflection of %.0f um at %.3f N\n",
              interpolation_name(map.interpolation()), map.nodes_per_axis(), map.step_rad(0) * 180 / M_PI,
              map.payload_bytes() / 1e6, e.max_um, e.rms_um, e.worst_direction_max_um, 100 * e.max_relative,
              100 * e.rms_relative, e.mean_deflection_um, e.load_n);
  EXPECT_EQ(e.samples, 10000);
  EXPECT_NEAR(e.load_n, 6.867, 1e-12);
  EXPECT_LE(e.max_um, 1.0);
  EXPECT_LE(e.worst_direction_max_um, 1.0);
  EXPECT_LE(e.max_relative, 0.01);
  // The report is not a lucky draw: other poses give the same order of error.
  const MapError again = map.measure_error(exact, 10000, 99);
  EXPECT_LE(again.max_um, 1.0);
  EXPECT_LT(again.rms_um, 2 * e.rms_um + 1e-3);
}

TEST(CompensationMap, InterpolationAndStepStudy) {
  // Prints the error of each interpolation at a few steps (the README's table); asserts only the orders: a finer grid
  // and a higher order are better.
  const Compensator exact = Compensator::from_file(an::default_device_path());
  double previous_cubic = 1e9;
  for (int nodes : {7, 13, 25, 49}) {
    double errs[3];
    int k = 0;
    for (Interpolation in : {Interpolation::Trilinear, Interpolation::CatmullRom, Interpolation::Cubic}) {
      MapOptions o;
      o.nodes_per_axis = nodes;
      o.interpolation = in;
      o.error_samples = 2000;
      const ComplianceMap m = ComplianceMap::build(exact, o);
      errs[k++] = m.error().max_um;
      std::printf("%2d nodes %-11s max %8.4f um rms %8.4f um max %7.4f %%\n", nodes, interpolation_name(in),
                  m.error().max_um, m.error().rms_um, 100 * m.error().max_relative);
    }
    EXPECT_LT(errs[2], errs[0]);
    EXPECT_LT(errs[2], previous_cubic);
    previous_cubic = errs[2];
  }
}

TEST(CompensationMap, RoundTripsAndRefusesAStaleOrDamagedFile) {
  const fs::path dir = fs::temp_directory_path() / "compensation_map_test";
  fs::create_directories(dir);
  const Compensator exact = Compensator::from_file(an::default_device_path());
  MapOptions o;
  o.error_samples = 100;
  o.nodes_per_axis = 13;
  const ComplianceMap map = ComplianceMap::build(exact, o);
  const std::string bytes = map.serialize();
  const ComplianceMap back = ComplianceMap::parse(bytes, "m.map");
  std::mt19937_64 rng(1);
  std::uniform_real_distribution<double> u(0.15, 0.284);  // the cranks reach 155-285 mm
  for (int i = 0; i < 200; ++i) {
    const Vec3 w(u(rng), u(rng), u(rng));
    std::array<double, 3> th;
    for (int a = 0; a < 3; ++a) th[a] = std::asin((w[a] - 0.22) / 0.065);  // config/hiphad.yaml: S - E = 220 mm, l = 65 mm
    Mat6 c1, c2;
    Vec6 g1, g2;
    const auto f1 = map.lookup(th, 0.1, c1, g1), f2 = back.lookup(th, 0.1, c2, g2);
    ASSERT_EQ(f1, f2);
    ASSERT_EQ(c1, c2);
    const bool outside = (w.array() < 0.16).any() || (w.array() > 0.28).any();
    EXPECT_EQ(outside, (f1 & kOutsideMap) != 0);
  }
  // The same device contents under another name is the same device; one changed byte is another device.
  const fs::path same = dir / "same.yaml", other = dir / "other.yaml";
  fs::copy_file(an::default_device_path(), same, fs::copy_options::overwrite_existing);
  { std::ofstream(other) << slurp(an::default_device_path()) << "# one more line\n"; }
  Compensator ok = Compensator::from_file(same.string());
  EXPECT_NO_THROW(ok.use_map(std::make_shared<const ComplianceMap>(back)));
  Compensator stale = Compensator::from_file(other.string());
  try {
    stale.use_map(std::make_shared<const ComplianceMap>(back));
    FAIL() << "a stale map was accepted";
  } catch (const std::runtime_error& e) {
    const std::string s = e.what();
    EXPECT_NE(s.find("stale"), std::string::npos) << s;
    EXPECT_NE(s.find(other.string()), std::string::npos) << s;
    EXPECT_EQ(s.find('\n'), std::string::npos);
  }
  CompensatorOptions sma;
  sma.model = an::ModelKind::Sma;
  Compensator other_model = Compensator::from_file(same.string(), sma);
  EXPECT_THROW(other_model.use_map(std::make_shared<const ComplianceMap>(back)), std::runtime_error);
  std::string damaged = bytes;
  damaged[damaged.size() - 3] ^= 0x10;
  EXPECT_THROW(ComplianceMap::parse(damaged, "d.map"), std::runtime_error);
  EXPECT_THROW(ComplianceMap::parse(bytes.substr(0, bytes.size() - 8), "t.map"), std::runtime_error);
  EXPECT_THROW(ComplianceMap::parse("{\"format\": \"x\"}\n", "x.map"), std::runtime_error);
  // The map's compensation agrees with the exact one inside the box.
  ok.use_map(std::make_shared<const ComplianceMap>(back));
  Vec6 w = Vec6::Zero();
  w[2] = -6.867;
  const Compensation a = ok.compensate({0.1, 0.2, -0.3}, w), b = ok.compensate_exact({0.1, 0.2, -0.3}, w);
  EXPECT_TRUE(a.from_map);
  EXPECT_FALSE(b.from_map);
  EXPECT_LT((a.displacement - b.displacement).head<3>().norm(), 1e-5);  // 13 nodes: max 6 um
}

}  // namespace
