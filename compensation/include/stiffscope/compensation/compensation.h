/* compensation/compensation.h - the C interface of the compensation library, for a controller written in C (a
 * Simulink/QUARC S-function, a ROS 2 control loop, a CHAI3D device driver). Link stiffscope_compensation (C++).
 *
 * Call sequence (compensation/README.md): create once outside the loop; in the loop call stiffscope_compensate (or
 * stiffscope_compensate_torques) every period - it allocates nothing, takes no lock, does no I/O and returns in a fixed
 * number of operations; destroy at the end. Only create can fail with a message (stiffscope_last_error). */
#ifndef STIFFSCOPE_COMPENSATION_H
#define STIFFSCOPE_COMPENSATION_H

#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

typedef struct stiffscope_compensator stiffscope_compensator;

/* Validity bits of stiffscope_result.flags (0 = valid), as compensator.hpp's Validity. */
enum {
  STIFFSCOPE_OUTSIDE_WORKSPACE = 1u << 0,
  STIFFSCOPE_UNREACHABLE = 1u << 1,
  STIFFSCOPE_NEAR_SINGULARITY = 1u << 2,
  STIFFSCOPE_FORCE_BEYOND_RANGE = 1u << 3,
  STIFFSCOPE_INVALID_INPUT = 1u << 4,
  STIFFSCOPE_OUTSIDE_MAP = 1u << 5
};

typedef struct {
  double wrist_m[3];            /* W_r by direct kinematics (where the encoders say), base axes, m */
  double displacement[6];       /* compliant twist of W_r: translation (m), rotation (rad) */
  double corrected_wrist_m[3];  /* wrist_m + the translation: where the handle is */
  uint32_t flags;               /* STIFFSCOPE_* bits */
  int gravity_included;         /* 1 if the device's weight is in the displacement */
  int from_map;                 /* 1 if the workspace map gave the compliance */
} stiffscope_result;

/* Creates a compensator from a device file (config/hiphad.yaml or diagnose --device-out). model: "vjm" (NULL = vjm) or
 * "sma"; joints: a joint set of the file (NULL = "identified" if the file has it, else "thesis"); map_path: a map from
 * `stiffscope compensate --build-map` (NULL = the exact model every call); include_gravity: 0 or 1. Returns NULL on
 * failure, with the reason in stiffscope_last_error(). */
stiffscope_compensator* stiffscope_compensator_create(const char* device_path, const char* model, const char* joints,
                                                      const char* map_path, int include_gravity);
/* crank_rad[3]: the three crank angles (rad); wrench[6]: the load on the handle, force (N) then moment (N m), base
 * axes. Fills *out; returns its flags (0 = valid), or STIFFSCOPE_INVALID_INPUT for a NULL argument. */
uint32_t stiffscope_compensate(const stiffscope_compensator* c, const double crank_rad[3], const double wrench[6],
                               stiffscope_result* out);
/* The motors' torques (N m) instead of the wrench: the handle load is their reaction -J^-T tau (eq 3.1). */
uint32_t stiffscope_compensate_torques(const stiffscope_compensator* c, const double crank_rad[3],
                                       const double torque_nm[3], stiffscope_result* out);
void stiffscope_compensator_destroy(stiffscope_compensator* c);
/* The last create failure of this thread as one sentence ("" if none). */
const char* stiffscope_last_error(void);

#ifdef __cplusplus
}
#endif
#endif
