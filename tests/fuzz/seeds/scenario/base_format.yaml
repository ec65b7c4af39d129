format: 1
base: rig-p2
solver:
  duration_s: 0.25
