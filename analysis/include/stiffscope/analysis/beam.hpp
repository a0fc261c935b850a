// analysis/beam.hpp - 3-D frame element (thesis eqs 2.4-2.5; McGuire, Gallagher & Ziemian): Euler-Bernoulli as in the
// thesis, or Timoshenko where the section has a shear area (Przemieniecki, Theory of Matrix Structural Analysis, 4.4:
// the bending terms with phi = 12 E I / (G A_s L^2); the cantilever's tip moves F L / (G A_s) more under a force).
// Local frame: x along the beam from node 1 to node 2; I_z resists bending in the local x-y plane,
// I_y bending in the local x-z plane. DoF order per node: u, v, w, theta_x, theta_y, theta_z.
#pragma once
#include <Eigen/Core>

#include "stiffscope/analysis/lie.hpp"

namespace stiffscope::analysis {

struct Section {
  double length_m = 0;
  double area_m2 = 0;
  double iy_m4 = 0;
  double iz_m4 = 0;
  double j_m4 = 0;  // torsion constant
  double shear_area_m2 = 0;  // A_s = kappa A for the shear deformation; 0: none (Euler-Bernoulli)
};

struct Material {
  double youngs_modulus_pa = 0;
  double shear_modulus_pa = 0;
  double density_kg_m3 = 0;
};

using Mat12 = Eigen::Matrix<double, 12, 12>;

// 12x12 stiffness of a free-free element in its local frame.
Mat12 beam_stiffness_local(const Section& s, const Material& m);

// 6x6 stiffness of node 2 when node 1 is clamped (the one-node beam of eq 2.4, signs corrected).
Mat6 cantilever_stiffness_local(const Section& s, const Material& m);

// Its inverse in closed form: the tip compliance of a clamped beam (the VJM 6-DoF link spring, eq 2.47).
Mat6 cantilever_compliance_local(const Section& s, const Material& m);

}  // namespace stiffscope::analysis
