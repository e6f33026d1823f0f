# make contact: the rod itself inverted for 4 mN along a short line on the wall (from a centred 10R
# surrogate); 3R, 3R*, 6R and 10R simulated under the rod's currents against the same wall, so each
# model's contact force is compared with the rod's (the target).
catheter: ../catheter.yaml
model: {type: rod}
path: {csv: line_rod.csv}
contact_force:
  surface: {type: plane, point_mm: [0, 30, 0], normal: [0, -1, 0], stiffness_n_per_mm: rigid}
  force_n: 0.004
  free_tangent: [0, 0, 1]
evaluate_models:
  - {type: prb, n: 3}
  - {type: prb, params: ../prb_3r_star_paper.yaml}
  - {type: prb, n: 6, layout: centered}
  - {type: prb, n: 10, layout: centered}
