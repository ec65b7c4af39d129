#!/usr/bin/env bash
# The speed goals of issue 22 (docs/solvers.md, "Instructions per step"), in one run:
#  - callgrind instructions per 10 us step (the simulation loop: hs_sim_run inclusive,
#    over its steps) and per derivative evaluation (hs_plant_deriv inclusive, over its
#    calls) for rig-p2, the default line and deboning, with each fixed-step method
#    (RK4, Heun, AB3: sampled control) and the adaptive ones under continuous control
#  - instructions of `hscara run rig-p2` outside the loop and the record writer, and of
#    `hscara list` (whole process), and its CPU time
#  - the loop's real-time factor of the default line at 10 us (the summary's, wall time
#    of the loop; median of 3 runs)
# Instruction counts do not depend on the machine's load; times do.
#   usage: bench/speed.sh [HSCARA]          (default: build/hscara; needs valgrind)
set -euo pipefail
here="$(cd "$(dirname "$0")/.." && pwd)"
hs="${1:-$here/build/hscara}"
command -v valgrind >/dev/null || { echo "speed.sh: valgrind is needed (apt-get install valgrind)"; exit 2; }
exec python3 - "$hs" <<'PY'
import os, re, resource, subprocess, sys, tempfile, statistics as st

hs = sys.argv[1]
tmp = tempfile.mkdtemp()

def callgrind(args):
    """callgrind's caller tree of one hscara run, or None if the run is refused"""
    out = os.path.join(tmp, "cg.out")
    r = subprocess.run(["valgrind", "--tool=callgrind", "--callgrind-out-file=" + out, hs] + args,
                       stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    if r.returncode != 0:
        return None
    txt = subprocess.run(["callgrind_annotate", "--inclusive=yes", "--tree=caller", out],
                         capture_output=True, text=True, check=True).stdout
    return txt

def num(s):
    return int(s.replace(",", ""))

def inclusive(txt, fn):
    """inclusive Ir of the functions whose name starts with fn (LTO clones included)"""
    tot = 0
    for m in re.finditer(r"^\s*([\d,]+) \([^)]*\)\s+\*\s+\?\?\?:(%s[\w.]*) " % re.escape(fn), txt, re.M):
        tot += num(m.group(1))
    return tot

def calls(txt, fn):
    """calls of fn from its callers (the caller tree's '< ... (Nx)' lines above '* fn')"""
    n = 0
    blocks = txt.split("\n\n")
    for b in blocks:
        if re.search(r"\*\s+\?\?\?:%s[\w.]* " % re.escape(fn), b):
            for m in re.finditer(r"^\s*[\d,]+ \([^)]*\)\s+<\s+\S+ \(([\d,]+)x\)", b, re.M):
                n += num(m.group(1))
    return n

SC = [("rig-p2", ["rig-p2"], 1.0), ("arm-step", ["arm-step"], 0.3),
      ("line", ["line-compensated"], 0.3), ("line-full", ["line-full"], 0.3),
      ("deboning", ["deboning"], 0.3)]
METHODS = [("rk4", []), ("heun", []), ("ab3", []),
           ("rosenbrock (continuous)", ["--set", "control.evaluation=continuous"]),
           ("dopri5 (continuous)", ["--set", "control.evaluation=continuous"])]
print("%-10s %-24s %14s %14s %10s" % ("scenario", "method", "instr/step", "instr/deriv", "derivs"))
for name, base, dur in SC:
    for meth, extra in METHODS:
        m = meth.split()[0]
        args = ["run"] + base + ["--set", "solver.method=" + m, "--set", "solver.duration_s=%g" % dur,
                                 "-o", os.path.join(tmp, "r.csv"), "-q"] + extra
        txt = callgrind(args)
        if txt is None:
            print("%-10s %-24s %14s %14s %10s" % (name, meth, "refused", "-", "-"))
            continue
        loop = inclusive(txt, "hs_sim_run") + inclusive(txt, "hs_rosw_run") + \
            inclusive(txt, "hs_dopri_run") + inclusive(txt, "hs_cvode_run")
        d_ir, d_n = inclusive(txt, "hs_plant_deriv"), calls(txt, "hs_plant_deriv")
        steps = round(dur / 1e-5)
        per_step = "%14.0f" % (loop / steps) if m in ("rk4", "heun", "ab3") else "%14s" % "-"
        per_d = "%14.0f" % (d_ir / d_n) if d_n else "%14s" % "inlined"
        print("%-10s %-24s %s %s %10d" % (name, meth, per_step, per_d, d_n))

# the process outside the loop and the record writer
txt = callgrind(["run", "rig-p2", "-o", os.path.join(tmp, "r.csv"), "-q"])
total = num(re.search(r"([\d,]+) \([^)]*\)\s+PROGRAM TOTALS", txt).group(1))
loop = inclusive(txt, "hs_sim_run")
writer = inclusive(txt, "put_row") + inclusive(txt, "hs_scenario_write") + inclusive(txt, "put_provenance")
print("\nhscara run rig-p2 (default method): %d instructions, loop %d (%.0f per step), "
      "record writer %d, outside both %d" % (total, loop, loop / 1e5, writer, total - loop - writer))
txt = callgrind(["list"])
total = num(re.search(r"([\d,]+) \([^)]*\)\s+PROGRAM TOTALS", txt).group(1))
cpu = []
for _ in range(9):
    r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    subprocess.run([hs, "list"], stdout=subprocess.DEVNULL, check=True)
    r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu.append((r1.ru_utime - r0.ru_utime + r1.ru_stime - r0.ru_stime) * 1e3)
print("hscara list: %d instructions, CPU %.2f ms (user + system, median of 9)" % (total, st.median(cpu)))

# the loop's real-time factor of the default line at 10 us
rtf = []
for _ in range(3):
    p = subprocess.run([hs, "run", "-o", os.path.join(tmp, "d.csv")], capture_output=True, text=True, check=True)
    m = re.search(r"real-time factor ([\d.e+]+)", p.stdout + p.stderr)
    rtf.append(float(m.group(1)))
print("default line at 10 us (default method): loop real-time factor %.3g (median of 3; wall time of the loop)" % st.median(rtf))
PY
