/* The plant's parameter keys: name, field, unit, range and one line of documentation of
 * every plant.* key, in scenario-file order. A private header of the library: the
 * parameter table (src/io/param_table.c) expands it into its entries, and the overlay of
 * the controller's belief (src/plant/overlay.c) into the offsets of the numeric fields.
 *
 * PLANT_KEYS(P, B, NUM, STRUCT) expands to one NUM(DBL(...)) per numeric key and one
 * STRUCT(ENUM|INT|BOOL(...)) per key that sets the model's structure, for the keys under
 * prefix P (a string literal) and the members under B. The includer defines DBL, ENUM,
 * INT and BOOL as DBL(key, member, unit, lo, hi, flags, doc), ENUM(key, member, names,
 * doc), INT(key, member, lo, hi, doc), BOOL(key, member, doc), and GT, LT (the exclusive
 * bound flags) where it keeps them. Values in parentheses are the papers' (Liang, Bridges
 * and co-workers; MOOG G761 catalogue). */
#ifndef HSCARA_PLANT_KEYS_H
#define HSCARA_PLANT_KEYS_H

#define HS_KEYS_TWO_PI (2.0 * HS_PI)

#define VALVE(P, B, n, i, NUM, STRUCT)                                                         \
  NUM(DBL(P "valve" #n ".rated_flow_m3_s", B.valve[i].rated_flow, "m^3/s", 0, 0.1, GT,         \
      "flow at full opening and rated_dp (38 L/min = 6.33e-4)"))                               \
  NUM(DBL(P "valve" #n ".rated_dp_Pa", B.valve[i].rated_dp, "Pa", 0, 1e8, GT,                  \
      "total valve pressure drop of rated_flow (7e6 for the G761)"))                           \
  NUM(DBL(P "valve" #n ".rated_current_A", B.valve[i].rated_current, "A", 0, 10, GT,           \
      "coil current for full opening"))                                                        \
  STRUCT(ENUM(P "valve" #n ".coil_mode", B.valve[i].coil_mode, coil_modes,                     \
       "coil driven by a voltage (L-R circuit) or by a current amplifier"))                    \
  NUM(DBL(P "valve" #n ".coil_resistance_ohm", B.valve[i].coil_resistance, "ohm", 0, 1e5,      \
      GT, "coil resistance (coils as connected)"))                                             \
  NUM(DBL(P "valve" #n ".coil_inductance_H", B.valve[i].coil_inductance, "H", 0, 100, 0u,      \
      "coil inductance"))                                                                      \
  NUM(DBL(P "valve" #n ".amp_time_constant_s", B.valve[i].amp_time_constant, "s", 0, 1,        \
      0u, "current mode: amplifier lag; 0 = ideal"))                                           \
  STRUCT(ENUM(P "valve" #n ".spool_order", B.valve[i].spool_order, spool_orders,               \
       "spool dynamics: first- or second-order lag on the coil current"))                      \
  NUM(DBL(P "valve" #n ".spool_time_constant_s", B.valve[i].spool_time_constant, "s", 0,       \
      1, GT, "first-order spool lag"))                                                         \
  NUM(DBL(P "valve" #n ".spool_wn_rad_s", B.valve[i].spool_wn, "rad/s", 0, 1e6, GT,            \
      "second-order spool natural frequency"))                                                 \
  NUM(DBL(P "valve" #n ".spool_zeta", B.valve[i].spool_zeta, "-", 0, 100, GT,                  \
      "second-order spool damping ratio"))                                                     \
  NUM(DBL(P "valve" #n ".spool_rate_limit_1_s", B.valve[i].spool_rate_limit, "1/s", 0,         \
      1e6, 0u, "largest spool speed in strokes/s (pilot-flow saturation); 0 = none"))          \
  NUM(DBL(P "valve" #n ".transition_dp_Pa", B.valve[i].transition_dp, "Pa", 0, 1e8, GT,        \
      "laminar-turbulent transition of the land orifices"))                                    \
  NUM(DBL(P "valve" #n ".underlap", B.valve[i].underlap, "-", 0, 0.2, LT,                      \
      "land underlap as a fraction of the rated stroke; 0 = critically lapped"))               \
  NUM(DBL(P "valve" #n ".command_limit", B.valve[i].command_limit, "V or A", 0, 1e3, 0u,       \
      "command saturation (V in voltage mode, A in current mode); 0 = rated command"))

#define ACTUATOR(P, B, n, i, NUM, STRUCT)                                                      \
  NUM(DBL(P "actuator" #n ".displacement_m3_rad", B.actuator[i].displacement, "m^3/rad", 0,    \
      1e-2, GT, "volumetric displacement D_M (4.0e-5 in the papers)"))                         \
  NUM(DBL(P "actuator" #n ".dead_volume_m3", B.actuator[i].dead_volume, "m^3", 0, 1e-2, GT,    \
      "dead volume V0 per chamber (manifold, passages)"))                                      \
  NUM(DBL(P "actuator" #n ".angle_min_rad", B.actuator[i].angle_min, "rad", -HS_KEYS_TWO_PI,   \
      HS_KEYS_TWO_PI, 0u, "joint angle at the lower external stop"))                           \
  NUM(DBL(P "actuator" #n ".angle_max_rad", B.actuator[i].angle_max, "rad", -HS_KEYS_TWO_PI,   \
      HS_KEYS_TWO_PI, 0u, "joint angle at the upper external stop"))                           \
  NUM(DBL(P "actuator" #n ".leak_area_m2", B.actuator[i].leak_area, "m^2", 0, 1e-3, 0u,        \
      "turbulent cross-port leak area A_L (paper 001 eq. 12); 0 = none"))                      \
  NUM(DBL(P "actuator" #n ".leak_laminar_m3_s_Pa", B.actuator[i].leak_laminar, "m^3/(s Pa)",   \
      0, 1e-6, 0u, "laminar cross-port leak coefficient C_L; 0 = none"))                       \
  NUM(DBL(P "actuator" #n ".leak_transition_dp_Pa", B.actuator[i].leak_transition_dp,          \
      "Pa", 0, 1e8, GT, "laminar-turbulent transition of the leak orifice"))                   \
  NUM(DBL(P "actuator" #n ".viscous_N_m_s_rad", B.actuator[i].viscous, "N m s/rad", 0,         \
      1e5, 0u, "viscous friction sigma"))                                                      \
  NUM(DBL(P "actuator" #n ".coulomb_N_m", B.actuator[i].coulomb, "N m", 0, 1e5, 0u,            \
      "Coulomb friction torque"))                                                              \
  NUM(DBL(P "actuator" #n ".stiction_N_m", B.actuator[i].stiction, "N m", 0, 1e5, 0u,          \
      "breakaway torque (0 or >= coulomb)"))                                                   \
  NUM(DBL(P "actuator" #n ".stribeck_speed_rad_s", B.actuator[i].stribeck_speed, "rad/s",      \
      0, 1e3, GT, "Stribeck speed of the stiction decay"))                                     \
  NUM(DBL(P "actuator" #n ".friction_reg_speed_rad_s", B.actuator[i].friction_reg_speed,       \
      "rad/s", 0, 1e3, GT, "speed scale of the tanh regularisation of sign(w)"))               \
  NUM(DBL(P "actuator" #n ".stop_stiffness_N_m_rad", B.actuator[i].stop_stiffness,             \
      "N m/rad", 0, 1e12, 0u, "stiffness of the external stops"))                              \
  NUM(DBL(P "actuator" #n ".stop_damping_N_m_s_rad", B.actuator[i].stop_damping,               \
      "N m s/rad", 0, 1e9, 0u, "damping of the external stops"))                               \
  NUM(DBL(P "actuator" #n ".relief_crack_dp_Pa", B.actuator[i].relief_crack_dp, "Pa", 0,       \
      1e8, 0u, "cross-port relief cracking pressure difference; 0 = no relief valves"))        \
  NUM(DBL(P "actuator" #n ".relief_gain_m3_s_Pa", B.actuator[i].relief_gain, "m^3/(s Pa)",     \
      0, 1, 0u, "relief flow per Pa above cracking"))

/* link n of the arm carries actuator n's rotor at its root; stator n sits at the root of
 * link n too (stator 1 on the column top, stator 2 at the elbow, on link 1) */
#define LINK(P, B, n, i, NUM, STRUCT)                                                          \
  NUM(DBL(P "arm.link" #n ".length_m", B.arm.link_length[i], "m", 0, 10, GT,                   \
      "joint-to-joint length (a1 = 0.5, a2 = 0.49)"))                                          \
  NUM(DBL(P "arm.link" #n ".mass_kg", B.arm.link_mass[i], "kg", 0, 1e3, 0u,                    \
      "link structure mass"))                                                                  \
  NUM(DBL(P "arm.link" #n ".cog_m", B.arm.link_cog[i], "m", -10, 10, 0u,                       \
      "COG distance from the link's proximal joint, on its axis"))                             \
  NUM(DBL(P "arm.link" #n ".inertia_kg_m2", B.arm.link_inertia[i], "kg m^2", 0, 1e3, 0u,       \
      "link moment of inertia about its own COG"))                                             \
  NUM(DBL(P "arm.link" #n ".stator_mass_kg", B.arm.stator_mass[i], "kg", 0, 1e3, 0u,           \
      "actuator housing + valve at the link's proximal joint"))                                \
  NUM(DBL(P "arm.link" #n ".stator_inertia_kg_m2", B.arm.stator_inertia[i], "kg m^2", 0,       \
      1e3, 0u, "actuator housing inertia about its own axis"))                                 \
  NUM(DBL(P "arm.link" #n ".rotor_mass_kg", B.arm.rotor_mass[i], "kg", 0, 1e3, 0u,             \
      "vane rotor + shaft, on the link at its proximal joint"))                                \
  NUM(DBL(P "arm.link" #n ".rotor_inertia_kg_m2", B.arm.rotor_inertia[i], "kg m^2", 0,         \
      1e3, 0u, "rotor inertia about the joint axis (0.0025)"))


/* The plant's keys under prefix P (a string literal) for the members under B: the plant
 * itself ("plant.", plant) and, for the numeric keys, what the controller believes of it
 * (control.model.plant.*, BELIEF_KEYS below). */
#define PLANT_KEYS(P, B, NUM, STRUCT)                                                          \
    /* plant: supply, fluid */                                                                 \
    NUM(DBL(P "supply_pressure_Pa", B.supply_pressure, "Pa", 0, 1e8, GT | LT,                  \
        "supply pressure, GAUGE (20.7e6)"))                                                    \
    NUM(DBL(P "tank_pressure_Pa", B.tank_pressure, "Pa", -0.9 * HS_P_ATM, 1e8, 0u,             \
        "return line pressure, GAUGE"))                                                        \
    NUM(DBL(P "fluid.density_kg_m3", B.fluid.density, "kg/m^3", 0, 1e4, GT,                    \
        "oil density (870 for ISO VG 32)"))                                                    \
    NUM(DBL(P "fluid.viscosity_m2_s", B.fluid.viscosity, "m^2/s", 0, 1e-2, GT,                 \
        "kinematic viscosity (32e-6 for ISO VG 32 at 40 C)"))                                  \
    NUM(DBL(P "fluid.bulk_modulus_Pa", B.fluid.bulk_modulus, "Pa", 0, 1e10, GT,                \
        "effective bulk modulus of the air-free liquid and housing"))                          \
    NUM(DBL(P "fluid.air_fraction", B.fluid.air_fraction, "-", 0, 0.5, LT,                     \
        "entrained air volume fraction at air_ref_pressure; 0 = no air model"))                \
    NUM(DBL(P "fluid.air_ref_pressure_Pa", B.fluid.air_ref_pressure, "Pa", 0, 1e8, GT,         \
        "ABSOLUTE pressure where air_fraction is given"))                                      \
    NUM(DBL(P "fluid.polytropic_index", B.fluid.polytropic_index, "-", 1, 1.4, 0u,             \
        "gas law exponent of the air: 1 isothermal, 1.4 adiabatic"))                           \
    NUM(DBL(P "fluid.discharge_coeff", B.fluid.discharge_coeff, "-", 0, 1, GT,                 \
        "discharge coefficient Cd of the spool ports"))                                        \
    VALVE(P, B, 1, 0, NUM, STRUCT)                                                             \
    VALVE(P, B, 2, 1, NUM, STRUCT)                                                             \
    ACTUATOR(P, B, 1, 0, NUM, STRUCT)                                                          \
    ACTUATOR(P, B, 2, 1, NUM, STRUCT)                                                          \
    /* column */                                                                               \
    STRUCT(ENUM(P "column.model", B.column.model, column_models,                               \
         "rigid support, N lumped segments, or the top twist plus k fixed-interface modes"))   \
    STRUCT(INT(P "column.segments", B.column.segments, 0, HS_COLUMN_MAX_SEGMENTS,              \
        "segment model: lumped segments N; 0 = rigid support (any model)"))                    \
    STRUCT(INT(P "column.modes", B.column.modes, 0, HS_COLUMN_MAX_MODES,                       \
        "modal model: fixed-interface torsion modes k besides the static shape"))              \
    NUM(DBL(P "column.length_m", B.column.length, "m", 0, 100, GT, "column length"))           \
    NUM(DBL(P "column.shear_modulus_Pa", B.column.shear_modulus, "Pa", 0, 1e12, GT,            \
        "shear modulus G (steel 81e9)"))                                                       \
    NUM(DBL(P "column.youngs_modulus_Pa", B.column.youngs_modulus, "Pa", 0, 1e12, GT,          \
        "Young's modulus E (warping stiffness E C_w)"))                                        \
    NUM(DBL(P "column.density_kg_m3", B.column.density, "kg/m^3", 0, 1e5, GT,                  \
        "material density"))                                                                   \
    STRUCT(ENUM(P "column.section", B.column.section, sections,                                \
         "ibeam: from depth/flange/web; direct: torsion_constant, polar_moment, warping"))     \
    NUM(DBL(P "column.depth_m", B.column.depth, "m", 0, 10, 0u, "I-beam depth h"))             \
    NUM(DBL(P "column.flange_width_m", B.column.flange_width, "m", 0, 10, 0u,                  \
        "I-beam flange width b"))                                                              \
    NUM(DBL(P "column.web_thickness_m", B.column.web_thickness, "m", 0, 1, 0u,                 \
        "I-beam web thickness t_w"))                                                           \
    NUM(DBL(P "column.flange_thickness_m", B.column.flange_thickness, "m", 0, 1, 0u,           \
        "I-beam flange thickness t_f"))                                                        \
    NUM(DBL(P "column.torsion_constant_m4", B.column.torsion_constant, "m^4", 0, 1, 0u,        \
        "St. Venant torsion constant J_t (direct section)"))                                   \
    NUM(DBL(P "column.polar_moment_m4", B.column.polar_moment, "m^4", 0, 1, 0u,                \
        "polar moment of area I_p = I_x + I_y (direct section)"))                              \
    NUM(DBL(P "column.warping_constant_m6", B.column.warping_constant, "m^6", 0, 1, 0u,        \
        "warping constant C_w (direct section); 0 = St. Venant torsion"))                      \
    STRUCT(BOOL(P "column.warping_restrained", B.column.warping_restrained,                    \
         "warping restrained at the base (welded base plate); false = free to warp"))          \
    NUM(DBL(P "column.damping_time_s", B.column.damping_time, "s", 0, 10, 0u,                  \
        "Kelvin-Voigt material damping time: c_segment = tau_d k_segment"))                    \
    STRUCT(ENUM(P "column.modal_damping", B.column.modal_damping, column_dampings,             \
         "modal model: zeta_n = tau_d w_n / 2 (as the segments) or damping_ratio per mode"))   \
    NUM(DBL(P "column.damping_ratio", B.column.damping_ratio, "-", 0, 1, LT,                   \
        "modal model with modal_damping = ratio: damping ratio of every mode"))                \
    /* arm */                                                                                  \
    LINK(P, B, 1, 0, NUM, STRUCT)                                                              \
    LINK(P, B, 2, 1, NUM, STRUCT)                                                              \
    NUM(DBL(P "arm.ee_mass_kg", B.arm.ee_mass, "kg", 0, 1e3, 0u,                               \
        "end effector / z stage at the tip"))                                                  \
    NUM(DBL(P "arm.payload_mass_kg", B.arm.payload_mass, "kg", 0, 1e3, 0u,                     \
        "payload at the tip (5 in paper 000)"))                                                \
    NUM(DBL(P "arm.base_radius_m", B.arm.base_radius, "m", 0, 10, 0u,                          \
        "r1: column axis to joint 1"))                                                         \
    NUM(DBL(P "arm.base_angle_rad", B.arm.base_angle, "rad", -HS_KEYS_TWO_PI, HS_KEYS_TWO_PI, 0u, \
        "alpha: direction of joint 1 from the column axis, column-top frame"))                 \
    NUM(DBL(P "arm.top_inertia_kg_m2", B.arm.top_inertia, "kg m^2", 0, 1e4, 0u,                \
        "flange/bracket on the column top about its axis"))                                    \
    STRUCT(INT(P "arm.joints", B.arm.joints, 1, 2,                                             \
        "joints that move: 2 = the SCARA arm; 1 = joint 2 held rigid at fixed_theta2_rad "     \
        "(paper 001's rig: one valve, one actuator on its load; no joint-2 states)"))          \
    NUM(DBL(P "arm.fixed_theta2_rad", B.arm.fixed_theta2, "rad", -HS_KEYS_TWO_PI,              \
        HS_KEYS_TWO_PI, 0u, "with joints = 1: the angle joint 2 is held at"))                  \
    /* the hydraulic power unit (supply.h), off by default: an ideal supply */                 \
    STRUCT(BOOL(P "power_unit.enabled", B.power_unit.enabled,                                  \
         "model the power unit (pump, relief, accumulator, supply line) instead of an ideal "  \
         "supply"))                                                                            \
    NUM(DBL(P "power_unit.pump_flow_m3_s", B.power_unit.pump_flow, "m^3/s", 0, 1, GT,          \
        "fixed-displacement pump delivery (40 L/min = 6.67e-4)"))                              \
    NUM(DBL(P "power_unit.relief_Pa", B.power_unit.relief, "Pa", 0, 1e8, 0u,                   \
        "relief valve setting, GAUGE; 0 = supply_pressure_Pa"))                                \
    NUM(DBL(P "power_unit.relief_override_Pa", B.power_unit.relief_override, "Pa", 0, 1e8, GT, \
        "pressure rise above the setting at which the relief passes the whole pump flow"))     \
    NUM(DBL(P "power_unit.accumulator_volume_m3", B.power_unit.accumulator_volume, "m^3", 0,   \
        1, 0u, "accumulator gas volume at pre-charge; 0 = no accumulator"))                    \
    NUM(DBL(P "power_unit.precharge_Pa", B.power_unit.precharge, "Pa", 0, 1e8, GT,             \
        "accumulator gas pre-charge, GAUGE (below the relief setting)"))                       \
    NUM(DBL(P "power_unit.gas_index", B.power_unit.gas_index, "-", 1, 1.67, 0u,                \
        "polytropic index of the accumulator gas (1 isothermal, 1.4 adiabatic nitrogen)"))     \
    NUM(DBL(P "power_unit.hose_volume_m3", B.power_unit.hose_volume, "m^3", 0, 1, GT,          \
        "oil volume of the supply node (hoses, manifold)"))                                    \
    NUM(DBL(P "power_unit.line_resistance_Pa_s_m3", B.power_unit.line_resistance,              \
        "Pa s/m^3", 0, 1e13, 0u, "linear loss of the supply line to the valves; 0 = none"))


#endif
