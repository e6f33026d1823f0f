# The Cosserat rod (continuum reference model, docs/rod.md) of the prototype driven by
# the sample currents trajectory; same shape-set layout as the PRB run of simulate_demo.yaml.
catheter: catheter.yaml
model:
  type: rod
  rod:
    segments: 16            # multiple-shooting segments (plus one boundary per load point)
    steps_per_segment: 4    # fixed RK4 steps per segment
    coil_spread: false      # the coil set acts at its centre (its length_mm is 0 in catheter.yaml)
actuation:
  currents_csv: currents_demo.csv
solver: {warm_start: true}
output: {n_samples: 101}
