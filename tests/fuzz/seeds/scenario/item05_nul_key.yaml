"plant\0x":
  supply_pressure_Pa: 1e7
