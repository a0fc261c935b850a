/* tests/compensation/c_example.c - a controller written in C using compensation.h: create, a loop of calls, destroy.
 * It checks what a C caller can check on its own: linearity in the load, the torque path against the wrench path
 * (F = -tau / (l cos theta), eq 3.1 with l = 65 mm), the flags, and the one-sentence error of a bad device path.
 * Usage: compensation_c_example DEVICE_FILE. Exit 0 = all checks passed. */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "stiffscope/compensation/compensation.h"

static int failures = 0;
static void check(int ok, const char* what) {
  if (!ok) {
    fprintf(stderr, "FAILED: %s\n", what);
    ++failures;
  }
}

int main(int argc, char** argv) {
  if (argc != 2) {
    fprintf(stderr, "usage: compensation_c_example DEVICE_FILE\n");
    return 2;
  }
  stiffscope_compensator* bad = stiffscope_compensator_create("/nonexistent/device.yaml", NULL, NULL, NULL, 0);
  check(bad == NULL, "a missing device file is refused");
  check(strstr(stiffscope_last_error(), "/nonexistent/device.yaml") != NULL, "the error names the file");
  printf("refused as expected: %s\n", stiffscope_last_error());

  stiffscope_compensator* c = stiffscope_compensator_create(argv[1], "vjm", "thesis", NULL, 0);
  if (!c) {
    fprintf(stderr, "create failed: %s\n", stiffscope_last_error());
    return 1;
  }
  const double home[3] = {0, 0, 0}; /* theta_i1 = 0 at the home node (config/hiphad.yaml) */
  const double w1[6] = {0, 0, -6.867, 0, 0, 0}, w2[6] = {0, 0, -13.734, 0, 0, 0};
  stiffscope_result r1, r2, rt;
  check(stiffscope_compensate(c, home, w1, &r1) == 0, "the thesis load at home is valid");
  check(stiffscope_compensate(c, home, w2, &r2) == STIFFSCOPE_FORCE_BEYOND_RANGE, "twice the load is flagged");
  check(fabs(r1.wrist_m[2] - 0.220) < 1e-12, "home is 220 mm");
  check(r1.displacement[2] < -1e-3 && r1.displacement[2] > -1e-2, "millimetres along -u3 under 700 g");
  for (int i = 0; i < 6; ++i) check(fabs(r2.displacement[i] - 2 * r1.displacement[i]) <= 1e-12 * fabs(r2.displacement[2]), "linear in the load");
  check(fabs(r1.corrected_wrist_m[2] - (r1.wrist_m[2] + r1.displacement[2])) < 1e-15, "corrected = wrist + displacement");
  /* The motors hold the hand's push F_z = -6.867 N with tau_3 = -F_z l cos(0) (the hand's reaction). */
  const double tau[3] = {0, 0, 6.867 * 0.065};
  check(stiffscope_compensate_torques(c, home, tau, &rt) == 0, "torques at home are valid");
  for (int i = 0; i < 6; ++i) check(fabs(rt.displacement[i] - r1.displacement[i]) <= 1e-12 * fabs(r1.displacement[2]), "torques = wrench");
  const double far[3] = {1.5, 0, 0};
  check(stiffscope_compensate(c, far, w1, &rt) & STIFFSCOPE_UNREACHABLE, "a crank beyond its limit is unreachable");
  const double nan_w[6] = {NAN, 0, 0, 0, 0, 0};
  check(stiffscope_compensate(c, home, nan_w, &rt) == STIFFSCOPE_INVALID_INPUT, "NaN is invalid input");
  /* A 1 kHz loop's worth of calls along a slow sweep. */
  double sum = 0;
  for (int k = 0; k < 1000; ++k) {
    const double th[3] = {0.3 * sin(k * 1e-3), 0.2 * cos(k * 2e-3), -0.25 * sin(k * 3e-3)};
    stiffscope_compensate(c, th, w1, &rt);
    sum += rt.displacement[2];
  }
  check(sum < 0, "the loop ran");
  printf("home, 6.867 N along -u3: displacement %.4f %.4f %.4f mm\n", r1.displacement[0] * 1e3, r1.displacement[1] * 1e3,
         r1.displacement[2] * 1e3);
  stiffscope_compensator_destroy(c);
  printf("%s\n", failures ? "FAILED" : "ok");
  return failures ? 1 : 0;
}
