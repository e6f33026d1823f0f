# Tolerance study of the prototype (make sweep-tolerance): how manufacturing tolerances
# spread the tip along the sample currents trajectory. Each tolerance is a normal
# distribution with σ equal to the tolerance; 200 random samples, seeded.
stage: simulate
base: ../simulate_demo.yaml            # the 3R PRB model under configs/currents_demo.csv (16 time indices)
parameters:
  - {path: catheter.tube.youngs_modulus_mpa, normal: [5.05, 0.2525]}   # E ± 5 %
  - {path: catheter.tube.shear_modulus_mpa, normal: [1.87, 0.0935]}    # G ± 5 %
  - {path: catheter.tube.outer_diameter_mm, normal: [3.18, 0.05]}      # OD ± 0.05 mm
  - {path: catheter.coil_sets.0.s_mm, normal: [72.9, 1.0]}             # coil-set position ± 1 mm
design: {kind: random, samples: 200, seed: 0}
fixed: ["output.n_samples=21"]
collect:
  - {name: tip_x_mm_t5, dataset: tip/position_mm, index: [5, 0]}
  - {name: tip_y_mm_t5, dataset: tip/position_mm, index: [5, 1]}
  - {name: tip_x_mm_t11, dataset: tip/position_mm, index: [11, 0]}
  - {name: tip_y_mm_t11, dataset: tip/position_mm, index: [11, 1]}
  - {name: tip_z_mm_t11, dataset: tip/position_mm, index: [11, 2]}
