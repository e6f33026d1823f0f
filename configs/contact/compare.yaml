# make contact: 3R, 3R*, 6R and 10R against the rod pressing on the wall: shape and contact-force errors.
catheter: ../catheter.yaml
measured: rod.h5  # set by the Makefile
figures: {enabled: true}
contact:
  surface: {type: plane, point_mm: [0, 30, 0], normal: [0, -1, 0], stiffness_n_per_mm: rigid}
models:
  - {label: 3R, model: {type: prb, n: 3}}
  - {label: 3R*, model: {type: prb, params: ../prb_3r_star_paper.yaml}}
  - {label: 6R, model: {type: prb, n: 6, layout: centered}}
  - {label: 10R, model: {type: prb, n: 10, layout: centered}}
