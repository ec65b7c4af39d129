# Which tolerance matters for the compensated line? A Latin-hypercube Monte Carlo over
# the oil's bulk modulus, the payload, the supply pressure and the valves' rated flow,
# ranked by standardised regression coefficients:
#   hscara sweep studies/line-montecarlo.yaml -o line-mc.db --plot line-mc
#   hscara results line-mc.db --sensitivity
format: 1
name: line-montecarlo
scenario: line-compensated
monte_carlo:
  count: 64
  seed: 2026
  sampling: lhs
  keys:
    plant.fluid.bulk_modulus_Pa: {dist: uniform, min: 0.7e9, max: 1.4e9}
    plant.arm.payload_mass_kg: {dist: normal, mean: 5, sd: 0.5, min: 3.5, max: 6.5}
    plant.supply_pressure_Pa: {dist: normal, mean: 20.7e6, sd: 0.5e6, min: 19e6, max: 22e6}
    valves.rated_flow_m3_s: {dist: lognormal, median: 3.1667e-4, sigma: 0.05}
metrics: [max_twist, max_twist_deflection, rms_path_error, t_settle, peak_torque1,
          hydraulic_energy]
