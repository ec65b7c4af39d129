plant:
  arm: {base_angle_rad: 1e-310}
traj: {line: {end_m: [0.5, 1e-400]}}
