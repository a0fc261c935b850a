# HIPHAD v1.0, 3-DoF translational (R-Cube) version as measured in the thesis
# (../shared/seed/000_98a7e63fd8dbe01b.txt). SI units throughout: m, m^2, m^4, Pa, kg, N, N*m/rad.
# Every value comes from the thesis unless it is marked `chosen:` with the reason. analysis/MODEL.md explains
# the frames and which equation uses what.
name: HIPHAD v1.0 (3-DoF)

geometry:
  crank_length: 0.065        # l_i1 (Table 3.7 l11/l12; asin(60.98/65) = 69.74 deg reproduces Table 3.5)
  home: 0.220                # home / mid position on every axis (Fig 5.1)
  workspace_min: 0.160       # measurement grid 160/220/280 mm (Fig 5.1)
  workspace_max: 0.280
  # chosen: E = 25 mm. Eq 3.1's offset between each leg's tip and the wrist point; the thesis gives no value.
  # Leg i meets the platform at T_i = W_r + E u_i, so a force along u_i at W_r reaches leg i as a pure force.
  E: 0.025
  # chosen: S_i = home + E, so that theta_i1 = 0 at home (eq 3.1: W_ri = S_i + l sin(theta_i1) - E).
  S: [0.245, 0.245, 0.245]
  # chosen: P_i = 79 mm, the offset of the parallelogram plane (eq 3.7). With l22 = 76 mm and links 3 and 4 of
  # Table 3.7 (105.07 and 169.82 mm) this is the value that keeps the elbow furthest from both singularities
  # over the whole 160-280 mm cube (margins printed by the kinematics test).
  P: [0.079, 0.079, 0.079]
  pivot_separation: 0.076    # l21 (Table 3.7): the coupler, so the two crank pivots are 76 mm apart
  coupler_extension: 0.076   # l22 (Table 3.7): coupler extension from the upper crank tip up to W_p (eq 3.7)
  elbow_sign: 1              # eq 3.19 takes the positive root
  # chosen: 75 deg. Table 3.5 measured limits are 67.6-70.3 deg; the 160-280 mm cube needs 67.4 deg.
  crank_limit_deg: 75
  # chosen: poses whose elbow is within 5 deg of straight or folded are refused as singular.
  singularity_margin_deg: 5

# chosen: aluminium alloy (6061-T6 typical values); the thesis names no material.
material:
  E: 70.0e9                  # Pa
  G: 26.0e9                  # Pa, E / (2 (1 + 0.346))
  density: 2700              # kg/m^3

# Table 3.7, copied as printed (m, m^2, m^4). l11 and l12 share one column.
sections:
  Wb1: {L: 0.144,     A: 0.0003,   Iy: 9.0e-8,      Iz: 6.25e-10,   J: 9.0625e-8}
  Wb2: {L: 0.076,     A: 0.0003,   Iy: 9.0e-8,      Iz: 6.25e-10,   J: 9.0625e-8}
  l11: {L: 0.065,     A: 0.000112, Iy: 1.82933e-9,  Iz: 1.20883e-8, J: 1.39176e-8}
  l12: {L: 0.065,     A: 0.000112, Iy: 1.82933e-9,  Iz: 1.20883e-8, J: 1.39176e-8}
  l21: {L: 0.076,     A: 0.000196, Iy: 3.20133e-9,  Iz: 3.20133e-9, J: 6.40267e-9}
  l22: {L: 0.076,     A: 0.000196, Iy: 3.20133e-9,  Iz: 3.20133e-9, J: 6.40267e-9}
  l31: {L: 0.02,      A: 0.000084, Iy: 1.372e-9,    Iz: 8.9962e-9,  J: 1.03682e-8}
  l32: {L: 0.085071,  A: 0.000084, Iy: 1.372e-9,    Iz: 8.9962e-9,  J: 1.03682e-8}
  l41: {L: 0.0365514, A: 0.000168, Iy: 2.744e-9,    Iz: 2.016e-9,   J: 4.76e-9}
  l42: {L: 0.0672424, A: 0.000168, Iy: 2.744e-9,    Iz: 2.016e-9,   J: 4.76e-9}
  l43: {L: 0.0104433, A: 0.000168, Iy: 2.744e-9,    Iz: 2.016e-9,   J: 4.76e-9}
  l44: {L: 0.0555788, A: 0.000168, Iy: 2.744e-9,    Iz: 2.016e-9,   J: 4.76e-9}
# chosen: Timoshenko links, shear area 5/6 A (a solid rectangle). The thesis's beams (eqs 2.4-2.5) are Euler-Bernoulli,
# which leaves the links' shear deformation out: 0.2 % of the compliance, about 10 um at the centre under the thesis
# load, which an independently built finite-element model of the device shows at 9 sigma over the thesis plan
# (tests/analysis/fe_reality_test.cc). 0 (or no key) gives the thesis's Euler-Bernoulli links.
shear_coefficient: 0.8333333333

# Joint stiffness sets, in each joint's frame (z = axis, x = along the outgoing link): tx ty tz in N/m,
# rx ry (tilts) and rz (about the axis) in N*m/rad; "rigid" or "free" are allowed. Anything not listed is
# rigid, except rz of the passive joints j2..j7, which is free. `--joints rigid` is the links-only model.
joint_sets:
  # Section 5, identified at (220, 220, 220) under -u3 (eq 5.1): KQ4 = 11.0974, KQ6 = KQ7 = KQ10 = KQ11 = 99.25,
  # printed as rad/Nm but only meaningful as N*m/rad. Mapping (MODEL.md): KQ4 is the braked actuator about its
  # axis (j1); KQ6/KQ7 the two tilts of the W_p joint (j5); KQ10/KQ11 the two tilts of the elbow (j6).
  thesis:
    j1: {rz: 11.0974}
    j5: {rx: 99.25, ry: 99.25}
    j6: {rx: 99.25, ry: 99.25}

# Link masses are not separate entries: every segment weighs density * A * L of Table 3.7 (2700 kg/m^3), lumped
# half at each end node (sma_gravity_wrench, build_sma_structure). Per leg: Wb1 116.6 g, Wb2 61.6 g, l11 = l12
# 19.7 g, l21 = l22 40.2 g, link 3 23.8 g, link 4 77.0 g (398.8 g, of which the grounded brackets carry half to the
# ground). Joint hardware (bearings, pins, screws) is not in this file: the twin's `preload_mass_scale` stands for it.
# chosen: 0.15 kg mobile platform with handle (the thesis's GE is not given); used by the gravity load case.
platform_mass: 0.15
gravity: [0, 0, -9.81]       # u3 is vertical: the hung weight pulls along -u3 (section 5.1)

load:
  force_n: 6.867             # 700 g (section 5.1)
