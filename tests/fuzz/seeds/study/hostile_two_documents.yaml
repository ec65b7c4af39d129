scenario: rig-p2
grid: {keys: {control.joint1.kp: [1]}}
---
scenario: rig-p2
