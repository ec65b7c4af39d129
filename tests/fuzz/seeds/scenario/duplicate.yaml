solver:
  dt_s: 1e-5
  dt_s: 2e-5
