# Short CI variant of actuate_circle.yaml: a 3R PRB model inverted on 12 points,
# the paper's 3R* evaluated under its currents.
catheter: catheter.yaml
model: {type: prb, n: 3}
path:
  circle: {center_mm: [0.0, 25.0, 97.4], radius_mm: 6.0, normal: [0, 0, 1], n_points: 12}
  match: in_plane
solver: {max_current_a: 0.3}
evaluate_models:
  - {params: prb_3r_star_paper.yaml}
  - {type: prb, n: 6}
  - {params: prb_3r_star_paper.yaml}   # make demo sets this to the calibrated 3R* (params_3r.params.yaml)
output: {currents_csv: true, figures: true}
