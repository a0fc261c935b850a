#include "stiffscope/vision/rig.hpp"

#include <ceres/autodiff_cost_function.h>
#include <ceres/rotation.h>
#include <yaml-cpp/yaml.h>

#include <Eigen/Dense>
#include <cmath>
#include <fstream>
#include <iomanip>
#include <set>
#include <sstream>
#include <stdexcept>

#ifndef STIFFSCOPE_SOURCE_DIR
#define STIFFSCOPE_SOURCE_DIR "."
#endif

namespace stiffscope::vision {
namespace {

constexpr int kNI = BrownConrady::kNumParams;
const char* kRigFormat = "stiffscope-rig-1";
const char* kPoseNames[6] = {"rx_rad", "ry_rad", "rz_rad", "tx_m", "ty_m", "tz_m"};

// ---- reading -------------------------------------------------------------------------------------------------

// Text from the file (keys, values) shown in a message: control and non-ASCII bytes as '?', cut to `max` characters.
std::string printable(const std::string& s, size_t max) {
  std::string o;
  for (size_t i = 0; i < s.size() && i < max; ++i) {
    const unsigned char c = static_cast<unsigned char>(s[i]);
    o += (c < 0x20 || c >= 0x7f) ? '?' : static_cast<char>(c);
  }
  return s.size() > max ? o + "..." : o;
}

struct Reader {
  std::string file;
  [[noreturn]] void fail(const std::string& field, const std::string& what) const {
    throw std::runtime_error(file + ": " + printable(field, 80) + " " + printable(what, 400) + ".");
  }
  const YAML::Node need(const YAML::Node& n, const std::string& key, const std::string& where) const {
    if (!n.IsMap()) fail(where, "is not a mapping");
    const YAML::Node v = n[key];
    if (!v) fail(where.empty() ? key : where + "." + key, "is missing");
    return v;
  }
  double number(const YAML::Node& v, const std::string& field) const {
    if (!v.IsScalar()) fail(field, "is not a number");
    double x = 0;
    try {
      x = v.as<double>();
    } catch (const YAML::Exception&) {
      fail(field, "is not a number");
    }
    if (!std::isfinite(x)) fail(field, "is not a finite number");
    return x;
  }
  double number(const YAML::Node& n, const std::string& key, const std::string& where) const {
    return number(need(n, key, where), where + "." + key);
  }
  std::string text(const YAML::Node& v, const std::string& field) const {
    if (!v.IsScalar()) fail(field, "is not a text");
    return v.as<std::string>();
  }
  std::vector<double> numbers(const YAML::Node& v, const std::string& field, size_t n) const {
    if (!v.IsSequence() || v.size() != n) fail(field, "must be a list of " + std::to_string(n) + " numbers");
    std::vector<double> out;
    for (size_t i = 0; i < n; ++i) out.push_back(number(v[i], field + "[" + std::to_string(i) + "]"));
    return out;
  }
  Eigen::Vector3d vec3(const YAML::Node& v, const std::string& field) const {
    const auto x = numbers(v, field, 3);
    return {x[0], x[1], x[2]};
  }
  // A unit slip in a key name (translation_m for translation_mm, focal_length_mm for fx_px, ...) is named, not ignored.
  void refuse_keys(const YAML::Node& n, const std::string& where, std::initializer_list<const char*> allowed) const {
    if (!n.IsMap()) fail(where, "is not a mapping");
    for (const auto& kv : n) {
      const std::string k = kv.first.as<std::string>();
      bool ok = false;
      for (const char* a : allowed) ok = ok || k == a;
      if (!ok) {
        std::string list;
        for (const char* a : allowed) list += (list.empty() ? "" : ", ") + std::string(a);
        fail(where.empty() ? k : where + "." + k, "is not a known field (known: " + list + "; units are part of the names)");
      }
    }
  }
  Rigid3 transform(const YAML::Node& n, const std::string& where) const {
    refuse_keys(n, where, {"rotation_vector_rad", "translation_mm"});
    const Eigen::Vector3d rv = vec3(need(n, "rotation_vector_rad", where), where + ".rotation_vector_rad");
    if (rv.norm() > M_PI + 1e-9)
      fail(where + ".rotation_vector_rad", "is longer than pi (a rotation vector in degrees is not accepted)");
    const Eigen::Vector3d t_mm = vec3(need(n, "translation_mm", where), where + ".translation_mm");
    if (t_mm.norm() > 1e5) fail(where + ".translation_mm", "is more than 100 m away (the unit must be mm)");
    return Rigid3::from_rotation_vector(rv, t_mm * 1e-3);
  }
};

bool is_ipv4(const std::string& s) {
  int parts = 0;
  std::istringstream in(s);
  std::string p;
  while (std::getline(in, p, '.')) {
    if (p.empty() || p.size() > 3 || p.find_first_not_of("0123456789") != std::string::npos || std::stoi(p) > 255) return false;
    ++parts;
  }
  return parts == 4 && s.back() != '.';
}

// The `verify:` block: each limit above 0 and below the command line's bound (calibration/verify.hpp's check()).
RigVerifyLimits read_verify_limits(const Reader& r, const YAML::Node& v) {
  r.refuse_keys(v, "verify", {"max_length_error_um", "max_scale_error_ppm", "max_direction_error_mrad", "max_rotation_mrad",
                              "max_ray_residual_px", "max_artefact_error_um"});
  RigVerifyLimits l;
  auto get = [&](const char* key, double max, std::optional<double>& out) {
    if (!v[key]) return;
    const double x = r.number(v[key], std::string("verify.") + key);
    if (!(x > 0 && x < max)) r.fail(std::string("verify.") + key, "must be above 0 and below " + std::to_string(static_cast<long>(max)));
    out = x;
  };
  get("max_length_error_um", 10000, l.max_length_error_um);
  get("max_scale_error_ppm", 100000, l.max_scale_error_ppm);
  get("max_direction_error_mrad", 100, l.max_direction_error_mrad);
  get("max_rotation_mrad", 100, l.max_rotation_mrad);
  get("max_ray_residual_px", 100, l.max_ray_residual_px);
  get("max_artefact_error_um", 10000, l.max_artefact_error_um);
  return l;
}

RigCamera read_camera(const Reader& r, const YAML::Node& n, int i) {
  const std::string w = "cameras[" + std::to_string(i) + "]";
  r.refuse_keys(n, w, {"name", "connection", "image_size_px", "pixel_pitch_um", "intrinsics", "distortion", "cam_from_rig"});
  RigCamera c;
  c.name = r.text(r.need(n, "name", w), w + ".name");
  if (c.name.empty() || c.name.find_first_of(" .,\t") != std::string::npos)
    r.fail(w + ".name", "must be a word without spaces, dots or commas");
  const std::string cw = "camera '" + c.name + "'";
  const YAML::Node con = r.need(n, "connection", w);
  r.refuse_keys(con, w + ".connection", {"kind", "ip", "serial"});
  const std::string kind = r.text(r.need(con, "kind", w + ".connection"), w + ".connection.kind");
  if (kind == "sim") {
    c.connection.kind = CameraConnection::Kind::Simulated;
  } else if (kind == "gige") {
    c.connection.kind = CameraConnection::Kind::GigE;
    if (con["ip"]) c.connection.ip = r.text(con["ip"], w + ".connection.ip");
    if (con["serial"]) c.connection.serial = r.text(con["serial"], w + ".connection.serial");
    if (c.connection.ip.empty() && c.connection.serial.empty())
      r.fail(w + ".connection", "of a gige camera needs its ip or its serial");
    if (!c.connection.ip.empty() && !is_ipv4(c.connection.ip))
      r.fail(w + ".connection.ip", "is not an IPv4 address (four numbers 0-255 joined by dots)");
  } else {
    r.fail(w + ".connection.kind", "must be sim or gige");
  }
  const auto size = r.numbers(r.need(n, "image_size_px", w), w + ".image_size_px", 2);
  for (double s : size)
    if (s != std::floor(s) || s < 1 || s > 100000) r.fail(w + ".image_size_px", "must be two whole numbers from 1 to 100000");
  c.model.width_px = static_cast<int>(size[0]), c.model.height_px = static_cast<int>(size[1]);
  if (n["pixel_pitch_um"]) {
    const double p = r.number(n["pixel_pitch_um"], w + ".pixel_pitch_um");
    if (!(p > 0.5 && p < 100)) r.fail(w + ".pixel_pitch_um", "must be a pixel pitch in micrometres (0.5 to 100)");
    c.model.pixel_pitch_m = p * 1e-6;
  }
  const YAML::Node in = r.need(n, "intrinsics", w);
  r.refuse_keys(in, w + ".intrinsics", {"fx_px", "fy_px", "cx_px", "cy_px"});
  for (int k = 0; k < 4; ++k) c.model.params[k] = r.number(in, BrownConrady::kNames[k], w + ".intrinsics");
  const YAML::Node d = r.need(n, "distortion", w);
  r.refuse_keys(d, w + ".distortion", {"k1", "k2", "p1", "p2", "k3"});
  for (int k = 4; k < kNI; ++k) c.model.params[k] = r.number(d, BrownConrady::kNames[k], w + ".distortion");
  const std::string why = c.model.check();
  if (!why.empty()) r.fail(w, "(" + cw + "): " + why);
  c.cam_from_rig = r.transform(r.need(n, "cam_from_rig", w), w + ".cam_from_rig");
  return c;
}

// Units of the covariance as the file writes it: translations in mm (the names say tx_mm), the rest SI.
double file_unit(const std::string& name) { return name.size() > 3 && name.substr(name.size() - 3) == "_mm" ? 1e-3 : 1.0; }

std::string file_name(const std::string& si_name) {
  const std::string tail = si_name.size() > 2 ? si_name.substr(si_name.size() - 2) : "";
  if (tail == "_m") return si_name + "m";  // tx_m -> tx_mm
  return si_name;
}

}  // namespace

// ---- StereoRig ---------------------------------------------------------------------------------------------

int StereoRig::parameter_count() const {
  const int n = static_cast<int>(cameras.size());
  return n * kNI + std::max(0, n - 1) * 6;
}

int StereoRig::pose_offset(int camera) const {
  if (camera <= 0) return -1;
  return static_cast<int>(cameras.size()) * kNI + (camera - 1) * 6;
}

std::vector<std::string> StereoRig::parameter_names() const {
  std::vector<std::string> out;
  for (const auto& c : cameras)
    for (const char* k : BrownConrady::kNames) out.push_back(c.name + "." + k);
  for (size_t i = 1; i < cameras.size(); ++i)
    for (const char* k : kPoseNames) out.push_back(cameras[i].name + "." + k);
  return out;
}

Eigen::VectorXd StereoRig::parameter_vector() const {
  Eigen::VectorXd v(parameter_count());
  for (size_t i = 0; i < cameras.size(); ++i) {
    for (int k = 0; k < kNI; ++k) v[intrinsics_offset(static_cast<int>(i)) + k] = cameras[i].model.params[k];
    if (i > 0) v.segment<6>(pose_offset(static_cast<int>(i))) = cameras[i].cam_from_rig.to_vector();
  }
  return v;
}

void StereoRig::set_parameter_vector(const Eigen::VectorXd& v) {
  if (v.size() != parameter_count()) throw std::invalid_argument("set_parameter_vector: wrong size.");
  for (size_t i = 0; i < cameras.size(); ++i) {
    for (int k = 0; k < kNI; ++k) cameras[i].model.params[k] = v[intrinsics_offset(static_cast<int>(i)) + k];
    if (i > 0) cameras[i].cam_from_rig = Rigid3::from_vector(v.segment<6>(pose_offset(static_cast<int>(i))));
  }
}

int StereoRig::camera_index(const std::string& n) const {
  for (size_t i = 0; i < cameras.size(); ++i)
    if (cameras[i].name == n) return static_cast<int>(i);
  return -1;
}

std::vector<std::string> StereoRig::camera_names() const {
  std::vector<std::string> out;
  for (const RigCamera& c : cameras) out.push_back(c.name);
  return out;
}

std::string StereoRig::check() const {
  if (cameras.empty()) return "a rig needs at least one camera";
  std::set<std::string> names, addresses;
  for (size_t i = 0; i < cameras.size(); ++i) {
    const auto& c = cameras[i];
    const std::string w = "camera '" + c.name + "'";
    if (!names.insert(c.name).second) return "two cameras are named '" + c.name + "'";
    const std::string why = c.model.check();
    if (!why.empty()) return w + ": " + why;
    if (c.connection.kind == CameraConnection::Kind::GigE) {
      if (!c.connection.ip.empty() && !addresses.insert("ip " + c.connection.ip).second)
        return w + " has the same ip (" + c.connection.ip + ") as another camera";
      if (!c.connection.serial.empty() && !addresses.insert("serial " + c.connection.serial).second)
        return w + " has the same serial (" + c.connection.serial + ") as another camera";
    }
    if (!c.cam_from_rig.R.allFinite() || !c.cam_from_rig.t_m.allFinite()) return w + ": cam_from_rig is not finite";
    if (i == 0 && (!c.cam_from_rig.R.isIdentity(1e-12) || c.cam_from_rig.t_m.norm() > 1e-12))
      return w + ": the first camera defines the rig frame, so its cam_from_rig must be the identity";
  }
  if (covariance.size() != 0) {
    const int n = parameter_count();
    if (covariance.rows() != n || covariance.cols() != n)
      return "the covariance must be " + std::to_string(n) + " x " + std::to_string(n) + " (one row per calibrated parameter)";
    if (!covariance.allFinite()) return "the covariance is not finite";
    if ((covariance - covariance.transpose()).cwiseAbs().maxCoeff() > 1e-9 * (covariance.cwiseAbs().maxCoeff() + 1e-300))
      return "the covariance is not symmetric";
    Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> es(covariance);
    if (es.eigenvalues().minCoeff() < -1e-9 * std::max(1e-300, es.eigenvalues().maxCoeff()))
      return "the covariance is not positive semi-definite";
  }
  return "";
}

// ---- the rig file ----------------------------------------------------------------------------------------

StereoRig parse_rig(const std::string& text, const std::string& source) {
  const Reader r{source};
  YAML::Node root;
  try {
    root = YAML::Load(text);
  } catch (const YAML::Exception& e) {
    throw std::runtime_error(source + ": not valid YAML (line " + std::to_string(e.mark.line + 1) + ").");
  }
  if (!root.IsMap()) throw std::runtime_error(source + ": the rig file is not a YAML mapping.");
  r.refuse_keys(root, "", {"format", "name", "cameras", "covariance", "device", "plate", "verify"});
  const std::string format = r.text(r.need(root, "format", ""), "format");
  if (format != kRigFormat)
    r.fail("format", "is '" + format + "', and this version of stiffscope reads " + std::string(kRigFormat));
  StereoRig rig;
  rig.source = source;
  if (root["name"]) rig.name = r.text(root["name"], "name");
  const YAML::Node cams = r.need(root, "cameras", "");
  if (!cams.IsSequence() || cams.size() < 1 || cams.size() > 8) r.fail("cameras", "must be a list of 1 to 8 cameras");
  for (size_t i = 0; i < cams.size(); ++i) rig.cameras.push_back(read_camera(r, cams[i], static_cast<int>(i)));
  if (const YAML::Node cov = root["covariance"]) {
    r.refuse_keys(cov, "covariance", {"parameters", "matrix"});
    const YAML::Node p = r.need(cov, "parameters", "covariance");
    const std::vector<std::string> expect = rig.parameter_names();
    if (!p.IsSequence() || p.size() != expect.size())
      r.fail("covariance.parameters", "must list the " + std::to_string(expect.size()) + " calibrated parameters");
    std::vector<double> unit;
    for (size_t i = 0; i < expect.size(); ++i) {
      const std::string name = r.text(p[i], "covariance.parameters[" + std::to_string(i) + "]");
      if (name != file_name(expect[i]))
        r.fail("covariance.parameters[" + std::to_string(i) + "]", "is '" + name + "' where '" + file_name(expect[i]) + "' is expected");
      unit.push_back(file_unit(name));
    }
    const YAML::Node m = r.need(cov, "matrix", "covariance");
    const size_t n = expect.size();
    if (!m.IsSequence() || m.size() != n) r.fail("covariance.matrix", "must have " + std::to_string(n) + " rows");
    rig.covariance.resize(static_cast<int>(n), static_cast<int>(n));
    for (size_t i = 0; i < n; ++i) {
      const auto row = r.numbers(m[i], "covariance.matrix[" + std::to_string(i) + "]", n);
      for (size_t j = 0; j < n; ++j) rig.covariance(static_cast<int>(i), static_cast<int>(j)) = row[j] * unit[i] * unit[j];
    }
  }
  if (const YAML::Node d = root["device"]) {
    r.refuse_keys(d, "device", {"device_from_rig", "measured_axes_in_rig", "fit_rms_mm", "covariance"});
    DeviceAxes a;
    a.device_from_rig = r.transform(r.need(d, "device_from_rig", "device"), "device.device_from_rig");
    a.measured_axes_in_rig = a.device_from_rig.R.transpose();
    if (const YAML::Node ax = d["measured_axes_in_rig"]) {
      if (!ax.IsSequence() || ax.size() != 3) r.fail("device.measured_axes_in_rig", "must be three unit vectors (u1, u2, u3)");
      for (int k = 0; k < 3; ++k) {
        const Eigen::Vector3d u = r.vec3(ax[k], "device.measured_axes_in_rig[" + std::to_string(k) + "]");
        if (std::abs(u.norm() - 1) > 1e-6) r.fail("device.measured_axes_in_rig[" + std::to_string(k) + "]", "is not a unit vector");
        a.measured_axes_in_rig.col(k) = u;
      }
    }
    if (d["fit_rms_mm"]) {
      a.fit_rms_m = r.number(d["fit_rms_mm"], "device.fit_rms_mm") * 1e-3;
      if (a.fit_rms_m < 0) r.fail("device.fit_rms_mm", "must not be negative");
    }
    if (const YAML::Node c = d["covariance"]) {  // over rx ry rz (rad), tx ty tz (mm)
      if (!c.IsSequence() || c.size() != 6) r.fail("device.covariance", "must have 6 rows (rx ry rz in rad, tx ty tz in mm)");
      for (int i = 0; i < 6; ++i) {
        const auto row = r.numbers(c[i], "device.covariance[" + std::to_string(i) + "]", 6);
        for (int j = 0; j < 6; ++j) a.covariance(i, j) = row[j] * (i >= 3 ? 1e-3 : 1) * (j >= 3 ? 1e-3 : 1);
      }
    }
    rig.device = a;
  }
  if (const YAML::Node p = root["plate"]) {
    r.refuse_keys(p, "plate", {"wrist_from_plate_mm", "device_from_plate_rotation_vector_rad", "note"});
    PlateMount m;
    m.wrist_from_plate_m = r.vec3(r.need(p, "wrist_from_plate_mm", "plate"), "plate.wrist_from_plate_mm") * 1e-3;
    if (m.wrist_from_plate_m.norm() > 1.0) r.fail("plate.wrist_from_plate_mm", "is more than 1 m (the unit must be mm)");
    if (p["device_from_plate_rotation_vector_rad"]) {
      const Eigen::Vector3d rv = r.vec3(p["device_from_plate_rotation_vector_rad"], "plate.device_from_plate_rotation_vector_rad");
      if (rv.norm() > M_PI + 1e-9) r.fail("plate.device_from_plate_rotation_vector_rad", "is longer than pi (degrees are not accepted)");
      m.device_from_plate_R = rotation_from_vector(rv);
    }
    if (p["note"]) m.note = r.text(p["note"], "plate.note");
    rig.plate = m;
  }
  if (const YAML::Node v = root["verify"]) rig.verify_limits = read_verify_limits(r, v);
  const std::string why = rig.check();
  if (!why.empty()) throw std::runtime_error(source + ": " + why + ".");
  return rig;
}

StereoRig load_rig(const std::filesystem::path& path) {
  std::error_code ec;
  if (!std::filesystem::exists(path, ec)) throw std::runtime_error(path.string() + ": no such rig file.");
  if (std::filesystem::is_directory(path, ec)) throw std::runtime_error(path.string() + ": is a folder, not a rig file.");
  std::ifstream in(path, std::ios::binary);
  if (!in) throw std::runtime_error(path.string() + ": the rig file cannot be read.");
  std::ostringstream ss;
  ss << in.rdbuf();
  return parse_rig(ss.str(), path.string());
}

std::filesystem::path default_sim_rig_path() { return std::filesystem::path(STIFFSCOPE_SOURCE_DIR) / "config" / "rig_sim.yaml"; }
StereoRig load_default_sim_rig() { return load_rig(default_sim_rig_path()); }

// A string as a YAML scalar, quoted where YAML needs it (": ", "#", a leading "-", ...).
static std::string yaml_scalar(const std::string& text) {
  YAML::Emitter e;
  e << text;
  return e.c_str();
}

std::string rig_to_yaml(const StereoRig& rig) {
  const std::string why = rig.check();
  if (!why.empty()) throw std::invalid_argument("rig_to_yaml: " + why + ".");
  std::ostringstream o;
  o << std::setprecision(17);
  auto vec = [&](const Eigen::Vector3d& v, double s) {
    o << "[" << v.x() * s << ", " << v.y() * s << ", " << v.z() * s << "]";
  };
  auto transform = [&](const Rigid3& T) {
    o << "{rotation_vector_rad: ";
    vec(T.rotation_vector(), 1);
    o << ", translation_mm: ";
    vec(T.t_m, 1e3);
    o << "}";
  };
  o << "# stiffscope rig file (vision/README.md). Rig frame = the first camera's frame (x right, y down, z forward).\n";
  o << "format: " << kRigFormat << "\n";
  if (!rig.name.empty()) o << "name: " << yaml_scalar(rig.name) << "\n";
  o << "cameras:\n";
  for (const auto& c : rig.cameras) {
    o << "  - name: " << yaml_scalar(c.name) << "\n";
    if (c.connection.kind == CameraConnection::Kind::Simulated) {
      o << "    connection: {kind: sim}\n";
    } else {
      o << "    connection: {kind: gige";
      if (!c.connection.ip.empty()) o << ", ip: \"" << c.connection.ip << "\"";
      if (!c.connection.serial.empty()) o << ", serial: \"" << c.connection.serial << "\"";
      o << "}\n";
    }
    o << "    image_size_px: [" << c.model.width_px << ", " << c.model.height_px << "]\n";
    if (c.model.pixel_pitch_m > 0) o << "    pixel_pitch_um: " << c.model.pixel_pitch_m * 1e6 << "\n";
    const auto& p = c.model.params;
    o << "    intrinsics: {fx_px: " << p[0] << ", fy_px: " << p[1] << ", cx_px: " << p[2] << ", cy_px: " << p[3] << "}\n";
    o << "    distortion: {k1: " << p[4] << ", k2: " << p[5] << ", p1: " << p[6] << ", p2: " << p[7] << ", k3: " << p[8] << "}\n";
    o << "    cam_from_rig: ";
    transform(c.cam_from_rig);
    o << "\n";
  }
  if (rig.covariance.size() != 0) {
    const auto names = rig.parameter_names();
    o << "covariance:  # of the calibrated parameters, in the units of their names\n  parameters: [";
    for (size_t i = 0; i < names.size(); ++i) o << (i ? ", " : "") << file_name(names[i]);
    o << "]\n  matrix:\n";
    for (size_t i = 0; i < names.size(); ++i) {
      o << "    - [";
      for (size_t j = 0; j < names.size(); ++j)
        o << (j ? ", " : "")
          << rig.covariance(static_cast<int>(i), static_cast<int>(j)) / file_unit(file_name(names[i])) / file_unit(file_name(names[j]));
      o << "]\n";
    }
  }
  if (rig.device) {
    const auto& a = *rig.device;
    o << "device:\n  device_from_rig: ";
    transform(a.device_from_rig);
    o << "\n  measured_axes_in_rig:\n";
    for (int k = 0; k < 3; ++k) {
      o << "    - ";
      vec(a.measured_axes_in_rig.col(k), 1);
      o << "\n";
    }
    o << "  fit_rms_mm: " << a.fit_rms_m * 1e3 << "\n";
    if (!a.covariance.isZero(0)) {
      o << "  covariance:  # rx ry rz (rad), tx ty tz (mm)\n";
      for (int i = 0; i < 6; ++i) {
        o << "    - [";
        for (int j = 0; j < 6; ++j) o << (j ? ", " : "") << a.covariance(i, j) * (i >= 3 ? 1e3 : 1) * (j >= 3 ? 1e3 : 1);
        o << "]\n";
      }
    }
  }
  if (rig.plate) {
    o << "plate:\n  wrist_from_plate_mm: ";
    vec(rig.plate->wrist_from_plate_m, 1e3);
    o << "\n";
    if (rig.plate->device_from_plate_R) {
      o << "  device_from_plate_rotation_vector_rad: ";
      const Eigen::AngleAxisd aa(*rig.plate->device_from_plate_R);
      vec(aa.axis() * aa.angle(), 1);
      o << "\n";
    }
    if (!rig.plate->note.empty()) {
      YAML::Emitter e;
      e << YAML::DoubleQuoted << rig.plate->note;
      o << "  note: " << e.c_str() << "\n";
    }
  }
  if (rig.verify_limits) {
    const RigVerifyLimits& l = *rig.verify_limits;
    o << "verify:\n";
    const std::pair<const char*, const std::optional<double>*> fields[] = {
        {"max_length_error_um", &l.max_length_error_um}, {"max_scale_error_ppm", &l.max_scale_error_ppm},
        {"max_direction_error_mrad", &l.max_direction_error_mrad}, {"max_rotation_mrad", &l.max_rotation_mrad},
        {"max_ray_residual_px", &l.max_ray_residual_px}, {"max_artefact_error_um", &l.max_artefact_error_um}};
    bool any = false;
    for (const auto& [k, x] : fields)
      if (*x) o << "  " << k << ": " << **x << "\n", any = true;
    if (!any) o << "  {}\n";
  }
  return o.str();
}

Rigid3 device_from_plate(const PlateMount& mount, const Eigen::Vector3d& wrist, const Eigen::Vector3d& rot) {
  if (!mount.device_from_plate_R)
    throw std::invalid_argument("device_from_plate: the plate mount does not give the plate's axes in the device.");
  const Eigen::Matrix3d Rd = rotation_from_vector(rot);
  // p = W + Rd (R_dp p_plate - wrist_from_plate)
  return {Rd * *mount.device_from_plate_R, wrist - Rd * mount.wrist_from_plate_m};
}

Rigid3 cam_from_plate(const StereoRig& rig, int camera, const Rigid3& dev_from_plate) {
  if (!rig.device) throw std::invalid_argument("cam_from_plate: the rig does not know the device axes.");
  return rig.cameras.at(static_cast<size_t>(camera)).cam_from_rig * rig.device->device_from_rig.inverse() * dev_from_plate;
}

// ---- triangulation -------------------------------------------------------------------------------------------

namespace {

// Reprojection of a rig-frame point by a camera whose pose in the rig is a parameter block.
struct PosedReprojection {
  template <typename T>
  bool operator()(const T* intrinsics, const T* cam_from_rig, const T* p_rig, T* uv) const {
    T p_cam[3];
    ceres::AngleAxisRotatePoint(cam_from_rig, p_rig, p_cam);
    for (int k = 0; k < 3; ++k) p_cam[k] += cam_from_rig[3 + k];
    BrownConrady::image_from_camera(intrinsics, p_cam, uv);
    return true;
  }
};

}  // namespace

Eigen::Vector2d project_in_rig(const StereoRig& rig, int camera, const Eigen::Vector3d& p_rig) {
  const auto& c = rig.cameras.at(static_cast<size_t>(camera));
  return c.model.project(c.cam_from_rig * p_rig);
}

TriangulatedPoint triangulate(const StereoRig& rig, const std::vector<PixelObservation>& obs) {
  std::set<int> seen;
  for (const auto& o : obs) {
    if (o.camera < 0 || o.camera >= static_cast<int>(rig.cameras.size()))
      throw std::invalid_argument("triangulate: camera " + std::to_string(o.camera) + " is not in the rig.");
    if (!o.uv_px.allFinite() || !o.cov_px2.allFinite())
      throw std::invalid_argument("triangulate: an observation by camera '" + rig.cameras[o.camera].name + "' is not finite.");
    seen.insert(o.camera);
  }
  if (seen.size() < 2) throw std::invalid_argument("triangulate: a point needs observations by at least two cameras.");
  // Linear start: the point closest to every camera's ray (least squares on the undistorted rays).
  Eigen::Matrix3d A = Eigen::Matrix3d::Zero();
  Eigen::Vector3d b = Eigen::Vector3d::Zero();
  for (const auto& o : obs) {
    const auto& c = rig.cameras[o.camera];
    const Rigid3 rig_from_cam = c.cam_from_rig.inverse();
    const Eigen::Vector2d xn = c.model.normalized_from_pixel(o.uv_px);
    const Eigen::Vector3d d = (rig_from_cam.R * Eigen::Vector3d(xn.x(), xn.y(), 1)).normalized();
    const Eigen::Matrix3d P = Eigen::Matrix3d::Identity() - d * d.transpose();
    A += P;
    b += P * rig_from_cam.t_m;
  }
  Eigen::Vector3d p = A.ldlt().solve(b);
  // Gauss-Newton on the covariance-weighted reprojection error.
  Eigen::Matrix3d H = Eigen::Matrix3d::Zero();
  for (int it = 0; it < 10; ++it) {
    H.setZero();
    Eigen::Vector3d g = Eigen::Vector3d::Zero();
    for (const auto& o : obs) {
      const auto& c = rig.cameras[o.camera];
      const Eigen::Vector3d pc = c.cam_from_rig * p;
      if (!(pc.z() > 0))
        throw std::invalid_argument("triangulate: the point lies behind camera '" + c.name + "'.");
      const Eigen::Matrix<double, 2, 3> J = c.model.project_jacobian(pc) * c.cam_from_rig.R;
      const Eigen::Matrix2d W = o.cov_px2.inverse();
      const Eigen::Vector2d e = c.model.project(pc) - o.uv_px;
      H += J.transpose() * W * J;
      g += J.transpose() * W * e;
    }
    const Eigen::Vector3d step = H.ldlt().solve(g);
    p -= step;
    if (step.norm() < 1e-13) break;
  }
  TriangulatedPoint out;
  out.p_rig_m = p;
  double sse = 0;
  H.setZero();
  for (const auto& o : obs) {
    const auto& c = rig.cameras[o.camera];
    const Eigen::Vector3d pc = c.cam_from_rig * p;
    const Eigen::Matrix<double, 2, 3> J = c.model.project_jacobian(pc) * c.cam_from_rig.R;
    H += J.transpose() * o.cov_px2.inverse() * J;
    sse += (c.model.project(pc) - o.uv_px).squaredNorm();
  }
  out.rms_px = std::sqrt(sse / obs.size());
  const Eigen::Matrix3d Hinv = H.inverse();
  out.cov_m2 = Hinv;
  out.cov_with_rig_m2 = Hinv;
  if (rig.covariance.size() != 0) {
    // dp/dtheta = -H^-1 J_p^T W J_theta, J_theta through the auto-differentiated reprojection.
    const int n = rig.parameter_count();
    Eigen::MatrixXd G = Eigen::MatrixXd::Zero(3, n);  // J_p^T W J_theta summed
    ceres::AutoDiffCostFunction<PosedReprojection, 2, kNI, 6, 3> cost(new PosedReprojection);
    for (const auto& o : obs) {
      const auto& c = rig.cameras[o.camera];
      const Eigen::Matrix<double, 6, 1> pose = c.cam_from_rig.to_vector();
      double uv[2];
      Eigen::Matrix<double, 2, kNI, Eigen::RowMajor> Ji;
      Eigen::Matrix<double, 2, 6, Eigen::RowMajor> Jc;
      Eigen::Matrix<double, 2, 3, Eigen::RowMajor> Jp;
      const double* params[3] = {c.model.params.data(), pose.data(), p.data()};
      double* jac[3] = {Ji.data(), Jc.data(), Jp.data()};
      cost.Evaluate(params, uv, jac);
      const Eigen::Matrix<double, 3, 2> JtW = Jp.transpose() * o.cov_px2.inverse();
      G.middleCols(rig.intrinsics_offset(o.camera), kNI) += JtW * Ji;
      if (o.camera > 0) G.middleCols(rig.pose_offset(o.camera), 6) += JtW * Jc;
    }
    const Eigen::MatrixXd D = -Hinv * G;
    out.cov_with_rig_m2 += D * rig.covariance * D.transpose();
  }
  return out;
}

}  // namespace stiffscope::vision
