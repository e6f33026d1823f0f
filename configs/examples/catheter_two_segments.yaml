# Worked example (make example): a catheter that is not the paper's prototype.
# Two segments — a stiffer 60 mm shaft and a softer 20 mm distal section — and two coil
# sets, one on the shaft and one near the tip. Every physical field is required
# (docs/config-reference.md, `mricath config show catheter`).
name: two-segment, two-set example
segments:
  - name: shaft
    length_mm: 60.0
    outer_diameter_mm: 2.0
    inner_diameter_mm: 1.2
    youngs_modulus_mpa: 8.0
    poisson_ratio: 0.45            # G = E / (2 (1 + ν))
    density_kg_per_mm3: 1.12e-6
  - name: distal
    length_mm: 20.0
    outer_diameter_mm: 2.0
    inner_diameter_mm: 1.2
    youngs_modulus_mpa: 4.0
    poisson_ratio: 0.45
    density_kg_per_mm3: 1.12e-6
coil_sets:
  - name: mid
    s_mm: 40.0
    length_mm: 0.0
    mass_kg: null                  # estimated from the 38 AWG wire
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
  b0_t: [0.0, 3.0, 0.0]            # 3 T along +y
gravity:
  enabled: true
  direction: [0, 0, 1]             # hanging along +z
  fluid_density_kg_per_mm3: 1.0e-6 # in water
