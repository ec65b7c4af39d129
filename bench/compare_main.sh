#!/usr/bin/env bash
# The goal ratios of docs/solvers.md in one run: this build against another (main at an
# earlier commit, built in a separate directory), alternating runs of the two, medians.
# Per configuration: the simulation loop's CPU time (hs_experiment_run through the build's
# libhscara.so), its wall time (the summary's "simulated in X s") and the whole process's
# CPU time (user + system, from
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
import csv, math, os, re, resource, shutil, statistics as st, subprocess, sys, tempfile, time

new, old, runs = sys.argv[1], sys.argv[2], int(sys.argv[3])
tmp = tempfile.mkdtemp()
CONT = ["--set", "control.evaluation=continuous", "--set", "solver.method=dopri5"]
ROSW = ["--set", "control.evaluation=continuous", "--set", "solver.method=rosenbrock"]
REF = ["--set", "control.evaluation=continuous", "--set", "solver.method=bdf",
       "--set", "solver.rtol=1e-10"]
# label: (scenario arguments, simulated s)
CFGS = {
    "rig-p2|rk4-sampled": (["rig-p2"], 1.0),
    "line|rk4-sampled": ([], 1.5),
    # Heun is newer than main: this build only
    "rig-p2|heun-sampled": (["rig-p2", "--set", "solver.method=heun"], 1.0),
    "line|heun-sampled": (["--set", "solver.method=heun"], 1.5),
    "rig-p2|dopri5-continuous-1e-4": (["rig-p2"] + CONT + ["--set", "solver.rtol=1e-4"], 1.0),
    "line|dopri5-continuous-1e-3": (CONT + ["--set", "solver.rtol=1e-3"], 1.5),
    # the Rosenbrock-W method is newer than main: this build only
    "rig-p2|rosenbrock-continuous-3e-4": (["rig-p2"] + ROSW + ["--set", "solver.rtol=3e-4"], 1.0),
    "line|rosenbrock-continuous-3e-4": (ROSW + ["--set", "solver.rtol=3e-4"], 1.5),
}
NEW_ONLY = {c for c in CFGS if "rosenbrock" in c or "heun" in c}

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
    return loop, cpu, ee(path), loop_cpu(binary, args)

def loop_cpu(binary, args):
    """CPU seconds of hs_experiment_run alone (the goals' "real time in CPU"), through the
    build's libhscara.so beside its hscara: the summary's loop time is wall time."""
    import ctypes
    lib = ctypes.CDLL(os.path.join(os.path.dirname(binary), "libhscara.so"))
    P = ctypes.c_void_p
    lib.hs_params_create.restype = P
    lib.hs_scenario_resolve.argtypes = [ctypes.c_char_p, P, ctypes.c_char_p, ctypes.c_size_t, P]
    lib.hs_param_set.argtypes = [P, ctypes.c_char_p, P]
    lib.hs_experiment_create.argtypes = [P, ctypes.POINTER(P), P]
    lib.hs_experiment_run.argtypes = [P, P]
    lib.hs_experiment_free.argtypes = [ctypes.POINTER(P)]
    lib.hs_params_free.argtypes = [ctypes.POINTER(P)]
    err, name = ctypes.create_string_buffer(8192), ctypes.create_string_buffer(256)
    p = P(lib.hs_params_create())
    rest = list(args)
    if rest and not rest[0].startswith("-"):
        assert lib.hs_scenario_resolve(rest.pop(0).encode(), p, name, 256, err) == 0, err.raw
    while rest:
        assert rest.pop(0) == "--set"
        assert lib.hs_param_set(p, rest.pop(0).encode(), err) == 0, err.raw
    e = P()
    assert lib.hs_experiment_create(p, ctypes.byref(e), err) == 0, err.raw
    t0 = time.process_time()
    rc = lib.hs_experiment_run(e, err)
    t = time.process_time() - t0
    lib.hs_experiment_free(ctypes.byref(e))
    lib.hs_params_free(ctypes.byref(p))
    assert rc == 0, err.raw
    return t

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
            if tag == "main" and cfg in NEW_ONLY:
                continue
            res.setdefault((tag, cfg), []).append(once(binary, args))
refs = {"rig-p2": once(new, ["rig-p2"] + REF)[2], "line": once(new, REF)[2]}
shutil.rmtree(tmp, ignore_errors=True)

med = {k: (st.median(x[0] for x in v), st.median(x[1] for x in v), st.median(x[3] for x in v))
       for k, v in res.items()}
print("compare_main: this = %s, main = %s, medians of %d alternating runs" % (new, old, runs))
print("loop: hs_experiment_run's CPU time (wall: the summary's); process: hscara run's CPU")
print("%-34s %10s %10s %6s %10s %10s %10s %10s %6s" % ("scenario|method", "main loop",
      "this loop", "ratio", "main wall", "this wall", "main proc", "this proc", "ratio"))
for cfg in CFGS:
    n = med[("this", cfg)]
    if cfg in NEW_ONLY:
        print("%-34s %10s %9.4fs %6s %10s %9.4fs %10s %9.4fs %6s" %
              (cfg, "-", n[2], "-", "-", n[0], "-", n[1], "-"))
        continue
    o = med[("main", cfg)]
    print("%-34s %9.4fs %9.4fs %5.2fx %9.4fs %9.4fs %9.4fs %9.4fs %5.2fx" %
          (cfg, o[2], n[2], o[2] / n[2], o[0], n[0], o[1], n[1], o[1] / n[1]))
print()
def verdict(ok):
    return "met" if ok else "NOT met"
# the sampled goals against main's RK4, for each fixed-step method here; the Heun rows'
# distance from this build's RK4 record says what the cheaper method costs in accuracy
o = med[("main", "rig-p2|rk4-sampled")]
for meth in ("rk4", "heun"):
    cfg = "rig-p2|%s-sampled" % meth
    n = med[("this", cfg)]
    acc = "" if meth == "rk4" else ", EE %.2g mm from RK4" % err_mm(
        res[("this", cfg)][0][2], res[("this", "rig-p2|rk4-sampled")][0][2])
    print("goal rig-p2 sampled (%s): loop >= 5x faster than main: %.2fx  %s%s" %
          (meth, o[2] / n[2], verdict(o[2] / n[2] >= 5), acc))
    print("goal rig-p2 sampled (%s): process >= 3x faster:        %.2fx  %s" %
          (meth, o[1] / n[1], verdict(o[1] / n[1] >= 3)))
for meth in ("rk4", "heun"):
    cfg = "line|%s-sampled" % meth
    n = med[("this", cfg)]
    acc = "" if meth == "rk4" else ", EE %.2g mm from RK4" % err_mm(
        res[("this", cfg)][0][2], res[("this", "line|rk4-sampled")][0][2])
    print("goal line sampled (%s): >= 30x real time: %.1fx (loop CPU), %.1fx (whole process)  %s%s"
          % (meth, 1.5 / n[2], 1.5 / n[1], verdict(1.5 / n[2] >= 30), acc))
for cfg, (_, dur) in CFGS.items():
    if "continuous" not in cfg:
        continue
    case = cfg.split("|")[0]
    e = err_mm(res[("this", cfg)][0][2], refs[case])
    rtf = dur / med[("this", cfg)][2]
    meth = cfg.split("|")[1]
    main_rtf = "-" if cfg in NEW_ONLY else "%.0fx" % (dur / med[("main", cfg)][2])
    print("goal %-6s continuous (%s): >= 500x at <= 0.1 mm: %.0fx real time (loop CPU; main %s), "
          "EE error %.3g mm  %s" % (case, meth, rtf, main_rtf, e,
                                   verdict(rtf >= 500 and e <= 0.1)))
PY
