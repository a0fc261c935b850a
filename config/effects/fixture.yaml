# Fixture and load-line effects (chosen, not identified; see analysis/EFFECTS.md): a base that turns by 0.1 mrad
# per N m about the bracket centroid, the load line attached 3 mm beside and 2 mm below the wrist point, j1 brakes
# whose compliance grows with the crank angle (x e^0.26 = 1.3 at the +u faces, x 0.77 at the -u faces) and 10 um noise.
base_rotation_mrad_per_nm: [0.1, 0.1, 0.05]
load_offset_mm: [3, 0, -2]
joint_compliance_slope:
  - {joint: j1, dof: rz, at_edge: 0.26}
noise_sigma_mm: 0.01
