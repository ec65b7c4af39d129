"""hscara from Python: scenarios, runs, records and the plant derivative.

The package calls the C library libhscara.so through ctypes; results are NumPy arrays,
and pandas DataFrames when pandas is installed. Units are SI throughout, as in the
scenario keys (``..._m``, ``..._s``, ``..._Pa``); ``units`` dictionaries name them.

    import hscara
    s = hscara.Scenario("arm-step")              # built-in name, YAML file, or a dict
    s["control.joint1.kp"] = 12.0                # any key of `hscara params`
    r = s.run()
    r.record["theta1"], r.units["theta1"]        # NumPy column, "rad"
    r.summary["max_twist"]                       # the metrics table (metrics.h)
    r.dataframe()                                # pandas, if installed

    plant = s.plant()                            # for your own solver (SciPy)
    sol = scipy.integrate.solve_ivp(plant.rhs(u=[0.5, 0.0]), (0, 0.05), plant.x0)

    res = hscara.sweep("studies/sizing-sweep.yaml", "sizing.db", jobs=2)  # or optimize()
    res.dataframe()                              # one row per case: keys, status, metrics

Errors from the library raise :class:`HscaraError` with its message (the key, value,
unit and range for bad input; time and state for a failed run).
"""

import ctypes as _ct
import operator as _operator
import os as _os

import numpy as _np

from . import _lib
from ._lib import lib as _clib  # noqa: F401  (loaded: fails early with a clear message)

__all__ = ["HscaraError", "Scenario", "Result", "Plant", "ClosedLoop", "StudyResults",
           "version", "presets", "sweep", "optimize", "open_study"]


class HscaraError(RuntimeError):
    """An error reported by libhscara: ``code`` is its hs_status (common.h), ``status`` the
    status's name ("invalid argument", ...), ``str(e)`` the library's one-line message."""

    def __init__(self, code, message):
        """code: the hs_status; message: the message, naming the key, file or state."""
        super().__init__(message)
        self.code = code
        self.status = _lib.hs_status_name(code).decode()


def _check(rc, err):
    if rc != 0:
        raise HscaraError(rc, err.msg.decode(errors="replace"))


def _text(value, what):
    """value (str or bytes) as the bytes C reads. C reads a string up to its first NUL, so
    a NUL inside would silently cut the value short: ValueError instead."""
    b = value.encode() if isinstance(value, str) else bytes(value)
    if b"\0" in b:
        raise ValueError("hscara: %s contains a NUL character (%r): C would read it only up "
                         "to there" % (what, value))
    return b


def _path(value, what):
    """A path (str, bytes or os.PathLike) as the bytes C opens; a NUL raises ValueError."""
    return _text(_os.fsencode(value), what)


_JOBS_MAX = 256  # worker processes, as `hscara sweep -j N` accepts


def _jobs(jobs):
    """jobs as the C int of hs_sweep_options, refused rather than wrapped around."""
    try:
        n = _operator.index(jobs)
    except TypeError:
        raise TypeError("hscara: jobs must be an integer (0: one worker per core), not %r"
                        % (jobs,)) from None
    if not 0 <= n <= _JOBS_MAX:
        raise ValueError("hscara: jobs = %d: out of range; expected 0 (one worker per core) "
                         "to %d worker processes" % (n, _JOBS_MAX))
    return n


def version():
    """The linked library's version, "MAJOR.MINOR.PATCH"."""
    return _lib.hs_version().decode()


__version__ = version()


def presets():
    """The built-in scenarios: {name: one-line description}. "default", the built-in
    default, is a name too, though not listed: it is one of these (`hscara list`)."""
    names = _lib.hs_experiment_preset_names()
    out, i = {}, 0
    while names[i]:
        d = _lib.hs_experiment_preset_description(names[i])
        out[names[i].decode()] = d.decode() if d else ""
        i += 1
    return out


def _value_text(v):
    """A Python value as scenario text (the same forms as a YAML file or --set)."""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (list, tuple, _np.ndarray)):
        return "[" + ", ".join(_value_text(x) for x in v) + "]"
    if isinstance(v, (int, _np.integer)):
        return str(int(v))
    if isinstance(v, (float, _np.floating)):
        return repr(float(v))
    return str(v)


def _parse_value(text):
    """Scenario text back to Python: float, int, bool, list or str."""
    t = text.strip()
    if t in ("true", "false"):
        return t == "true"
    if t.startswith("["):
        inner = t[1:-1].strip()
        if inner.startswith("["):  # [[x, y], ...]
            return [_parse_value("[" + p.strip().lstrip("[").rstrip("]") + "]")
                    for p in inner.split("],")]
        return [_parse_value(p) for p in inner.split(",")] if inner else []
    try:
        return int(t)
    except ValueError:
        pass
    try:
        return float(t)
    except ValueError:
        return t


def _flatten(d, prefix=""):
    for k, v in d.items():
        key = prefix + str(k)
        if isinstance(v, dict):
            yield from _flatten(v, key + ".")
        else:
            yield key, v


class _Owner:
    """Owner of one C object (``_h``), freed by ``_free``: at once by :meth:`close` or on
    leaving a ``with`` block, else when garbage collection takes the Python object. Every
    use after that raises RuntimeError instead of reaching freed memory."""

    _h = None

    def _what(self):
        return "this " + type(self).__name__

    def _live(self):
        """The C handle; RuntimeError once closed."""
        h = self._h
        if not h:
            raise RuntimeError("hscara: %s is closed" % self._what())
        return h

    def close(self):
        """Frees the C object now; any later use raises RuntimeError. Closing twice is
        harmless."""
        h, self._h = self._h, None
        if h:
            self._free(_ct.byref(h))

    def __del__(self):
        if _ct is not None:  # not at interpreter exit, when the module is torn down
            self.close()

    def __enter__(self):
        self._live()
        return self

    def __exit__(self, *exc):
        self.close()


class Scenario(_Owner):
    """A complete set of scenario parameters (a heap-made hs_experiment_params).

    ``Scenario()`` is the built-in default; ``Scenario("arm-step")`` a built-in scenario
    (``"default"`` included); ``Scenario("my.yaml")`` a file (a path that contains "/",
    ends in .yaml / .yml, or names an existing file that is not a directory: the rule of
    `hscara run`); ``Scenario({...})`` a nested dict as a scenario file would hold it, with
    an optional "base" (a built-in name); ``Scenario.from_text(yaml)`` a scenario's text.
    ``close()`` (or a ``with`` block) frees it at once; using it afterwards raises
    RuntimeError.
    """

    _free = staticmethod(_lib.hs_params_free)

    def __init__(self, source=None, name=None):
        """source: None (the built-in default), a built-in name, a scenario file's path
        (str or os.PathLike) or a dict (nested, or dotted keys, and "base"); name: the
        scenario's name (default: the built-in name, the file's base name without its
        extension, or "dict")."""
        self.name = "default"
        self._h = _ct.c_void_p(_lib.hs_params_create())
        if not self._h:
            raise MemoryError("hscara: cannot allocate a scenario")
        err = _lib.HsError()
        if isinstance(source, dict):
            d = dict(source)
            base = d.pop("base", None)
            if base is not None:
                self._resolve(str(base), err)
            self.name = name or (str(base) if base else "dict")
            self.update(dict(_flatten(d)))
        elif source is not None:
            self._resolve(source, err)
            if name:
                self.name = name
        elif name:
            self.name = name

    def _what(self):
        return "scenario '%s'" % self.name

    def _resolve(self, arg, err):
        n = 4096
        buf = _ct.create_string_buffer(n)
        _check(_lib.hs_scenario_resolve(_path(arg, "the scenario"), self._live(), buf, n,
                                        _ct.byref(err)), err)
        self.name = buf.value.decode(errors="replace")

    @classmethod
    def from_text(cls, text, name="text"):
        """A scenario from YAML text (a scenario file's content); name is the scenario's
        name, and the file name its error messages give."""
        s = cls(name=name)
        err = _lib.HsError()
        _check(_lib.hs_scenario_read_string(_text(text, "the scenario text"),
                                            _text(name, "the name"), s._live(),
                                            _ct.byref(err)), err)
        return s

    def copy(self):
        """An independent copy of the scenario (and its name): setting a key of one leaves
        the other as it was."""
        s = Scenario.__new__(Scenario)
        s.name = self.name
        s._h = _ct.c_void_p(_lib.hs_params_copy(self._live()))
        if not s._h:
            raise MemoryError("hscara: cannot allocate a scenario")
        return s

    def __setitem__(self, key, value):
        """scenario["control.joint1.kp"] = 12.0: sets one key (HscaraError naming key,
        value, unit and range when the value is refused; the scenario then is unchanged)."""
        h = self._live()
        k = _text(str(key), "the key %r" % (key,))
        v = _text(_value_text(value), "the value of %r" % (key,))
        err = _lib.HsError()
        _check(_lib.hs_param_set_where(h, k + b"=" + v, None, _ct.byref(err)), err)

    def update(self, values):
        """Sets many keys: {dotted key: value}."""
        for k, v in values.items():
            self[k] = v

    def __getitem__(self, key):
        """scenario["control.joint1.kp"]: one key's value (float, int, bool, str or a list);
        KeyError for an unknown key."""
        h = self._live()
        info = _lib.hs_param_find(_text(str(key), "the key %r" % (key,)))
        if not info:
            raise KeyError("hscara: unknown key '%s' (see `hscara params`)" % key)
        n = 4096
        while True:
            buf = _ct.create_string_buffer(n)
            w = _lib.hs_param_format(h, info, buf, n)
            if w < n:
                return _parse_value(buf.value.decode())
            n = w + 1

    @property
    def text(self):
        """The complete scenario as YAML (`hscara params`): a valid scenario file."""
        ptr = _lib.hs_scenario_to_text(self._live(), None)
        if not ptr:
            raise MemoryError("hscara: cannot format the scenario")
        try:
            return _ct.string_at(ptr).decode()
        finally:
            _lib.hs_free(ptr)

    def run(self):
        """Runs the scenario (like `hscara run`): a :class:`Result`. A run that fails raises
        HscaraError; its partial record is then in the exception's ``result``."""
        import time

        e = _ct.c_void_p()
        err = _lib.HsError()
        _check(_lib.hs_experiment_create(self._live(), _ct.byref(e), _ct.byref(err)), err)
        try:
            t0 = time.perf_counter()
            rc = _lib.hs_experiment_run(e, _ct.byref(err))
            wall = time.perf_counter() - t0
            result = Result(self.name, e, wall)
        finally:
            _lib.hs_experiment_free(_ct.byref(e))
        if rc != 0:
            ex = HscaraError(rc, err.msg.decode(errors="replace"))
            ex.result = result
            raise ex
        return result

    def plant(self):
        """The scenario's plant for your own solver: a :class:`Plant`."""
        return Plant(self)

    def closed_loop(self):
        """The scenario's plant and controller under continuous control as one ODE for your
        own solver: a :class:`ClosedLoop`."""
        return ClosedLoop(self)


class Result:
    """A run's record (``record``: {column: NumPy array}, ``units``, ``descriptions``),
    summary (``summary``: {metric: value}, ``summary_units``; metrics.h: +inf for a
    quantity that did not occur, NaN for one that does not apply) and the method it
    stepped with (``solver_method``: "ab3", "heun", ...; what "auto" took). The record's units are
    the CSV's: a pressure is gauge ("Pa"; the description says GAUGE). A Result holds
    copies: it needs neither the scenario nor the run any more."""

    def __init__(self, name, e, wall_time):
        """Copies the record and summary of the run e (an hs_experiment handle) of the
        scenario called name, which took wall_time seconds; :meth:`Scenario.run` makes
        it."""
        self.name = name
        rec = _lib.hs_experiment_record(e).contents
        cols = _lib.hs_record_columns()
        n, nc = rec.nrow, rec.ncol
        data = _np.ctypeslib.as_array(rec.data, shape=(max(n, 1) * nc,))[: n * nc]
        table = data.reshape(n, nc).copy() if n else _np.zeros((0, nc))
        self.columns = [cols[j].name.decode() for j in range(nc)]
        self.units = {cols[j].name.decode(): cols[j].unit.decode() for j in range(nc)}
        self.descriptions = {cols[j].name.decode(): cols[j].description.decode()
                             for j in range(nc)}
        self.record = {c: table[:, j] for j, c in enumerate(self.columns)}
        nm = _lib.hs_metric_count()
        vals = (_ct.c_double * nm)()
        _lib.hs_experiment_metrics(e, wall_time, vals)
        infos = [_lib.hs_metric_at(i).contents for i in range(nm)]
        self.summary = {m.name.decode(): vals[i] for i, m in enumerate(infos)}
        self.summary_units = {m.name.decode(): m.unit.decode() for m in infos}
        #: the method the run stepped with (solver.method's key; what "auto" took)
        method = _lib.hs_experiment_solver_method(e)
        self.solver_method = method.decode() if method else None
        self.wall_time = wall_time

    def array(self):
        """The record as one (rows x columns) NumPy array, columns in ``columns`` order."""
        return _np.column_stack([self.record[c] for c in self.columns])

    def dataframe(self):
        """The record as a pandas DataFrame (pandas must be installed); units in
        ``df.attrs["units"]``."""
        import pandas as pd

        df = pd.DataFrame(self.record, columns=self.columns)
        df.attrs["units"] = dict(self.units)
        return df


# The chamber pressures are the plant's only absolute states (the oil's bulk modulus and
# cavitation need them; plant.h): the library's state table calls them "Pa" like every
# pressure a person reads, which is gauge in hscara (scenario keys, the record). The
# table's unit strings are also read by the solvers' scales and written into the
# linearisation's files, so the word is added here, where the state meets a person.
_ABSOLUTE_STATES = ("pa1", "pb1", "pa2", "pb2")


def _state_units(m, nx):
    out = []
    for i in range(nx):
        name = _lib.hs_model_state_name(m, i).decode()
        unit = _lib.hs_model_state_unit(m, i).decode()
        out.append(unit + " (absolute)" if unit == "Pa" and name in _ABSOLUTE_STATES else unit)
    return out


class Plant(_Owner):
    """The plant of a scenario for use with your own solver, e.g. scipy.integrate.solve_ivp.

    ``x0`` is the scenario's initial state (the rest state its run starts from), ``states``
    the state table (name, unit, scale) and ``deriv(t, x, u)`` the pure derivative
    hs_plant_deriv: x' for the state x and valve commands u (V or A, saturated at
    ``command_max``). The chamber pressures pa1 ... pb2 of x are ABSOLUTE, unit "Pa
    (absolute)": the record's columns of the same names are gauge (absolute minus
    101325 Pa). ``close()`` frees it at once; using it afterwards raises RuntimeError."""

    _free = staticmethod(_lib.hs_experiment_free)

    def __init__(self, scenario):
        """scenario: the :class:`Scenario` whose plant this is, copied: the Plant does not
        need the Scenario afterwards (:meth:`Scenario.plant` is the usual way)."""
        self._h = _ct.c_void_p()
        err = _lib.HsError()
        _check(_lib.hs_experiment_create(scenario._live(), _ct.byref(self._h),
                                         _ct.byref(err)), err)
        m = _lib.hs_experiment_model(self._h)
        self.nx = _lib.hs_model_nx(m)
        x = _lib.hs_experiment_state(self._h)
        self.x0 = _np.array([x[i] for i in range(self.nx)])
        self.names = [_lib.hs_model_state_name(m, i).decode() for i in range(self.nx)]
        self.units = _state_units(m, self.nx)
        self.scales = _np.array([_lib.hs_model_state_scale(m, i) for i in range(self.nx)])
        self.command_max = _np.array([_lib.hs_model_command_max(m, i) for i in (0, 1)])
        self._xdot = _np.zeros(self.nx)
        self._u = _np.zeros(2)

    @property
    def states(self):
        """The state table: a DataFrame (name, unit, scale, x0) with pandas, else a list of
        (name, unit, scale) tuples."""
        try:
            import pandas as pd
        except ImportError:
            return list(zip(self.names, self.units, self.scales.tolist()))
        return pd.DataFrame({"name": self.names, "unit": self.units, "scale": self.scales,
                             "x0": self.x0})

    def index(self, name):
        """Position of the state called name in x."""
        try:
            return self.names.index(name)
        except ValueError:
            raise KeyError("hscara: no state '%s' (states: %s)" % (name, ", ".join(self.names)))

    def deriv(self, t, x, u):
        """x' = f(t, x, u), a new NumPy array."""
        m = _lib.hs_experiment_model(self._live())
        x = _np.ascontiguousarray(x, dtype=float)
        if x.shape != (self.nx,):
            raise ValueError("hscara: x must have %d entries, not %s" % (self.nx, x.shape))
        self._u[:] = u
        dp = _ct.POINTER(_ct.c_double)
        _lib.hs_plant_deriv(m, float(t), x.ctypes.data_as(dp), self._u.ctypes.data_as(dp),
                            self._xdot.ctypes.data_as(dp), None)
        return self._xdot.copy()

    def rhs(self, u=(0.0, 0.0), controller=None):
        """A function f(t, x) for solve_ivp: constant commands u, or u = controller(t, x)."""
        if controller is None:
            u = _np.asarray(u, dtype=float)
            return lambda t, x: self.deriv(t, x, u)
        return lambda t, x: self.deriv(t, x, controller(t, x))

    def atol(self, rtol=1e-6):
        """Absolute tolerances per state for an adaptive solver: rtol times each state's
        scale (as hscara's CVODE integrator uses them)."""
        return rtol * self.scales


class ClosedLoop(_Owner):
    """Plant and controller of a scenario under ``control.evaluation: continuous`` as one ODE
    y' = f(t, y), exactly as hscara's own integrators advance it: y is the plant state
    (``nx`` entries, the order of :class:`Plant`, chamber pressures absolute) followed by
    the controller's states (PID integrals, derivative filters, twist filter). ``y0`` is
    the run's initial state and ``rhs(t, y)`` the derivative, e.g. for
    scipy.integrate.solve_ivp. Scenarios with an instrument that is sampled by nature
    (camera rate or latency, noise) raise HscaraError: their held readings are not a
    function of y. ``close()`` frees it at once; using it afterwards raises RuntimeError."""

    _free = staticmethod(_lib.hs_experiment_free)

    def __init__(self, scenario):
        """scenario: the :class:`Scenario` to close the loop of (copied, with
        control.evaluation set to continuous; :meth:`Scenario.closed_loop` is the usual
        way)."""
        s = scenario.copy()
        s["control.evaluation"] = "continuous"
        self._h = _ct.c_void_p()
        err = _lib.HsError()
        _check(_lib.hs_experiment_create(s._live(), _ct.byref(self._h), _ct.byref(err)), err)
        s.close()
        self.n = _lib.hs_experiment_closed_loop_size(self._h)
        if self.n < 0:
            raise HscaraError(2, "hscara: scenario '%s' has a sampled instrument (camera rate or "
                              "latency, noise): no closed loop as one ODE" % scenario.name)
        m = _lib.hs_experiment_model(self._h)
        self.nx = _lib.hs_model_nx(m)
        self.names = [_lib.hs_model_state_name(m, i).decode() for i in range(self.nx)]
        self.names += ["controller_%d" % (i + 1) for i in range(self.n - self.nx)]
        self.scales = _np.array([_lib.hs_model_state_scale(m, i) for i in range(self.nx)] +
                                [1.0] * (self.n - self.nx))
        self.y0 = _np.zeros(self.n)
        dp = _ct.POINTER(_ct.c_double)
        _lib.hs_experiment_closed_loop_init(self._h, self.y0.ctypes.data_as(dp))
        self._ydot = _np.zeros(self.n)
        self._ydot_p = self._ydot.ctypes.data_as(dp)
        self.evaluations = 0

    def index(self, name):
        """Position of the state called name in y."""
        return self.names.index(name)

    def rhs(self, t, y):
        """y' = f(t, y), a new NumPy array."""
        h = self._live()
        y = _np.ascontiguousarray(y, dtype=float)
        if y.shape != (self.n,):
            raise ValueError("hscara: y must have %d entries, not %s" % (self.n, y.shape))
        self.evaluations += 1
        rc = _lib.hs_experiment_closed_loop_rhs(h, float(t),
                                                y.ctypes.data_as(_ct.POINTER(_ct.c_double)),
                                                self._ydot_p)
        if rc != 0:
            raise HscaraError(rc, "hscara: closed-loop derivative failed (code %d) at t = %g s"
                              % (rc, t))
        return self._ydot.copy()

    def atol(self, rtol=1e-6):
        """Absolute tolerances per state: rtol times each state's scale."""
        return rtol * self.scales


def _study_handle(study):
    """A study read by the library: study is a file's path, or its YAML text (a string
    with a line break)."""
    if not _lib.have_studies:
        raise HscaraError(-1, "hscara: this libhscara was built without the study layer")
    h = _ct.c_void_p()
    err = _lib.HsError()
    if isinstance(study, str) and "\n" in study:
        rc = _lib.hs_study_open(None, _text(study, "the study text"), None, _ct.byref(h),
                                _ct.byref(err))
    else:
        rc = _lib.hs_study_open(_path(study, "the study file's path"), None, None,
                                _ct.byref(h), _ct.byref(err))
    _check(rc, err)
    return h


_LANES = {"auto": 0, 0: 0, 1: 1, 4: 4, 8: 8}


def _run_study(study, db, jobs, new, keep_records, optimize, progress=None, lanes="auto"):
    o = _lib.HsSweepOptions()
    if isinstance(lanes, bool) or lanes not in _LANES:
        raise ValueError("hscara: lanes must be 'auto', 1, 4 or 8, not %r" % (lanes,))
    o.lanes = _LANES[lanes]
    db_path = _path(db, "the database's path")  # kept alive while C holds o.db_path
    o.db_path = db_path
    o.jobs = _jobs(jobs)
    o.fresh = 1 if new else 0
    o.keep_records = 1 if keep_records else 0
    raised = []
    hook = None
    if progress is not None:
        if not callable(progress):
            raise TypeError("hscara: progress must be a callable (it is called with a dict "
                            "of the sweep's counts), not %r" % (progress,))

        def _hook(ctx, st):
            if raised:
                return 1
            s = st.contents
            try:
                stop = progress({"total": s.total, "stored_before": s.stored_before,
                                 "ran": s.ran, "failed": s.failed, "planned": s.planned,
                                 "wall_s": s.wall})
            except BaseException as exc:  # re-raised once the sweep has stopped cleanly
                raised.append(exc)
                return 1
            return 1 if stop else 0

        hook = _lib.SweepProgressFn(_hook)  # kept alive while C holds it
        o.on_progress = _ct.cast(hook, _ct.c_void_p)
    h = _study_handle(study)
    try:
        err = _lib.HsError()
        if optimize:
            res = _lib.HsOptResult()
            _check(_lib.hs_optimize_run(h, _ct.byref(o), _ct.byref(res),
                                        _ct.byref(err)), err)
        else:
            st = _lib.HsSweepStats()
            _check(_lib.hs_sweep_run(h, _ct.byref(o), _ct.byref(st), _ct.byref(err)),
                   err)
    finally:
        _lib.hs_study_close(_ct.byref(h))
        del hook
    if raised:
        raise raised[0]
    return open_study(db)


def sweep(study, db, jobs=0, new=False, keep_records=False, progress=None, lanes="auto"):
    """Runs every case of a study not yet stored in the database db (as `hscara sweep STUDY
    -o DB -j JOBS`): in jobs worker processes (0: one per core, at most 256), resumable, a
    failing case stored as failed. study is a study file's path or its YAML text (a string
    with a line break). new=True empties an existing database of another study first.
    progress (optional): called as cases are stored with a dict of the counts ``total``,
    ``stored_before``, ``ran``, ``failed``, ``planned`` (this call's cases) and ``wall_s``;
    a true return stops the sweep (what is stored stays stored; rerun to resume), an
    exception stops it and is raised here.
    lanes: cases a worker integrates at once in SIMD lanes, as `hscara sweep --lanes`:
    "auto" (8 with AVX-512, 4 with AVX2, else 1), 1, 4 or 8; each case's results are its
    run alone's to the bit.
    Returns the database opened: a :class:`StudyResults`."""
    return _run_study(study, db, jobs, new, keep_records, optimize=False, progress=progress,
                      lanes=lanes)


def optimize(study, db, jobs=0, new=False):
    """Runs a study's optimisation (NLopt; as `hscara optimize STUDY -o DB`), every
    evaluation a case in db. Returns the database opened; ``best()`` is the best feasible
    evaluation."""
    return _run_study(study, db, jobs, new, False, optimize=True)


def open_study(db):
    """Opens a study database written by `hscara sweep` or `hscara optimize` (or
    :func:`sweep`): a :class:`StudyResults`. Only reads it (read-only, as `hscara results`
    does: a read-only directory or another user's file is fine)."""
    return StudyResults(db)


def _connect_read_only(path):
    """An sqlite3 connection that only reads the database at path, as hscara's own readers
    open it (src/study/db.c, hs_db_open_read): mode=ro, so that a read-only file, mount or
    another user's file can be read and nothing is written; where the directory is not
    writable, so that SQLite cannot make its WAL index (PATH-shm) beside the file,
    immutable=1 (nothing can be writing it then: a writer needs that directory too).
    There, a non-empty write-ahead log holds cases not yet in the file, which immutable
    would skip: HscaraError instead."""
    import sqlite3
    import urllib.parse

    def connect(immutable):
        uri = "file:%s?mode=ro%s" % (urllib.parse.quote(_os.path.abspath(path)),
                                     "&immutable=1" if immutable else "")
        con = sqlite3.connect(uri, uri=True)
        try:
            con.execute("SELECT count(*) FROM sqlite_master").fetchone()
        except sqlite3.OperationalError:
            con.close()
            raise
        except sqlite3.DatabaseError as e:  # not an SQLite file at all
            con.close()
            raise HscaraError(-6, "%s: not an hscara study database (%s)" % (path, e)) from None
        return con

    try:
        return connect(False)
    except sqlite3.OperationalError as e:
        if _os.access(_os.path.dirname(_os.path.abspath(path)), _os.W_OK):
            raise HscaraError(-5, "%s: cannot read: %s" % (path, e)) from None
    wal = path + "-wal"
    if _os.path.isfile(wal) and _os.path.getsize(wal) > 0:
        raise HscaraError(-5, "%s: cannot read: its write-ahead log %s holds cases not yet in "
                          "the database file, and the directory is not writable; copy both "
                          "files to a writable directory" % (path, wal))
    try:
        return connect(True)
    except sqlite3.OperationalError as e:
        raise HscaraError(-5, "%s: cannot read: %s" % (path, e)) from None


class StudyResults:
    """A results database (docs/studies.md has its schema), read with Python's sqlite3.

    ``name``, ``kind`` ("grid", "monte_carlo", "morris", "optimize"), ``hscara_version``, ``created_utc``,
    ``study_text`` and ``scenario_text`` (the study file and its effective base scenario);
    ``keys`` and ``metrics`` ({name: unit}); ``cases``: one dict per stored case (``id``,
    ``status`` "ok"/"failed"/"input", ``message``, ``wall_time_s``, ``objective``,
    ``feasible``, then every key and metric by name); ``dataframe()`` the same as pandas.
    """

    def __init__(self, db):
        """db: the database's path (str or os.PathLike); FileNotFoundError if there is none,
        HscaraError if it is not an hscara study database. Reads it all, then closes it."""
        import sqlite3

        self.path = _os.fspath(db)
        if not _os.path.isfile(self.path):
            raise FileNotFoundError("%s: no such study database" % self.path)
        con = _connect_read_only(self.path)
        try:
            try:
                row = con.execute("SELECT name, kind, hscara_version, created_utc, study_text, "
                                  "scenario_text, ncases, format FROM study").fetchone()
            except sqlite3.DatabaseError as e:
                raise HscaraError(-6, "%s: not an hscara study database (%s)" % (self.path, e))
            if row is None:
                raise HscaraError(-6, "%s: not an hscara study database (no study row)"
                                  % self.path)
            (self.name, self.kind, self.hscara_version, self.created_utc, self.study_text,
             self.scenario_text, self.ncases, self.format) = row
            self.keys = {n: u or "" for n, u in
                         con.execute("SELECT name, unit FROM keys ORDER BY idx")}
            self.metrics = {n: u or "" for n, u in
                            con.execute("SELECT name, unit FROM metrics ORDER BY idx")}
            cur = con.execute("SELECT * FROM cases ORDER BY id")
            self.columns = [d[0] for d in cur.description]
            self.cases = [dict(zip(self.columns, r)) for r in cur]
        finally:
            con.close()
        self.units = dict(self.keys)
        self.units.update(self.metrics)
        self.units["wall_time_s"] = "s"

    def __len__(self):
        """The number of stored cases."""
        return len(self.cases)

    def ok(self):
        """The cases that ran to their end (status "ok")."""
        return [c for c in self.cases if c["status"] == "ok"]

    def column(self, name, status="ok"):
        """One key or metric over the cases of that status (None: all) as a NumPy array."""
        if name not in self.columns:
            raise KeyError("%s: no column %r (columns: %s)" % (self.path, name,
                                                               ", ".join(self.columns)))
        return _np.array([_np.nan if c[name] is None else c[name] for c in self.cases
                         if status is None or c["status"] == status], dtype=float)

    def best(self):
        """The best feasible evaluation of an optimisation (lowest objective), or None."""
        rows = [c for c in self.cases if c["status"] == "ok" and c.get("feasible") == 1
                and c.get("objective") is not None]
        return min(rows, key=lambda c: c["objective"]) if rows else None

    def dataframe(self):
        """The cases as a pandas DataFrame (pandas must be installed), indexed by case id;
        units in ``df.attrs["units"]``."""
        import pandas as pd

        df = pd.DataFrame(self.cases, columns=self.columns).set_index("id")
        df.attrs["units"] = dict(self.units)
        return df
