scenario: rig-p2
morris:
  trajectories: 3
  levels: 4
  seed: 2
  keys:
    plant.valve1.rated_flow_m3_s: &b {min: 2e-4, max: 6e-4, scale: log}
    plant.valve2.rated_flow_m3_s: *b
