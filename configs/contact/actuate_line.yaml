# make contact: currents that press the tip on a wall with 4 mN along a line of ablation
# lesions (the height along z left free), found with 3R and checked with 3R* and the rod.
catheter: ../catheter.yaml
model: {type: prb, n: 3}
path: {csv: line.csv}
contact_force:
  surface: {type: plane, point_mm: [0, 30, 0], normal: [0, -1, 0], stiffness_n_per_mm: rigid}
  force_n: 0.004
  free_tangent: [0, 0, 1]
evaluate_models:
  - {type: prb, params: ../prb_3r_star_paper.yaml}
  - {type: rod}
