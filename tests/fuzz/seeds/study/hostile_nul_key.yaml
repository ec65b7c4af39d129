"scen\0ario": rig-p2
grid: {keys: {control.joint1.kp: [1]}}
