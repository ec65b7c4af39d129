scenario: line-conventional
set:
  traj.waypoints.points_m: [[0.5, 0.1], [0.6, 0.2]]
optimize:
  algorithm: multistart
  local: cobyla
  starts: 2
  seed: 3
  variables:
    control.joint1.kp: {min: 4, max: 60, start: 10, scale: log}
    initial.theta_rad[0]: {min: -0.8, max: 0.8}
  objective:
    minimize: {rms_path_error: 1, peak_torque1: 1e-3}
  constraints:
    final_error_pos: {max: 0.05}
    peak_spool: {min: 0, max: 1}
  budget: {evaluations: 12, time_s: 60}
  tolerance: {x_rel: 1e-8, f_rel: 0, f_abs: 0}
