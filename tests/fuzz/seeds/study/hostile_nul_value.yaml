scenario: "rig-p2\0.yaml"
grid: {keys: {control.joint1.kp: [1]}}
