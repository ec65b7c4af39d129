#!/usr/bin/env bash
# The goal ratios of docs/solvers.md in one run: this build against another (main at an
# earlier commit, built in a separate directory), alternating runs of the two, medians.
# Per configuration: the simulation loop's time (the summary's "simulated in X s", wall
# time of hs_experiment_run) and the whole process's CPU time (user + system, from
# getrusage: microseconds); for the continuous-control runs also the real-time factor and
# the largest end-effector distance over the record from a converged reference (this
# build, BDF at rtol 1e-10 under continuous control).
#   usage: bench/compare_main.sh OTHER_HSCARA [runs]      (runs: default 5)
#   e.g.   mkdir -p /tmp/old/src && git archive 5cbf3a9 | tar -x -C /tmp/old/src
#          cmake -S /tmp/old/src -B /tmp/old/build -DHSCARA_BUILD_TESTS=OFF
#          cmake --build /tmp/old/build --target hscara && bench/compare_main.sh /tmp/old/build/hscara 7
# On a shared machine the times scatter (the loop's is wall time): read the ratios of the
# alternating runs, and the instruction counts of docs/solvers.md for before/after.
set -euo pipefail
here="$(cd "$(dirname "$0")/.." && pwd)"
exec python3 - "$here/build/hscara" "$1" "${2:-5}" <<'PY'
import csv, math, os, re, resource, shutil, statistics as st, subprocess, sys, tempfile

new, old, runs = sys.argv[1], sys.argv[2], int(sys.argv[3])
tmp = tempfile.mkdtemp()
CONT = ["--set", "control.evaluation=continuous", "--set", "solver.method=dopri5"]
REF = ["--set", "control.evaluation=continuous", "--set", "solver.method=bdf",
       "--set", "solver.rtol=1e-10"]
# label: (scenario arguments, simulated s)
CFGS = {
    "rig-p2|rk4-sampled": (["rig-p2"], 1.0),
    "line|rk4-sampled": ([], 1.5),
    "rig-p2|dopri5-continuous-1e-4": (["rig-p2"] + CONT + ["--set", "solver.rtol=1e-4"], 1.0),
    "line|dopri5-continuous-1e-3": (CONT + ["--set", "solver.rtol=1e-3"], 1.5),
}

def once(binary, args):
    out = os.path.join(tmp, "o")
    shutil.rmtree(out, ignore_errors=True)
    r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    p = subprocess.run([binary, "run"] + args + ["-o", out], capture_output=True, text=True)
    r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    if p.returncode != 0:
        sys.exit("compare_main: %s run %s failed: %s" % (binary, " ".join(args), p.stderr))
    loop = float(re.search(r"simulated in ([0-9.e+-]+) s wall", p.stdout).group(1))
    cpu = (r1.ru_utime - r0.ru_utime) + (r1.ru_stime - r0.ru_stime)
    path = [os.path.join(out, f) for f in os.listdir(out) if f.endswith(".csv")][0]
    return loop, cpu, ee(path)

def ee(path):
    rows = csv.reader(l for l in open(path) if not l.startswith("#"))
    h = next(rows)
    ix, iy = h.index("x_ee"), h.index("y_ee")
    return [(float(a[ix]), float(a[iy])) for a in rows]

def err_mm(a, b):
    return 1e3 * max(math.hypot(p[0] - q[0], p[1] - q[1]) for p, q in zip(a, b))

res = {}
for i in range(runs):
    for cfg, (args, _) in CFGS.items():
        for tag, binary in (("main", old), ("this", new)):
            res.setdefault((tag, cfg), []).append(once(binary, args))
refs = {"rig-p2": once(new, ["rig-p2"] + REF)[2], "line": once(new, REF)[2]}
shutil.rmtree(tmp, ignore_errors=True)

med = {k: (st.median(x[0] for x in v), st.median(x[1] for x in v)) for k, v in res.items()}
print("compare_main: this = %s, main = %s, medians of %d alternating runs" % (new, old, runs))
print("%-32s %11s %11s %6s %11s %11s %6s" % ("scenario|method", "main loop", "this loop",
      "ratio", "main CPU", "this CPU", "ratio"))
for cfg in CFGS:
    o, n = med[("main", cfg)], med[("this", cfg)]
    print("%-32s %10.4fs %10.4fs %5.2fx %10.4fs %10.4fs %5.2fx" %
          (cfg, o[0], n[0], o[0] / n[0], o[1], n[1], o[1] / n[1]))
print()
def verdict(ok):
    return "met" if ok else "NOT met"
o, n = med[("main", "rig-p2|rk4-sampled")], med[("this", "rig-p2|rk4-sampled")]
print("goal rig-p2 sampled: loop >= 5x faster than main: %.2fx  %s" % (o[0] / n[0], verdict(o[0] / n[0] >= 5)))
print("goal rig-p2 sampled: process >= 3x faster:        %.2fx  %s" % (o[1] / n[1], verdict(o[1] / n[1] >= 3)))
n = med[("this", "line|rk4-sampled")]
print("goal line sampled: >= 30x real time:              %.1fx (loop), %.1fx (whole process CPU)  %s"
      % (1.5 / n[0], 1.5 / n[1], verdict(1.5 / n[0] >= 30)))
for cfg, (_, dur) in CFGS.items():
    if "continuous" not in cfg:
        continue
    case = cfg.split("|")[0]
    e = err_mm(res[("this", cfg)][0][2], refs[case])
    rtf = dur / med[("this", cfg)][0]
    print("goal %-6s continuous: >= 500x at <= 0.1 mm:   %.0fx real time (loop; main %.0fx), "
          "EE error %.3g mm  %s" % (case, rtf, dur / med[("main", cfg)][0], e,
                                   verdict(rtf >= 500 and e <= 0.1)))
PY
