# The simulated rig's calibration target (the demo calibrates config/rig_sim.yaml from rendered views of it): a
# donut-marked dot grid, DICe style. Format: calibration/README.md ("Targets").
# chosen: 15 x 11 dots at 10 mm pitch (140 x 100 mm, about 60 % of the cameras' 242 x 181 mm field at 550 mm), 5 mm
#   dots (33 px across at 550 mm), donut holes of 2.5 mm; the markers' L at grid (5,4)-(10,4)-(5,7) (arms of 5 and
#   3 pitches, so no sheared reading of the L fits the lattice).
name: sim-calibration-dots
kind: dots
dots: [15, 11]
pitch_mm: 10
donut: true
dot_diameter_mm: 5
hole_diameter_mm: 2.5
markers: {corner: [5, 4], x_end: [10, 4], y_end: [5, 7]}
