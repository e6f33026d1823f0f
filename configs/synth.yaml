# mricath synth: the committed sample experiment (sample_data/), made by `make sample-data`.
# Rig: camera 6 m from the catheter looking along B0 (+y), 300 mm lens, 5 µm pixels
# (0.1 mm/px on the catheter); a 45° first-surface mirror beside the catheter (−x side).
seed: 4
truth:
  catheter: catheter.yaml
  # The prototype is deliberately not a PRB model: the Cosserat rod with perturbations —
  # E +3 %, G −4 %, a slight intrinsic curvature (~2 mm of tip offset unloaded) — and the
  # coil set's mass (catheter.yaml: estimated from the 38 AWG wire), as in the paper's Fig. 4.
  model:
    type: rod
    rod: {youngs_scale: 1.03, shear_scale: 0.96, intrinsic_curvature_per_mm: [0.0003, -0.0002, 0.0]}
  actuation:
    currents_csv: ../sample_data/currents.csv
  solver: {warm_start: true}
  output: {n_samples: 203}
camera:
  focal_mm: 301.2              # the true lens: nominal 300 mm, +0.4 %
  pixel_mm: 0.005
  width_px: 1500
  height_px: 1200
  principal_offset_px: [8.0, -5.0]
  distortion: [0.0, 0.0, 0.0, 0.0, 0.0]
  position_mm: [-61.5, -6000.0, 45.0]
  look_at_mm: [-61.5, 0.0, 45.0]
  up: [0.0, 0.0, -1.0]
  roll_deg: 0.25
mirror:
  center_mm: [-77.0, 1.0, 45.0]
  normal: [1.0, -1.02, 0.0]    # ~45.6° to the optical axis
  width_mm: 172.0
  height_mm: 132.0
  reflectance: 0.9
scene: {}
calibration:
  board: {nx: 8, ny: 5, square_mm: 4.5, margin_mm: 3.0}
  poses:
    - {tilt_deg: [0, 0, 0], center_mm: [-14, 0, 45]}
    - {tilt_deg: [17, 0, 0], center_mm: [-14, 4, 35]}
    - {tilt_deg: [-17, 6, 0], center_mm: [-12, -4, 58]}
    - {tilt_deg: [0, 20, 0], center_mm: [-14, 0, 70]}
    - {tilt_deg: [6, -20, 6], center_mm: [-15, 3, 25]}
  registration:               # the fiducial board in its fixture on the base mount (catheter frame)
    x_axis: [-1.0, 1.0, 0.0]
    y_axis: [0.0, 0.0, 1.0]
    origin_mm: [2.0, 11.0, 31.0]
output:
  dir: ../sample_data
  render_step_mm: 0.75
