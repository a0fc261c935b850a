// compensation/compliance_map.cc - the workspace map (compliance_map.hpp).
#include "stiffscope/compensation/compliance_map.hpp"

#include <Eigen/Eigenvalues>
#include <cmath>
#include <cstring>
#include <fstream>
#include <nlohmann/json.hpp>
#include <random>
#include <sstream>
#include <stdexcept>

namespace stiffscope::compensation {

namespace an = analysis;

namespace {

constexpr const char* kFormat = "stiffscope-compliance-map-1";

// Per-axis weights of the stencil at fraction t in [0, 1] of the cell (nodes -1, 0, 1, 2; trilinear uses 0 and 1).
template <int S>
void weights(Interpolation kind, double t, double* w) noexcept {
  if constexpr (S == 2) {
    (void)kind;
    w[0] = 1 - t;
    w[1] = t;
  } else {
    const double t2 = t * t, t3 = t2 * t;
    if (kind == Interpolation::CatmullRom) {
      w[0] = 0.5 * (-t + 2 * t2 - t3);
      w[1] = 0.5 * (2 - 5 * t2 + 3 * t3);
      w[2] = 0.5 * (t + 4 * t2 - 3 * t3);
      w[3] = 0.5 * (-t2 + t3);
    } else {  // Lagrange cubic through the four nodes
      w[0] = -t * (t - 1) * (t - 2) / 6;
      w[1] = (t + 1) * (t - 1) * (t - 2) / 2;
      w[2] = -(t + 1) * t * (t - 2) / 2;
      w[3] = (t + 1) * t * (t - 1) / 6;
    }
  }
}

void unpack(const double* v, Mat6& c, Vec6& g) {
  int q = 0;
  for (int i = 0; i < 6; ++i)
    for (int j = i; j < 6; ++j) c(i, j) = c(j, i) = v[q++];
  for (int i = 0; i < 6; ++i) g[i] = v[21 + i];
}

double elbow_margin(const an::DeviceModel& m, const Vec3& w) {
  const an::DevicePose p = an::inverse_kinematics(m, w);
  double margin = M_PI;
  for (const auto& leg : p.legs) margin = std::min(margin, std::min(std::abs(leg.theta4), M_PI - std::abs(leg.theta4)));
  return margin;
}

}  // namespace

const char* interpolation_name(Interpolation i) {
  switch (i) {
    case Interpolation::Trilinear: return "trilinear";
    case Interpolation::CatmullRom: return "catmull-rom";
    case Interpolation::Cubic: return "cubic";
  }
  return "?";
}

Interpolation parse_interpolation(const std::string& n) {
  if (n == "trilinear") return Interpolation::Trilinear;
  if (n == "catmull-rom") return Interpolation::CatmullRom;
  if (n == "cubic") return Interpolation::Cubic;
  throw std::invalid_argument("unknown interpolation '" + n + "' (expected trilinear, catmull-rom or cubic)");
}

void MapOptions::check() const {
  if (nodes_per_axis < 4 || nodes_per_axis > 200)
    throw std::invalid_argument("MapOptions::nodes_per_axis must be in [4, 200]");
  if (error_samples < 1 || error_samples > 10000000)
    throw std::invalid_argument("MapOptions::error_samples must be in [1, 10000000]");
}

// Ghost layer by cubic extrapolation (f_-1 = 4 f_0 - 6 f_1 + 4 f_2 - f_3), one axis after the other, so that the 4-node
// stencils of the boundary cells keep their order without reaching poses the device cannot take.
void ComplianceMap::pad_ghosts() {
  const int a = 1, b = n_;  // first and last interior index in padded coordinates
  for (int axis = 0; axis < 3; ++axis)
    for (int p = 0; p < np_; ++p)
      for (int q = 0; q < np_; ++q)
        for (int v = 0; v < kValues; ++v) {
          auto ref = [&](int i) -> double& {
            return axis == 0 ? at(i, p, q, v) : axis == 1 ? at(p, i, q, v) : at(p, q, i, v);
          };
          ref(a - 1) = 4 * ref(a) - 6 * ref(a + 1) + 4 * ref(a + 2) - ref(a + 3);
          ref(b + 1) = 4 * ref(b) - 6 * ref(b - 1) + 4 * ref(b - 2) - ref(b - 3);
        }
}

std::array<double, 3> ComplianceMap::crank_of(int i, int j, int k) const {
  const int idx[3] = {i - 1, j - 1, k - 1};  // padded index 1 is the box's first node
  std::array<double, 3> th;
  for (int a = 0; a < 3; ++a) th[a] = lo_[a] + h_[a] * idx[a];
  return th;
}

bool ComplianceMap::fill_node(const Compensator& exact, int i, int j, int k) {
  const Vec3 w = exact.wrist_from_cranks(crank_of(i, j, k));
  Mat6 c;
  Vec6 g;
  if (exact.exact_compliance(w, c, g) & (kUnreachable | kInvalidInput)) return false;
  int q = 0;
  for (int a = 0; a < 6; ++a)
    for (int b = a; b < 6; ++b) at(i, j, k, q++) = c(a, b);
  for (int a = 0; a < 6; ++a) at(i, j, k, 21 + a) = g[a];
  at(i, j, k, 27) = elbow_margin(exact.device(), w);
  return true;
}

ComplianceMap ComplianceMap::build(const Compensator& exact, const MapOptions& o) {
  o.check();
  const an::DeviceModel& m = exact.device();
  ComplianceMap map;
  map.device_ = m.source;
  map.device_sha256_ = exact.device_sha256();
  map.model_ = an::model_name(exact.options().model);
  map.joints_ = exact.joints_name();
  map.gravity_ = exact.options().include_gravity;
  map.interpolation_ = o.interpolation;
  const auto& geo = m.geometry;
  map.n_ = o.nodes_per_axis;
  for (int a = 0; a < 3; ++a) {
    const auto theta = [&](double w) { return std::asin((w + geo.platform_offset_e_m - geo.s_m[a]) / geo.crank_length_m); };
    map.lo_[a] = theta(geo.workspace_min_m);
    map.h_[a] = (theta(geo.workspace_max_m) - map.lo_[a]) / (map.n_ - 1);
  }
  map.np_ = map.n_ + 2;
  map.values_.assign(std::size_t(map.np_) * map.np_ * map.np_ * kValues, 0.0);
  // Every node of the padded grid from the exact model; the ghost layer too where the cranks reach it (75 deg of
  // crank limit against the box's 67.4 deg), else the whole ghost layer by extrapolation.
  bool ghosts_exact = true;
  for (int k = 0; k < map.np_; ++k)
    for (int j = 0; j < map.np_; ++j)
      for (int i = 0; i < map.np_; ++i) {
        const bool ghost = std::min({i, j, k}) == 0 || std::max({i, j, k}) == map.np_ - 1;
        if (!map.fill_node(exact, i, j, k)) {
          if (ghost) {
            ghosts_exact = false;
            continue;
          }
          const Vec3 w = exact.wrist_from_cranks(map.crank_of(i, j, k));
          std::ostringstream s;
          s << m.source << ": the workspace box node (" << w.x() * 1e3 << ", " << w.y() * 1e3 << ", " << w.z() * 1e3
            << ") mm is not reachable, so no map can cover the box";
          throw std::runtime_error(s.str());
        }
      }
  map.ghosts_exact_ = ghosts_exact;
  if (!ghosts_exact) map.pad_ghosts();
  map.error_ = map.measure_error(exact, o.error_samples, o.seed);
  return map;
}

template <int S>
void ComplianceMap::interpolate(const Vec3& u, double* out) const noexcept {
  int base[3];
  double w[3][S];
  for (int a = 0; a < 3; ++a) {
    int i = static_cast<int>(std::floor(u[a]));
    i = std::min(std::max(i, 0), n_ - 2);
    weights<S>(interpolation_, u[a] - i, w[a]);
    base[a] = i + 1 - (S == 4 ? 1 : 0);  // padded index of the stencil's first node
  }
  double acc[kValues] = {};
  for (int k = 0; k < S; ++k)
    for (int j = 0; j < S; ++j) {
      const double wjk = w[1][j] * w[2][k];
      const double* row = &values_[((std::size_t(base[2] + k) * np_ + base[1] + j) * np_ + base[0]) * kValues];
      for (int i = 0; i < S; ++i) {
        const double wt = wjk * w[0][i];
        const double* v = row + i * kValues;
        for (int q = 0; q < kValues; ++q) acc[q] += wt * v[q];
      }
    }
  std::memcpy(out, acc, sizeof(acc));
}

std::uint32_t ComplianceMap::lookup(const std::array<double, 3>& crank, double near_singularity_rad, Mat6& c,
                                    Vec6& g) const noexcept {
  std::uint32_t flags = 0;
  Vec3 u;
  for (int a = 0; a < 3; ++a) {
    u[a] = (crank[a] - lo_[a]) / h_[a];
    const double tol = 1e-9;
    if (!(u[a] >= -tol && u[a] <= n_ - 1 + tol)) flags |= kOutsideMap | kOutsideWorkspace;
    if (!(u[a] >= 0)) u[a] = 0;  // NaN too (the compensator never passes one)
    if (u[a] > n_ - 1) u[a] = n_ - 1;
  }
  double v[kValues];
  if (interpolation_ == Interpolation::Trilinear) interpolate<2>(u, v);
  else interpolate<4>(u, v);
  unpack(v, c, g);
  if (v[27] < near_singularity_rad) flags |= kNearSingularity;
  return flags;
}

MapError ComplianceMap::measure_error(const Compensator& exact, int samples, std::uint64_t seed) const {
  const auto& geo = exact.device().geometry;
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> pos(geo.workspace_min_m, geo.workspace_max_m);
  std::normal_distribution<double> dir(0, 1);
  MapError e;
  e.load_n = exact.device().default_force_n;
  double sum2 = 0, sumr2 = 0, sumd = 0;
  int tries = 0;
  while (e.samples < samples && tries++ < 100 * samples) {
    const Vec3 w(pos(rng), pos(rng), pos(rng));
    Vec3 f(dir(rng), dir(rng), dir(rng));
    f *= e.load_n / f.norm();
    Mat6 ce, cm;
    Vec6 g;
    if (exact.exact_compliance(w, ce, g) & (kUnreachable | kInvalidInput)) continue;
    std::array<double, 3> th;
    for (int a = 0; a < 3; ++a) th[a] = std::asin((w[a] + geo.platform_offset_e_m - geo.s_m[a]) / geo.crank_length_m);
    lookup(th, 0, cm, g);
    const Mat3 dc = (cm - ce).topLeftCorner<3, 3>();
    const Vec3 d = ce.topLeftCorner<3, 3>() * f, err = dc * f;
    const double um = err.norm() * 1e6, rel = err.norm() / d.norm();
    const double worst = Eigen::SelfAdjointEigenSolver<Mat3>(dc, Eigen::EigenvaluesOnly).eigenvalues().cwiseAbs().maxCoeff();
    e.max_um = std::max(e.max_um, um);
    e.max_relative = std::max(e.max_relative, rel);
    e.worst_direction_max_um = std::max(e.worst_direction_max_um, worst * e.load_n * 1e6);
    sum2 += um * um;
    sumr2 += rel * rel;
    sumd += d.norm() * 1e6;
    ++e.samples;
  }
  if (e.samples > 0) {
    e.rms_um = std::sqrt(sum2 / e.samples);
    e.rms_relative = std::sqrt(sumr2 / e.samples);
    e.mean_deflection_um = sumd / e.samples;
  }
  return e;
}

void ComplianceMap::check_matches(const Compensator& c) const {
  if (c.device_sha256().empty() || c.device_sha256() != device_sha256_)
    throw std::runtime_error("the map was built from a device file with SHA-256 " + device_sha256_.substr(0, 12) +
                             "..., not " + c.device().source + " (" +
                             (c.device_sha256().empty() ? std::string("unreadable") : c.device_sha256().substr(0, 12)) +
                             "...): it is stale, rebuild it with stiffscope compensate --build-map");
  if (model_ != an::model_name(c.options().model) || joints_ != c.joints_name() || gravity_ != c.options().include_gravity)
    throw std::runtime_error("the map was built with model " + model_ + ", joint set " + joints_ + " and gravity " +
                             (gravity_ ? "on" : "off") + ", not the compensator's: rebuild it with the same options");
}

std::string ComplianceMap::serialize() const {
  nlohmann::json h;
  h["format"] = kFormat;
  h["device"] = device_;
  h["device_sha256"] = device_sha256_;
  h["model"] = model_;
  h["joints"] = joints_;
  h["gravity_included"] = gravity_;
  h["interpolation"] = interpolation_name(interpolation_);
  h["crank_min_rad"] = lo_;
  h["crank_step_rad"] = h_;
  h["nodes_per_axis"] = n_;
  h["values_per_node"] = kValues;
  h["ghost_layer"] = ghosts_exact_ ? "exact" : "extrapolated";
  h["error"] = {{"samples", error_.samples}, {"load_n", error_.load_n}, {"max_um", error_.max_um},
                {"rms_um", error_.rms_um}, {"max_relative", error_.max_relative}, {"rms_relative", error_.rms_relative},
                {"worst_direction_max_um", error_.worst_direction_max_um},
                {"mean_deflection_um", error_.mean_deflection_um}};
  h["payload_sha256"] = sha256_hex(values_.data(), payload_bytes());
  std::string out = h.dump() + "\n";
  out.append(reinterpret_cast<const char*>(values_.data()), payload_bytes());
  return out;
}

ComplianceMap ComplianceMap::parse(const std::string& bytes, const std::string& path) {
  const std::size_t nl = bytes.find('\n');
  nlohmann::json h;
  try {
    if (nl == std::string::npos) throw std::runtime_error("no header");
    h = nlohmann::json::parse(bytes.substr(0, nl));
    if (h.at("format") != kFormat) throw std::runtime_error("format");
  } catch (const std::exception&) {
    throw std::runtime_error(path + " is not a compliance map (" + kFormat + "): its header line cannot be read");
  }
  ComplianceMap m;
  try {
    m.device_ = h.at("device");
    m.device_sha256_ = h.at("device_sha256");
    m.model_ = h.at("model");
    m.joints_ = h.at("joints");
    m.gravity_ = h.at("gravity_included");
    m.interpolation_ = parse_interpolation(h.at("interpolation"));
    m.lo_ = h.at("crank_min_rad").get<std::array<double, 3>>();
    m.h_ = h.at("crank_step_rad").get<std::array<double, 3>>();
    m.n_ = h.at("nodes_per_axis");
    m.ghosts_exact_ = h.at("ghost_layer") == "exact";
    const auto& e = h.at("error");
    m.error_ = {e.at("samples"), e.at("load_n"), e.at("max_um"), e.at("rms_um"), e.at("max_relative"),
                e.at("rms_relative"), e.at("worst_direction_max_um"), e.at("mean_deflection_um")};
    if (h.at("values_per_node") != kValues || m.n_ < 4 || m.n_ > 1000 ||
        !(std::min({m.h_[0], m.h_[1], m.h_[2]}) > 0) || !std::isfinite(m.lo_[0] + m.lo_[1] + m.lo_[2]))
      throw std::runtime_error("grid");
  } catch (const std::exception&) {
    throw std::runtime_error(path + ": the compliance map's header has a missing or out-of-range field");
  }
  m.np_ = m.n_ + 2;
  const std::size_t count = std::size_t(m.np_) * m.np_ * m.np_ * kValues;
  if (bytes.size() - nl - 1 != count * sizeof(double))
    throw std::runtime_error(path + ": the compliance map is truncated or too long (" +
                             std::to_string(bytes.size() - nl - 1) + " payload bytes, expected " +
                             std::to_string(count * sizeof(double)) + ")");
  m.values_.resize(count);
  std::memcpy(m.values_.data(), bytes.data() + nl + 1, count * sizeof(double));
  if (sha256_hex(m.values_.data(), m.payload_bytes()) != h.value("payload_sha256", std::string()))
    throw std::runtime_error(path + ": the compliance map's payload does not match its SHA-256 (the file is damaged)");
  return m;
}

ComplianceMap ComplianceMap::load(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw std::runtime_error("the compliance map " + path + " cannot be read");
  std::ostringstream s;
  s << in.rdbuf();
  return parse(s.str(), path);
}

}  // namespace stiffscope::compensation
