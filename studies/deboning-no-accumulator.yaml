# The same cycle without the accumulator: the 10 L/min pump alone cannot cover the cycle's
# 17 L/min peak, and the supply sags (docs/control.md, "Sizing the power unit").
base: deboning
traj:
  cycle:
    cut_force_N: 50
plant:
  power_unit:
    enabled: true
    pump_flow_m3_s: 1.667e-4
    accumulator_volume_m3: 0
