// analysis/src/effects/registry.cc - the registry of effects (effect.hpp): the shipped effects, one line each, in the
// order the candidate table lists their candidates; then the ones a program adds.
#include <algorithm>
#include <deque>

#include "fields.hpp"

namespace stiffscope::analysis {

void EffectType::check_file(const std::string&, const Effects&) const {}
bool EffectType::device_file_can_hold(const Effects& e) const { return !active(e); }
void EffectType::add_candidates(CandidateTable&) const {}
void EffectType::add_physical(const CaptureContext&, const Effects&, Vec6&) const {}
void EffectType::add_measured(const CaptureContext&, const Effects&, Vec6&) const {}

namespace {

// The effects, and what follows from them: the ones with capture hooks and the candidate table. Both are rebuilt by
// every change of the registry; tables built before a change stay valid (a model built on one keeps its pointer).
struct Registry {
  std::vector<std::shared_ptr<const EffectType>> all;
  size_t shipped = 0;
  std::vector<const EffectType*> hooked;
  std::deque<CandidateTable> tables;
  Registry() {
    using namespace effects;
    all = {joint_stiffness_effect(), modulus_effect(),      compliance_scale_effect(), camera_scale_effect(),
           camera_rotation_effect(), base_translation_effect(), load_tilt_effect(),     clearance_effect(),
           encoder_effect(),         joint_gaps_effect(),   drift_effect(),            joint_slopes_effect(),
           load_offset_effect(),     base_rotation_effect(), friction_effect(),        link_stiffness_effect(),
           gravity_preload_effect(), measurement_noise_effect()};
    shipped = all.size();
    refresh();
  }
  void refresh() {
    hooked.clear();
    for (const auto& t : all)
      if (t->has_capture_hooks()) hooked.push_back(t.get());
    CandidateTable table;
    for (const auto& t : all) t->add_candidates(table);
    tables.push_back(std::move(table));
  }
};

Registry& registry() {
  static Registry r;
  return r;
}

}  // namespace

const std::vector<std::shared_ptr<const EffectType>>& effect_registry() { return registry().all; }

const std::vector<const EffectType*>& effects_with_capture_hooks() { return registry().hooked; }

const CandidateTable& registered_candidates() { return registry().tables.back(); }

void register_effect(std::shared_ptr<const EffectType> t) {
  if (!t) throw std::invalid_argument("register_effect: no effect given");
  Registry& r = registry();
  for (const auto& x : r.all) {
    if (x->name() == t->name()) throw std::invalid_argument("register_effect: an effect named '" + t->name() + "' is already registered");
    const auto keys = x->yaml_keys();
    for (const std::string& k : t->yaml_keys())
      if (std::find(keys.begin(), keys.end(), k) != keys.end())
        throw std::invalid_argument("register_effect: the effects-file field '" + k + "' of '" + t->name() + "' is already read by '" +
                                    x->name() + "'");
  }
  r.all.push_back(std::move(t));
  r.refresh();
}

void unregister_effect(const std::string& name) {
  Registry& r = registry();
  for (size_t i = r.shipped; i < r.all.size(); ++i)
    if (r.all[i]->name() == name) {
      r.all.erase(r.all.begin() + static_cast<std::ptrdiff_t>(i));
      r.refresh();
      return;
    }
}

const EffectType* effect_for_key(const std::string& key) {
  for (const auto& t : effect_registry())
    for (const std::string& k : t->yaml_keys())
      if (k == key) return t.get();
  return nullptr;
}

bool device_file_can_hold(const Effects& e) {
  for (const auto& t : effect_registry())
    if (t->active(e) && !t->device_file_can_hold(e)) return false;
  return true;
}

ScopedEffect::ScopedEffect(std::shared_ptr<const EffectType> t) : name_(t ? t->name() : "") { register_effect(std::move(t)); }
ScopedEffect::~ScopedEffect() { unregister_effect(name_); }

}  // namespace stiffscope::analysis
