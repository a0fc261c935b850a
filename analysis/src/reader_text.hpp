// analysis/src/reader_text.hpp - private: what the file readers share so that every refusal is one sentence naming the
// file (never a library's exception text): loading a YAML file, wording a yaml-cpp or nlohmann exception, and showing a
// value of the file in a message.
#pragma once
#include <yaml-cpp/yaml.h>

#include <filesystem>
#include <nlohmann/json.hpp>
#include <stdexcept>
#include <string>

namespace stiffscope::analysis::detail {

// A value from a file, quoted for a message: at most `max` characters, control and non-ASCII bytes shown as '?'.
inline std::string shown(const std::string& s, size_t max = 40) {
  std::string o = "'";
  for (size_t i = 0; i < s.size() && i < max; ++i) {
    const unsigned char c = static_cast<unsigned char>(s[i]);
    o += (c < 0x20 || c >= 0x7f) ? '?' : static_cast<char>(c);
  }
  return o + (s.size() > max ? "...'" : "'");
}

// Loads a YAML file; throws one sentence naming `path` if it is missing, not a regular file, unreadable, not valid
// YAML (with the line) or nested too deeply. `what` names the kind of file ("plan file").
inline YAML::Node load_yaml_file(const std::string& path, const std::string& what) {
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

// The sentence for a yaml-cpp exception raised while the fields were read (a value of the wrong kind: a list or map
// where a scalar belongs, or text where a number belongs).
inline std::string yaml_value_error(const std::string& path, const YAML::Exception& e) {
  return path + ": a value " + (e.mark.is_null() ? std::string("in the file") : "at line " + std::to_string(e.mark.line + 1)) +
         " is not of the kind its field needs";
}

// The sentence for an nlohmann exception: not valid JSON (with the line), a number out of range, or a value of the
// wrong type.
inline std::string json_error(const std::string& src, const std::string& text, const nlohmann::json::exception& e) {
  if (const auto* p = dynamic_cast<const nlohmann::json::parse_error*>(&e)) {
    const size_t at = std::min<size_t>(p->byte ? p->byte - 1 : 0, text.size());
    size_t line = 1;
    for (size_t i = 0; i < at; ++i) line += text[i] == '\n';
    return src + ": is not valid JSON (line " + std::to_string(line) + ")";
  }
  if (e.id == 406) return src + ": is not valid JSON (a number is out of range)";
  return src + ": a field holds a JSON value of the wrong type";
}

}  // namespace stiffscope::analysis::detail
