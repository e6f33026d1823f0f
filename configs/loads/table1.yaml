# The paper's Table I: external loads used to optimize the PRB parameters.
# Forces in N, torques in N·mm. Five linearly spaced values between min and max; each
# component is applied alone, except the tip's compressive f_z, which is applied together
# with an equal f_x (which keeps the catheter from buckling). 6 groups × 5 = 30 cases.
#
# Frame: every wrench is world-fixed (a dead load) in the catheter frame: origin at the
# base mount, z along the unloaded catheter (base → tip), y along B0.
# Signs: f_x, τ_x, τ_z are positive along +x, +x, +z. The tip f_z is a contact force that
# pushes the tip toward the base, so it is compressive: −z.
name: table1
description: Paper Table I loads (coil set at 72.9 mm, tip at 101.35 mm), world-fixed wrenches.
groups:
  - {name: coil_fx,   at: coil_set, direction: [1, 0, 0, 0, 0, 0],  linspace: [0.01, 0.50, 5],   unit: N}
  - {name: coil_tx,   at: coil_set, direction: [0, 0, 0, 1, 0, 0],  linspace: [0.01, 0.20, 5],   unit: N·mm}
  - {name: coil_tz,   at: coil_set, direction: [0, 0, 0, 0, 0, 1],  linspace: [0.001, 0.020, 5], unit: N·mm}
  - {name: tip_fx,    at: tip,      direction: [1, 0, 0, 0, 0, 0],  linspace: [0.001, 0.020, 5], unit: N}
  - {name: tip_fz_fx, at: tip,      direction: [1, 0, -1, 0, 0, 0], linspace: [0.001, 0.005, 5], unit: N}
  - {name: tip_tz,    at: tip,      direction: [0, 0, 0, 0, 0, 1],  linspace: [0.01, 0.20, 5],   unit: N·mm}
