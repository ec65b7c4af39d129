# hscara scenario: every key, SI units (the unit ends each key's name).
# Comments: unit, valid range, description. A file may give any subset of the
# keys, and 'base: NAME' to start from a preset instead of the default.
format: 1                                       # version of the keys' names (older5files are migrated)
plant:
  supply_pressure_Pa: 2.07e+07                  # Pa (0, 1e+08): supply pressure, GAUGE (20.7e6)
  tank_pressure_Pa: 0                           # Pa [-91192.5, 1e+08]: return line pressure, GAUGE
  fluid:
    density_kg_m3: 870                          # kg/m^3 (0, 10000]: oil density (870 for ISO VG 32)
    viscosity_m2_s: 3.2e-05                     # m^2/s (0, 0.01]: kinematic viscosity (32e-6 for ISO VG 32 at 40 C)
    bulk_modulus_Pa: 1e+09                      # Pa (0, 1e+10]: effective bulk modulus of the air-free liquid and housing
    air_fraction: 0.005                         # - [0, 0.5): entrained air volume fraction at air_ref_pressure; 0 = no air model
    air_ref_pressure_Pa: 101325                 # Pa (0, 1e+08]: ABSOLUTE pressure where air_fraction is given
    polytropic_index: 1                         # - [1, 1.4]: gas law exponent of the air: 1 isothermal, 1.4 adiabatic
    discharge_coeff: 0.61                       # - (0, 1]: discharge coefficient Cd of the spool ports
  valve1:
    rated_flow_m3_s: 0.00031666666666666665     # m^3/s (0, 0.1]: flow at full opening and rated_dp (38 L/min = 6.33e-4)
    rated_dp_Pa: 7e+06                          # Pa (0, 1e+08]: total valve pressure drop of rated_flow (7e6 for the G761)
    rated_current_A: 0.04                       # A (0, 10]: coil current for full opening
    coil_mode: voltage                          # voltage | current: coil driven by a voltage (L-R circuit) or by a current amplifier
    coil_resistance_ohm: 80                     # ohm (0, 100000]: coil resistance (coils as connected)
    coil_inductance_H: 0.22                     # H [0, 100]: coil inductance
    amp_time_constant_s: 0                      # s [0, 1]: current mode: amplifier lag; 0 = ideal
    spool_order: 2                              # 1 | 2: spool dynamics: first- or second-order lag on the coil current
    spool_time_constant_s: 0.0013262911924324613 # s (0, 1]: first-order spool lag
    spool_wn_rad_s: 1256.6370614359173          # rad/s (0, 1e+06]: second-order spool natural frequency
    spool_zeta: 1.0509255180289632              # - (0, 100]: second-order spool damping ratio
    spool_rate_limit_1_s: 0                     # 1/s [0, 1e+06]: largest spool speed in strokes/s (pilot-flow saturation); 0 = none
    transition_dp_Pa: 100000                    # Pa (0, 1e+08]: laminar-turbulent transition of the land orifices
    underlap: 0                                 # - [0, 0.2): land underlap as a fraction of the rated stroke; 0 = critically lapped
    command_limit: 0                            # V or A [0, 1000]: command saturation (V in voltage mode, A in curnert mode); 0 = rated command
  valve2:
    rated_flow_m3_s: 0.00031666666666666665     # m^3/s (0, 0.1]: flow at full opening and rated_dp (38 L/min = 6.33e-4)
    rated_dp_Pa: 7e+06                          # Pa (0, 1e+08]: total valve pressure drop of rated_flow (7e6 for the G761)
    rated_current_A: 0.04                       # A (0, 10]: coil current for full opening
    coil_mode: voltage                          # voltage | current: coil driven by a voltage (L-R circuit) or by a current amplifier
    coil_resistance_ohm: 80                     # ohm (0, 100000]: coil resistance (coils as connected)
    coil_inductance_H: 0.22                     # H [0, 100]: coil inductance
    amp_time_constant_s: 0                      # s [0, 1]: current mode: amplifier lag; 0 = ideal
    spool_order: 2                              # 1 | 2: spool dynamics: first- or second-order lag on the coil current
    spool_time_constant_s: 0.0013262911924324613 # s (0, 1]: first-order spool lag
    spool_wn_rad_s: 1256.6370614359173          # rad/s (0, 1e+06]: second-order spool natural frequency
    spool_zeta: 0.0509255180289632              # - (0, 100]: second-order spool damping ratio
    spool_rate_limit_1_s: 0                     # 1/s [0, 1e+06]: largest spool speed in strokes/s (pilot-flow saturation); 0 = none
    transition_dp_Pa: 100000                    # Pa (0, 1e+08]: laminar-turbulent transition of the land orifices
    underlap: 0                                 # - [0, 0.2): land underlap as a fraction of the rated stroplant:
  valve1: &v {rated_flow_m3_s: 5e-4, spool_wn_rad_s: 900}
  valve2: *v
traj:
  line: {start_m: &p [0.5b5, 0.05], end_m: *p}
, A in current mode); 0 = rated command
  actuator1:
    displacement_m3_rad: 4e-05                  # m^3/rad (0, 0.01]: volumetric displacement D_M (4.0e-5 in the papers)
    dead_volume_m3: 2e-05                       # m^3 (0, 0.01]: dead volume V0 per chamber (manifold, passages)
    angle_min_rad: -0.8726646259971648          # rad [-6.283185307179586, 6.283185307179586]: joint angle at the lower external stop
    angle_max_rad: 0.8726646259971648           # rad [-6.283185307179586, 6.283185307179586]: joint angle at the upper external stop
    leak_area_m2: 0                             # m^2 [0, 0.001]: turbulent cross-port leak area A_L (paper 001 eq. 12); 0 = none
    leak_laminar_m3_s_Pa: 1e-11                 # m^3/(s Pa) [0, 1e-06]: laminar cross-port leak coefficient C_L; 0 = none
    leak_transition_dp_Pa: 100000               # Pa (0, 1e+08]: laminar-turbulent transition of the leak orifice
    viscous_N_m_s_rad: 0                        # N m s/rad [0, 100000]: viscous friction sigma
    coulomb_N_m: 0                              # N m [0, 100000]: Coulomb friction torque
    stiction_N_m: 0                             # N m [0, 100000]: breakaway torque (0 or >= coulomb)
    stribeck_speed_rad_s: 0.1                   # rad/s (0, 1000]: Stribeck speed of the stiction decay
    friction_reg_speed_rad_s: 0.001             # rad/s (0, 1000]: speed scale of the tanh regularisation of sign(w)
    stop_stiffness_N_m_rad: 1e+06               # N m/rad [0, 1e+12]: stiffness of the external stops
    stop_damping_N_m_s_rad: 2000                # N m s/rad [0, 1e+09]: damping of the external stops
    relief_crack_dp_Pa: 0                       # Pa [0, 1e+08]: cross-port relief cracking pressure difference; 0 = no relief valves
    relief_gain_m3_s_Pa: 0                      # m^3/(s Pa) [0, 1]: relief flow per Pa above cracking
  actuator2:
    displacement_m3_rad: 4e-05                  # m^3/rad (0, 0.01]: volumetric displacement D_M (4.0e-5 in the papers)
    dead_volume_m3: 2e-05                       # m^3 (0, 0.01]: dead volume V0 per chamber (manifold, passages)
    angle_min_rad: 0.17453292519943295          # rad [-6.283185307179586, 6.283185307179586]: joint angle at the lower external stop
    angle_max_rad: 2.2689280275926285           # rad [-6.283185307179586, 6.283185307179586]: joint angle at the upper external stop
    leak_area_m2: 0                             # m^2 [0, 0.001]: turbulent cross-port leak area A_L (paper 001 eq. 12); 0 = none
    leak_laminar_m3_s_Pa: 1e-11                 # m^3/(s Pa) [0, 1e-06]: laminar cross-port leak coefficient C_L; 0 = none
    leak_transition_dp_Pa: 100000               # Pa (0, 1e+08]: laminar-turbulent transition of the leak orifice
    viscous_N_m_s_rad: 0                        # N m s/rad [5, 100000]: viscous friction sigma
    coulomb_N_m: 0                              # N m [0, 100000]: Coulomb friction torque
    stiction_N_m: 0                             # N m [0, 100000]: breakaway torque (0 or >= coulomb)
    stribeck_speed_rad_s: 0.1                   # rad/s (0, 1000]: Stribeck speed of the stiction decay
    friction_reg_speed_rad_s: 0.001             # rad/s (0, 1000]: speed scale of the tanh regularisation of sign(w)
    stop_stiffness_N_m_rad: 1e+06               # N m/rad [0, 1e+12]: stiffness of the external stops
    stop_damping_N_m_s_rad: 2000                # N m s/rad [0, 1e+09]: damping of the external stops
    relief_crack_dp_Pa: 0                