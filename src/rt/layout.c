/* hscara rt --layout: the signals on each transport (the one table the docs repeat). */
#include <stdio.h>

#include "rt/rt.h"

static const struct {
  const char *name, *unit, *what;
} k_meas[HS_RT_NMEAS] = {
    {"t", "s", "simulated time of the period's start (k period)"},
    {"theta1", "rad", "joint 1 angle"},
    {"theta2", "rad", "joint 2 angle"},
    {"omega1", "rad/s", "joint 1 rate"},
    {"omega2", "rad/s", "joint 2 rate"},
    {"pa1", "Pa", "actuator 1 chamber A pressure, absolute"},
    {"pb1", "Pa", "actuator 1 chamber B pressure, absolute"},
    {"pa2", "Pa", "actuator 2 chamber A pressure, absolute"},
    {"pb2", "Pa", "actuator 2 chamber B pressure, absolute"},
    {"twist", "rad", "column twist at the top (0 on a rigid support)"},
    {"x_ee", "m", "end effector x, fixed frame"},
    {"y_ee", "m", "end effector y, fixed frame"},
};

void hs_rt_print_layout(FILE *f) {
  fputs("UDP (--udp LISTEN --peer PEER): raw little-endian IEEE-754 float64, no header\n"
        "  plant -> controller, one datagram of 96 bytes each period:\n"
        "  index  byte  name     unit    meaning\n", f);
  for (int i = 0; i < HS_RT_NMEAS; ++i)
    fprintf(f, "  %5d  %4d  %-7s  %-6s  %s\n", i, 8 * i, k_meas[i].name, k_meas[i].unit,
            k_meas[i].what);
  fputs("  controller -> plant, a datagram of 16 bytes:\n"
        "      0     0  u1       V       valve 1 command (A for current-driven valves)\n"
        "      1     8  u2       V       valve 2 command\n"
        "  the newest datagram received in a period is in force from the next period's\n"
        "  start; a datagram of another size is counted (bad_datagrams) and ignored\n\n",
        f);
  fputs("Modbus TCP (--modbus ADDR:PORT): IEEE-754 float32 in two 16-bit registers, high\n"
        "word first (big-endian word order, ABCD); addresses from 0, any unit id\n"
        "  input registers (function 04):\n"
        "  register  name     unit\n", f);
  for (int i = 0; i < HS_RT_NMEAS; ++i)
    fprintf(f, "  %3d-%-3d   %-7s  %s\n", 2 * i, 2 * i + 1, k_meas[i].name, k_meas[i].unit);
  fputs("   24-25    period   -      index of the period, uint32, high word first\n"
        "   26       status   -      bits: 1 watchdog tripped, 2 internal controller,\n"
        "                            4 no command received yet, 8 no measurements yet\n"
        "  holding registers (functions 03, 06, 16, 23):\n"
        "    0-1     u1       V      valve 1 command\n"
        "    2-3     u2       V      valve 2 command\n"
        "  every write request to them is one new command, in force from the next\n"
        "  period: write all four in one Write Multiple Registers (16) request\n\n",
        f);
  fputs("Shared memory (--shm /NAME): struct hscara_shm_block of <hscara/rt_shm.h>, 256\n"
        "bytes; meas[12] as the UDP datagram (float64), cmd[2] = {u1, u2}, each half under\n"
        "its own sequence counter (hscara_shm_read_meas, hscara_shm_write_cmd)\n\n",
        f);
  fputs("Commands: non-finite (NaN, inf) ones are refused and counted (bad_commands), the\n"
        "command before stays in force and ages; beyond a valve's saturation\n"
        "(plant.valveN.command_limit, else the rated command) they are clamped to it and counted (clamped_commands).\n"
        "Watchdog: no new command for longer than --watchdog puts both valves to null (0)\n"
        "until the next one; until the first command the valves are at null.\n",
        f);
}
