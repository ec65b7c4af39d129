scenario: rig-p2
description: [[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]
grid: {keys: {control.joint1.kp: [1]}}
