# Worked example, step 4: currents for both coil sets that drive the tip around a circle
# (matched in its plane), inverted with the calibrated 5R*; the rod and 3R* evaluated.
catheter: catheter_two_segments.yaml
model: {type: prb, params: ../../build/example/params_5r.params.yaml}
path:
  circle: {center_mm: [0.0, 15.0, 70.0], radius_mm: 5.0, normal: [0, 0, 1], n_points: 16}
  match: in_plane
solver: {max_current_a: 0.05}
evaluate_models:
  - {type: prb, params: ../../build/example/params_3r.params.yaml}
  - {type: prb, n: 20, layout: centered}
output: {currents_csv: true, figures: true}
