// apps/options.hpp - option handling shared by the subcommands (model names, device files).
#pragma once
#include <stdexcept>
#include <string>

#include "command.hpp"
#include "stiffscope/analysis/device.hpp"
#include "stiffscope/analysis/stiffness.hpp"

namespace stiffscope::app {

// --model: an unknown name is a usage error (exit 2) naming the option.
inline analysis::ModelKind model_option(const std::string& name) {
  try {
    return analysis::parse_model_kind(name);
  } catch (const std::invalid_argument& e) {
    throw CLI::ValidationError("--model", e.what());
  }
}

// --model for the twin and the diagnosis: the full models only. The thesis's reduced VJM sums one joint set over the
// legs, so per-leg and position-dependent joint effects cannot be expressed in it (it is for `predict` comparisons).
inline analysis::ModelKind full_model_option(const std::string& name) {
  const analysis::ModelKind k = model_option(name);
  if (k == analysis::ModelKind::VjmThesis)
    throw CLI::ValidationError("--model", "vjm-thesis is the thesis's reduced model for comparisons in predict; use vjm or sma here");
  return k;
}

// --device: the given file, or config/hiphad.yaml of the sources when empty.
inline analysis::DeviceModel device_option(const std::string& path) {
  return analysis::load_device(path.empty() ? analysis::default_device_path() : path);
}

}  // namespace stiffscope::app
