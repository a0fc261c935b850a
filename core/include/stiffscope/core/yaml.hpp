// core/yaml.hpp - what the file readers share so that every refusal is one sentence naming the file (never a
// library's exception text): loading a YAML file, wording a yaml-cpp or nlohmann exception.
#pragma once
#include <yaml-cpp/yaml.h>

#include <nlohmann/json.hpp>
#include <string>

namespace stiffscope::core {

// Loads a YAML file; throws std::runtime_error, one sentence naming `path`, if it is missing, not a regular file,
// unreadable or not valid YAML (with the line). `what` names the kind of file ("plan file").
YAML::Node load_yaml_file(const std::string& path, const std::string& what);

// The sentence for a yaml-cpp exception raised while the fields were read (a value of the wrong kind: a list or map
// where a scalar belongs, or text where a number belongs).
std::string yaml_value_error(const std::string& path, const YAML::Exception& e);

// The sentence for an nlohmann exception: not valid JSON (with the line), a number out of range, or a value of the
// wrong type. `text` is the document (to find the line).
std::string json_error(const std::string& src, const std::string& text, const nlohmann::json::exception& e);

}  // namespace stiffscope::core
