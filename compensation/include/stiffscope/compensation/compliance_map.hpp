// compensation/compliance_map.hpp - the workspace map: the exact model's 6x6 compliance at W_r (and the gravity twist
// and the elbows' singularity margin) on a grid over the workspace box, interpolated smoothly, built once and stored
// as a file that carries the device file's SHA-256 (a stale map is refused). It reports its own error against the
// exact model over random reachable poses.
//
// The grid is regular in the crank angles theta_i1, not in W_r: the box [min, max]^3 is the box of crank angles
// asin((W + E - S_i) / l) (eq 3.1 is separable), and the compliance is smooth in theta (cos theta_i1 terms) where it is
// steep in W_r near the box's far faces (d theta / dW = 1 / (l cos theta) grows 2.6x from home to 280 mm). A lookup
// needs no trigonometry: the crank angles are its coordinates.
//
// File: one header line of JSON ("format": "stiffscope-compliance-map-1", the device file, its SHA-256, model, joint set,
// gravity option, grid, interpolation, error report, SHA-256 of the payload), '\n', then the payload: (n+2)^3 nodes
// (one ghost layer per side, extrapolated), theta_11 fastest, kValues little-endian doubles each.
#pragma once
#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "stiffscope/compensation/compensator.hpp"

namespace stiffscope::compensation {

enum class Interpolation {
  Trilinear,   // 2 nodes per axis; error O(h^2)
  CatmullRom,  // 4 nodes per axis, C1 (Catmull-Rom spline); reproduces quadratics, error O(h^3)
  Cubic,       // 4 nodes per axis, Lagrange cubic; reproduces cubics, error O(h^4), C0 at the nodes
};
const char* interpolation_name(Interpolation i);
Interpolation parse_interpolation(const std::string& name);  // throws std::invalid_argument naming it

struct MapOptions {
  int nodes_per_axis = 25;                           // grid nodes per crank angle across the box (>= 4)
  Interpolation interpolation = Interpolation::Cubic;
  int error_samples = 10000;                         // random reachable poses of the self-check
  std::uint64_t seed = 1;                            // of those poses and the load directions
  void check() const;                                // throws std::invalid_argument, one sentence naming the field
};

// The map's error against the exact model at the thesis load (`load_n`) in a random direction per pose, translation of
// W_r: absolute (um) and relative to the exact deflection; and the worst load direction (spectral norm of the error of
// the 3x3 translational compliance block times the load).
struct MapError {
  int samples = 0;
  double load_n = 0;
  double max_um = 0, rms_um = 0;
  double max_relative = 0, rms_relative = 0;
  double worst_direction_max_um = 0;
  double mean_deflection_um = 0;
};

class ComplianceMap {
 public:
  static constexpr int kValues = 28;  // 21 compliance (upper triangle, row-major), 6 gravity twist, 1 elbow margin (rad)

  // Builds the map from the compensator's exact model over the device's workspace box; throws one sentence if a grid
  // node is not reachable. Then measures its error (error()).
  static ComplianceMap build(const Compensator& exact, const MapOptions& options = {});
  // The file's bytes (header line + payload), and back. parse() throws std::runtime_error naming `path`.
  std::string serialize() const;
  static ComplianceMap parse(const std::string& bytes, const std::string& path);
  static ComplianceMap load(const std::string& path);

  // Throws std::runtime_error (one sentence) unless the map was built from this compensator's device file (SHA-256),
  // model, joint set and gravity option.
  void check_matches(const Compensator& c) const;

  // Interpolated compliance and gravity twist at the crank angles (real-time safe). Returns kOutsideMap |
  // kOutsideWorkspace when they are outside the box (the nearest box point is used) and kNearSingularity when the
  // interpolated elbow margin is below `near_singularity_rad`.
  std::uint32_t lookup(const std::array<double, 3>& crank_rad, double near_singularity_rad, Mat6& compliance,
                       Vec6& gravity_twist) const noexcept;

  // Re-measures the error against `exact` (build() does it once).
  MapError measure_error(const Compensator& exact, int samples, std::uint64_t seed) const;

  const MapError& error() const { return error_; }
  Interpolation interpolation() const { return interpolation_; }
  int nodes_per_axis() const { return n_; }
  double step_rad(int axis) const { return h_[axis]; }
  const std::string& device_sha256() const { return device_sha256_; }
  std::size_t payload_bytes() const { return values_.size() * sizeof(double); }

 private:
  template <int S>
  void interpolate(const Vec3& u, double* out) const noexcept;
  double& at(int i, int j, int k, int v) { return values_[((std::size_t(k) * np_ + j) * np_ + i) * kValues + v]; }
  void pad_ghosts();
  std::array<double, 3> crank_of(int i, int j, int k) const;  // padded indices
  bool fill_node(const Compensator& exact, int i, int j, int k);

  std::string device_, device_sha256_, model_, joints_;
  bool gravity_ = false;
  bool ghosts_exact_ = false;  // the ghost layer from the model (reachable) or extrapolated
  Interpolation interpolation_ = Interpolation::Cubic;
  std::array<double, 3> lo_{}, h_{};  // crank angle of the first node and the step, per axis (rad)
  int n_ = 0, np_ = 0;  // nodes per axis inside the box, and with the ghost layers
  MapError error_;
  std::vector<double> values_;
};

}  // namespace stiffscope::compensation
