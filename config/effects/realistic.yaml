# A "realistic" combination for the demo (chosen, not a blind truth). The joint scales were tuned by hand so that
# the twin's along-load displacements at the 11 measured nodes quoted in the thesis (measured_extremes.csv,
# on_grid = yes) come within 0.61 mm rms of them (the nominal thesis joint set misses them by 2.1 mm rms):
# the braked actuators are 5x and the elbow tilts 6x stiffer than the thesis's single-node identification.
# On top: a clearance of 30 um per axis and 10 um measurement noise. See analysis/EFFECTS.md.
joint_stiffness:
  - {joint: j1, dof: rz, scale: 5}
  - {joint: j6, dof: rx, scale: 6}
  - {joint: j6, dof: ry, scale: 6}
clearance_mm: [0.03, 0.03, 0.03]
noise_sigma_mm: 0.01
