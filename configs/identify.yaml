# mricath identify: physical parameters of the rod model from the measured shapes of the sample
# experiment (make demo sets measured to its reconstruction). The truth is synth's (configs/synth.yaml):
# E +3 %, G −4 %, intrinsic curvature [0.0003, −0.0002] 1/mm, B0 and the coil axes as nominal; the
# base offset of a reconstruction is its registration error (no truth for it).
catheter: catheter.yaml
measured: ../build/demo/shapes_measured.h5
truth: synth.yaml
parameters:                 # names: docs/identify.md; those not listed stay at their nominal values
  E_mpa: {}
  G_mpa: {}
  curvature_x_per_mm: {}
  curvature_y_per_mm: {}
  b0_tilt_a_deg: {}
  b0_tilt_b_deg: {}
  base_rx_deg: {}
  base_ry_deg: {}
  base_rz_deg: {}
  base_x_mm: {}
  base_y_mm: {}
  base_z_mm: {}
  recon_scale_x_pct: {}     # self-calibration: the reconstruction's scale per view (x direct, y mirror) and along z
  recon_scale_y_pct: {}
  recon_scale_z_pct: {}
fit:
  frames: null              # every valid frame: the frame sandwich needs more frames (16) than free parameters (15)
  points: 10
  covariance: frames_cr3    # errors correlated along each frame's curve, each frame's leverage removed (docs/identify.md)
  common_error:             # the reconstruction's frame-common error field, marginalized (docs/identify.md)
    sd_mm: null             # no prior: σ_c estimated from the residuals (a bias field measured on the rig: its RMS)
    length_mm: 30.0         # its correlation length along the arc (about a third of the catheter's 101 mm)
profile: []                 # e.g. [E_mpa]: a profile-likelihood plot and interval (a refit per grid point)
