#include "stiffscope/analysis/fe_reality.hpp"

#include <Eigen/SparseCholesky>
#include <Eigen/SparseCore>
#include <cmath>
#include <stdexcept>

#include "stiffscope/analysis/stiffness.hpp"

namespace stiffscope::analysis {

namespace {

using Mat12 = Eigen::Matrix<double, 12, 12>;
using Triplets = std::vector<Eigen::Triplet<double>>;

// Penalty stiffness standing for a rigid direction. Chosen by the SMA comparison (fe_reality_test.cc): one
// Euler-Bernoulli segment per link agrees with the SMA's multipliers to 1e-6 (relative) with these; ten times stiffer
// loses more to round-off (2e-3 at 1e16 / 1e12) than it gains, ten times softer gives way (1e-5).
constexpr double kPenaltyTranslation_n_m = 1e12;
constexpr double kPenaltyRotation_nm_rad = 1e8;

// Timoshenko 3-D frame element in its local frame (Przemieniecki, Theory of Matrix Structural Analysis, 4.4): the
// bending terms carry phi = 12 E I / (G A_s L^2), A_s = 5/6 A (solid rectangle); phi = 0 is Euler-Bernoulli.
Mat12 timoshenko_local(double l, double ea, double eiy, double eiz, double gj, double ga_s) {
  const double py = ga_s > 0 ? 12 * eiz / (ga_s * l * l) : 0;  // bending in x-y (v, theta_z)
  const double pz = ga_s > 0 ? 12 * eiy / (ga_s * l * l) : 0;  // bending in x-z (w, theta_y)
  Mat12 k = Mat12::Zero();
  auto put = [&k](int i, int j, double v) {
    k(i, j) += v;
    if (i != j) k(j, i) += v;
  };
  put(0, 0, ea / l); put(6, 6, ea / l); put(0, 6, -ea / l);
  put(3, 3, gj / l); put(9, 9, gj / l); put(3, 9, -gj / l);
  const double a = eiz / ((1 + py) * l * l * l);
  put(1, 1, 12 * a); put(7, 7, 12 * a); put(1, 7, -12 * a);
  put(1, 5, 6 * a * l); put(1, 11, 6 * a * l); put(5, 7, -6 * a * l); put(7, 11, -6 * a * l);
  put(5, 5, (4 + py) * a * l * l); put(11, 11, (4 + py) * a * l * l); put(5, 11, (2 - py) * a * l * l);
  const double b = eiy / ((1 + pz) * l * l * l);
  put(2, 2, 12 * b); put(8, 8, 12 * b); put(2, 8, -12 * b);
  put(2, 4, -6 * b * l); put(2, 10, -6 * b * l); put(4, 8, 6 * b * l); put(8, 10, 6 * b * l);
  put(4, 4, (4 + pz) * b * l * l); put(10, 10, (4 + pz) * b * l * l); put(4, 10, (2 - pz) * b * l * l);
  return k;
}

// The structure under assembly: node positions (6 DoFs each, base frame) and the stiffness triplets.
struct Assembly {
  std::vector<Vec3> nodes;
  Triplets t;
  int add(const Vec3& p) {
    nodes.push_back(p);
    return static_cast<int>(nodes.size()) - 1;
  }
  // Adds g^T k g for DoF lists (node, component) -1 = ground.
  void add_block(const std::vector<int>& dofs, const Eigen::MatrixXd& k) {
    for (size_t i = 0; i < dofs.size(); ++i)
      for (size_t j = 0; j < dofs.size(); ++j)
        if (dofs[i] >= 0 && dofs[j] >= 0 && k(i, j) != 0) t.emplace_back(dofs[i], dofs[j], k(i, j));
  }
};

std::vector<int> dofs_of(int a, int b) {
  std::vector<int> d;
  for (int n : {a, b})
    for (int c = 0; c < 6; ++c) d.push_back(n < 0 ? -1 : 6 * n + c);
  return d;
}

// A connector between nodes a and b (either may be the ground, -1) acting at point p: the relative motion of p as
// carried by b and by a, (u_b + th_b x (p - x_b)) - (u_a + th_a x (p - x_a)) and th_b - th_a, resolved in `frame`
// (columns = axes), resists with k[i] per direction (translations N/m, rotations N m/rad; kRigid -> penalty).
void connect(Assembly& s, int a, int b, const Vec3& p, const Mat3& frame, const Vec6& k) {
  Eigen::Matrix<double, 6, 12> g = Eigen::Matrix<double, 6, 12>::Zero();
  const Vec3 ra = a >= 0 ? Vec3(p - s.nodes[a]) : Vec3::Zero(), rb = b >= 0 ? Vec3(p - s.nodes[b]) : Vec3::Zero();
  // th x r = -skew(r) th
  g.block<3, 3>(0, 0) = -frame.transpose();
  g.block<3, 3>(0, 3) = frame.transpose() * skew(ra);
  g.block<3, 3>(0, 6) = frame.transpose();
  g.block<3, 3>(0, 9) = -frame.transpose() * skew(rb);
  g.block<3, 3>(3, 3) = -frame.transpose();
  g.block<3, 3>(3, 9) = frame.transpose();
  Vec6 kk;
  for (int i = 0; i < 6; ++i)
    kk[i] = std::isinf(k[i]) ? (i < 3 ? kPenaltyTranslation_n_m : kPenaltyRotation_nm_rad) : k[i];
  s.add_block(dofs_of(a, b), g.transpose() * kk.asDiagonal() * g);
}

// The section's stiffness terms as this reality models them.
struct Rigidity {
  double ea, eiy, eiz, gj, ga_s;
};
Rigidity rigidity(const DeviceModel& m, const FeReality& r, int leg, int link) {
  const Section& s = m.sections[link];
  const double e = m.material.youngs_modulus_pa, g = m.material.shear_modulus_pa;
  double j = s.j_m4;
  if (r.saint_venant_torsion) {
    // a solid rectangle: depth along local y from I_z, width along z from I_y (I = w d^3 / 12)
    const double dy = std::sqrt(12 * s.iz_m4 / s.area_m2), dz = std::sqrt(12 * s.iy_m4 / s.area_m2);
    if (std::abs(dy * dz / s.area_m2 - 1) < 0.02) j = rectangle_torsion_constant(dy, dz);
  }
  return {e * s.area_m2 * r.ea[leg][link], e * s.iy_m4 * r.eiy[leg][link], e * s.iz_m4 * r.eiz[leg][link],
          g * j * r.gj[leg][link], r.shear ? g * s.area_m2 * 5.0 / 6.0 : 0.0};
}

// A link from node a (or the ground) to node b, cut into segments along its own frame; the segment ends stand on
// the line from a's end, the last one at b.
void add_link(Assembly& s, const DeviceModel& m, const FeReality& r, int leg, int link, int a, int b, const Mat3& frame) {
  const Section& sec = m.sections[link];
  const Rigidity q = rigidity(m, r, leg, link);
  const int n = r.segments_per_link;
  const double l = sec.length_m / n;
  Mat12 t = Mat12::Zero();
  for (int i = 0; i < 4; ++i) t.block<3, 3>(3 * i, 3 * i) = frame;
  const Mat12 kw = t * timoshenko_local(l, q.ea, q.eiy, q.eiz, q.gj, q.ga_s) * t.transpose();
  const Vec3 start = s.nodes[b] - sec.length_m * frame.col(0);
  int prev = a;
  for (int k = 1; k <= n; ++k) {
    const int next = k == n ? b : s.add(start + k * l * frame.col(0));
    s.add_block(dofs_of(prev, next), kw);
    prev = next;
  }
}

int joint_node(const std::array<int, 18>& g, int idx) { return idx < 0 ? -1 : g[idx]; }

}  // namespace

double rectangle_torsion_constant(double b_m, double h_m) {
  const double b = std::max(b_m, h_m), h = std::min(b_m, h_m);
  double sum = 0;
  for (int n = 1; n < 40; n += 2) sum += std::tanh(n * M_PI * b / (2 * h)) / std::pow(n, 5);
  return b * h * h * h / 3 * (1 - 192 / std::pow(M_PI, 5) * h / b * sum);
}

void FeReality::check() const {
  auto fail = [](const std::string& w) { throw std::invalid_argument("FeReality: " + w); };
  if (segments_per_link < 1 || segments_per_link > 100) fail("segments_per_link must be 1..100");
  for (const auto* f : {&eiy, &eiz, &gj, &ea})
    for (const auto& leg : *f)
      for (double v : leg)
        if (!(v > 0) || !std::isfinite(v)) fail("every section factor (eiy, eiz, gj, ea) must be finite and > 0");
  for (const auto& leg : joints)
    for (const auto& j : leg)
      for (int i = 0; i < 6; ++i)
        if (!(j[i] >= 0)) fail("every joint stiffness must be >= 0 (kFree), finite or kRigid");
}

FeReality fe_reality_of(const std::array<JointStiffness, kJointsPerLeg>& joints, const std::string& name) {
  FeReality r;
  r.name = name;
  for (auto* f : {&r.eiy, &r.eiz, &r.gj, &r.ea})
    for (auto& leg : *f) leg.fill(1.0);
  r.joints.fill(joints);
  return r;
}

std::vector<Vec6> fe_displacements(const DeviceModel& m, const FeReality& r, const Vec3& wrist_m,
                                   const std::vector<Vec6>& wrenches) {
  r.check();
  const DevicePose pose = inverse_kinematics(m, wrist_m);
  Assembly s;
  const int wrist = s.add(pose.wrist);
  const auto& topo = leg_topology();
  for (int leg = 0; leg < 3; ++leg) {
    const LegPose& p = pose.legs[leg];
    std::array<int, 18> g;
    for (int i = 0; i < kNodesPerLeg; ++i) g[i] = s.add(p.node[i]);
    g[kLegPlatform] = s.add(p.tip());
    for (const auto* steps : {&topo.branch_a, &topo.branch_b, &topo.chain})
      for (const LegStep& st : *steps) {
        if (st.kind == LegStep::kBeam) {
          add_link(s, m, r, leg, st.index, joint_node(g, st.a), g[st.b], p.link_frame[st.index]);
        } else {
          connect(s, g[st.a], g[st.b], s.nodes[g[st.a]], p.joint_frame[st.index], r.joints[leg][st.index]);
        }
      }
    // the platform: a stiff frame from W_r to the leg's tip
    connect(s, wrist, g[kLegPlatform], p.tip(), Mat3::Identity(), Vec6::Constant(kRigid));
  }
  const int n = 6 * static_cast<int>(s.nodes.size());
  Eigen::SparseMatrix<double> k(n, n);
  k.setFromTriplets(s.t.begin(), s.t.end());
  Eigen::SimplicialLDLT<Eigen::SparseMatrix<double>> ldlt(k);
  if (ldlt.info() != Eigen::Success) throw std::runtime_error("the finite-element reality '" + r.name + "' is a mechanism");
  std::vector<Vec6> out;
  for (const Vec6& w : wrenches) {
    Eigen::VectorXd f = Eigen::VectorXd::Zero(n);
    f.segment<6>(6 * wrist) = w;
    Eigen::VectorXd x = ldlt.solve(f);
    x += ldlt.solve(f - k * x);  // one step of refinement against the penalty terms' round-off
    out.push_back(x.segment<6>(6 * wrist));
  }
  return out;
}

std::vector<Vec3> fe_campaign_displacements(const DeviceModel& m, const FeReality& r, const Campaign& c) {
  std::vector<Vec3> out(c.measurements.size());
  // one factorisation per node
  std::vector<bool> done(c.measurements.size(), false);
  for (size_t i = 0; i < c.measurements.size(); ++i) {
    if (done[i]) continue;
    std::vector<size_t> same;
    std::vector<Vec6> w;
    for (size_t j = i; j < c.measurements.size(); ++j)
      if (!done[j] && (c.measurements[j].node_m - c.measurements[i].node_m).norm() < 1e-12) {
        same.push_back(j);
        Vec6 x = Vec6::Zero();
        x.head<3>() = c.measurements[j].load_n;
        w.push_back(x);
        done[j] = true;
      }
    const std::vector<Vec6> d = fe_displacements(m, r, c.measurements[i].node_m, w);
    for (size_t k = 0; k < same.size(); ++k) out[same[k]] = d[k].head<3>();
  }
  return out;
}

}  // namespace stiffscope::analysis
