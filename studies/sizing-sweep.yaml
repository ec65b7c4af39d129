# Paper 001's actuator sizing question as a sweep: the 1.13 m envelope move for nine
# actuator displacements D_M (both actuators, scaled geometrically with their masses and
# inertias) at the lab's 14.9 MPa and the paper's 20.7 MPa. The same cases as the sizing
# table of `hscara reproduce`. Run: hscara sweep studies/sizing-sweep.yaml -o sizing.db
format: 1
name: sizing-sweep
scenario: ../scenarios/envelope-move.yaml
grid:
  keys:
    plant.supply_pressure_Pa: [14.9e6, 20.7e6]
    actuators.displacement_m3_rad: [1.5e-5, 2.0e-5, 2.5e-5, 3.0e-5, 3.5e-5, 4.0e-5, 5.0e-5,
                                    6.5e-5, 8.0e-5]
metrics: [t_settle, move_avg_speed, peak_ee_speed, peak_joint_speed1, peak_joint_speed2,
          peak_torque1, peak_torque2, min_chamber_pressure, max_chamber_pressure]
