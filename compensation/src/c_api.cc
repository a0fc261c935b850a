// compensation/c_api.cc - the C interface (compensation.h) over Compensator.
#include "stiffscope/compensation/compensation.h"

#include <memory>
#include <string>

#include "stiffscope/compensation/compliance_map.hpp"

struct stiffscope_compensator {
  stiffscope::compensation::Compensator c;
};

namespace {

thread_local std::string g_last_error;

uint32_t fill(const stiffscope::compensation::Compensation& r, stiffscope_result* out) {
  for (int i = 0; i < 3; ++i) {
    out->wrist_m[i] = r.wrist_m[i];
    out->corrected_wrist_m[i] = r.corrected_wrist_m[i];
  }
  for (int i = 0; i < 6; ++i) out->displacement[i] = r.displacement[i];
  out->flags = r.flags;
  out->gravity_included = r.gravity_included ? 1 : 0;
  out->from_map = r.from_map ? 1 : 0;
  return r.flags;
}

}  // namespace

extern "C" {

stiffscope_compensator* stiffscope_compensator_create(const char* device_path, const char* model, const char* joints,
                                                      const char* map_path, int include_gravity) {
  namespace cp = stiffscope::compensation;
  g_last_error.clear();
  try {
    if (!device_path) throw std::invalid_argument("no device file path was given (device_path is NULL)");
    cp::CompensatorOptions o;
    if (model) {
      o.model = stiffscope::analysis::parse_model_kind(model);
      if (o.model == stiffscope::analysis::ModelKind::VjmThesis)
        throw std::invalid_argument("the model must be vjm or sma, not vjm-thesis");
    }
    if (joints) o.joints = joints;
    o.include_gravity = include_gravity != 0;
    auto c = std::make_unique<stiffscope_compensator>(stiffscope_compensator{cp::Compensator::from_file(device_path, o)});
    if (map_path) c->c.use_map(std::make_shared<const cp::ComplianceMap>(cp::ComplianceMap::load(map_path)));
    return c.release();
  } catch (const std::exception& e) {
    g_last_error = e.what();
    return nullptr;
  }
}

uint32_t stiffscope_compensate(const stiffscope_compensator* c, const double crank_rad[3], const double wrench[6],
                               stiffscope_result* out) {
  if (!c || !crank_rad || !wrench || !out) return STIFFSCOPE_INVALID_INPUT;
  stiffscope::compensation::Vec6 w;
  for (int i = 0; i < 6; ++i) w[i] = wrench[i];
  return fill(c->c.compensate({crank_rad[0], crank_rad[1], crank_rad[2]}, w), out);
}

uint32_t stiffscope_compensate_torques(const stiffscope_compensator* c, const double crank_rad[3],
                                       const double torque_nm[3], stiffscope_result* out) {
  if (!c || !crank_rad || !torque_nm || !out) return STIFFSCOPE_INVALID_INPUT;
  const stiffscope::compensation::Vec3 t(torque_nm[0], torque_nm[1], torque_nm[2]);
  return fill(c->c.compensate_torques({crank_rad[0], crank_rad[1], crank_rad[2]}, t), out);
}

void stiffscope_compensator_destroy(stiffscope_compensator* c) { delete c; }

const char* stiffscope_last_error(void) { return g_last_error.c_str(); }

}  // extern "C"
