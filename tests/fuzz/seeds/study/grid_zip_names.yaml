format: 1
name: zip
scenario: line-conventional
set:
  solver.duration_s: 0.5
  traj.line.end_m: [0.55, 0.2]
case_timeout_s: 30
grid:
  mode: zip
  keys:
    control.mode: [conventional, compensated]
    control.joint1.kp: [10, 20]
metrics: [t_reach, peak_torque1]
