# A shortened calibration for CI (smoke test): Table I, a fine 12R PRB reference
# (fast, no rod), a small swarm. Same format as calibrate_3r.yaml.
catheter: catheter.yaml
loads: loads/table1.yaml
points:
  - {at: coil_set}
  - {at: tip}
params: {n: 3, name: 3R*-ci}
reference:
  model: {type: prb, n: 12, layout: centered}
optimizer:
  particles: 12
  iterations: 25
  seed: 0
  early_stop: {ftol: 1.0e-6, patience: 10}
  polish: {method: l-bfgs-b, max_iter: 5}
solver: {tol_residual_nmm: 1.0e-9, max_iter: 30, restarts: 1}
comparison:
  uniform_baseline: true
  models:
    - {name: "3R* (paper)", model: {params: prb_3r_star_paper.yaml}}
