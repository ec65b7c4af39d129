# Robustness of the full scheme with the LQG filter's torque-bias state on paper 000's line (line-full) to the plant alone deviating from the
# controller's model, with the controller sampled at 1 kHz (both sides know the period). The controller keeps its nominal belief (control.model.plant.*
# fixed below at the nominal plant: docs/control.md sec. 6) while a Latin-hypercube Monte
# Carlo moves the plant: payload +-20 %, column shear modulus +-10 %, each valve's rated
# flow +-10 %, each actuator's laminar leak x0.5 to x2 (log-normal about the nominal,
# truncated there), Coulomb friction 0 to 10 N m at each joint, bulk modulus 0.8 to
# 1.4 GPa, each valve's underlap 0 to 2 %.
#   hscara sweep studies/robust-line-1khz-bias.yaml -o robust-line-1khz-bias.db -j 2
#   hscara report robust-line-1khz-bias.db -o robust-line-1khz-bias-report   # percentiles, worst case, dominant key
#   hscara results robust-line-1khz-bias.db --sensitivity
# docs/control.md ("Robustness") has the figures measured with it.
format: 1
name: robust-line-1khz-bias
scenario: line-full
case_timeout_s: 600
set:
  # the LQG filter's torque-bias state (docs/control.md sec. 9): joint 1's unknown friction
  # estimated instead of read as twist
  control.damping.bias_torque_N_m: 200
  # the tanh smoothing of sign(w) at 0.01 rad/s instead of 0.001: with up to 10 N m of
  # Coulomb friction the default's eigenvalue (3.4e5 1/s at 6 N m) is beyond RK4 at 10 us
  plant.actuator1.friction_reg_speed_rad_s: 0.01
  plant.actuator2.friction_reg_speed_rad_s: 0.01
  control.sample_period_s: 1e-3
  # the twist LQG's default weights (3 mm, 0.15 m/s: designed at the 1 ms period, >= 6 dB
  # and 45 deg at valve 1 on the nominal plant), stated so the study does not move with them
  control.damping.ee_tol_m: 0.003
  control.damping.ee_rate_tol_m_s: 0.15
  # the controller's belief stays at the nominal plant whatever the plant does
  control.model.plant.arm.payload_mass_kg: 5
  control.model.plant.column.shear_modulus_Pa: 81e9
  control.model.plant.valve1.rated_flow_m3_s: 3.1666666666666665e-4
  control.model.plant.valve2.rated_flow_m3_s: 3.1666666666666665e-4
  control.model.plant.actuator1.leak_laminar_m3_s_Pa: 1e-11
  control.model.plant.actuator2.leak_laminar_m3_s_Pa: 1e-11
  control.model.plant.actuator1.coulomb_N_m: 0
  control.model.plant.actuator2.coulomb_N_m: 0
  control.model.plant.fluid.bulk_modulus_Pa: 1.0e9
  control.model.plant.valve1.underlap: 0
  control.model.plant.valve2.underlap: 0
monte_carlo:
  count: 64
  seed: 2026
  sampling: lhs
  keys:
    plant.arm.payload_mass_kg: {dist: uniform, min: 4, max: 6}
    plant.column.shear_modulus_Pa: {dist: uniform, min: 72.9e9, max: 89.1e9}
    plant.valve1.rated_flow_m3_s: {dist: uniform, min: 2.85e-4, max: 3.4833e-4}
    plant.valve2.rated_flow_m3_s: {dist: uniform, min: 2.85e-4, max: 3.4833e-4}
    plant.actuator1.leak_laminar_m3_s_Pa: {dist: lognormal, median: 1e-11, sigma: 0.34657, min: 0.5e-11, max: 2e-11}
    plant.actuator2.leak_laminar_m3_s_Pa: {dist: lognormal, median: 1e-11, sigma: 0.34657, min: 0.5e-11, max: 2e-11}
    plant.actuator1.coulomb_N_m: {dist: uniform, min: 0, max: 10}
    plant.actuator2.coulomb_N_m: {dist: uniform, min: 0, max: 10}
    plant.fluid.bulk_modulus_Pa: {dist: uniform, min: 0.8e9, max: 1.4e9}
    plant.valve1.underlap: {dist: uniform, min: 0, max: 0.02}
    plant.valve2.underlap: {dist: uniform, min: 0, max: 0.02}
metrics: [max_path_dev, rms_path_error, max_twist, hydraulic_energy]
# the goal of docs/control.md: the cases within it are counted by hscara report and
# hscara compare --robustness
goals:
  max_path_dev: {max: 5e-3}
