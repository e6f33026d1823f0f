# mricath control in force mode: regulate the prototype's tip contact force on a wall (issue 26; docs/control.md,
# "Force mode"). The wall of make contact's ablation line (y = 30 mm, rigid); the targets: 4 mN, then 6 mN, at a point
# of that line, the tip's position along the line (x) matched too. The true catheter is a 10R PRB with the control_prototype
# errors, a 50 ms lag and a 1.5 mm heartbeat pushing the base against the wall; the controller knows the nominal 3R model.
# Force sensing with each 10 Hz frame, 100 ms late, 0.2 mN noise.
catheter: catheter.yaml
plant:
  model: {type: prb, n: 10, layout: centered}
  lag_tau_s: 0.05
  errors:
    youngs_scale: 1.15
    shear_scale: 0.9
    length_scale: 1.01
    diameter_scale: 1.02
    coil_tilt_rad: 0.05
    b0_scale: 0.97
    b0_tilt_rad: 0.03
  base_motion:
    - {amplitude: 1.5, frequency_hz: 1.2, direction: [0, 1, 0]}     # heartbeat toward the wall, mm
measurement:
  imaging_rate_hz: 10
  latency_s: 0.1
  noise_mm: 0.2
  seed: 1
controller:
  model: {type: prb, n: 3}
  gain: 0.15
  max_current_a: 0.3
  slew_a_per_s: 2.0
  feedforward: true
contact:
  surface: {type: plane, point_mm: [0, 30, 0], normal: [0, -1, 0], stiffness_n_per_mm: rigid}
  targets:
    - {point_mm: [0.0, 30.0, 94.0], force_n: 0.004, hold_s: 5.0}
    - {point_mm: [0.0, 30.0, 94.0], force_n: 0.006, hold_s: 5.0}
  tangent: [1, 0, 0]
  match_tangent: true
  max_force_n: 0.01
  settle_tol_n: 0.0005
  force_noise_n: 0.0002
timing: {duration_s: 10.0, dt_s: 0.02}
metrics: {from_s: 1.0}
