# The catheter prototype of the paper (Table III) and the environment of its experiment.
# Units are in the key names: mm, MPa, kg, T, m/s².
name: prototype (paper Table III)
tube:
  outer_diameter_mm: 3.18      # QOSINA T2011 silicone tube
  inner_diameter_mm: 1.98
  length_mm: 101.35
  youngs_modulus_mpa: 5.05
  shear_modulus_mpa: 1.87      # the paper prints "Unit"; it is MPa
  density_kg_per_mm3: 1.12e-6  # silicone
coil_sets:
  - name: coil_set
    s_mm: 72.9                 # distance of the coil set from the base
    length_mm: 0.0             # treated as a point
    mass_kg: null              # null: estimated from 38 AWG copper wire (~0.21 g, see docs/physics.md)
    coils:
      - {name: axial, turns: 100, area_mm2: 15.55, axis_body: [0, 0, 1]}
      - {name: side_x, turns: 30, area_mm2: 48.02, axis_body: [1, 0, 0]}
      - {name: side_y, turns: 30, area_mm2: 48.02, axis_body: [0, 1, 0]}
field:
  b0_t: [0.0, 3.0, 0.0]        # 3 T along +y
gravity:
  enabled: true
  direction: [0, 0, 1]         # the catheter hangs down along +z into a water tank
  acceleration_mps2: 9.80665
  fluid_density_kg_per_mm3: 1.0e-6   # water: buoyancy
