# Worked example, step 3: every model under the measured currents (make example passes the paths).
catheter: catheter_two_segments.yaml
measured: ../../build/example/measured.h5
models:
  - {label: 3R, model: {type: prb, n: 3, layout: uniform}}
  - {label: 5R, model: {type: prb, n: 5, layout: uniform}}
  - {label: 3R* (calibrated), model: {type: prb, params: ../../build/example/params_3r.params.yaml}}
  - {label: 5R* (calibrated), model: {type: prb, params: ../../build/example/params_5r.params.yaml}}
  - {label: 20R centred, model: {type: prb, n: 20, layout: centered}}
solver: {warm_start: true}
figures: {time_indices: [4, 12]}    # Fig. 6 overlays need figures.rig and figures.frames_dir (a real rig)
