#include "stiffscope/core/yaml.hpp"

#include <algorithm>
#include <filesystem>
#include <stdexcept>

namespace stiffscope::core {

YAML::Node load_yaml_file(const std::string& path, const std::string& what) {
  std::error_code ec;
  if (!std::filesystem::is_regular_file(path, ec)) throw std::runtime_error(path + ": cannot read the " + what + " (no such file)");
  try {
    return YAML::LoadFile(path);
  } catch (const YAML::BadFile&) {
    throw std::runtime_error(path + ": cannot read the " + what);
  } catch (const YAML::Exception& e) {
    throw std::runtime_error(path + ": the " + what + " is not valid YAML (line " + std::to_string(e.mark.line + 1) + ")");
  }
}

std::string yaml_value_error(const std::string& path, const YAML::Exception& e) {
  return path + ": a value " + (e.mark.is_null() ? std::string("in the file") : "at line " + std::to_string(e.mark.line + 1)) +
         " is not of the kind its field needs";
}

std::string json_error(const std::string& src, const std::string& text, const nlohmann::json::exception& e) {
  if (const auto* p = dynamic_cast<const nlohmann::json::parse_error*>(&e)) {
    const size_t at = std::min<size_t>(p->byte ? p->byte - 1 : 0, text.size());
    size_t line = 1;
    for (size_t i = 0; i < at; ++i) line += text[i] == '\n';
    return src + ": is not valid JSON (line " + std::to_string(line) + ")";
  }
  if (e.id == 406) return src + ": is not valid JSON (a number is out of range)";
  return src + ": a field holds a JSON value of the wrong type";
}

}  // namespace stiffscope::core
