plant:
  supply_pressure_Pa: "\