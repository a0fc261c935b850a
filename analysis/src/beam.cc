#include "stiffscope/analysis/beam.hpp"

namespace stiffscope::analysis {

Mat12 beam_stiffness_local(const Section& s, const Material& m) {
  const double L = s.length_m, E = m.youngs_modulus_pa, G = m.shear_modulus_pa;
  const double ea = E * s.area_m2 / L, gj = G * s.j_m4 / L;
  // Timoshenko: phi = 12 E I / (G A_s L^2) per bending plane (0 without a shear area)
  const double gas = G * s.shear_area_m2;
  const double pz = gas > 0 ? 12 * E * s.iz_m4 / (gas * L * L) : 0, py = gas > 0 ? 12 * E * s.iy_m4 / (gas * L * L) : 0;
  const double z12 = 12 * E * s.iz_m4 / (L * L * L) / (1 + pz), z6 = 6 * E * s.iz_m4 / (L * L) / (1 + pz);
  const double z4 = (4 + pz) * E * s.iz_m4 / L / (1 + pz), z2 = (2 - pz) * E * s.iz_m4 / L / (1 + pz);
  const double y12 = 12 * E * s.iy_m4 / (L * L * L) / (1 + py), y6 = 6 * E * s.iy_m4 / (L * L) / (1 + py);
  const double y4 = (4 + py) * E * s.iy_m4 / L / (1 + py), y2 = (2 - py) * E * s.iy_m4 / L / (1 + py);
  Mat12 k = Mat12::Zero();
  auto set = [&k](int i, int j, double v) { k(i, j) = v; k(j, i) = v; };
  // axial u1,u7 and torsion
  set(0, 0, ea); set(6, 6, ea); set(0, 6, -ea);
  set(3, 3, gj); set(9, 9, gj); set(3, 9, -gj);
  // bending in x-y plane: v (1,7), theta_z (5,11), I_z
  set(1, 1, z12); set(7, 7, z12); set(1, 7, -z12);
  set(1, 5, z6); set(1, 11, z6); set(5, 7, -z6); set(7, 11, -z6);
  set(5, 5, z4); set(11, 11, z4); set(5, 11, z2);
  // bending in x-z plane: w (2,8), theta_y (4,10), I_y
  set(2, 2, y12); set(8, 8, y12); set(2, 8, -y12);
  set(2, 4, -y6); set(2, 10, -y6); set(4, 8, y6); set(8, 10, y6);
  set(4, 4, y4); set(10, 10, y4); set(4, 10, y2);
  return k;
}

Mat6 cantilever_stiffness_local(const Section& s, const Material& m) {
  return beam_stiffness_local(s, m).block<6, 6>(6, 6);
}

Mat6 cantilever_compliance_local(const Section& s, const Material& m) {
  const double L = s.length_m, E = m.youngs_modulus_pa, G = m.shear_modulus_pa;
  Mat6 c = Mat6::Zero();
  c(0, 0) = L / (E * s.area_m2);
  c(3, 3) = L / (G * s.j_m4);
  // x-y plane (I_z): v = F L^3/3EI + M L^2/2EI, theta_z = F L^2/2EI + M L/EI
  const double shear = s.shear_area_m2 > 0 ? L / (G * s.shear_area_m2) : 0;  // Timoshenko: F L / (G A_s) more
  c(1, 1) = L * L * L / (3 * E * s.iz_m4) + shear;
  c(5, 5) = L / (E * s.iz_m4);
  c(1, 5) = c(5, 1) = L * L / (2 * E * s.iz_m4);
  // x-z plane (I_y): w under F_z, theta_y = -dw/dx
  c(2, 2) = L * L * L / (3 * E * s.iy_m4) + shear;
  c(4, 4) = L / (E * s.iy_m4);
  c(2, 4) = c(4, 2) = -L * L / (2 * E * s.iy_m4);
  return c;
}

}  // namespace stiffscope::analysis
