#include "stiffscope/analysis/structure.hpp"

#include <Eigen/LU>
#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace stiffscope::analysis {

namespace {

struct Kkt {
  Eigen::MatrixXd k;    // stiffness, 6n x 6n
  Eigen::MatrixXd a;    // constraints, m x 6n
};

void add_block(Eigen::MatrixXd& k, int i, int j, const Mat6& b) {
  if (i < 0 || j < 0) return;
  k.block<6, 6>(6 * i, 6 * j) += b;
}

Kkt assemble(const Structure& s) {
  const int n = static_cast<int>(s.nodes.size());
  Kkt out;
  out.k = Eigen::MatrixXd::Zero(6 * n, 6 * n);
  std::vector<Eigen::Matrix<double, 1, Eigen::Dynamic>> rows;
  auto row = [&](int node_b, int node_a, const Vec6& e_b, const Vec6& e_a) {
    Eigen::Matrix<double, 1, Eigen::Dynamic> r = Eigen::Matrix<double, 1, Eigen::Dynamic>::Zero(6 * n);
    if (node_b >= 0) r.segment<6>(6 * node_b) += e_b.transpose();
    if (node_a >= 0) r.segment<6>(6 * node_a) += e_a.transpose();
    rows.push_back(r);
  };
  for (const auto& b : s.beams) {
    Mat12 t = Mat12::Zero();
    for (int q = 0; q < 4; ++q) t.block<3, 3>(3 * q, 3 * q) = b.frame;
    const Mat12 kw = t * beam_stiffness_local(b.section, b.material) * t.transpose();
    add_block(out.k, b.a, b.a, kw.block<6, 6>(0, 0));
    add_block(out.k, b.a, b.b, kw.block<6, 6>(0, 6));
    add_block(out.k, b.b, b.a, kw.block<6, 6>(6, 0));
    add_block(out.k, b.b, b.b, kw.block<6, 6>(6, 6));
  }
  for (const auto& sp : s.springs) {
    const Mat6 t = block_rotation(sp.frame);
    const Mat6 kw = t * sp.stiffness_local * t.transpose();
    add_block(out.k, sp.a, sp.a, kw);
    add_block(out.k, sp.b, sp.b, kw);
    add_block(out.k, sp.a, sp.b, -kw);
    add_block(out.k, sp.b, sp.a, -kw);
  }
  for (const auto& j : s.joints) {
    const Mat6 t = block_rotation(j.frame);
    for (int c = 0; c < 6; ++c) {
      const Vec6 e = t.col(c);
      const double k = j.k[c];
      if (std::isinf(k)) {
        row(j.b, j.a, e, -e);  // eq 2.10: e^T (x_b - x_a) = 0
      } else if (k > 0) {
        const Mat6 kw = k * e * e.transpose();
        add_block(out.k, j.a, j.a, kw);
        add_block(out.k, j.b, j.b, kw);
        add_block(out.k, j.a, j.b, -kw);
        add_block(out.k, j.b, j.a, -kw);
      }
    }
  }
  for (const auto& rl : s.rigid_links) {
    // x_a - transport(a - b) x_b = 0 (eqs 2.26-2.30)
    const Mat6 t = twist_transport(s.nodes[rl.a] - s.nodes[rl.b]);
    for (int c = 0; c < 6; ++c) row(rl.a, rl.b, Vec6::Unit(c), -t.row(c).transpose());
  }
  out.a = Eigen::MatrixXd::Zero(static_cast<int>(rows.size()), 6 * n);
  for (size_t i = 0; i < rows.size(); ++i) out.a.row(static_cast<int>(i)) = rows[i];
  return out;
}

Eigen::MatrixXd kkt_matrix(const Kkt& a) {
  const int n = static_cast<int>(a.k.rows()), m = static_cast<int>(a.a.rows());
  Eigen::MatrixXd g = Eigen::MatrixXd::Zero(n + m, n + m);
  g.topLeftCorner(n, n) = a.k;
  // Constraint rows scaled to the stiffness magnitude (lambda is rescaled, x is not) so that the LU pivots of
  // stiffness and multiplier blocks are comparable.
  const double s = n > 0 ? std::max(a.k.diagonal().cwiseAbs().maxCoeff(), 1.0) : 1.0;
  g.topRightCorner(n, m) = s * a.a.transpose();
  g.bottomLeftCorner(m, n) = s * a.a;
  return g;
}

}  // namespace

std::vector<Eigen::VectorXd> solve_static(const Structure& s, const std::vector<NodalWrenches>& cases) {
  const Kkt a = assemble(s);
  const Eigen::MatrixXd g = kkt_matrix(a);
  Eigen::FullPivLU<Eigen::MatrixXd> lu(g);
  lu.setThreshold(1e-13);
  if (!lu.isInvertible())
    throw std::runtime_error("the structure is a mechanism: its static equilibrium is not unique");
  Eigen::MatrixXd f = Eigen::MatrixXd::Zero(g.rows(), static_cast<int>(cases.size()));
  for (size_t c = 0; c < cases.size(); ++c)
    for (const auto& [node, w] : cases[c]) f.col(static_cast<int>(c)).segment<6>(6 * node) += w;
  const Eigen::MatrixXd x = lu.solve(f);
  std::vector<Eigen::VectorXd> out;
  for (size_t c = 0; c < cases.size(); ++c) out.push_back(x.col(static_cast<int>(c)).head(a.k.rows()));
  return out;
}

Eigen::VectorXd solve_static(const Structure& s, const NodalWrenches& loads) {
  return solve_static(s, std::vector<NodalWrenches>{loads}).front();
}

Mat6 condensed_stiffness(const Structure& s, int node) {
  const Kkt a = assemble(s);
  const Eigen::MatrixXd g = kkt_matrix(a);
  const int n = static_cast<int>(g.rows());
  // Permutation (eq 2.17-2.19): the node of interest last, everything else (incl. multipliers) first.
  Eigen::VectorXi order(n);
  int k = 0;
  for (int i = 0; i < n; ++i)
    if (i / 6 != node || i >= static_cast<int>(a.k.rows())) order[k++] = i;
  for (int c = 0; c < 6; ++c) order[k++] = 6 * node + c;
  Eigen::MatrixXd p(n, n);
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < n; ++j) p(i, j) = g(order[i], order[j]);
  const int r = n - 6;
  Eigen::FullPivLU<Eigen::MatrixXd> lu(p.topLeftCorner(r, r));
  lu.setThreshold(1e-13);
  if (!lu.isInvertible()) throw std::runtime_error("the structure is a mechanism away from the condensed node");
  // eq 2.25: K_E = K_33 - K_R3 K_R1^-1 K_R2
  Mat6 ke = p.bottomRightCorner(6, 6) - p.bottomLeftCorner(6, r) * lu.solve(p.topRightCorner(r, 6));
  return 0.5 * (ke + ke.transpose());
}

}  // namespace stiffscope::analysis
