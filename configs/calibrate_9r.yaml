# Calibrate a 9R PRB model against the Cosserat rod under Table I, the same way as
# calibrate_3r.yaml (same reference cache), to see what calibration buys at n = 9.
catheter: catheter.yaml
loads: loads/table1.yaml
points:
  - {at: coil_set, alpha: 1.0, beta: 1.0}
  - {at: tip, alpha: 1.0, beta: 1.0}
params: {n: 9, name: 9R*, min_link_mm: 0.1, bend_nmm_per_rad: [0.02, 50.0], twist_nmm_per_rad: [0.02, 50.0]}
reference:
  model: {type: rod}
optimizer:
  particles: 60
  iterations: 100
  seed: 0
  early_stop: {ftol: 1.0e-6, patience: 40}
  polish: {method: gradient, max_iter: 100}
solver: {tol_residual_nmm: 1.0e-9, max_iter: 30, restarts: 1}
comparison:
  uniform_baseline: true
  models:
    - {name: 3R uniform, model: {type: prb, n: 3, layout: uniform}}
    - {name: "3R* (paper)", model: {params: prb_3r_star_paper.yaml}}
