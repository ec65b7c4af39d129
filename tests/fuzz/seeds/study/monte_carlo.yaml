scenario: rig-p2
monte_carlo:
  count: 20
  seed: 7
  sampling: lhs
  keys:
    plant.fluid.bulk_modulus_Pa: {dist: uniform, min: 0.8e9, max: 1.4e9}
    plant.arm.payload_mass_kg: {dist: normal, mean: 5, sd: 2, min: 3, max: 6}
    plant.actuator1.leak_laminar_m3_s_Pa: {dist: lognormal, median: 1e-11, sigma: 0.7}
