# Identification from rig logs: the valve's real rated flow and the actuator's Coulomb
# friction of paper 001's rig, fitted to two logs at once (taken at 14.9 and at 10 MPa
# supply), each in the logger's own column names and units. The logs are synthetic
# (make_logs.py: hscara at 2.85e-4 m^3/s and 8 N m, plus Gaussian noise of 0.02 deg and
# 0.3 bar), so the fit can be checked against the truth:
#   hscara optimize studies/ident/rig-ident.yaml -o ident.db
# prints both parameters with their 95 % confidence intervals and correlation (stored in
# ident.db, tables estimates and estimate_correlation); docs/studies.md has the figures.
format: 1
name: rig-ident
scenario: rig-p2
set:
  solver.duration_s: 0.6
  # the tanh smoothing of sign(w) at 0.01 rad/s: RK4 at 10 us takes it with 10 N m
  plant.actuator1.friction_reg_speed_rad_s: 0.01
optimize:
  algorithm: bobyqa
  variables:
    plant.valve1.rated_flow_m3_s: {min: 2e-4, max: 4e-4, start: 3.1667e-4}
    plant.actuator1.coulomb_N_m: {min: 0, max: 20, start: 2}
  objective:
    minimize: measured_ssr
  measured:
    - file: rig-14.9MPa.csv
      columns:                   # record column: the log's "NAME [UNIT]"
        time: t_ms [ms]
        theta1: enc1_deg [deg]
        pa1: PA1_bar [bar]       # gauge, as the record's
        pb1: PB1_bar [bar]
      sigma: {theta1: 0.02, pa1: 0.3, pb1: 0.3}
    - file: rig-10MPa.csv
      set: {plant.supply_pressure_Pa: 10e6}
      columns:                   # record column: the log's "NAME [UNIT]"
        time: t_ms [ms]
        theta1: enc1_deg [deg]
        pa1: PA1_bar [bar]       # gauge, as the record's
        pb1: PB1_bar [bar]
      sigma: {theta1: 0.02, pa1: 0.3, pb1: 0.3}
  budget: {evaluations: 80}
  tolerance: {x_rel: 1e-6}
metrics: [measured_ssr, measured_rms]
