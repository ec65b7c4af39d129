# Sizing the deboning line's power unit: pump delivery x accumulator volume for the
# deboning cycle at 100 parts/min with a 50 N cutting force (scenarios/deboning-50N.yaml:
# feed-forward, LQG damping and camera correction; a 14 MPa pre-charge). The cut's error,
# the supply pressure's sag and the energy per run of 5 parts tell which pump and
# accumulator the cycle needs (docs/control.md, "Sizing the power unit").
# Run: hscara sweep studies/deboning-power-unit.yaml -o power.db --plot power
#      hscara results power.db
format: 1
name: deboning-power-unit
scenario: ../scenarios/deboning-50N.yaml
grid:
  keys:
    plant.power_unit.pump_flow_m3_s: [1.0e-4, 1.667e-4, 2.333e-4, 3.0e-4]  # 6, 10, 14, 18 L/min
    plant.power_unit.accumulator_volume_m3: [0, 0.25e-3, 1.0e-3]         # none, 0.25 L, 1 L
metrics: [cut_rms_error, cut_max_error, min_supply_pressure, min_chamber_pressure,
          peak_supply_flow, hydraulic_energy, max_twist]
