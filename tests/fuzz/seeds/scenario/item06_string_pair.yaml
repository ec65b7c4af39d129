traj:
  line:
    end_m: ["0.4, 0.5"]
