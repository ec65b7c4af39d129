#!/usr/bin/python3
"""Writes the synthetic rig logs of the identification example (studies/ident/).

Each log is what a rig's data logger would write for paper 001's rig (the rig-p2
scenario, one joint on its load): a run of hscara at KNOWN parameters (the "truth"
below: a valve that flows 10 % less than its rating and 8 N m of Coulomb friction),
sampled every 1 ms, with Gaussian noise of known standard deviation added, in the
logger's own column names and units (time in ms, the encoder in deg, the chamber
pressures in bar, gauge). rig-ident.yaml then fits the two parameters back from both
logs at once. Usage (from the repository's root, after building):

    python3 studies/ident/make_logs.py build/hscara

The logs are committed; rerunning this writes the same files (seeded noise)."""
import io
import subprocess
import sys

import numpy as np

TRUTH = {
    "plant.valve1.rated_flow_m3_s": 2.85e-4,  # 10 % under the catalogue's 3.1667e-4
    "plant.actuator1.coulomb_N_m": 8.0,
}
COMMON = {
    "solver.duration_s": 0.6,
    "plant.actuator1.friction_reg_speed_rad_s": 0.01,
}
RECORDS = [  # file, the conditions it was taken under (the study's measured.set)
    ("rig-14.9MPa.csv", {}),
    ("rig-10MPa.csv", {"plant.supply_pressure_Pa": 10e6}),
]
SIGMA_DEG, SIGMA_BAR = 0.02, 0.3  # the noise added, in the log's units
EVERY = 10  # record rows are 0.1 ms apart: one log row per 1 ms


def run(hscara, extra):
    args = [hscara, "run", "rig-p2", "-q", "-o", "-"]
    for k, v in {**COMMON, **TRUTH, **extra}.items():
        args += ["--set", f"{k}={v!r}"]
    out = subprocess.run(args, check=True, capture_output=True, text=True).stdout
    lines = [l for l in out.splitlines() if not l.startswith("#")]
    head = lines[0].split(",")
    data = np.loadtxt(io.StringIO("\n".join(lines[1:])), delimiter=",")
    return {name: data[:, i] for i, name in enumerate(head)}


def main():
    hscara = sys.argv[1] if len(sys.argv) > 1 else "build/hscara"
    rng = np.random.default_rng(20261223)
    for name, extra in RECORDS:
        rec = run(hscara, extra)
        sl = slice(0, None, EVERY)
        t_ms = rec["t"][sl] * 1e3
        n = len(t_ms)
        enc = np.degrees(rec["theta1"][sl]) + rng.normal(0.0, SIGMA_DEG, n)
        pa = rec["pa1"][sl] / 1e5 + rng.normal(0.0, SIGMA_BAR, n)
        pb = rec["pb1"][sl] / 1e5 + rng.normal(0.0, SIGMA_BAR, n)
        with open(f"studies/ident/{name}", "w") as f:
            f.write("# synthetic rig log: hscara rig-p2 with " +
                    ", ".join(f"{k}={v}" for k, v in {**TRUTH, **extra}.items()) +
                    f"; noise sd {SIGMA_DEG} deg, {SIGMA_BAR} bar (studies/ident/make_logs.py)\n")
            f.write("t_ms,enc1_deg,PA1_bar,PB1_bar\n")
            for row in zip(t_ms, enc, pa, pb):
                f.write("%.1f,%.5f,%.4f,%.4f\n" % row)


if __name__ == "__main__":
    main()
