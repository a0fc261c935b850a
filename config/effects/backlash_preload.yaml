# Joint backlash with the gravity preload (chosen, not identified): a 0.3 mrad half-gap in each braked actuator
# (j1 rz, the thesis's KQ4 as contact stiffness) and 2 mrad in leg 1's W_p tilt, measured from the state under the
# links' and platform's weight, with 10 um noise. See analysis/EFFECTS.md, "Non-linear effects".
joint_gaps:
  - {joint: j1, dof: rz, leg: 1, half_gap_mrad: 0.3}
  - {joint: j1, dof: rz, leg: 2, half_gap_mrad: 0.3}
  - {joint: j1, dof: rz, leg: 3, half_gap_mrad: 0.3}
  - {joint: j5, dof: rx, leg: 1, half_gap_mrad: 2}
gravity_preload: true
noise_sigma_mm: 0.01
