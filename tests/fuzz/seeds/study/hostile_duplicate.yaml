scenario: rig-p2
grid:
  keys:
    control.joint1.kp: [1]
    control.joint1.kp: [2]
