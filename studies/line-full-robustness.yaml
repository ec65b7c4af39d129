# How much model error does the full scheme tolerate on paper 000's line at the planner's
# minimum time x 1.2? The controller keeps its nominal model (control.model.plant.* fixed
# at the nominal values below) while a Latin-hypercube Monte Carlo moves the plant: the
# payload, the column's shear modulus, both valves' rated flow and the oil's bulk modulus,
# each by about its tolerance on a real cell:
#   hscara sweep studies/line-full-robustness.yaml -o robust.db -j 2
#   hscara results robust.db --sensitivity
# Measured: max_path_dev median 6.7 mm (2.9 to 17.2 mm; 18 of 64 cases under the 5 mm goal)
# where the nominal plant gives 0.35 mm. The path error grows with a deviation of either
# sign, so its linear sensitivities explain little (R^2 0.06); the twist is linear (R^2
# 0.89: the column's stiffness first, then the payload).
# (docs/control.md sec. 6 has the one-at-a-time table of the same deviations.)
format: 1
name: line-full-robustness
scenario: line-full
set:
  control.model.plant.arm.payload_mass_kg: 5
  control.model.plant.column.shear_modulus_Pa: 81e9
  control.model.plant.valve1.rated_flow_m3_s: 3.1666666666666665e-4
  control.model.plant.valve2.rated_flow_m3_s: 3.1666666666666665e-4
  control.model.plant.fluid.bulk_modulus_Pa: 1.0e9
monte_carlo:
  count: 64
  seed: 2026
  sampling: lhs
  keys:
    plant.arm.payload_mass_kg: {dist: uniform, min: 4.5, max: 5.5}
    plant.column.shear_modulus_Pa: {dist: uniform, min: 73e9, max: 89e9}
    valves.rated_flow_m3_s: {dist: uniform, min: 2.85e-4, max: 3.48e-4}
    plant.fluid.bulk_modulus_Pa: {dist: uniform, min: 0.8e9, max: 1.2e9}
metrics: [max_path_dev, rms_path_error, max_twist, hydraulic_energy]
