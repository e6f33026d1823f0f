# A catheter that is not the paper's: a thinner, stiffer tube with two coil sets.
# Every physical field is required (docs/config-reference.md, `mricath config show catheter`).
name: two-set example
tube:
  outer_diameter_mm: 2.0
  inner_diameter_mm: 1.2
  length_mm: 80.0
  youngs_modulus_mpa: 8.0
  poisson_ratio: 0.45          # G = E / (2 (1 + ν)) = 2.76 MPa
  density_kg_per_mm3: 1.12e-6
coil_sets:
  - name: mid
    s_mm: 40.0
    length_mm: 0.0
    mass_kg: null
    coils:
      - {name: mid_axial, turns: 100, area_mm2: 15.55, axis_body: [0, 0, 1]}
      - {name: mid_side_x, turns: 30, area_mm2: 48.02, axis_body: [1, 0, 0]}
      - {name: mid_side_y, turns: 30, area_mm2: 48.02, axis_body: [0, 1, 0]}
  - name: distal
    s_mm: 75.0
    length_mm: 0.0
    mass_kg: null
    coils:
      - {name: tip_axial, turns: 100, area_mm2: 15.55, axis_body: [0, 0, 1]}
      - {name: tip_side_x, turns: 30, area_mm2: 48.02, axis_body: [1, 0, 0]}
      - {name: tip_side_y, turns: 30, area_mm2: 48.02, axis_body: [0, 1, 0]}
field:
  b0_t: [0.0, 3.0, 0.0]
gravity:
  enabled: true
  direction: [0, 0, 1]
  fluid_density_kg_per_mm3: 1.0e-6
