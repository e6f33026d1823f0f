# The paper's prototype in water stepped into a wall (issue 25; docs/dynamics.md, "Contact"): the axial coil steps
# to 0.05 A at t = 0.05 s, which would swing the tip 34.7 mm along +y; a compliant wall (tissue-like, 0.1 N/mm)
# at y = 20 mm stops it. Coulomb friction μ = 0.3 regularized over ε = 0.5 mm/s; Hunt–Crossley damping
# d = 0.05 s/mm. The fluid as configs/dynamics/prototype_step_water.yaml. The time step resolves the contact:
# the summary prints the contact frequency f_c = √(k/m_eff)/2π and the steps per contact period (≥ 10 or flagged).
catheter: ../catheter.yaml
model: {type: prb, n: 10, layout: coil_aware}
output: {n_samples: 41}
contact:
  surface: {type: plane, point_mm: [0.0, 20.0, 0.0], normal: [0.0, -1.0, 0.0], stiffness_n_per_mm: 0.1}
  friction_coefficient: 0.3
dynamics:
  t_end_s: 1.0
  dt_s: 0.00025          # f_c ≈ 306 Hz at the deepest indentation: 13 steps per contact period
  method: sdirk2
  start_at_equilibrium: true
  fluid:
    added_mass_coefficient: 1.0
    drag_coefficient: 1.2
    linear_drag_ns_per_mm2: 0.0
    kelvin_voigt_time_s: 0.002
    rotary_inertia: true
  currents:
    step: {time_s: 0.05, before_a: [0.0, 0.0, 0.0], after_a: [0.05, 0.0, 0.0]}
  contact:
    damping_s_per_mm: 0.05
    friction_velocity_mm_per_s: 0.5
