# make paper: the comparison at full settings, with the rod and the 6R*/9R* calibrations.
catheter: catheter.yaml
measured: ../build/paper/shapes_measured.h5
models:
  - {label: 3R, model: {type: prb, n: 3, layout: uniform}, color: tab:red}
  - {label: 6R, model: {type: prb, n: 6, layout: uniform}, color: tab:blue}
  - {label: 9R, model: {type: prb, n: 9, layout: uniform}, color: gold}
  - {label: 3R* (calibrated), model: {type: prb, params: ../build/paper/params_3r.params.yaml}, color: tab:green}
  - {label: 3R* (paper Table II), model: {type: prb, params: prb_3r_star_paper.yaml}, color: tab:purple}
  - {label: 6R* (calibrated), model: {type: prb, params: ../build/paper/params_6r.params.yaml}, color: tab:cyan}
  - {label: 9R* (calibrated), model: {type: prb, params: ../build/paper/params_9r.params.yaml}, color: tab:olive}
  - {label: rod, model: {type: rod}, color: black}
solver: {warm_start: true}
figures:
  time_indices: [5, 11]
  frames_dir: ../sample_data/frames
  rig: ../build/paper/rig.h5
