# The simulated stereo rig: what the twin's two cameras really are (the truth the renderer uses; a calibration of
# rendered target views should recover it). Format: vision/README.md ("The rig file"). The rig frame is the left
# camera's frame (x right, y down, z along its optical axis).
#
# From the thesis (ch. 4, Table 4.2): two Teledyne Dalsa Genie C1600 (1600 x 1200 px, 4.4 um pixels) with Fujinon
# HF16HA-1B 16 mm lenses, so f = 16 mm / 4.4 um = 3636 px; camera y points opposite the device's u3 (Fig. 4.6).
# chosen: the pair looks along +u2 at the plate from the u2 < 160 mm side, converged by 30 degrees (15 degrees each
#   side of the view axis), 550 mm from the plate at the centre node, so the baseline is 2 x 550 x sin 15 = 284.7 mm.
#   Why 550 mm and not the thesis's 295-394 mm: the plate moves with the wrist over the whole 120 mm workspace cube
#   and both cameras must see all four circles at all 27 nodes; the 1200 px side sees 0.33 x the distance, so the
#   nearest node plane (u2 = 160 mm) must be >= ~470 mm away. Here the plate is 473-627 mm from the cameras and keeps
#   >= 45 px from every image border at every node (test RigFile.SimRigSeesThePlateAtEveryThesisNode).
# chosen: each camera's intrinsics and distortion differ a little from nominal (as real ones do), so that a
#   calibration has something to find.
format: stiffscope-rig-1
name: sim-genie-c1600-pair
cameras:
  - name: left
    connection: {kind: sim}
    image_size_px: [1600, 1200]
    pixel_pitch_um: 4.4
    intrinsics: {fx_px: 3632.8, fy_px: 3633.9, cx_px: 801.7, cy_px: 597.2}
    distortion: {k1: -0.052, k2: 0.018, p1: 0.00012, p2: -0.00008, k3: 0}
    cam_from_rig: {rotation_vector_rad: [0, 0, 0], translation_mm: [0, 0, 0]}
  - name: right
    connection: {kind: sim}
    image_size_px: [1600, 1200]
    pixel_pitch_um: 4.4
    intrinsics: {fx_px: 3641.5, fy_px: 3640.6, cx_px: 796.4, cy_px: 603.8}
    distortion: {k1: -0.047, k2: 0.011, p1: -0.00006, p2: 0.00011, k3: 0}
    # 30 degrees about the left camera's y axis; the right camera sits 275 mm to the left camera's right and 73.7 mm
    # further forward, both aimed at the plate's centre at the centre node.
    cam_from_rig: {rotation_vector_rad: [0, 0.523598775598299, 0], translation_mm: [-275, 0, 73.6860279185587]}
# The device axes seen from the rig (the twin's truth; a real rig learns them from a sweep, calibration/README.md):
# p_device = R p_rig + t, with the left camera at (77.65, -341.26, 220) mm in the device frame.
device:
  device_from_rig: {rotation_vector_rad: [-1.56100873559529, 0.205510698796862, -0.205510698796862],
                    translation_mm: [77.6495251936136, -341.259204458988, 220]}
  fit_rms_mm: 0
plate:
  # chosen: the four-circle plate (config/four_circle.yaml) faces -u2 (the cameras) on the platform, its centroid 30 mm
  # in front of W_r; its x runs along +u1 and its y along -u3. Circle 0 is then at W_r + (-15, -30, 10) mm.
  wrist_from_plate_mm: [15, 30, -10]
  device_from_plate_rotation_vector_rad: [-1.5707963267948966, 0, 0]
  note: "chosen: the plate's mount on the platform is not measured; W_r - circle 0 = (15, 30, -10) mm in the device axes"
