plant: 1
control:
  joint1: 3
