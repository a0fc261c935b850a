// Displacement accuracy on rendered stereo pairs against the renderer's truth, at the twin's rig (the plate 550 mm
// away at the centre node) and at the thesis's working distance (350 mm), side by side with the thesis's approach on
// the same images. The README's numbers come from the same study with more moves (stiffscope_bench,
// BM_PlateDisplacementAccuracy); here 24 moves per geometry keep the test short.
#include <gtest/gtest.h>

#include "plate_study.hpp"

using namespace stiffscope_test;

namespace {

// about_view_limit_rad: the 15 urad at the thesis's distance; at 550 mm the floor itself is ~14 urad, so there
// the test holds the rotation about the view to 1.3x its floor (the 200-move figure is in calibration/README.md).
void expect_accuracy(const StudyResult& r, int trials, double about_view_limit_rad) {
  EXPECT_EQ(r.trials, trials);
  EXPECT_EQ(r.failed, 0);
  // Translation of the plate origin: <= 1 um RMS across the viewing direction, <= 3 um along it.
  EXPECT_LE(r.rms_translation_m[0], 1e-6);
  EXPECT_LE(r.rms_translation_m[1], 1e-6);
  EXPECT_LE(r.rms_translation_m[2], 3e-6);
  // Rotation about the viewing axis; the tilts within 1.3x the floor four circle centres allow.
  EXPECT_LE(r.rms_rotation_rad[2], about_view_limit_rad);
  EXPECT_LE(r.rms_rotation_rad[0], 1.3 * r.floor_rotation_rad[0]);
  EXPECT_LE(r.rms_rotation_rad[1], 1.3 * r.floor_rotation_rad[1]);
  // Honest covariance (144 whitened components: the sd's own standard error is ~6 %).
  EXPECT_GE(r.normalized_sd, 0.8);
  EXPECT_LE(r.normalized_sd, 1.25);
  EXPECT_GE(r.wrist_normalized_sd, 0.8);
  EXPECT_LE(r.wrist_normalized_sd, 1.25);
  // The thesis's approach on the same images (ellipse centres, no distortion, one plane per camera, mm/px scale) is
  // far worse along the view and across it.
  EXPECT_GT(r.thesis_rms_translation_m.norm(), 3 * r.rms_translation_m.norm());
}

}  // namespace

TEST(PlateDisplacementOnRenderedPairs, TwinRigAtTheCentreNode) {
  StudyOptions o;
  o.trials = 24;
  o.seed = 21;
  const StudyResult r = run_displacement_study(stiffscope::vision::load_default_sim_rig(), o);
  print_study("rig_sim.yaml, centre node", r);
  expect_accuracy(r, o.trials, 1.3 * r.floor_rotation_rad[2]);
}

TEST(PlateDisplacementOnRenderedPairs, ThesisWorkingDistance350mm) {
  StudyOptions o;
  o.trials = 24;
  o.seed = 22;
  const StudyResult r = run_displacement_study(rig_at_distance(0.35), o);
  print_study("pair at 350 mm", r);
  EXPECT_NEAR(r.distance_m, 0.35, 1e-3);
  expect_accuracy(r, o.trials, 15e-6);
}
