scenario: rig-p2
name: "gains Ã("
grid: {keys: {control.joint1.kp: [1]}}
