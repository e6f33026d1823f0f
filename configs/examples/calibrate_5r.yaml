# Worked example, step 2b: PSO of a 5R* model against the rod under the paper's Table I
# scheme rescaled to this catheter (every load at both coil sets and at the tip).
catheter: catheter_two_segments.yaml
loads: {scaled_from: ../loads/table1.yaml, reference_catheter: ../catheter.yaml}
# points: null → both coil-set centres and the tip
params: {n: 5, name: 5R*}
reference:
  model: {type: rod, rod: {segments: 16, steps_per_segment: 4}}
optimizer:
  particles: 16
  iterations: 30
  seed: 0
  early_stop: {ftol: 1.0e-6, patience: 10}
  polish: {method: nelder-mead, max_iter: 20}
solver: {tol_residual_nmm: 1.0e-9, max_iter: 30, restarts: 1}
comparison: {uniform_baseline: true}
