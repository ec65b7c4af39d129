# Auto-tuning the two joint PD loops for paper 000's line (conventional joint control on
# the compliant column): the gains and derivative times that minimise the RMS path error
# plus the settling time, with no chamber pressure above the supply (20.7 MPa gauge =
# 20.8 MPa absolute). Run: hscara optimize studies/line-gains.yaml -o line-gains.db
format: 1
name: line-gains
scenario: line-conventional
optimize:
  algorithm: cobyla
  variables:
    control.joint1.kp: {min: 4, max: 80, start: 18, scale: log}
    control.joint1.td_s: {min: 0.005, max: 0.2, start: 0.042, scale: log}
    control.joint2.kp: {min: 0.3, max: 10, start: 1.5, scale: log}
    control.joint2.td_s: {min: 0.005, max: 0.2, start: 0.05, scale: log}
  objective:
    # dimensionless: 1 cm of RMS path error weighs as much as 0.1 s of settling
    minimize: {rms_path_error: 100, t_settle: 10}
  constraints:
    max_chamber_pressure: {max: 2.08e7}
  budget: {evaluations: 80, time_s: 900}
  tolerance: {x_rel: 1e-3}
metrics: [rms_path_error, t_settle, max_path_dev, max_twist, peak_torque1, peak_torque2,
          max_chamber_pressure, min_chamber_pressure]
