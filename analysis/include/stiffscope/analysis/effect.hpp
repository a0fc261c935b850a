// analysis/effect.hpp - the registry of effects: every effect the twin can carry and the diagnosis can attribute is one
// source file (analysis/src/effects/) that declares its effects-file keys with their parser and range checks, whether
// a device file can hold it (`diagnose --device-out`), the candidates it offers the diagnosis and, for an effect whose
// physics is a motion of the platform or an error of the cameras, that physics. The shipped effects are listed once,
// in analysis/src/effects/registry.cc; a program (a test) adds its own with register_effect before it uses them.
//
// State: a shipped effect keeps its state in its own fields of Effects (twin.hpp), whose physics stages
// (device_compliance6, with_base_spring, friction_forces, node_response, twin_wrist_motion_from_compliance) read them;
// an added effect keeps its numbers in Effects::extra under its name and adds its physics through the capture hooks.
#pragma once
#include <yaml-cpp/yaml.h>

#include <memory>
#include <string>
#include <vector>

#include "stiffscope/analysis/twin.hpp"

namespace stiffscope::analysis {

class CandidateTable;

// What a capture hook sees of one capture: the believed node, the nominal and the true (tilted) load, the time since
// the node's reference capture and the 6x6 compliance at W_r the twin used.
struct CaptureContext {
  Vec3 node_m = Vec3::Zero();
  Vec3 nominal_load_n = Vec3::Zero();
  Vec3 load_n = Vec3::Zero();
  double seconds_since_reference = 0;
  const Mat6* c_wrist = nullptr;
};

class EffectType {
 public:
  virtual ~EffectType() = default;
  // Its name ("camera_scale"): the key of its state in Effects::extra for an added effect, and how messages name it.
  virtual std::string name() const = 0;
  // The effects-file fields it reads (analysis/EFFECTS.md), each unique across the registry.
  virtual std::vector<std::string> yaml_keys() const = 0;
  // Reads field `key` of an effects file into e; refuses a value out of range with one sentence naming `path` and the
  // field (std::runtime_error). yaml-cpp's own exceptions are worded by load_effects.
  virtual void parse(const std::string& key, const YAML::Node& value, const std::string& path, Effects& e) const = 0;
  // Checks across its fields once the whole file is read (default: none).
  virtual void check_file(const std::string& path, const Effects& e) const;
  // Whether e carries this effect (differs from "no effect").
  virtual bool active(const Effects& e) const = 0;
  // Whether a device file can hold this effect as e carries it (default: only when it is not active).
  virtual bool device_file_can_hold(const Effects& e) const;
  // Adds the candidates it offers the diagnosis to t, in the order the table lists them (default: none).
  virtual void add_candidates(CandidateTable& t) const;
  // The capture hooks (defaults: nothing): a twist added to the platform's physical motion, and a change of what the
  // cameras report (the measured twist, after the shipped camera effects). Called only when active(e).
  virtual void add_physical(const CaptureContext& c, const Effects& e, Vec6& twist) const;
  virtual void add_measured(const CaptureContext& c, const Effects& e, Vec6& measured) const;
  // True for an effect that overrides a capture hook (so that only those are called per capture).
  virtual bool has_capture_hooks() const { return false; }
};

// The registry in order: the shipped effects, then the added ones in the order they were added.
const std::vector<std::shared_ptr<const EffectType>>& effect_registry();
// Adds an effect; throws std::invalid_argument if its name or one of its keys is already registered. Not thread-safe
// against a diagnosis running at the same time: register before use. candidate_library() is rebuilt (tables handed
// out before stay valid).
void register_effect(std::shared_ptr<const EffectType> t);
// Removes an added effect by name (a test's scope); shipped effects cannot be removed.
void unregister_effect(const std::string& name);
// The effect whose effects-file keys hold `key`, or nullptr.
const EffectType* effect_for_key(const std::string& key);
// Whether a device file can hold every effect e carries (diagnose --device-out).
bool device_file_can_hold(const Effects& e);
// The registered effects that override a capture hook, in registry order.
const std::vector<const EffectType*>& effects_with_capture_hooks();
// The candidates of every registered effect, in registry order (candidate_library() returns it).
const CandidateTable& registered_candidates();

// Registers an effect for the lifetime of the object (a test's effect).
class ScopedEffect {
 public:
  explicit ScopedEffect(std::shared_ptr<const EffectType> t);
  ~ScopedEffect();
  ScopedEffect(const ScopedEffect&) = delete;
  ScopedEffect& operator=(const ScopedEffect&) = delete;

 private:
  std::string name_;
};

}  // namespace stiffscope::analysis
