# The paper's optimal 3R* PRB parameters (Table II).
# The paper's unit "rad/Nmm" can only be N·mm/rad; k is read as (bend, twist) pairs
# per joint from the base: joint 1 (0.5441 bend, 0.3836 twist), joint 2 (0.4158, 0.8039),
# joint 3 (4.5943, 7.9468). Both bending axes get the bend value.
name: 3R* (paper Table II)
lengths_mm: [12.78, 57.55, 30.79, 0.23]
k_pairs_nmm_per_rad: [0.5441, 0.3836, 0.4158, 0.8039, 4.5943, 7.9468]
source: Table II of the paper (PSO against the continuum model of its ref. [11])
