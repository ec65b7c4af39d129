traj:
  kind: table
  table: {file: "in \"q\" \\ \u00e9.csv", interpolation: hold}
control:
  mode: open_loop
  open_loop:
    file: cmd.csv
