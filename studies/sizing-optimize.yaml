# Paper 001's actuator sizing answered by optimisation: the actuator displacement D_M
# (both actuators, scaled geometrically) and the valves' rated flow that make the 1.13 m
# envelope move fastest (highest average speed = 1.13 m / settling time) at 20.7 MPa,
# within the torque the paper's arm takes (|T1| <= 1500 N m, |T2| <= 500 N m; paper 001
# reports 1470 and 480 N m) and without cavitation (every chamber above 0.2 MPa
# absolute). Compare with the D_M sweep (sizing-sweep.yaml, hscara reproduce's R7).
# Run: hscara optimize studies/sizing-optimize.yaml -o sizing-opt.db
format: 1
name: sizing-optimize
scenario: ../scenarios/envelope-move.yaml
optimize:
  algorithm: multistart
  local: cobyla
  starts: 3
  seed: 1
  variables:
    actuators.displacement_m3_rad: {min: 1.5e-5, max: 8e-5, start: 4e-5, scale: log}
    valves.rated_flow_m3_s: {min: 1.5e-4, max: 1.2e-3, start: 3.1667e-4, scale: log}
  objective:
    maximize: move_avg_speed
  constraints:
    peak_torque1: {max: 1500}
    peak_torque2: {max: 500}
    min_chamber_pressure: {min: 2e5}
  budget: {evaluations: 90}
  tolerance: {x_rel: 1e-3}
metrics: [t_settle, move_avg_speed, peak_ee_speed, peak_torque1, peak_torque2,
          min_chamber_pressure, max_chamber_pressure]
