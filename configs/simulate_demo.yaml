# A 3R PRB model of the prototype driven by the sample currents trajectory.
catheter: catheter.yaml
model: {type: prb, n: 3, layout: uniform}
actuation:
  currents_csv: currents_demo.csv
solver: {warm_start: true}
output: {n_samples: 101}
