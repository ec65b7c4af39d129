"""Tests of the Python package against the C library's own results and physical facts.

Run: python3 -m pytest python/tests (with HSCARA_LIBRARY=path/to/libhscara.so, or a
build in build/). HSCARA_BIN (the directory or path of the `hscara` tool) enables the
comparisons with the command line."""

import inspect
import os
import subprocess
import sys
import textwrap

import numpy as np
import pytest

import hscara


ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def tool():
    b = os.environ.get("HSCARA_BIN")
    if not b:
        return None
    return os.path.join(b, "hscara") if os.path.isdir(b) else b


def small_step_scenario():
    """arm-step with P-only joint loops and a 0.05 rad step that never saturates the
    valves: a closed loop whose controller is one line of Python."""
    s = hscara.Scenario("arm-step")
    frm = s["traj.step.from_rad"]
    s["traj.step.to_rad"] = [frm[0] + 0.05, frm[1] - 0.03]
    for j in (1, 2):
        s["control.joint%d.td_s" % j] = 0.0
        s["control.joint%d.ti_s" % j] = 0.0
    s["control.joint2.kp"] = 5.0
    s["solver.duration_s"] = 0.3
    return s


def test_version_and_presets():
    assert hscara.version().count(".") == 2
    p = hscara.presets()
    assert "arm-step" in p and p["arm-step"]
    t = tool()
    if t:
        out = subprocess.run([t, "--version"], capture_output=True, text=True, check=True)
        assert out.stdout.split()[-1] == hscara.version()


def test_scenario_sources_agree(tmp_path):
    s = hscara.Scenario("arm-step")
    path = tmp_path / "mine.yaml"
    path.write_text(s.text)
    f = hscara.Scenario(str(path))
    assert f.name == "mine"
    assert f.text == s.text  # every key reads back to the same value
    assert hscara.Scenario.from_text(s.text).text == s.text
    d = hscara.Scenario({"base": "arm-step", "control": {"joint1": {"kp": 9.5}},
                         "traj": {"step": {"to_rad": [0.1, 1.2]}}})
    assert d["control.joint1.kp"] == 9.5
    assert d["traj.step.to_rad"] == [0.1, 1.2]
    assert d["control.joint2.kp"] == s["control.joint2.kp"]
    c = d.copy()
    c["control.joint1.kp"] = 3
    assert d["control.joint1.kp"] == 9.5 and c["control.joint1.kp"] == 3
    assert hscara.Scenario()["plant.supply_pressure_Pa"] > 0


def test_bad_input_names_the_key():
    s = hscara.Scenario("arm-step")
    with pytest.raises(hscara.HscaraError) as e:
        s["control.joint1.kp"] = -1
    assert "control.joint1.kp" in str(e.value) and e.value.status == "invalid argument"
    with pytest.raises(hscara.HscaraError):
        s["control.joint1.kpp"] = 1
    with pytest.raises(KeyError):
        s["no.such.key"]
    with pytest.raises(hscara.HscaraError):
        hscara.Scenario("no-such-preset")


def test_record_and_summary():
    s = hscara.Scenario("arm-step")
    r = s.run()
    t = r.record["t"]
    assert t[0] == 0.0 and abs(t[-1] - s["solver.duration_s"]) < 1e-12
    assert r.units["theta1"] == "rad" and r.units["pa1"] == "Pa"
    # the vane actuator's torque law on every row, D_M from the scenario
    dm = s["plant.actuator1.displacement_m3_rad"]
    np.testing.assert_allclose(r.record["torque1"], dm * (r.record["pa1"] - r.record["pb1"]),
                               rtol=1e-9, atol=1e-9)
    # a rigid support does not twist; the peak torque is the record's
    assert r.summary["max_twist"] == 0.0
    assert r.summary_units["max_twist"] == "rad"
    peak = np.max(np.abs(r.record["torque1"]))
    key = [k for k in r.summary if "torque" in k and "peak" in k and "1" in k]
    assert key, sorted(r.summary)
    assert r.summary[key[0]] >= peak * (1 - 1e-9)
    df = r.dataframe()
    assert list(df.columns) == r.columns and len(df) == len(t)
    assert r.array().shape == (len(t), len(r.columns))


def test_solver_method_is_what_the_run_stepped_with():
    """``solver_method``: the method set, or what auto took, whose record auto's equals
    bit for bit (AB3 on the rig; Heun under a stiff Coulomb friction)."""
    s = hscara.Scenario("rig-p2")
    s["solver.duration_s"] = 0.02
    auto = s.run()
    assert auto.solver_method == "ab3"
    s["solver.method"] = "ab3"
    assert np.array_equal(s.run().array(), auto.array())
    s["solver.method"] = "rk4"
    assert s.run().solver_method == "rk4"
    s["solver.method"] = "auto"
    s["plant.actuator1.coulomb_N_m"] = 30.0
    heun_auto = s.run()
    assert heun_auto.solver_method == "heun"
    s["solver.method"] = "heun"
    assert np.array_equal(s.run().array(), heun_auto.array())


def test_record_matches_the_command_line(tmp_path):
    t = tool()
    if not t:
        pytest.skip("HSCARA_BIN not set: no hscara tool to compare with")
    pd = pytest.importorskip("pandas")
    subprocess.run([t, "run", "arm-step", "-q", "-o", str(tmp_path)], check=True)
    csv = pd.read_csv(tmp_path / "arm-step.csv", comment="#")
    r = hscara.Scenario("arm-step").run()
    for c in ("t", "theta1", "pa2", "spool1", "u2"):
        np.testing.assert_allclose(csv[c].to_numpy(), r.record[c], rtol=1e-8, atol=1e-12)


def test_rest_state_is_an_equilibrium():
    p = hscara.Scenario("line-conventional").plant()
    xdot = p.deriv(0.0, p.x0, [0.0, 0.0])
    assert np.all(xdot == 0.0)
    st = p.states
    assert len(st) == p.nx and p.index("pa1") >= 0
    assert p.scales[p.index("pa1")] > 1e6  # pressures scale with the supply


def test_solve_ivp_matches_hscara_run():
    """The plant derivative integrated by SciPy (RK45, tight tolerances) with the same
    P control in Python reproduces hscara's own RK4 run at 10 us: the run holds each
    command for one 10 us sample, a difference far below the tolerance."""
    from scipy.integrate import solve_ivp

    s = small_step_scenario()
    r = s.run()
    plant = s.plant()
    i1, i2 = plant.index("theta1"), plant.index("theta2")
    ref = np.array(s["traj.step.to_rad"])
    kp = np.array([s["control.joint1.kp"], s["control.joint2.kp"]])

    def control(t, x):
        u = kp * (ref - x[[i1, i2]])
        return np.clip(u, -plant.command_max, plant.command_max)

    assert np.all(np.abs(r.record["u1"]) < plant.command_max[0])  # never saturated
    sol = solve_ivp(plant.rhs(controller=control), (0.0, r.record["t"][-1]), plant.x0,
                    method="RK45", t_eval=r.record["t"], rtol=1e-9, atol=plant.atol(1e-9))
    assert sol.success, sol.message
    moved = np.max(np.abs(r.record["theta1"] - r.record["theta1"][0]))
    assert moved > 0.04  # the step happened
    for name, i in (("theta1", i1), ("theta2", i2)):
        err = np.max(np.abs(sol.y[i] - r.record[name]))
        assert err < 1e-3 * moved, (name, err)
    dp = np.max(np.abs(sol.y[plant.index("pa1")] - (r.record["pa1"] + 101325.0)))
    assert dp < 1e-3 * np.max(np.abs(r.record["pa1"] - r.record["pb1"]))


GRID_STUDY = """\
format: 1
name: py-grid
scenario: arm-step
set:
  solver.duration_s: 0.05
grid:
  keys:
    control.joint1.kp: [4, 8]
    control.joint2.kp: [3, 6]
metrics: [max_twist, peak_torque1, peak_torque2, rms_path_error, hydraulic_energy]
"""


RIG_STUDY = """\
format: 1
name: py-rig-lanes
scenario: rig-p2
set:
  solver.duration_s: 0.1
monte_carlo:
  count: 11
  seed: 5
  keys:
    valves.rated_flow_m3_s: {dist: uniform, min: 2.5e-4, max: 4e-4}
    plant.actuator1.viscous_N_m_s_rad: {dist: uniform, min: 0, max: 40}
metrics: [t_reach, peak_torque1, min_chamber_pressure, hydraulic_energy]
"""


def test_sweep_lanes_equal_one_at_a_time(tmp_path):
    # Python's sweep goes through the library's: the cases in SIMD lanes (the default)
    # store exactly what they store one at a time
    lanes = hscara.sweep(RIG_STUDY, tmp_path / "lanes.db", jobs=2)
    alone = hscara.sweep(RIG_STUDY, tmp_path / "alone.db", jobs=2, lanes=1)
    keys = ("status", "t_reach", "peak_torque1", "min_chamber_pressure", "hydraulic_energy")
    a = sorted((c["id"],) + tuple(c[k] for k in keys) for c in lanes.cases)
    b = sorted((c["id"],) + tuple(c[k] for k in keys) for c in alone.cases)
    assert len(a) == 11 and a == b
    with pytest.raises(ValueError, match="lanes"):
        hscara.sweep(RIG_STUDY, tmp_path / "bad.db", lanes=3)


def test_sweep_progress_callback(tmp_path):
    seen = []
    res = hscara.sweep(GRID_STUDY, tmp_path / "p.db", jobs=1, progress=seen.append)
    assert len(res) == 4
    assert seen and all(d["total"] == 4 and d["planned"] == 4 for d in seen)
    ran = [d["ran"] for d in seen]
    assert ran == sorted(ran) and ran[-1] == 4
    # a true return stops the sweep: fewer cases stored, and a rerun resumes
    calls = []

    def stop_after_one(d):
        calls.append(d)
        return d["ran"] >= 1

    part = hscara.sweep(GRID_STUDY, tmp_path / "q.db", jobs=1, progress=stop_after_one)
    assert 1 <= len(part) < 4
    done = hscara.sweep(GRID_STUDY, tmp_path / "q.db", jobs=1)
    assert len(done) == 4
    # an exception in the callback stops the sweep and is raised, not swallowed

    def boom(d):
        raise ValueError("from the callback")

    with pytest.raises(ValueError, match="from the callback"):
        hscara.sweep(GRID_STUDY, tmp_path / "r.db", jobs=1, progress=boom)
    with pytest.raises(TypeError, match="callable"):
        hscara.sweep(GRID_STUDY, tmp_path / "s.db", progress=3)


def test_sweep_stores_the_full_factorial_and_the_direct_runs_metrics(tmp_path):
    db = tmp_path / "grid.db"
    res = hscara.sweep(GRID_STUDY, db, jobs=2)
    assert res.name == "py-grid" and res.kind == "grid"
    assert res.study_text == GRID_STUDY
    assert res.hscara_version == hscara.version()
    assert len(res) == 4 and [c["status"] for c in res.cases] == ["ok"] * 4
    pairs = sorted((c["control.joint1.kp"], c["control.joint2.kp"]) for c in res.cases)
    assert pairs == [(4.0, 3.0), (4.0, 6.0), (8.0, 3.0), (8.0, 6.0)]
    assert res.metrics["peak_torque1"] == "N m"
    # every stored metric equals a direct run of the same scenario and keys (a second
    # path through the library: no worker process, no database)
    for c in res.cases:
        s = hscara.Scenario("arm-step")
        s["solver.duration_s"] = 0.05
        s["control.joint1.kp"] = c["control.joint1.kp"]
        s["control.joint2.kp"] = c["control.joint2.kp"]
        r = s.run()
        for m in res.metrics:
            assert c[m] == pytest.approx(r.summary[m], rel=1e-12, abs=1e-300), (c["id"], m)
    # a larger gain on joint 1 gives a larger peak torque on joint 1 (same joint-2 gain)
    by = {(c["control.joint1.kp"], c["control.joint2.kp"]): c for c in res.cases}
    assert by[(8.0, 3.0)]["peak_torque1"] > by[(4.0, 3.0)]["peak_torque1"]
    # resumable: the same sweep again runs nothing and leaves the same rows
    again = hscara.sweep(GRID_STUDY, db, jobs=1)
    assert [(c["id"], c["peak_torque1"]) for c in again.cases] == \
        [(c["id"], c["peak_torque1"]) for c in res.cases]
    # a different study against the database is refused unless new=True
    other = GRID_STUDY.replace("[4, 8]", "[5, 9]")
    with pytest.raises(hscara.HscaraError):
        hscara.sweep(other, db, jobs=1)
    assert len(hscara.sweep(other, db, jobs=1, new=True)) == 4


def test_study_dataframe_and_units(tmp_path):
    pd = pytest.importorskip("pandas")
    db = tmp_path / "grid.db"
    hscara.sweep(GRID_STUDY, db, jobs=1)
    res = hscara.open_study(db)
    df = res.dataframe()
    assert isinstance(df, pd.DataFrame) and list(df.index) == [0, 1, 2, 3]
    assert df.attrs["units"]["rms_path_error"] == "m"
    assert np.allclose(df["peak_torque1"].to_numpy(), res.column("peak_torque1"))
    # the database read independently with sqlite3 has the same numbers
    import sqlite3

    with sqlite3.connect(db) as con:
        raw = [r[0] for r in con.execute('SELECT "max_twist" FROM cases ORDER BY id')]
    assert raw == list(df["max_twist"])


def _drop_dac_caps():
    """In the child before exec: CAP_DAC_OVERRIDE and CAP_DAC_READ_SEARCH out of the
    bounding set (prctl PR_CAPBSET_DROP = 24), or, where that is refused, nobody."""
    import ctypes

    libc = ctypes.CDLL(None, use_errno=True)
    if libc.prctl(24, 1, 0, 0, 0) != 0 or libc.prctl(24, 2, 0, 0, 0) != 0:
        os.setgroups([])
        os.setgid(65534)
        os.setuid(65534)


def _read_as_another_user(top, code, *args):
    """Runs Python code (with this package) in top, as a user the permission bits bind:
    this user, or, when the tests run as root, root without CAP_DAC_OVERRIDE and
    CAP_DAC_READ_SEARCH (nobody where those cannot be dropped)."""
    env = dict(os.environ, PYTHONPATH=os.path.join(ROOT, "python"), PYTHONDONTWRITEBYTECODE="1")
    kw = {}
    if os.geteuid() == 0:
        # root without the capabilities that pass over permission bits (out of the
        # bounding set before exec): bound by the bits as the owner, while the package
        # and its build stay reachable wherever the clone is; else nobody
        kw = {"preexec_fn": _drop_dac_caps}
    return subprocess.run([sys.executable, "-c", code] + list(args), env=env, cwd=top,
                          capture_output=True, text=True, timeout=60, **kw)


def test_study_on_a_read_only_directory():
    """A results database whose file and directory nobody may write reads from Python as
    `hscara results` reads it (tests/test_resultsdb.c): opened read-only, immutable where
    SQLite cannot make its WAL index beside the file, and nothing left beside it; a
    write-ahead log there with cases not yet in the file is named, not skipped."""
    import json
    import shutil
    import sqlite3
    import tempfile

    top = tempfile.mkdtemp(prefix="hscara-ro-")  # not under pytest's 0700 tree: nobody reads it
    ro = os.path.join(top, "ro")
    try:
        os.chmod(top, 0o755)
        os.mkdir(ro)
        db = os.path.join(ro, "grid.db")
        hscara.sweep(GRID_STUDY, db, jobs=1)
        with sqlite3.connect(db) as con:  # the truth, read with write access beforehand
            want = [r[0] for r in con.execute('SELECT "peak_torque1" FROM cases ORDER BY id')]
        con.close()
        assert len(want) == 4 and sorted(os.listdir(ro)) == ["grid.db"]
        # a copy whose last case is still in its write-ahead log (a sweep's files copied
        # while it ran)
        live = os.path.join(top, "live.db")
        shutil.copy(db, live)
        con = sqlite3.connect(live)
        con.execute("PRAGMA wal_autocheckpoint = 0")
        con.execute("DELETE FROM cases WHERE id = 3")
        con.commit()
        os.mkdir(os.path.join(top, "ro2"))
        for suffix in ("", "-wal"):
            shutil.copy(live + suffix, os.path.join(top, "ro2", "live.db" + suffix))
        con.close()
        for d in (ro, os.path.join(top, "ro2")):
            for f in os.listdir(d):
                os.chmod(os.path.join(d, f), 0o444)
            os.chmod(d, 0o555)
        code = ("import hscara, json, sys\n"
                "r = hscara.open_study(sys.argv[1])\n"
                "print(json.dumps([len(r), r.name, list(r.column('peak_torque1'))]))")
        out = _read_as_another_user(top, code, db)
        assert out.returncode == 0, out.stderr
        assert json.loads(out.stdout) == [4, "py-grid", want]
        assert sorted(os.listdir(ro)) == ["grid.db"]  # no -wal, no -shm
        out = _read_as_another_user(top, code, os.path.join(top, "ro2", "live.db"))
        assert out.returncode != 0
        assert "live.db-wal holds cases not yet in the database file" in out.stderr, out.stderr
    finally:
        for d in (ro, os.path.join(top, "ro2")):
            if os.path.isdir(d):
                os.chmod(d, 0o755)
        shutil.rmtree(top)


def test_study_errors(tmp_path):
    with pytest.raises(FileNotFoundError):
        hscara.open_study(tmp_path / "none.db")
    import sqlite3

    other = tmp_path / "other.db"
    with sqlite3.connect(other) as con:
        con.execute("CREATE TABLE t(x)")
    with pytest.raises(hscara.HscaraError, match="not an hscara study database"):
        hscara.open_study(other)
    bad = GRID_STUDY.replace("control.joint2.kp", "control.joint2.kq")
    with pytest.raises(hscara.HscaraError, match="control.joint2.kq"):
        hscara.sweep(bad, tmp_path / "bad.db")
    assert not (tmp_path / "bad.db").exists()


def test_optimize_stores_every_evaluation_and_the_best(tmp_path):
    text = """\
format: 1
name: py-opt
scenario: arm-step
set:
  solver.duration_s: 0.02
optimize:
  algorithm: cobyla
  variables:
    control.joint1.kp: {min: 2, max: 10, start: 6}
  objective:
    minimize: peak_torque1
  budget: {evaluations: 12}
metrics: [peak_torque1]
"""
    db = tmp_path / "opt.db"
    res = hscara.optimize(text, db, jobs=1)
    assert 1 < len(res) <= 12
    import sqlite3

    with sqlite3.connect(db) as con:
        rows = list(con.execute("SELECT objective, peak_torque1, \"control.joint1.kp\" "
                                "FROM cases WHERE status = 'ok'"))
    # the objective is the metric itself; the best is the smallest stored
    assert all(o == pytest.approx(m, rel=1e-12) for o, m, _ in rows)
    best = res.best()
    assert best["objective"] == min(o for o, _, _ in rows)
    assert all(2.0 <= k <= 10.0 for _, _, k in rows)


def _radau_matches_the_run(s, rtol):
    """Scenario s run by hscara and its closed loop integrated by SciPy's Radau at rtol:
    theta1 agrees within 1e-4 of its travel. Returns (run, closed loop)."""
    from scipy.integrate import solve_ivp

    r = s.run()
    cl = s.closed_loop()
    sol = solve_ivp(cl.rhs, (0.0, r.record["t"][-1]), cl.y0, method="Radau",
                    t_eval=r.record["t"], rtol=rtol, atol=cl.atol(rtol))
    assert sol.success, sol.message
    th = sol.y[cl.index("theta1")]
    moved = np.max(np.abs(r.record["theta1"] - r.record["theta1"][0]))
    assert moved > 0.01
    assert np.max(np.abs(th - r.record["theta1"])) < 1e-4 * moved
    return r, cl


def test_closed_loop_matches_the_continuous_run():
    """The closed loop under continuous control as one ODE (plant and controller states),
    integrated by SciPy, reproduces hscara's own continuous run (DOPRI5, tight tolerance)."""
    s = hscara.Scenario("rig-p2")
    s["solver.duration_s"] = 0.05
    s["control.evaluation"] = "continuous"
    s["solver.method"] = "dopri5"
    s["solver.rtol"] = 1e-9
    _, cl = _radau_matches_the_run(s, 1e-8)
    assert cl.n >= cl.nx and cl.names[: cl.nx] == s.plant().names
    assert np.array_equal(cl.y0[: cl.nx], s.plant().x0)
    # a scenario whose camera is sampled by nature has no closed loop as one ODE
    s2 = hscara.Scenario("line-compensated")
    s2["sense.camera.rate_Hz"] = 100.0
    with pytest.raises(hscara.HscaraError):
        s2.closed_loop()


def test_rosenbrock_matches_scipy_radau():
    """hscara's Rosenbrock-W run of the continuous closed loop against SciPy's Radau on the
    same ODE (an independent implicit method): the joint angle within 1e-4 of its travel."""
    s = hscara.Scenario("rig-p2")
    s["solver.duration_s"] = 0.2
    s["control.evaluation"] = "continuous"
    s["solver.method"] = "rosenbrock"
    s["solver.rtol"] = 1e-6
    _radau_matches_the_run(s, 1e-9)


def test_scenario_default_is_the_built_in_name():
    """`default`, which `hscara list` shows, is a name Python takes too, and a base."""
    assert hscara.Scenario("default").text == hscara.Scenario().text
    assert hscara.Scenario("default").name == "default"
    d = hscara.Scenario({"base": "default", "solver": {"duration_s": 0.125}})
    s = hscara.Scenario()
    s["solver.duration_s"] = 0.125
    assert d.text == s.text


def _outcome(code):
    """What code (after `import hscara`) raised in a fresh interpreter, as "Type: message",
    "no error", or how the interpreter died (a segfault must not take pytest with it)."""
    prog = "import hscara\ntry:\n%s\nexcept Exception as e:\n" \
           "    print('%%s: %%s' %% (type(e).__name__, e))\nelse:\n    print('no error')\n" \
           % textwrap.indent(textwrap.dedent(code), "    ")
    r = subprocess.run([sys.executable, "-c", prog], capture_output=True, text=True, timeout=60)
    if r.returncode != 0:
        return "died with status %d: %s" % (r.returncode, r.stderr[-400:])
    return r.stdout.strip()


CLOSED_USES = {
    "Scenario.run": "s = hscara.Scenario('rig-p2'); s.__del__(); s.run()",
    "Scenario[key]": "s = hscara.Scenario('rig-p2'); s.__del__(); s['solver.dt_s']",
    "Scenario[key] = v": "s = hscara.Scenario('rig-p2'); s.__del__(); s['solver.dt_s'] = 1e-5",
    "Scenario.text": "s = hscara.Scenario('rig-p2'); s.__del__(); s.text",
    "Scenario.copy": "s = hscara.Scenario('rig-p2'); s.__del__(); s.copy()",
    "Scenario.plant": "s = hscara.Scenario('rig-p2'); s.__del__(); s.plant()",
    "Scenario.closed_loop": "s = hscara.Scenario('rig-p2'); s.__del__(); s.closed_loop()",
    "Scenario.close": "s = hscara.Scenario('rig-p2'); s.close(); s.close(); s.run()",
    "with Scenario": "with hscara.Scenario('rig-p2') as s:\n    pass\ns.run()",
    "Plant.deriv": "p = hscara.Scenario('rig-p2').plant(); p.__del__(); p.deriv(0.0, p.x0, [0, 0])",
    "Plant.close": "p = hscara.Scenario('rig-p2').plant(); p.close(); p.rhs()(0.0, p.x0)",
    "ClosedLoop.rhs": "c = hscara.Scenario('rig-p2').closed_loop(); c.__del__(); c.rhs(0.0, c.y0)",
}


@pytest.mark.parametrize("use", sorted(CLOSED_USES))
def test_a_closed_object_raises_instead_of_crashing(use):
    """After close() or __del__() every use raises RuntimeError naming the object: before,
    the freed C object was used (a segfault, or Plant.deriv reading freed memory)."""
    out = _outcome(CLOSED_USES[use])
    assert out.startswith("RuntimeError: hscara: ") and " is closed" in out, (use, out)


def test_the_objects_own_data_outlive_the_scenario():
    """A Plant and a Result hold their own copies: the scenario closed, they still work."""
    s = hscara.Scenario("rig-p2")
    s["solver.duration_s"] = 0.01
    p, r = s.plant(), s.run()
    s.close()
    assert np.all(p.deriv(0.0, p.x0, [0.0, 0.0]) == 0.0)  # the rest state
    assert len(r.record["t"]) > 1


def test_a_nul_in_a_string_is_refused_not_cut(tmp_path):
    """C reads a string up to its first NUL: "heun\\0rk4" would set heun, "rig-p2\\0x" load
    rig-p2 and "a.db\\0b" write a.db. Each raises ValueError and changes nothing."""
    s = hscara.Scenario("rig-p2")
    before = s.text
    with pytest.raises(ValueError, match="NUL"):
        s["solver.method"] = "heun\0rk4"
    with pytest.raises(ValueError, match="NUL"):
        s["solver.method\0x"] = "heun"
    with pytest.raises(ValueError, match="NUL"):
        s["solver.method\0x"]
    assert s.text == before
    with pytest.raises(ValueError, match="NUL"):
        hscara.Scenario("rig-p2\0x")
    with pytest.raises(ValueError, match="NUL"):
        hscara.Scenario({"base": "rig-p2\0x"})
    with pytest.raises(ValueError, match="NUL"):
        hscara.Scenario.from_text("solver:\n  dt_s: 1e-5\n\0 junk\n")
    with pytest.raises(ValueError, match="NUL"):
        hscara.sweep(GRID_STUDY + "\0", tmp_path / "a.db")
    with pytest.raises(ValueError, match="NUL"):
        hscara.sweep(GRID_STUDY, str(tmp_path / "a.db") + "\0b")
    assert os.listdir(tmp_path) == []


@pytest.mark.parametrize("jobs, error", [(2**31, ValueError), (2**64 + 2, ValueError),
                                         (-1, ValueError), (257, ValueError),
                                         (2.5, TypeError), ("2", TypeError)])
def test_jobs_out_of_range_is_refused_not_truncated(tmp_path, jobs, error):
    """jobs goes into a C int: 2**31 became -2**31, which means "one per core"."""
    with pytest.raises(error, match="jobs"):
        hscara.sweep(GRID_STUDY, tmp_path / "j.db", jobs=jobs)
    assert os.listdir(tmp_path) == []


def test_messages_are_pythons_not_the_command_lines():
    """A bad value names the key, value, unit and range, without the CLI's "--set:"."""
    s = hscara.Scenario("arm-step")
    for key, value in (("control.joint1.kp", -1), ("control.joint1.kpp", 1), ("plant", 3)):
        with pytest.raises(hscara.HscaraError) as e:
            s[key] = value
        assert not str(e.value).startswith("--set"), str(e.value)
        assert str(e.value).startswith(("control.joint1.kp", "unknown key", "'plant'")), \
            str(e.value)


def test_plant_pressure_units_say_absolute():
    """The plant state's pressures are absolute, the record's gauge (README: a pressure a
    gauge shows is gauge, plain "Pa"): the plant's unit says so, and the numbers agree."""
    s = hscara.Scenario("rig-p2")
    s["solver.duration_s"] = 0.01
    p, r = s.plant(), s.run()
    for name in ("pa1", "pb1"):
        i = p.index(name)
        assert p.units[i] == "Pa (absolute)" and r.units[name] == "Pa", name
        assert p.x0[i] == pytest.approx(r.record[name][0] + 101325.0, rel=1e-12)
    # the rig has one joint (plant.arm.joints = 1): no joint-2 chambers, 0 in the record
    assert "pa2" not in p.names and r.record["pa2"][0] == 0.0
    states = p.states
    units = list(states["unit"]) if hasattr(states, "columns") else [u for _, u, _ in states]
    assert units[p.index("pa1")] == "Pa (absolute)"


def test_namespace_and_docstrings():
    """dir(hscara) shows the package's own names only, and every public class, method and
    constructor says what it does."""
    public = [n for n in dir(hscara) if not n.startswith("_")]
    assert sorted(set(public) - set(hscara.__all__)) == []
    for name in hscara.__all__:
        obj = getattr(hscara, name)
        assert inspect.getdoc(obj), name
        if inspect.isclass(obj):
            for attr, member in vars(obj).items():
                if attr.startswith("_") and attr != "__init__":
                    continue
                if callable(member) or isinstance(member, (property, classmethod)):
                    assert member.__doc__, "%s.%s" % (name, attr)


def _readme_python_block():
    with open(os.path.join(ROOT, "README.md")) as f:
        text = f.read()
    part = text[text.index("\n## Python\n"):]
    start = part.index("```python\n") + len("```python\n")
    return part[start:part.index("```", start)]


def test_the_readmes_python_example_runs_as_written(tmp_path, monkeypatch):
    """The README's Python block, exactly as written, in a directory with the source tree's
    studies/ and scenarios/: its sweep must be a sweep study (line-gains is an optimisation
    and raised) and each line must work."""
    pytest.importorskip("pandas")  # the block calls dataframe()
    block = _readme_python_block()
    assert "hscara.sweep(" in block
    for d in ("studies", "scenarios"):
        os.symlink(os.path.join(ROOT, d), tmp_path / d)
    monkeypatch.chdir(tmp_path)
    ns = {}
    exec(compile(block, "README.md", "exec"), ns)
    res = ns["res"]
    assert res.kind == "grid" and len(res) > 1
    assert all(c["status"] == "ok" for c in res.cases)
