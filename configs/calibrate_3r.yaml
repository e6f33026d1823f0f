# Calibrate a 3R PRB model (the paper's 3R*) against the Cosserat rod under Table I
# (paper Sec. IV, eq. 9). Run:  mricath calibrate configs/calibrate_3r.yaml -o build/calibrate/params_3r.h5
# The rod reference is computed once and cached in reference.h5 next to the output
# (keyed by a hash of catheter, loads, points and rod options; 6R and 9R reuse it).
catheter: catheter.yaml
loads: loads/table1.yaml          # 30 cases; group weights may be set there or below
group_weights: {}                 # e.g. {coil_fx: 0.5} to keep the large coil forces from dominating
points:                           # reference points P of eq. (9a) with weights α_i, β_i
  - {at: coil_set, alpha: 1.0, beta: 1.0}
  - {at: tip, alpha: 1.0, beta: 1.0}
params:
  n: 3
  name: 3R*
  min_link_mm: 0.1                # every link r_0..r_3 ≥ 0.1 mm; Σ r = 101.35 mm exactly (eq. 9b)
  bend_nmm_per_rad: [0.02, 50.0]
  twist_nmm_per_rad: [0.02, 50.0]
  separate_bend_xy: false
  log_scale: true
reference:
  model: {type: rod}              # the continuum reference model (paper ref. [11])
optimizer:
  particles: 40
  iterations: 60                  # the swarm finds the basin; the gradient polish the optimum (docs/calibration.md)
  seed: 0
  boundary: nearest
  early_stop: {ftol: 1.0e-6, patience: 30}
  polish: {method: gradient, max_iter: 100}
solver: {tol_residual_nmm: 1.0e-9, max_iter: 30, restarts: 1, penalty: 10.0}
comparison:
  uniform_baseline: true          # the uniform 3R of the paper
  models:
    - {name: "3R* (paper)", model: {params: prb_3r_star_paper.yaml}}
