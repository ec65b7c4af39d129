traj:
  kind: table
  table: {file: "in \"q\" \L e9.csv", interpolation: hold}
control:
#  mode: oleonkpo_
  open_loop:
    file: cmd.csv
