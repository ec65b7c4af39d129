plant:
  supply_pressure_Pa: "1e7\0x"
