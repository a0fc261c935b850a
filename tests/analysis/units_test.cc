// The thesis's SMA printed ~1e-7 mm, 10^6 too small: a Pa/MPa or m/mm slip. These tests make it impossible.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <unistd.h>

#include "stiffscope/analysis/hiphad.hpp"

using namespace stiffscope::analysis;

namespace {

std::string device_text() {
  std::ifstream in(default_device_path());
  return std::string(std::istreambuf_iterator<char>(in), {});
}

// Writes a modified copy of config/hiphad.yaml and returns the loader's error.
std::string load_error(const std::string& from, const std::string& to) {
  std::string text = device_text();
  const auto pos = text.find(from);
  EXPECT_NE(pos, std::string::npos) << from;
  text.replace(pos, from.size(), to);
  // one file per process and call: ctest runs these tests as parallel processes
  static int calls = 0;
  const auto path = std::filesystem::temp_directory_path() /
                    ("stiffscope_units_test_" + std::to_string(::getpid()) + "_" + std::to_string(++calls) + ".yaml");
  std::ofstream(path) << text;
  try {
    load_device(path.string());
  } catch (const std::runtime_error& e) {
    return e.what();
  }
  return "";
}

}  // namespace

TEST(Units, ModulusInMegapascalIsRejectedNamingTheField) {
  const std::string e = load_error("E: 70.0e9", "E: 70000");
  EXPECT_NE(e.find("material.E"), std::string::npos) << e;
  EXPECT_NE(e.find("MPa"), std::string::npos) << e;
}

TEST(Units, LengthsAndSectionsInMillimetresAreRejected) {
  std::string e = load_error("Wb1: {L: 0.144,", "Wb1: {L: 144,");
  EXPECT_NE(e.find("sections.Wb1.L"), std::string::npos) << e;
  e = load_error("A: 0.000112, Iy: 1.82933e-9", "A: 112, Iy: 1.82933e-9");
  EXPECT_NE(e.find("sections.l11.A"), std::string::npos) << e;
  e = load_error("Iy: 9.0e-8,      Iz: 6.25e-10,   J: 9.0625e-8}\n  Wb2", "Iy: 90000,      Iz: 6.25e-10,   J: 9.0625e-8}\n  Wb2");
  EXPECT_NE(e.find("sections.Wb1.Iy"), std::string::npos) << e;
  e = load_error("E: 0.025", "E: 25");
  EXPECT_NE(e.find("geometry.E"), std::string::npos) << e;
}

// The links-only model in SI gives tenths of a millimetre, and the displacement scales exactly as 1/E:
// a 10^6 modulus slip would give 10^6 times smaller values, which the range check below cannot pass.
TEST(Units, LinksOnlyDisplacementIsTenthsOfAMillimetreAndScalesAsOneOverE) {
  const DeviceModel m = load_device(default_device_path());
  const DevicePose p = inverse_kinematics(m, Vec3(0.22, 0.22, 0.22));
  Vec6 w = Vec6::Zero();
  w[2] = -m.default_force_n;
  for (ModelKind k : {ModelKind::Vjm, ModelKind::Sma}) {
    const double dz = compliant_displacement(wrist_stiffness(k, m, p, m.joint_set("rigid")), w)[2];
    EXPECT_GT(-dz, 0.005e-3) << model_name(k);
    EXPECT_LT(-dz, 1.0e-3) << model_name(k);
    DeviceModel soft = m;
    soft.material.youngs_modulus_pa *= 0.5;
    soft.material.shear_modulus_pa *= 0.5;
    const double dz2 = compliant_displacement(wrist_stiffness(k, soft, p, soft.joint_set("rigid")), w)[2];
    EXPECT_NEAR(dz2 / dz, 2.0, 1e-9);
  }
}
