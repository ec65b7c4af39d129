scenario: /dev/zero
optimize:
  measured: {file: /dev/zero, columns: [theta1]}
  variables: {control.joint1.kp: {min: 1, max: 10}}
  objective: {minimize: measured_rms}
