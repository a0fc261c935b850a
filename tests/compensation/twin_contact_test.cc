// The proof on the twin: a haptic-contact scenario on poses and forces no identification saw. The handle follows random
// paths through the workspace at 1 kHz and meets a stiff virtual wall in a random direction per path (up to about twice
// the thesis load). The truth is the demo's twin (VJM, thesis joints, config/effects/realistic.yaml: j1 rz x5, j6 tilts
// x6, a 30 um wrist clearance): twin_wrist_motion's physical translation of W_r. Compared: no compensation; the thesis's
// device file; the device file identified (diagnose's device writer) from a simulated thesis-plan campaign of that twin,
// with and without the clearance's dead-band treatment, exact and through the map.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <random>

#include "stiffscope/analysis/device_writer.hpp"
#include "stiffscope/analysis/diagnosis.hpp"
#include "stiffscope/compensation/compliance_map.hpp"

namespace {

using namespace stiffscope::compensation;
namespace an = stiffscope::analysis;
namespace fs = std::filesystem;

struct Identified {
  std::string device_path;
  Vec3 clearance_m = Vec3::Zero();
};

// Simulates the thesis plan on the twin (noise 10 um), fits the shared joints and the clearance, writes the device file.
Identified identify_on_twin(const an::DeviceModel& m, const an::Effects& e, const fs::path& dir) {
  const an::Plan plan = an::load_plan(STIFFSCOPE_SOURCE_DIR "/config/plans/thesis.yaml", m);
  const an::JointSet& thesis = m.joint_set("thesis");
  const an::Campaign campaign = an::simulate(an::ModelKind::Vjm, m, thesis, e, plan, 4);
  const an::DiagnosisContext ctx{an::ModelKind::Vjm, &m, thesis, &campaign};
  const an::CampaignModel model(ctx);
  const std::vector<int> set = an::parse_candidate_list(ctx.table(), "j1_rz_all,j6_tilt_all,clearance");
  const an::FitResult fit = an::fit_candidates(model, set);
  Identified id;
  id.device_path = (dir / "identified.yaml").string();
  std::ofstream(id.device_path) << an::corrected_device_file(m, thesis, ctx.table(), fit, "twin_contact_test").yaml;
  an::Effects fitted;
  int o = 0;
  for (int ci : fit.candidates) {
    const an::Candidate& c = ctx.table()[ci];
    if (c.name == "clearance") c.apply(fit.params.data() + o, fitted);
    o += c.nparams();
  }
  id.clearance_m = fitted.clearance_m;
  return id;
}

struct Sample {
  std::array<double, 3> crank;
  Vec3 node_m, load_n;
};

// Random straight paths with a wiggle through the box (5 mm inside its faces), 500 samples (0.5 s at 1 kHz) each; a
// wall per path with a random normal, placed so that the deepest point of the path is 1-5 mm inside it (3 N/mm).
std::vector<Sample> contact_scenario(const an::DeviceModel& m, int paths, std::uint64_t seed) {
  const auto& g = m.geometry;
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> pos(g.workspace_min_m + 0.005, g.workspace_max_m - 0.005), depth(1e-3, 5e-3);
  std::normal_distribution<double> nd(0, 1);
  std::vector<Sample> out;
  const double k_wall = 3000;
  for (int p = 0; p < paths; ++p) {
    const Vec3 a(pos(rng), pos(rng), pos(rng)), b(pos(rng), pos(rng), pos(rng));
    const Vec3 n = Vec3(nd(rng), nd(rng), nd(rng)).normalized(), wig = Vec3(nd(rng), nd(rng), nd(rng)) * 2e-3;
    std::vector<Vec3> x(500);
    double deepest = -1e9;
    for (int i = 0; i < 500; ++i) {
      const double s = i / 499.0;
      x[i] = a + s * (b - a) + std::sin(6.283 * 3 * s) * wig;
      deepest = std::max(deepest, x[i].dot(n));
    }
    const double wall = deepest - depth(rng);
    for (const Vec3& w : x) {
      Sample smp;
      smp.node_m = w.cwiseMax(g.workspace_min_m).cwiseMin(g.workspace_max_m);
      for (int i = 0; i < 3; ++i)
        smp.crank[i] = std::asin((smp.node_m[i] + g.platform_offset_e_m - g.s_m[i]) / g.crank_length_m);  // eq 3.1
      smp.load_n = k_wall * std::max(0.0, smp.node_m.dot(n) - wall) * n;
      if (smp.load_n.norm() > 0.05) out.push_back(smp);  // in contact (the wall's force is what deforms the device)
    }
  }
  return out;
}

struct AxisStats {
  Vec3 rms_um = Vec3::Zero(), max_um = Vec3::Zero();
};
AxisStats stats(const std::vector<Vec3>& err) {
  AxisStats s;
  for (const Vec3& e : err) {
    s.rms_um += (e * 1e6).cwiseAbs2();
    s.max_um = s.max_um.cwiseMax((e * 1e6).cwiseAbs());
  }
  s.rms_um = (s.rms_um / double(err.size())).cwiseSqrt();
  return s;
}
void print(const char* what, const AxisStats& s) {
  std::printf("%-44s RMS %8.2f %8.2f %8.2f um   max %8.2f %8.2f %8.2f um\n", what, s.rms_um.x(), s.rms_um.y(),
              s.rms_um.z(), s.max_um.x(), s.max_um.y(), s.max_um.z());
}

AxisStats tracking(const Compensator& c, const std::vector<Sample>& samples, const std::vector<Vec3>& truth,
                   bool use_map) {
  std::vector<Vec3> err;
  for (std::size_t i = 0; i < samples.size(); ++i) {
    Vec6 w = Vec6::Zero();
    w.head<3>() = samples[i].load_n;
    const Compensation r = use_map ? c.compensate_map(samples[i].crank, w) : c.compensate_exact(samples[i].crank, w);
    EXPECT_EQ(r.flags & (kUnreachable | kInvalidInput | kOutsideMap), 0u);
    err.push_back((samples[i].node_m + truth[i]) - r.corrected_wrist_m);
  }
  return stats(err);
}

TEST(CompensationTwin, HapticContactOnHeldOutPosesAndForces) {
  const fs::path dir = fs::temp_directory_path() / "compensation_twin_test";
  fs::create_directories(dir);
  const an::DeviceModel m = an::load_device(an::default_device_path());
  const an::Effects e = an::load_effects(STIFFSCOPE_SOURCE_DIR "/config/effects/realistic.yaml");
  const Identified id = identify_on_twin(m, e, dir);
  std::printf("identified clearance %.2f %.2f %.2f um (truth 30)\n", id.clearance_m.x() * 1e6, id.clearance_m.y() * 1e6,
              id.clearance_m.z() * 1e6);
  const std::vector<Sample> samples = contact_scenario(m, 40, 23);
  ASSERT_GT(samples.size(), 2000u);
  double fmax = 0;
  std::vector<Vec3> truth;
  const an::DeviceModel twin_m = an::apply_modulus(m, e.modulus_scale);
  for (const Sample& s : samples) {
    fmax = std::max(fmax, s.load_n.norm());
    truth.push_back(an::twin_wrist_motion(an::ModelKind::Vjm, twin_m, m.joint_set("thesis"), e, s.node_m, s.load_n)
                        .physical.head<3>());
  }
  std::printf("%zu contact samples on 40 paths, |F| up to %.2f N (thesis load 6.867 N)\n", samples.size(), fmax);
  EXPECT_GT(fmax, 1.5 * 6.867);
  std::vector<Vec3> none(truth);
  const AxisStats raw = stats(none);
  print("uncompensated", raw);
  CompensatorOptions wide;
  wide.max_identified_force_n = 1e3;  // the flag is not what this test measures
  const Compensator thesis = Compensator::from_file(an::default_device_path(), wide);
  const AxisStats th = tracking(thesis, samples, truth, false);
  print("thesis device file (joints thesis)", th);
  const Compensator ident = Compensator::from_file(id.device_path, wide);
  EXPECT_EQ(ident.joints_name(), "identified");
  const AxisStats idn = tracking(ident, samples, truth, false);
  print("identified device file, no dead band", idn);
  CompensatorOptions dead = wide;
  dead.clearance_m = id.clearance_m;
  Compensator ident_dead = Compensator::from_file(id.device_path, dead);
  const AxisStats idd = tracking(ident_dead, samples, truth, false);
  print("identified + clearance dead band (exact)", idd);
  ident_dead.use_map(std::make_shared<const ComplianceMap>(ComplianceMap::build(ident_dead, {})));
  const AxisStats idm = tracking(ident_dead, samples, truth, true);
  print("identified + clearance dead band (map)", idm);
  for (int a = 0; a < 3; ++a) {
    EXPECT_LE(idd.rms_um[a], 0.05 * raw.rms_um[a]) << "axis " << a;
    EXPECT_LE(idd.rms_um[a], 5.0) << "axis " << a;
    EXPECT_LE(idm.rms_um[a], 5.0) << "axis " << a;
    EXPECT_GT(th.rms_um[a], 5 * idd.rms_um[a]) << "the thesis's joints must be visibly worse, axis " << a;
    // Without the dead band the 30 um gap stays: stiffness alone cannot compensate it.
    EXPECT_GT(idn.rms_um[a], 15.0) << "axis " << a;
  }
}

}  // namespace
