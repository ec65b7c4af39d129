#!/usr/bin/env python3
"""hscara's continuous-control run against SciPy's solve_ivp Radau on the same model.

The same model: the closed loop of the scenario under control.evaluation continuous (plant
and controller as one ODE, hscara.ClosedLoop: the library's own derivative through ctypes),
integrated by SciPy's Radau in Python, against hscara's own integrator on it (DOPRI5, or
the Rosenbrock-W method in the -rosenbrock cases). Accuracy: the largest end-effector distance (mm) over the record's rows from a
converged reference (hscara's BDF at rtol 1e-10). SciPy's tolerance is the loosest of a
ladder that is at least as accurate as hscara's run; times are CPU seconds of the
integration alone (medians: hs_experiment_run, solve_ivp), so the ratio is SciPy's time over hscara's.

A program to run by hand, not a test (it takes a minute or more):
    HSCARA_LIBRARY=build/libhscara.so PYTHONPATH=python /usr/bin/python3 bench/scipy_radau.py
    ... bench/scipy_radau.py --runs 5 rig-p2 line
"""
import argparse
import statistics
import sys
import time

import numpy as np

import hscara

# case: scenario, simulated time (s), hscara's method and tolerance
CASES = {
    "rig-p2": ("rig-p2", 0.5, "dopri5", 1e-4),
    "line": ("default", 1.5, "dopri5", 1e-3),
    "rig-p2-rosenbrock": ("rig-p2", 0.5, "rosenbrock", 3e-4),
    "line-rosenbrock": ("default", 1.5, "rosenbrock", 3e-4),
}
LADDER = (1e-3, 1e-4, 1e-5, 1e-6, 1e-7, 1e-8)


def scenario(name, duration, **keys):
    s = hscara.Scenario(None if name == "default" else name)
    s["solver.duration_s"] = duration
    s["control.evaluation"] = "continuous"
    for k, v in keys.items():
        s[k.replace("__", ".")] = v
    return s


def ee_from_states(s, cl, y):
    """End effector in the fixed frame from states (rows of y.T): the arm's forward
    kinematics rotated by the column top's twist (joint 1 on the column axis)."""
    if s["plant.arm.base_radius_m"] != 0.0:
        raise SystemExit("scipy_radau: base_radius_m must be 0 for this EE formula")
    a1, a2 = s["plant.arm.link1.length_m"], s["plant.arm.link2.length_m"]
    th1, th2 = y[cl.index("theta1")], y[cl.index("theta2")]
    phi = y[cl.index("phi")] if "phi" in cl.names else np.zeros_like(th1)
    lx = a1 * np.cos(th1) + a2 * np.cos(th1 + th2)
    ly = a1 * np.sin(th1) + a2 * np.sin(th1 + th2)
    return np.cos(phi) * lx - np.sin(phi) * ly, np.sin(phi) * lx + np.cos(phi) * ly


def ee_error_mm(ref, x, y):
    return 1e3 * float(np.max(np.hypot(x - ref[0], y - ref[1])))


def run_cpu(s):
    """CPU seconds of one hs_experiment_run of scenario s (creation not counted)."""
    import ctypes
    from hscara import _lib
    e = ctypes.c_void_p()
    err = _lib.HsError()
    if _lib.hs_experiment_create(s._p, ctypes.byref(e), ctypes.byref(err)) != 0:
        raise SystemExit("scipy_radau: %s" % err.msg.decode())
    try:
        t0 = time.process_time()
        rc = _lib.hs_experiment_run(e, ctypes.byref(err))
        t = time.process_time() - t0
    finally:
        _lib.hs_experiment_free(ctypes.byref(e))
    if rc != 0:
        raise SystemExit("scipy_radau: %s" % err.msg.decode())
    return t


def cpu(fn, runs):
    times, out = [], None
    for _ in range(runs):
        t0 = time.process_time()
        out = fn()
        times.append(time.process_time() - t0)
    return statistics.median(times), out


def run_case(label, runs):
    from scipy.integrate import solve_ivp

    name, duration, method, rtol = CASES[label]
    ref_run = scenario(name, duration, solver__method="bdf", solver__rtol=1e-10).run()
    t_rec = ref_run.record["t"]
    ref = (ref_run.record["x_ee"], ref_run.record["y_ee"])

    s = scenario(name, duration, solver__method=method, solver__rtol=rtol)
    r = s.run()
    # the integration alone: CPU time of hs_experiment_run (as SciPy's is of solve_ivp)
    t_h = statistics.median(run_cpu(s) for _ in range(runs))
    err_h = ee_error_mm(ref, r.record["x_ee"], r.record["y_ee"])

    cl = s.closed_loop()
    best = None
    for tol in LADDER:
        def solve():
            return solve_ivp(cl.rhs, (0.0, t_rec[-1]), cl.y0, method="Radau", rtol=tol,
                             atol=cl.atol(tol), t_eval=t_rec)
        cl.evaluations = 0
        t0 = time.process_time()
        sol = solve()
        t_once = time.process_time() - t0
        if not sol.success:
            print("  scipy Radau rtol %g: failed: %s" % (tol, sol.message))
            continue
        err = ee_error_mm(ref, *ee_from_states(s, cl, sol.y))
        print("  scipy Radau rtol %-6g EE err %9.3g mm  CPU %8.3f s  %7d rhs calls" %
              (tol, err, t_once, cl.evaluations), flush=True)
        if err <= err_h:
            best = (tol, err, solve, t_once, cl.evaluations)
            break
    print("%-8s hscara %s rtol %g: EE err %.3g mm, CPU %.4g s (%.0fx real time)" %
          (label, method.upper(), rtol, err_h, t_h, duration / t_h))
    if best is None:
        print("%-8s scipy Radau: no tolerance of %s reached %.3g mm" % (label, LADDER, err_h))
        return
    tol, err, solve, t_once, nev = best
    t_s = statistics.median([t_once] + [cpu(solve, 1)[0] for _ in range(runs - 1)])
    print("%-8s scipy Radau rtol %g: EE err %.3g mm, CPU %.4g s, %d rhs calls" %
          (label, tol, err, t_s, nev))
    print("%-8s ratio scipy / hscara: %.0fx" % (label, t_s / t_h))


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("cases", nargs="*", help="of: %s (default: all)" % ", ".join(CASES))
    ap.add_argument("--runs", type=int, default=3)
    a = ap.parse_args()
    print("scipy_radau: hscara %s, SciPy solve_ivp Radau on hscara.ClosedLoop; EE error vs "
          "BDF rtol 1e-10; CPU medians of %d runs" % (hscara.version(), a.runs))
    for c in a.cases or CASES:
        if c not in CASES:
            ap.error("unknown case %s (cases: %s)" % (c, ", ".join(CASES)))
        run_case(c, max(1, a.runs))
    return 0


if __name__ == "__main__":
    sys.exit(main())
