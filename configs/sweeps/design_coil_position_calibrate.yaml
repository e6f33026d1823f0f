# Design sweep (make sweep-design, part 2): the coil-set position from 50 to 95 mm against the
# 3R* calibration objective (eq. 9a) on Table I, with the fast CI calibration settings
# (a fine 12R reference instead of the rod). Each point has its own reference cache.
stage: calibrate
base: ../calibrate_ci.yaml
parameters:
  - {path: catheter.coil_sets.0.s_mm, linspace: [50.0, 95.0, 10]}
design: {kind: grid}
collect:
  - {name: objective, dataset: objective/total}
  - {name: tip_error_mean_mm, dataset: comparison/tip_error_mean_mm, reduce: last}
