scenario: rig-p2
grid:
  keys:
    control.joint1.td_s: {linspace: [0, 0.01, 3]}
    plant.fluid.bulk_modulus_Pa: {logspace: [1e8, 1e10, 3]}
    actuators.displacement_m3_rad: [8e-5]
    traj.line.end_m[1]: [0.25]
metrics: all
