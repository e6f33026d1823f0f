# make contact: the rod (the continuum reference) under the currents from actuate_line.yaml,
# against the same wall; currents_csv is set by the Makefile to actuate's output.
catheter: ../catheter.yaml
model: {type: rod}
actuation: {currents_csv: ../currents_demo.csv}
solver: {warm_start: false}
contact:
  surface: {type: plane, point_mm: [0, 30, 0], normal: [0, -1, 0], stiffness_n_per_mm: rigid}
