plant:
  arm:
    base_angle_rad: 6.283185307179586
