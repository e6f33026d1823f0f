# Compare the paper's models against the measured (reconstructed) shapes of the sample
# experiment, under the same currents (paper Sec. V-C, Figs. 4–6).
catheter: catheter.yaml
measured: ../build/demo/shapes_measured.h5
models:
  - {label: 3R, model: {type: prb, n: 3, layout: uniform}, color: tab:red}
  - {label: 6R, model: {type: prb, n: 6, layout: uniform}, color: tab:blue}
  - {label: 9R, model: {type: prb, n: 9, layout: uniform}, color: gold}
  - {label: 3R* (calibrated), model: {type: prb, params: ../build/demo/params_3r.params.yaml}, color: tab:green}
  - {label: 3R* (paper Table II), model: {type: prb, params: prb_3r_star_paper.yaml}, color: tab:purple}
  - {label: rod, model: {type: rod}, color: black}   # the nominal continuum model (the truth is a perturbed rod)
solver: {warm_start: true}
figures:
  time_indices: [5, 11]
  frames_dir: ../sample_data/frames
  rig: ../build/demo/rig.h5
