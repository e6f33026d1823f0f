# mricath actuate: currents that drive the tip around a circle (paper Figs. 2–3).
#
# The coil set makes no torque about B0 (+y), so the reachable tips form a 2-D
# surface that covers roughly ±60° around ±y (see docs/actuate.md). The circle is
# therefore centred off the axis, on the +y side, and matched in its plane
# (match: in_plane): seen along the catheter axis the tip follows the circle
# exactly; its height z follows the reachable surface (reported per point).
catheter: catheter.yaml
model: {type: rod}              # the continuum reference inverted for the currents (the paper's Fig. 2)
path:
  circle:
    center_mm: [0.0, 25.0, 97.4]  # catheter frame: 25 mm towards +y (along B0), about 4 mm above the unloaded tip
    radius_mm: 6.0
    normal: [0, 0, 1]             # matched in the x-y plane (the view along the catheter axis); z is free
    n_points: 24
  match: in_plane
solver:
  max_current_a: 0.3            # |u_k| ≤ 0.3 A on every coil
  reach_tol_mm: 1.0e-6
  current_regularization: 1.0   # smallest-norm currents among those giving the same shape
equilibrium: {warm_start: true}
evaluate_models:                # simulated under the rod's currents (the paper's Fig. 3)
  - {type: prb, n: 3}
  - {params: prb_3r_star_paper.yaml}
  - {params: prb_3r_star_paper.yaml}   # make demo sets this to the calibrated 3R* (params_3r.params.yaml), labelled "3R* (calibrated)"
output: {currents_csv: true, figures: true}
