# The deboning cycle as a design study: 100 parts/min on a 0.5 m/s conveyor, a 50 N
# cutting force, and the power unit that has to feed it (docs/control.md, "Sizing the power
# unit"). Run it:      build/hscara run studies/deboning.yaml -o out
# Plan / check it:     build/hscara plan studies/deboning.yaml
# Vary one key:        build/hscara run studies/deboning.yaml --set plant.power_unit.pump_flow_m3_s=1e-4
# (A study file format with sweeps is being built separately; this is a scenario file.)
base: deboning
traj:
  cycle:
    station_m: [0.40, 0.65]      # where the knife meets each part, fixed frame
    home_m: [0.45, 0.60]         # where it rests between cuts
    conveyor_direction_rad: 0
    conveyor_speed_m_s: 0.5
    pitch_m: 0.3                 # 0.6 s a part: 100 parts/min
    cut_length_m: 0.15
    cut_time_s: 0.2
    cut_direction_rad: -1.5707963267948966   # across the belt, towards the robot
    cut_force_N: 50
    count: 5
plant:
  power_unit:
    enabled: true
    pump_flow_m3_s: 1.667e-4     # 10 L/min: the cycle's mean draw is ~5 L/min
    accumulator_volume_m3: 1.0e-3
    precharge_Pa: 1.4e+07
    line_resistance_Pa_s_m3: 1.5e+09
