# Design sweep (make sweep-design, part 1): the coil-set position from 50 to 95 mm against the
# reachable tip workspace at 0.3 A — how many of 24 points on a 25 mm circle of targets the 3R model's
# tip reaches (actuate's reach) and how far the others stay.
stage: actuate
base: ../actuate_circle_ci.yaml
parameters:
  - {path: catheter.coil_sets.0.s_mm, linspace: [50.0, 95.0, 10]}
design: {kind: grid}
fixed: ["evaluate_models=[]", "output.figures=false", "output.currents_csv=false", "path.circle.radius_mm=25.0",
        "path.circle.n_points=24"]
collect:
  - {name: n_reached, dataset: reached, reduce: count_true}
  - {name: mean_distance_mm, dataset: distance_mm, reduce: mean}
  - {name: max_current_a, dataset: currents_a, reduce: max}
