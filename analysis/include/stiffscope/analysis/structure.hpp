// analysis/structure.hpp - a generic elastic structure (nodes, beams, springs, joints, rigid links) and its
// direct static solution with Lagrange multipliers (thesis eqs 2.10-2.16) and condensation to one node
// (eqs 2.17-2.25). This is the slow, literal reference; stiffness.hpp has the fast chain-structured solvers.
#pragma once
#include <Eigen/Core>
#include <string>
#include <utility>
#include <vector>

#include "stiffscope/analysis/beam.hpp"
#include "stiffscope/analysis/device.hpp"

namespace stiffscope::analysis {

struct Structure {
  static constexpr int kGround = -1;
  struct Beam {      // 12x12 element from node a to node b (a == kGround: clamped at a)
    int a, b;
    Section section;
    Material material;
    Mat3 frame;      // local axes (columns) in the base frame, x from a to b
  };
  struct Spring {    // 6x6 spring between nodes a and b (a == kGround: to the ground)
    int a, b;
    Mat6 stiffness_local;
    Mat3 frame;
  };
  struct Joint {     // coincident nodes a, b: rigid, spring or free in each direction of its frame
    int a, b;
    Mat3 frame;
    JointStiffness k;
  };
  struct RigidLink {  // node a moves rigidly with node b
    int a, b;
  };
  std::vector<Vec3> nodes;
  std::vector<Beam> beams;
  std::vector<Spring> springs;
  std::vector<Joint> joints;
  std::vector<RigidLink> rigid_links;

  int add_node(const Vec3& p) {
    nodes.push_back(p);
    return static_cast<int>(nodes.size()) - 1;
  }
};

using NodalWrenches = std::vector<std::pair<int, Vec6>>;

// Solves the full KKT system [K A^T; A 0][x; lambda] = [f; 0] and returns the 6 displacements of every node
// (size 6 * nodes). Throws std::runtime_error if the structure is a mechanism (the system is singular).
Eigen::VectorXd solve_static(const Structure& s, const NodalWrenches& loads);
// The same for several load cases with one factorisation.
std::vector<Eigen::VectorXd> solve_static(const Structure& s, const std::vector<NodalWrenches>& load_cases);

// The 6x6 stiffness seen at `node` with every other node and multiplier condensed out (eqs 2.19-2.25).
Mat6 condensed_stiffness(const Structure& s, int node);

}  // namespace stiffscope::analysis
