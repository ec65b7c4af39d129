# Paper 001's largest envelope move as a scenario: the 1.13 m step of the actuator sizing
# study (hscara reproduce, docs/reproduce.md R6/R7). The arm-step preset on the rigid
# support at 20.7 MPa; joint 2 fixed at 54.8 deg, joint 1 stepping symmetrically about the
# middle of its stops to 10 deg short of each (+-40 deg), which at a reach of 0.879 m is a
# 1.13 m straight-line EE displacement.
base: arm-step
plant:
  supply_pressure_Pa: 2.07e+07
  column:
    segments: 0
traj:
  kind: step
  step:
    from_rad: [-0.6981317007977318, 0.9562881474689953]
    to_rad: [0.6981317007977318, 0.9562881474689953]
initial:
  from_traj: true
solver:
  duration_s: 1.2
