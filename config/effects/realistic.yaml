# A "realistic" combination (chosen, not identified): softer braked actuators (j1 rz at 60 %), a clearance of
# 50 um per axis, a 1 % camera-rig scale error and 10 um noise. See analysis/EFFECTS.md.
joint_stiffness:
  - {joint: j1, dof: rz, scale: 0.6}
clearance_mm: [0.05, 0.05, 0.05]
camera_scale: 1.01
noise_sigma_mm: 0.01
