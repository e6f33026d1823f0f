# CI copy of workspace_prototype.yaml for the demo smoke test (tests/test_demo_pipeline.py: make demo
# WORKSPACE_CFG=configs/workspace_ci.yaml): the same prototype, box, thermal model and figures, a quarter of the samples.
catheter: catheter.yaml
model: {type: prb, n: 3, layout: uniform}
max_current_a: 0.2                 # |u_k| ≤ 0.2 A on every coil
sampling:
  n_samples: 1024                  # scrambled Sobol' (+ the 8 corners of the box)
  seed: 0
  ramp_steps: 8                    # each sample reached by a warm-started ramp from zero currents
  n_slices: 16                     # boundary: convex hull per slab along z
thermal:
  environment: still_water         # the paper's water tank (h = 500 W/m²K, docs/thermal.md)
  ambient_c: 20.0
  wire_gauge_awg: 38               # the prototype's 38-gauge enamelled copper wire
  dwell_s: 1.0
  max_rise_k: 10.0                 # flag samples whose steady rise exceeds 10 K
