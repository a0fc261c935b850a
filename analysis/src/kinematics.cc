#include "stiffscope/analysis/kinematics.hpp"
#include "stiffscope/core/text.hpp"

#include <cmath>

namespace stiffscope::analysis {

namespace {

std::string deg(double rad) { return core::general(rad * 180 / M_PI, 3) + " deg"; }

std::string mm(double v) { return core::general(v * 1e3, 4) + " mm"; }

// Frame with x along `x` and z along `z`, y = z cross x. Every caller passes orthogonal unit vectors (made of
// the leg frame's axes and sines/cosines), so no normalisation is needed in this hot path.
Mat3 frame_xz(const Vec3& x, const Vec3& z) {
  Mat3 r;
  r.col(0) = x;
  r.col(1) = z.cross(x);
  r.col(2) = z;
  return r;
}

struct LocalLeg {
  std::array<Vec3, kNodesPerLeg> node;
  Vec3 g1, g2;
  Vec3 dir3, dir4, crank;
};

// Leg geometry in the leg frame (leg 1 of Fig 3.3: crank axis u2, planar chain in the u2-u3 plane).
LocalLeg leg_geometry(const DeviceModel& m, int leg, double th1, double th3, double th4) {
  const auto& g = m.geometry;
  const double S = g.s_m[leg], P = g.p_m[leg], l = g.crank_length_m, h = g.pivot_separation_m;
  LocalLeg L;
  // The parallelogram lies in the u1-u3 plane of the leg: the second crank (l12) pivots at (S, P, 0) right
  // under W_p, the driving crank (l11) a coupler length h behind it along -u1; the coupler l21 joins the two
  // crank tips and l22 rises from the second crank's tip to W_p (eq 3.7).
  const Vec3 drive_pivot(S - h, P, 0.0), second_pivot(S, P, 0.0);
  L.crank = Vec3(std::sin(th1), 0, std::cos(th1));
  const Vec3 ey = Vec3::UnitY(), ez = Vec3::UnitZ();
  L.g1 = drive_pivot - m.section(Link::Wb1).length_m * ey;
  L.g2 = second_pivot - m.section(Link::Wb2).length_m * ey;
  auto& n = L.node;
  n[0] = n[2] = drive_pivot;                       // N1 (Wb1 end), N3 (l11 start): joint 1
  n[1] = n[4] = second_pivot;                      // N2, N5: joint 2
  n[3] = n[6] = drive_pivot + l * L.crank;         // N4, N7: joint 3
  n[5] = n[7] = second_pivot + l * L.crank;        // N6, N8: joint 4
  n[8] = n[9] = n[7] + g.coupler_extension_m * ez;  // N9 = W_p, N10: joint 5
  // Planar chain about -u1 (eq 3.14-3.15): directions measured from u3 towards u2.
  L.dir3 = Vec3(0, std::sin(th3), std::cos(th3));
  L.dir4 = Vec3(0, std::sin(th3 + th4), std::cos(th3 + th4));
  n[10] = n[9] + m.section(Link::l31).length_m * L.dir3;
  n[11] = n[12] = n[10] + m.section(Link::l32).length_m * L.dir3;  // elbow: joint 6
  n[13] = n[12] + m.section(Link::l41).length_m * L.dir4;
  n[14] = n[13] + m.section(Link::l42).length_m * L.dir4;
  n[15] = n[14] + m.section(Link::l43).length_m * L.dir4;
  n[16] = n[15] + m.section(Link::l44).length_m * L.dir4;  // N17 = T_i: joint 7 to the platform
  return L;
}

void fill_pose(const DeviceModel& m, int leg, double th1, double th3, double th4, LegPose& p) {
  const LocalLeg L = leg_geometry(m, leg, th1, th3, th4);
  const Mat3 R = leg_rotation(leg);
  p.leg = leg;
  p.leg_rotation = R;
  p.theta1 = th1;
  p.theta3 = th3;
  p.theta4 = th4;
  p.theta5 = -(th3 + th4);
  for (int i = 0; i < kNodesPerLeg; ++i) p.node[i] = R * L.node[i];
  p.ground_wb1 = R * L.g1;
  p.ground_wb2 = R * L.g2;
  const Vec3 ex = R.col(0), ey = R.col(1), ez = R.col(2);
  const Vec3 crank = R * L.crank, d3 = R * L.dir3, d4 = R * L.dir4;
  auto& lf = p.link_frame;
  // Base brackets: 60 x 5 mm plates (Table 3.7 I_y = 9e-8, I_z = 6.25e-10) lying flat, strong axis across u_i so
  // that the actuation force is carried in the plate's plane (the other choice doubles the links-only compliance
  // at the extended corner).
  lf[int(Link::Wb1)] = frame_xz(ey, ex);
  lf[int(Link::Wb2)] = frame_xz(ey, ex);
  lf[int(Link::l11)] = frame_xz(crank, ey);
  lf[int(Link::l12)] = frame_xz(crank, ey);
  lf[int(Link::l21)] = frame_xz(ex, ey);
  lf[int(Link::l22)] = frame_xz(ez, ey);
  // Links 3 and 4 carry out-of-plane loads only (their joints are passive in-plane): each section is turned so
  // that its larger second moment resists out-of-plane bending (link 3: I_z across the plane, link 4: I_y).
  for (Link k : {Link::l31, Link::l32}) lf[int(k)] = frame_xz(d3, ex.cross(d3));
  for (Link k : {Link::l41, Link::l42, Link::l43, Link::l44}) lf[int(k)] = frame_xz(d4, ex);
  auto& jf = p.joint_frame;
  jf[0] = frame_xz(crank, ey);
  jf[1] = frame_xz(crank, ey);
  jf[2] = frame_xz(ex, ey);
  jf[3] = frame_xz(ez, ey);
  jf[4] = frame_xz(d3, ex);
  jf[5] = frame_xz(d4, ex);
  jf[6] = frame_xz(d4, ex);
}

}  // namespace

Mat3 leg_rotation(int leg) {
  Mat3 c;
  c << 0, 0, 1, 1, 0, 0, 0, 1, 0;  // (x, y, z) -> (z, x, y): eq 3.75
  Mat3 r = Mat3::Identity();
  for (int i = 0; i < leg; ++i) r = c * r;
  return r;
}

DevicePose inverse_kinematics(const DeviceModel& m, const Vec3& wrist) {
  if (!wrist.allFinite()) throw KinematicsError("the wrist position is not a finite number");
  const auto& g = m.geometry;
  DevicePose pose;
  pose.wrist = wrist;
  const double l = g.crank_length_m, l3 = m.link3_length(), l4 = m.link4_length();
  for (int leg = 0; leg < 3; ++leg) {
    const Mat3 R = leg_rotation(leg);
    const Vec3 q = R.transpose() * wrist;  // wrist in the leg frame
    const std::string who = "leg " + std::to_string(leg + 1);
    // eqs 3.3-3.5 (sigma = +1)
    const double s1 = (q.x() + g.platform_offset_e_m - g.s_m[leg]) / l;
    if (std::abs(s1) > std::sin(g.crank_limit_rad))
      throw KinematicsError(who + " cannot reach u" + std::to_string(leg + 1) + " = " + mm(wrist[leg]) +
                            ": the crank would pass its limit of " + deg(g.crank_limit_rad));
    const double th1 = std::atan2(s1, std::sqrt(1 - s1 * s1));
    // Planar 2R chain from W_p to T_i (eqs 3.14-3.22), in (u2, u3) of the leg frame.
    const double wp_z = l * std::cos(th1) + g.coupler_extension_m;
    const double dy = q.y() - g.p_m[leg], dz = q.z() - wp_z;
    const double d2 = dy * dy + dz * dz;
    const double c4 = (d2 - l3 * l3 - l4 * l4) / (2 * l3 * l4);  // eq 3.18
    if (std::abs(c4) > 1)
      throw KinematicsError(who + " cannot reach the wrist: it lies " + mm(std::sqrt(d2)) +
                            " from W_p, links 3 and 4 reach " + mm(std::abs(l4 - l3)) + " to " + mm(l3 + l4));
    const double th4 = g.elbow_sign * std::acos(c4);  // eqs 3.19-3.20
    const double margin = std::min(std::abs(th4), M_PI - std::abs(th4));
    if (margin < g.singularity_margin_rad)
      throw KinematicsError(who + " is singular at this wrist position: the elbow is " + deg(margin) + " from " +
                            (std::abs(th4) < M_PI / 2 ? "straight" : "folded") + " (required margin " +
                            deg(g.singularity_margin_rad) + ")");
    // eq 3.21-3.22: direction of the chord minus the elbow offset angle
    const double th3 = std::atan2(dy, dz) - std::atan2(l4 * std::sin(th4), l3 + l4 * std::cos(th4));
    fill_pose(m, leg, th1, th3, th4, pose.legs[leg]);
  }
  return pose;
}

Vec3 wrist_from_actuators(const DeviceModel& m, const std::array<double, 3>& theta1) {
  Vec3 w;
  for (int i = 0; i < 3; ++i)
    w[i] = m.geometry.s_m[i] + m.geometry.crank_length_m * std::sin(theta1[i]) - m.geometry.platform_offset_e_m;
  return w;
}

Vec3 wrist_from_leg_joints(const DeviceModel& m, int leg, double th1, double th3, double th4) {
  const LocalLeg L = leg_geometry(m, leg, th1, th3, th4);
  const Vec3 tip = leg_rotation(leg) * L.node[16];
  Vec3 w = tip;
  w[leg] -= m.geometry.platform_offset_e_m;
  return w;
}

std::array<Vec3, 27> thesis_grid(const DeviceModel& m) {
  const auto& g = m.geometry;
  const double v[3] = {g.workspace_min_m, g.home_m, g.workspace_max_m};
  std::array<Vec3, 27> out;
  int k = 0;
  for (int c = 0; c < 3; ++c)
    for (int b = 0; b < 3; ++b)
      for (int a = 0; a < 3; ++a) out[k++] = Vec3(v[a], v[b], v[c]);
  return out;
}

}  // namespace stiffscope::analysis
