plant:
  valve1: &v {rated_flow_m3_s: 5e-4, spool_wn_rad_s: 900}
  valve2: *v
traj:
  line: {start_m: &p [0.55, 0.05], end_m: *p}
