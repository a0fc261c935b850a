// Calibration target specs (string or YAML), point ids, the printed layout (for rendering).
#include "stiffscope/calibration/targets.hpp"

#include <yaml-cpp/yaml.h>

#include <cmath>
#include <regex>
#include <set>
#include <sstream>
#include <stdexcept>

#include "stiffscope/core/text.hpp"

namespace stiffscope::calibration {
namespace {

constexpr int kIdHalf = 1 << 10;  // lattice indices -1024 < i, j < 1024

std::string mm_text(double m) { return core::general(m * 1e3) + "mm"; }

[[noreturn]] void fail(const std::string& where, const std::string& what) {
  throw std::invalid_argument(where + ": " + what + ".");
}

double yaml_number(const YAML::Node& n, const std::string& key, const std::string& where) {
  if (!n[key]) fail(where, key + " is missing");
  double v = 0;
  try {
    v = n[key].as<double>();
  } catch (const YAML::Exception&) {
    fail(where, key + " is not a number");
  }
  if (!std::isfinite(v)) fail(where, key + " is not finite");
  return v;
}

Eigen::Vector2i yaml_pair(const YAML::Node& n, const std::string& where) {
  if (!n || !n.IsSequence() || n.size() != 2) fail(where, "must be two whole numbers [column, row]");
  Eigen::Vector2i out;
  for (int k = 0; k < 2; ++k) {
    double v = 0;
    try {
      v = n[k].as<double>();
    } catch (const YAML::Exception&) {
      fail(where, "must be two whole numbers [column, row]");
    }
    if (v != std::floor(v) || std::abs(v) > 1000) fail(where, "must be two whole numbers [column, row]");
    out[k] = static_cast<int>(v);
  }
  return out;
}

TargetSpec spec_from_yaml(const std::filesystem::path& path) {
  const std::string where = "target file " + path.string();
  YAML::Node root;
  try {
    root = YAML::LoadFile(path.string());
  } catch (const YAML::BadFile&) {
    throw std::invalid_argument("cannot read " + where + ".");
  } catch (const YAML::Exception& e) {
    throw std::invalid_argument(where + " is not valid YAML (line " + std::to_string(e.mark.line + 1) + ").");
  }
  if (!root.IsMap()) fail(where, "must be a YAML map with a kind (chessboard or dots)");
  static const std::set<std::string> known = {"kind",       "inner_corners",   "dots",    "square_mm", "pitch_mm",
                                              "donut",      "dot_diameter_mm", "hole_diameter_mm", "markers", "name"};
  for (const auto& kv : root) {
    const std::string k = kv.first.as<std::string>();
    if (!known.count(k)) {
      if (k.size() > 2 && (k.ends_with("_m") || k.ends_with("_cm") || k.ends_with("_in")))
        fail(where, "field " + k + " has a unit this file does not take (lengths are in mm)");
      fail(where, "field " + k + " is not known");
    }
  }
  TargetSpec s;
  s.source = path.string();
  const std::string kind = root["kind"] ? root["kind"].as<std::string>() : "";
  const std::string grid_key = kind == "chessboard" ? "inner_corners" : "dots";
  if (kind == "chessboard") {
    s.kind = TargetSpec::Kind::Chessboard;
    s.pitch_m = yaml_number(root, "square_mm", where) * 1e-3;
  } else if (kind == "dots") {
    s.kind = TargetSpec::Kind::Dots;
    s.pitch_m = yaml_number(root, "pitch_mm", where) * 1e-3;
    if (root["donut"]) {
      try {
        s.donut = root["donut"].as<bool>();
      } catch (const YAML::Exception&) {
        fail(where, "donut must be true or false");
      }
    }
    if (root["dot_diameter_mm"]) s.dot_diameter_m = yaml_number(root, "dot_diameter_mm", where) * 1e-3;
    if (root["hole_diameter_mm"]) s.hole_diameter_m = yaml_number(root, "hole_diameter_mm", where) * 1e-3;
    if (const YAML::Node m = root["markers"]) {
      if (!m.IsMap()) fail(where, "markers must be a map {corner, x_end, y_end}");
      MarkerLayout L;
      L.corner = yaml_pair(m["corner"], where + ": markers.corner");
      L.x_end = yaml_pair(m["x_end"], where + ": markers.x_end");
      L.y_end = yaml_pair(m["y_end"], where + ": markers.y_end");
      s.markers = L;
    }
  } else {
    fail(where, "kind must be chessboard or dots");
  }
  const Eigen::Vector2i g = yaml_pair(root[grid_key], where + ": " + grid_key);
  s.cols = g.x(), s.rows = g.y();
  const std::string why = s.check();
  if (!why.empty()) fail(where, why);
  return s;
}

}  // namespace

int point_id(int i, int j) { return (j + kIdHalf) * (2 * kIdHalf) + (i + kIdHalf); }
Eigen::Vector2i point_index(int id) { return {id % (2 * kIdHalf) - kIdHalf, id / (2 * kIdHalf) - kIdHalf}; }
std::string point_label(int id) {
  const Eigen::Vector2i ij = point_index(id);
  return "(" + std::to_string(ij.x()) + "," + std::to_string(ij.y()) + ")";
}

std::string TargetSpec::check() const {
  const std::string grid = kind == Kind::Chessboard ? "inner corners" : "dots";
  if (cols < 2 || rows < 2 || cols > 500 || rows > 500) return "the grid must have 2 to 500 " + grid + " each way";
  if (!(pitch_m > 0) || !std::isfinite(pitch_m)) return "the square size or pitch must be a positive length";
  if (pitch_m > 0.5) return "a pitch over 500 mm is not a calibration target (the unit must be mm)";
  if (pitch_m < 1e-5) return "a pitch under 0.01 mm is not a calibration target (the unit must be mm)";
  if (kind == Kind::Chessboard) {
    if ((cols + rows) % 2 == 0)
      return "a chessboard of " + std::to_string(cols) + "x" + std::to_string(rows) +
             " inner corners looks the same turned by 180 degrees; use one with an odd and an even count (for example 9x6)";
    return "";
  }
  if (dot_diameter_m < 0 || dot_diameter_m >= pitch_m) return "dot_diameter_mm must be positive and less than the pitch";
  if (hole_diameter_m < 0 || (dot_diameter_m > 0 && hole_diameter_m >= dot_diameter_m))
    return "hole_diameter_mm must be positive and less than the dot diameter";
  if (markers) {
    if (!donut) return "markers are given but donut is false";
    const MarkerLayout& L = *markers;
    for (const Eigen::Vector2i& p : {L.corner, L.x_end, L.y_end})
      if (p.x() < 0 || p.y() < 0 || p.x() >= cols || p.y() >= rows) return "a marker lies outside the grid";
    const Eigen::Vector2i a = L.x_end - L.corner, b = L.y_end - L.corner;
    const bool straight = (a.x() == 0) != (a.y() == 0) && (b.x() == 0) != (b.y() == 0) && a.dot(b) == 0;
    if (!straight) return "the markers must form an L along the grid's rows and columns";
    if (a.cwiseAbs().sum() <= b.cwiseAbs().sum()) return "the x arm (corner to x_end) must be longer than the y arm";
  }
  return "";
}

std::string TargetSpec::to_string() const {
  std::string s = (kind == Kind::Chessboard ? "chessboard:" : "dots:") + std::to_string(cols) + "x" +
                  std::to_string(rows) + ":" + mm_text(pitch_m);
  if (kind == Kind::Dots && donut) s += ":donut";
  return s;
}

TargetSpec parse_target_spec(const std::string& text) {
  if (text.empty()) throw std::invalid_argument("the target spec is empty (chessboard:COLSxROWS:SIZEmm or dots:COLSxROWS:PITCHmm[:donut] or a YAML file).");
  const bool looks_like_spec = text.starts_with("chessboard:") || text.starts_with("dots:");
  if (!looks_like_spec) {
    std::error_code ec;
    if (std::filesystem::is_regular_file(text, ec)) return spec_from_yaml(text);
    throw std::invalid_argument("target '" + text + "' is neither a spec (chessboard:COLSxROWS:SIZEmm, dots:COLSxROWS:PITCHmm[:donut]) nor a readable file.");
  }
  static const std::regex re(R"(^(chessboard|dots):([0-9]+)x([0-9]+):([0-9]*\.?[0-9]+)([a-z]*)(:donut)?$)");
  std::smatch m;
  if (!std::regex_match(text, m, re))
    throw std::invalid_argument("target spec '" + text + "' is not of the form chessboard:COLSxROWS:SIZEmm or dots:COLSxROWS:PITCHmm[:donut].");
  TargetSpec s;
  s.source = text;
  s.kind = m[1] == "chessboard" ? TargetSpec::Kind::Chessboard : TargetSpec::Kind::Dots;
  if (m[2].length() > 4 || m[3].length() > 4) throw std::invalid_argument("target spec '" + text + "': the grid is too large.");
  s.cols = std::stoi(m[2]), s.rows = std::stoi(m[3]);
  if (m[5] != "mm")
    throw std::invalid_argument("target spec '" + text + "': the " + std::string(s.kind == TargetSpec::Kind::Chessboard ? "square size" : "pitch") +
                                " must be in mm (for example 25mm), not '" + m[5].str() + "'.");
  s.pitch_m = std::stod(m[4]) * 1e-3;
  s.donut = m[6].matched;
  if (s.donut && s.kind == TargetSpec::Kind::Chessboard)
    throw std::invalid_argument("target spec '" + text + "': donut markers belong to dot grids.");
  const std::string why = s.check();
  if (!why.empty()) throw std::invalid_argument("target spec '" + text + "': " + why + ".");
  return s;
}

void DetectOptions::check() const {
  auto fail = [](const std::string& why) { throw std::invalid_argument("calibration options: " + why + "."); };
  if (!(full_scale >= 0) || !std::isfinite(full_scale)) fail("full_scale must be 0 (from the image) or positive");
  if (min_points < 4) fail("min_points must be at least 4");
  if (!(min_dot_diameter_px >= 3)) fail("min_dot_diameter_px must be at least 3");
}

Eigen::Vector3d CalibrationTarget::nominal_point_m(int id) const {
  const Eigen::Vector2i ij = point_index(id);
  return {ij.x() * spec_.pitch_m, ij.y() * spec_.pitch_m, 0.0};
}

std::string CalibrationTarget::describe() const {
  const std::string g = std::to_string(spec_.cols) + "x" + std::to_string(spec_.rows);
  if (spec_.kind == TargetSpec::Kind::Chessboard) return "a chessboard of " + g + " inner corners";
  return std::string(spec_.donut ? "a donut-marked grid of " : "a grid of ") + g + " dots";
}

PrintedLayout printed_layout(const TargetSpec& s) {
  const std::string why = s.check();
  if (!why.empty()) throw std::invalid_argument("printed_layout: " + why + ".");
  PrintedLayout out;
  const double p = s.pitch_m;
  if (s.kind == TargetSpec::Kind::Chessboard) {
    // (cols + 1) x (rows + 1) squares around the inner corners; the square between corners (0,0) and (1,1) is dark.
    for (int r = -1; r < s.rows; ++r)
      for (int c = -1; c < s.cols; ++c)
        if (((c + r) % 2 + 2) % 2 == 0) out.squares.push_back({Eigen::Vector2d(c * p, r * p), Eigen::Vector2d((c + 1) * p, (r + 1) * p)});
    return out;
  }
  const double d = s.dot_diameter_m > 0 ? s.dot_diameter_m : 0.5 * p;
  const double hole = s.hole_diameter_m > 0 ? s.hole_diameter_m : 0.4 * d;
  if (s.donut && !s.markers) throw std::invalid_argument("printed_layout: a donut grid needs its marker layout to be drawn.");
  // Grid (c, r) -> L frame (i, j): origin at the corner marker, x along the longer arm.
  Eigen::Vector2i ex(1, 0), ey(0, 1), origin(0, 0);
  if (s.markers) {
    const MarkerLayout& L = *s.markers;
    origin = L.corner;
    const Eigen::Vector2i a = L.x_end - L.corner, b = L.y_end - L.corner;
    ex = Eigen::Vector2i(a.x() > 0 ? 1 : a.x() < 0 ? -1 : 0, a.y() > 0 ? 1 : a.y() < 0 ? -1 : 0);
    ey = Eigen::Vector2i(b.x() > 0 ? 1 : b.x() < 0 ? -1 : 0, b.y() > 0 ? 1 : b.y() < 0 ? -1 : 0);
  }
  for (int r = 0; r < s.rows; ++r)
    for (int c = 0; c < s.cols; ++c) {
      const Eigen::Vector2i g = Eigen::Vector2i(c, r) - origin;
      const int i = g.dot(ex), j = g.dot(ey);
      bool marker = false;
      if (s.markers) {
        const Eigen::Vector2i cr(c, r);
        marker = cr == s.markers->corner || cr == s.markers->x_end || cr == s.markers->y_end;
      }
      out.discs.push_back({Eigen::Vector2d(i * p, j * p), d, marker ? hole : 0.0});
      out.disc_ids.push_back(marker ? -1 : point_id(i, j));
    }
  return out;
}

}  // namespace stiffscope::calibration
