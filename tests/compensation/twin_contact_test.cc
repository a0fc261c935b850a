// The proof on the twin: a haptic-contact scenario on poses and forces no identification saw. The handle follows random
// paths through the workspace at 1 kHz and meets a stiff virtual wall in a random direction per path (up to about twice
// the thesis load). The truth is the demo's twin (VJM, thesis joints, config/effects/realistic.yaml: j1 rz x5, j6 tilts
// x6, a 30 um wrist clearance): twin_wrist_motion's physical translation of W_r. Compared: no compensation; the thesis's
// device file; the device file identified (diagnose's device writer) from a simulated thesis-plan campaign of that twin,
// with and without the clearance's dead-band treatment, exact and through the map.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

#include "stiffscope/analysis/device_writer.hpp"
#include "stiffscope/analysis/diagnosis.hpp"
#include "stiffscope/compensation/compliance_map.hpp"
#include "stiffscope/compensation/contact_scenario.hpp"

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
  id.clearance_m = fitted_clearance_m(ctx.table(), fit);
  return id;
}

void print(const char* what, const AxisError& s) {
  std::printf("%-44s RMS %8.2f %8.2f %8.2f um   max %8.2f %8.2f %8.2f um\n", what, s.rms_um.x(), s.rms_um.y(),
              s.rms_um.z(), s.max_um.x(), s.max_um.y(), s.max_um.z());
}

TEST(CompensationTwin, HapticContactOnHeldOutPosesAndForces) {
  const fs::path dir = fs::temp_directory_path() / "compensation_twin_test";
  fs::create_directories(dir);
  const an::DeviceModel m = an::load_device(an::default_device_path());
  const an::Effects e = an::load_effects(STIFFSCOPE_SOURCE_DIR "/config/effects/realistic.yaml");
  const Identified id = identify_on_twin(m, e, dir);
  std::printf("identified clearance %.2f %.2f %.2f um (truth 30)\n", id.clearance_m.x() * 1e6, id.clearance_m.y() * 1e6,
              id.clearance_m.z() * 1e6);
  const TwinTruth twin(an::ModelKind::Vjm, m, m.joint_set("thesis"), e);
  const std::vector<ContactSample> samples = contact_scenario(twin.device);
  ASSERT_GT(samples.size(), 2000u);
  const std::vector<Vec3> truth = twin.translations_m(samples);
  CompensatorOptions wide;
  wide.max_identified_force_n = 1e3;  // the flag is not what this test measures
  const Compensator thesis = Compensator::from_file(an::default_device_path(), wide);
  const ContactResult th = tracking_error(thesis, samples, truth);
  std::printf("%zu contact samples on 40 paths, |F| up to %.2f N (thesis load 6.867 N)\n", th.samples, th.max_force_n);
  EXPECT_GT(th.max_force_n, 1.5 * 6.867);
  const AxisError raw = th.uncompensated;
  print("uncompensated", raw);
  print("thesis device file (joints thesis)", th.compensated);
  const Compensator ident = Compensator::from_file(id.device_path, wide);
  EXPECT_EQ(ident.joints_name(), "identified");
  const AxisError idn = tracking_error(ident, samples, truth).compensated;
  print("identified device file, no dead band", idn);
  CompensatorOptions dead = wide;
  dead.clearance_m = id.clearance_m;
  Compensator ident_dead = Compensator::from_file(id.device_path, dead);
  // The one call the demo makes, on its own samples and truth: the same numbers.
  const ContactResult whole = run_contact_scenario(ident_dead, twin);
  const ContactResult idd_r = tracking_error(ident_dead, samples, truth);
  const AxisError idd = idd_r.compensated;
  print("identified + clearance dead band (exact)", idd);
  EXPECT_EQ(whole.compensated.rms_um, idd.rms_um);
  EXPECT_EQ(whole.uncompensated.rms_um, raw.rms_um);
  EXPECT_EQ(idd_r.flagged + th.flagged, 0);
  EXPECT_EQ(idd_r.path_before_um.size(), idd_r.path_after_um.size());
  EXPECT_GT(idd_r.path_before_um.size(), 10u);
  ident_dead.use_map(std::make_shared<const ComplianceMap>(ComplianceMap::build(ident_dead, {})));
  const ContactResult idm_r = tracking_error(ident_dead, samples, truth, true);
  const AxisError idm = idm_r.compensated;
  EXPECT_EQ(idm_r.flagged, 0);
  print("identified + clearance dead band (map)", idm);
  for (int a = 0; a < 3; ++a) {
    EXPECT_LE(idd.rms_um[a], 0.05 * raw.rms_um[a]) << "axis " << a;
    EXPECT_LE(idd.rms_um[a], 5.0) << "axis " << a;
    EXPECT_LE(idm.rms_um[a], 5.0) << "axis " << a;
    EXPECT_GT(th.compensated.rms_um[a], 5 * idd.rms_um[a]) << "the thesis's joints must be visibly worse, axis " << a;
    // Without the dead band the 30 um gap stays: stiffness alone cannot compensate it.
    EXPECT_GT(idn.rms_um[a], 15.0) << "axis " << a;
  }
}

}  // namespace
