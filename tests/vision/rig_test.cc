// The rig file (config/rig_sim.yaml and hostile variants) and triangulation with covariance (Monte Carlo).
#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <fstream>
#include <random>
#include <regex>

#include "common/refusal.hpp"
#include "stiffscope/vision/rig.hpp"
#include "stiffscope/vision/target.hpp"

using namespace stiffscope::vision;

namespace {

std::string sim_rig_text() {
  std::ifstream in(default_sim_rig_path());
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

// The message parse_rig gives for a mutated rig file (empty if it is accepted).
std::string refusal(const std::string& text) {
  return stiffscope::test::refusal_of([&] { parse_rig(text, "rig.yaml"); });
}

std::string replace(std::string s, const std::string& from, const std::string& to) { return stiffscope::test::replace_once(std::move(s), from, to); }

Eigen::MatrixXd random_spd(int n, double scale, std::mt19937& g) {
  std::normal_distribution<double> N;
  Eigen::MatrixXd A(n, n);
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < n; ++j) A(i, j) = N(g);
  return scale * (A * A.transpose() / n + 0.1 * Eigen::MatrixXd::Identity(n, n));
}

}  // namespace

TEST(RigFile, SimRigLoadsWithTheThesisCameras) {
  const StereoRig rig = load_default_sim_rig();
  ASSERT_EQ(rig.cameras.size(), 2u);
  for (const auto& c : rig.cameras) {
    EXPECT_EQ(c.model.width_px, 1600);
    EXPECT_EQ(c.model.height_px, 1200);
    EXPECT_NEAR(c.model.fx(), 16e-3 / 4.4e-6, 15);  // 16 mm lens on 4.4 um pixels
  }
  ASSERT_TRUE(rig.device.has_value());
  ASSERT_TRUE(rig.plate.has_value());
  // Baseline and convergence as the file's comment says.
  const Rigid3 rig_from_right = rig.cameras[1].cam_from_rig.inverse();
  EXPECT_NEAR(rig_from_right.t_m.norm(), 0.2847, 1e-3);
  EXPECT_NEAR(rig.cameras[1].cam_from_rig.rotation_vector().norm(), 30 * M_PI / 180, 1e-9);
  // The device axes: camera 0's y is -u3 (thesis Fig. 4.6).
  const Eigen::Matrix3d device_from_rig = rig.device->device_from_rig.R;
  EXPECT_NEAR(device_from_rig.col(1).dot(Eigen::Vector3d::UnitZ()), -1, 1e-9);
}

TEST(RigFile, SimRigSeesThePlateAtEveryThesisNode) {
  const StereoRig rig = load_default_sim_rig();
  const Target t = hiphad_four_circle_target();
  double worst = 1e9;
  for (double u1 : {0.16, 0.22, 0.28})
    for (double u2 : {0.16, 0.22, 0.28})
      for (double u3 : {0.16, 0.22, 0.28}) {
        const Rigid3 dp = device_from_plate(*rig.plate, {u1, u2, u3});
        for (int c = 0; c < 2; ++c) {
          const Rigid3 cp = cam_from_plate(rig, c, dp);
          for (const auto& circ : t.circles) {
            const Eigen::Vector3d pc = cp * Eigen::Vector3d(circ.center_m.x(), circ.center_m.y(), 0);
            ASSERT_GT(pc.z(), 0.4);
            const Eigen::Vector2d uv = rig.cameras[c].model.project(pc);
            const double r_px = rig.cameras[c].model.fx() * circ.diameter_m / 2 / pc.z();
            const auto& m = rig.cameras[c].model;
            worst = std::min({worst, uv.x() - r_px, uv.y() - r_px, m.width_px - 1 - uv.x() - r_px,
                              m.height_px - 1 - uv.y() - r_px});
          }
        }
      }
  EXPECT_GT(worst, 40) << "a circle comes within " << worst << " px of an image border";
}

TEST(RigFile, WritesAndReadsBackTheSameRig) {
  StereoRig rig = load_default_sim_rig();
  std::mt19937 g(5);
  rig.covariance = random_spd(rig.parameter_count(), 1e-6, g);
  rig.cameras[1].connection = {CameraConnection::Kind::GigE, "192.168.10.12", "S1234567"};
  rig.name = "demo: calibrated # pair";  // YAML's special characters in a name are quoted
  const StereoRig back = parse_rig(rig_to_yaml(rig), "back.yaml");
  EXPECT_LT((back.parameter_vector() - rig.parameter_vector()).norm(), 1e-12);
  EXPECT_LT((back.covariance - rig.covariance).norm(), 1e-15);
  EXPECT_EQ(back.cameras[1].connection.ip, "192.168.10.12");
  EXPECT_EQ(back.cameras[1].connection.serial, "S1234567");
  EXPECT_LT((back.device->device_from_rig.t_m - rig.device->device_from_rig.t_m).norm(), 1e-15);
  EXPECT_LT((*back.plate->device_from_plate_R - *rig.plate->device_from_plate_R).norm(), 1e-14);
  EXPECT_EQ(back.plate->note, rig.plate->note);
  EXPECT_EQ(back.name, rig.name);
}

TEST(RigFile, TheAcceptanceTestsLimitsAreReadCheckedAndWrittenBack) {
  const std::string with = sim_rig_text() + "verify:\n  max_length_error_um: 120\n  max_scale_error_ppm: 300\n";
  const StereoRig rig = parse_rig(with, "rig.yaml");
  ASSERT_TRUE(rig.verify_limits);
  EXPECT_EQ(*rig.verify_limits->max_length_error_um, 120);
  EXPECT_EQ(*rig.verify_limits->max_scale_error_ppm, 300);
  EXPECT_FALSE(rig.verify_limits->max_rotation_mrad);
  const StereoRig back = parse_rig(rig_to_yaml(rig), "back.yaml");
  ASSERT_TRUE(back.verify_limits);
  EXPECT_EQ(*back.verify_limits->max_length_error_um, 120);
  EXPECT_FALSE(back.verify_limits->max_ray_residual_px);
  EXPECT_FALSE(parse_rig(sim_rig_text(), "rig.yaml").verify_limits);
  const std::string slip = refusal(sim_rig_text() + "verify:\n  max_length_error_mm: 0.12\n");
  EXPECT_NE(slip.find("verify.max_length_error_mm"), std::string::npos) << slip;
  const std::string zero = refusal(sim_rig_text() + "verify:\n  max_scale_error_ppm: 0\n");
  EXPECT_NE(zero.find("verify.max_scale_error_ppm"), std::string::npos) << zero;
  EXPECT_NE(zero.find("above 0"), std::string::npos) << zero;
}

TEST(RigFile, RefusesBadFilesWithOneSentenceNamingTheField) {
  const std::string ok = sim_rig_text();
  ASSERT_EQ(refusal(ok), "");
  struct Case {
    std::string from, to, expect;
  } cases[] = {
      {"format: stiffscope-rig-1", "format: stiffscope-rig-9", "format"},
      {"fx_px: 3632.8", "fx_px: 16", "cameras[0] (camera 'left'): fx_px and fy_px must be focal lengths in pixels"},
      {"fx_px: 3632.8, ", "", "cameras[0].intrinsics.fx_px is missing"},
      {"translation_mm: [-275, 0, 73.6860279185587]", "translation_m: [-0.275, 0, 0.0737]", "cameras[1].cam_from_rig.translation_m is not a known field"},
      {"rotation_vector_rad: [0, 0.523598775598299, 0]", "rotation_vector_rad: [0, 30, 0]", "longer than pi"},
      {"k1: -0.047", "k1: .nan", "cameras[1].distortion.k1 is not a finite number"},
      {"image_size_px: [1600, 1200]", "image_size_px: [1600.5, 1200]", "cameras[0].image_size_px"},
      {"- name: right", "- name: left", "two cameras are named 'left'"},
      {"connection: {kind: sim}", "connection: {kind: usb}", "cameras[0].connection.kind must be sim or gige"},
      {"connection: {kind: sim}", "connection: {kind: gige, ip: 192.168.1.300}", "cameras[0].connection.ip is not an IPv4 address"},
      {"connection: {kind: sim}", "connection: {kind: gige}", "needs its ip or its serial"},
      {"wrist_from_plate_mm: [15, 30, -10]", "wrist_from_plate_mm: [15000, 30, -10]", "plate.wrist_from_plate_mm"},
  };
  for (const auto& c : cases) {
    const std::string msg = refusal(replace(ok, c.from, c.to));
    EXPECT_NE(msg.find(c.expect), std::string::npos) << c.to << " -> '" << msg << "'";
    EXPECT_EQ(msg.rfind("rig.yaml: ", 0), 0u) << msg;
    EXPECT_EQ(std::count(msg.begin(), msg.end(), '\n'), 0) << msg;
  }
  // The same IP twice.
  std::string two = replace(ok, "connection: {kind: sim}", "connection: {kind: gige, ip: 10.0.0.5}");
  two = replace(two, "connection: {kind: sim}", "connection: {kind: gige, ip: 10.0.0.5}");
  EXPECT_NE(refusal(two).find("same ip (10.0.0.5)"), std::string::npos) << refusal(two);
  // Not YAML, not a mapping, a missing file, a folder.
  EXPECT_NE(refusal("cameras: [").find("not valid YAML"), std::string::npos);
  EXPECT_NE(refusal("- 1\n- 2\n").find("not a YAML mapping"), std::string::npos);
  EXPECT_THROW(load_rig("/nonexistent/rig.yaml"), std::runtime_error);
  try {
    load_rig("/tmp");
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("is a folder"), std::string::npos);
  }
}

TEST(Triangulation, ExactPointsComeBackExactly) {
  const StereoRig rig = load_default_sim_rig();
  for (const Eigen::Vector3d p : {Eigen::Vector3d(0.01, -0.02, 0.55), Eigen::Vector3d(-0.05, 0.04, 0.62)}) {
    std::vector<PixelObservation> obs;
    for (int c = 0; c < 2; ++c) obs.push_back({c, project_in_rig(rig, c, p), Eigen::Matrix2d::Identity() * 1e-4});
    const TriangulatedPoint t = triangulate(rig, obs);
    EXPECT_LT((t.p_rig_m - p).norm(), 1e-10);
    EXPECT_LT(t.rms_px, 1e-8);
  }
  std::vector<PixelObservation> one = {{0, {800, 600}, Eigen::Matrix2d::Identity()}};
  EXPECT_THROW(triangulate(rig, one), std::invalid_argument);
}

TEST(Triangulation, CovarianceFromPixelNoiseMatchesMonteCarlo) {
  const StereoRig rig = load_default_sim_rig();
  const Eigen::Vector3d p(0.012, 0.008, 0.56);
  Eigen::Matrix2d cov0, cov1;
  cov0 << 0.02 * 0.02, 0.5e-4, 0.5e-4, 0.03 * 0.03;
  cov1 << 0.025 * 0.025, -0.4e-4, -0.4e-4, 0.02 * 0.02;
  const Eigen::Matrix2d L0 = cov0.llt().matrixL(), L1 = cov1.llt().matrixL();
  std::mt19937 g(11);
  std::normal_distribution<double> N;
  const int n = 3000;
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  Eigen::Matrix3d S = Eigen::Matrix3d::Zero();
  Eigen::Matrix3d predicted;
  std::vector<Eigen::Vector3d> xs;
  for (int k = 0; k < n; ++k) {
    std::vector<PixelObservation> obs = {{0, project_in_rig(rig, 0, p) + L0 * Eigen::Vector2d(N(g), N(g)), cov0},
                                         {1, project_in_rig(rig, 1, p) + L1 * Eigen::Vector2d(N(g), N(g)), cov1}};
    const TriangulatedPoint t = triangulate(rig, obs);
    xs.push_back(t.p_rig_m);
    mean += t.p_rig_m / n;
    predicted = t.cov_m2;
  }
  for (const auto& x : xs) S += (x - mean) * (x - mean).transpose() / (n - 1);
  // Compare along the principal directions of the prediction (depth is ~5x worse than across).
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es(predicted);
  for (int k = 0; k < 3; ++k) {
    const Eigen::Vector3d v = es.eigenvectors().col(k);
    EXPECT_NEAR(v.dot(S * v) / v.dot(predicted * v), 1.0, 0.1) << k;
  }
  EXPECT_LT((mean - p).norm(), 5 * std::sqrt(predicted.trace() / n));
}

TEST(Triangulation, CalibrationCovarianceMatchesMonteCarloOverRigs) {
  // Fixed pixels, rigs drawn from N(theta, Sigma): the spread of the triangulated point is the calibration part.
  StereoRig rig = load_default_sim_rig();
  std::mt19937 g(17);
  const int m = rig.parameter_count();
  Eigen::VectorXd sd = Eigen::VectorXd::Ones(m);
  for (int c = 0; c < 2; ++c) {
    const int o = rig.intrinsics_offset(c);
    sd.segment(o, 9) << 0.8, 0.8, 0.5, 0.5, 2e-4, 5e-4, 2e-5, 2e-5, 1e-3;
  }
  sd.segment<6>(rig.pose_offset(1)) << 5e-5, 5e-5, 3e-5, 2e-5, 2e-5, 5e-5;
  Eigen::MatrixXd C = random_spd(m, 1.0, g);
  const Eigen::VectorXd d = C.diagonal().cwiseSqrt().cwiseInverse();
  C = d.asDiagonal() * C * d.asDiagonal();  // a correlation matrix
  rig.covariance = sd.asDiagonal() * C * sd.asDiagonal();
  const Eigen::Vector3d p(-0.01, 0.015, 0.58);
  const Eigen::Matrix2d tiny = Eigen::Matrix2d::Identity() * 1e-4;
  const std::vector<PixelObservation> obs = {{0, project_in_rig(rig, 0, p), tiny}, {1, project_in_rig(rig, 1, p), tiny}};
  const TriangulatedPoint t = triangulate(rig, obs);
  const Eigen::Matrix3d predicted = t.cov_with_rig_m2 - t.cov_m2;
  const Eigen::MatrixXd L = rig.covariance.llt().matrixL();
  std::normal_distribution<double> N;
  const Eigen::VectorXd theta = rig.parameter_vector();
  StereoRig draw = rig;
  draw.covariance.resize(0, 0);
  const int n = 2000;
  std::vector<Eigen::Vector3d> xs;
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  for (int k = 0; k < n; ++k) {
    Eigen::VectorXd z(m);
    for (int i = 0; i < m; ++i) z[i] = N(g);
    draw.set_parameter_vector(theta + L * z);
    xs.push_back(triangulate(draw, obs).p_rig_m);
    mean += xs.back() / n;
  }
  Eigen::Matrix3d S = Eigen::Matrix3d::Zero();
  for (const auto& x : xs) S += (x - mean) * (x - mean).transpose() / (n - 1);
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es(predicted);
  for (int k = 0; k < 3; ++k) {
    const Eigen::Vector3d v = es.eigenvectors().col(k);
    EXPECT_NEAR(v.dot(S * v) / v.dot(predicted * v), 1.0, 0.12) << k;
  }
}
