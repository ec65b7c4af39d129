"""Loading libhscara.so and declaring the C functions the package calls (ctypes).

Where the library is looked for, first found wins:
  1. the file named by the environment variable HSCARA_LIBRARY;
  2. the library installed with this package (``cmake --install`` writes its path into
     ``_paths.py`` beside this file);
  3. ``build/libhscara.so`` of the source tree this package sits in (a developer's build);
  4. the system's search path (``ctypes.util.find_library("hscara")``).
"""

import ctypes
import ctypes.util
import os

HS_ERRMSG_LEN = 512


class HsError(ctypes.Structure):
    """hs_error of common.h: a status code and a one-line message."""

    _fields_ = [("code", ctypes.c_int), ("msg", ctypes.c_char * HS_ERRMSG_LEN)]


class HsRecord(ctypes.Structure):
    """hs_record of experiment.h: row-major table of doubles."""

    _fields_ = [
        ("ncol", ctypes.c_int),
        ("nrow", ctypes.c_long),
        ("capacity", ctypes.c_long),
        ("data", ctypes.POINTER(ctypes.c_double)),
    ]


class HsRecordColumn(ctypes.Structure):
    _fields_ = [("name", ctypes.c_char_p), ("unit", ctypes.c_char_p),
                ("description", ctypes.c_char_p)]


class HsMetricInfo(ctypes.Structure):
    _fields_ = [("name", ctypes.c_char_p), ("unit", ctypes.c_char_p),
                ("description", ctypes.c_char_p)]


HS_STUDY_MAX_KEYS = 16  # study.h


class HsSweepOptions(ctypes.Structure):
    """hs_sweep_options of sweep.h."""

    _fields_ = [
        ("db_path", ctypes.c_char_p),
        ("jobs", ctypes.c_int),
        ("fresh", ctypes.c_int),
        ("keep_records", ctypes.c_int),
        ("progress", ctypes.c_int),
        ("max_cases", ctypes.c_long),
        ("exec_", ctypes.c_void_p),
        ("on_progress", ctypes.c_void_p),  # hs_sweep_progress_fn (SweepProgressFn), or None
        ("progress_ctx", ctypes.c_void_p),
        ("lanes", ctypes.c_int),  # 0 auto, 1, 4 or 8 (ensemble.h)
    ]


class HsSweepStats(ctypes.Structure):
    """hs_sweep_stats of sweep.h."""

    _fields_ = [
        ("total", ctypes.c_long),
        ("stored_before", ctypes.c_long),
        ("ran", ctypes.c_long),
        ("failed", ctypes.c_long),
        ("input_errors", ctypes.c_long),
        ("wall", ctypes.c_double),
        ("planned", ctypes.c_long),
        ("stopped", ctypes.c_int),
        ("lanes", ctypes.c_int),
        ("isa", ctypes.c_char_p),
    ]


# hs_sweep_progress_fn of sweep.h: int (*)(void *ctx, const hs_sweep_stats *st); a
# non-zero return stops the sweep (what is stored stays stored)
SweepProgressFn = ctypes.CFUNCTYPE(ctypes.c_int, ctypes.c_void_p, ctypes.POINTER(HsSweepStats))


class HsIdentResult(ctypes.Structure):
    """hs_ident_result of sweep.h (hs_opt_result's confidence intervals)."""

    _fields_ = [
        ("ok", ctypes.c_int),
        ("p", ctypes.c_int),
        ("n", ctypes.c_long),
        ("rss", ctypes.c_double),
        ("s2", ctypes.c_double),
        ("dof", ctypes.c_double),
        ("level", ctypes.c_double),
        ("t", ctypes.c_double),
        ("value", ctypes.c_double * HS_STUDY_MAX_KEYS),
        ("se", ctypes.c_double * HS_STUDY_MAX_KEYS),
        ("lo", ctypes.c_double * HS_STUDY_MAX_KEYS),
        ("hi", ctypes.c_double * HS_STUDY_MAX_KEYS),
        ("corr", ctypes.c_double * (HS_STUDY_MAX_KEYS * HS_STUDY_MAX_KEYS)),
        ("note", ctypes.c_char * 256),
    ]


class HsOptResult(ctypes.Structure):
    """hs_opt_result of sweep.h: every field, since hs_optimize_run writes them all."""

    _fields_ = [
        ("evaluations", ctypes.c_long),
        ("ran", ctypes.c_long),
        ("best_id", ctypes.c_long),
        ("best_objective", ctypes.c_double),
        ("best_x", ctypes.c_double * HS_STUDY_MAX_KEYS),
        ("nlopt_code", ctypes.c_int),
        ("stop_reason", ctypes.c_char_p),
        ("have_ci", ctypes.c_int),
        ("ci", HsIdentResult),
    ]


def _candidates():
    env = os.environ.get("HSCARA_LIBRARY")
    if env:
        yield env
        return
    here = os.path.dirname(os.path.abspath(__file__))
    try:
        from . import _paths  # written by cmake --install

        yield os.path.normpath(os.path.join(here, _paths.LIBRARY))
    except ImportError:
        pass
    yield os.path.join(here, "..", "..", "build", "libhscara.so")
    found = ctypes.util.find_library("hscara")
    if found:
        yield found


def _load():
    tried = []
    for path in _candidates():
        tried.append(path)
        if os.path.sep in path and not os.path.exists(path):
            continue
        try:
            return ctypes.CDLL(path)
        except OSError as e:
            tried[-1] += " (%s)" % e
    raise OSError("hscara: cannot find libhscara.so (tried: %s); set HSCARA_LIBRARY to its "
                  "path" % (", ".join(tried) or "nothing"))


lib = _load()

_P = ctypes.c_void_p
_D = ctypes.c_double
_DP = ctypes.POINTER(ctypes.c_double)
_I = ctypes.c_int
_S = ctypes.c_char_p
_E = ctypes.POINTER(HsError)


def _fn(name, restype, *argtypes):
    f = getattr(lib, name)
    f.restype = restype
    f.argtypes = list(argtypes)
    return f


hs_version = _fn("hs_version", _S)
hs_status_name = _fn("hs_status_name", _S, _I)
hs_params_create = _fn("hs_params_create", _P)
hs_params_copy = _fn("hs_params_copy", _P, _P)
hs_params_free = _fn("hs_params_free", None, ctypes.POINTER(_P))
hs_scenario_resolve = _fn("hs_scenario_resolve", _I, _S, _P, _S, ctypes.c_size_t, _E)
hs_scenario_read_file = _fn("hs_scenario_read_file", _I, _S, _P, _E)
hs_scenario_read_string = _fn("hs_scenario_read_string", _I, _S, _S, _P, _E)
hs_scenario_to_text = _fn("hs_scenario_to_text", _P, _P, _S)
hs_free = _fn("hs_free", None, _P)
hs_param_set = _fn("hs_param_set", _I, _P, _S, _E)
hs_param_set_where = _fn("hs_param_set_where", _I, _P, _S, _S, _E)
hs_param_find = _fn("hs_param_find", _P, _S)
hs_param_format = _fn("hs_param_format", _I, _P, _P, _S, ctypes.c_size_t)
hs_param_count = _fn("hs_param_count", _I)
hs_experiment_preset_names = _fn("hs_experiment_preset_names", ctypes.POINTER(_S))
hs_experiment_preset_description = _fn("hs_experiment_preset_description", _S, _S)
hs_experiment_create = _fn("hs_experiment_create", _I, _P, ctypes.POINTER(_P), _E)
hs_experiment_free = _fn("hs_experiment_free", None, ctypes.POINTER(_P))
hs_experiment_run = _fn("hs_experiment_run", _I, _P, _E)
hs_experiment_record = _fn("hs_experiment_record", ctypes.POINTER(HsRecord), _P)
hs_experiment_model = _fn("hs_experiment_model", _P, _P)
hs_experiment_state = _fn("hs_experiment_state", _DP, _P)
hs_experiment_closed_loop_size = _fn("hs_experiment_closed_loop_size", _I, _P)
hs_experiment_closed_loop_init = _fn("hs_experiment_closed_loop_init", _I, _P, _DP)
hs_experiment_closed_loop_rhs = _fn("hs_experiment_closed_loop_rhs", _I, _P, ctypes.c_double, _DP,
                                    _DP)
hs_experiment_metrics = _fn("hs_experiment_metrics", None, _P, _D, _DP)
hs_experiment_solver_method = _fn("hs_experiment_solver_method", _S, _P)
hs_record_columns = _fn("hs_record_columns", ctypes.POINTER(HsRecordColumn))
hs_metric_count = _fn("hs_metric_count", _I)
hs_metric_at = _fn("hs_metric_at", ctypes.POINTER(HsMetricInfo), _I)
hs_model_nx = _fn("hs_model_nx", _I, _P)
hs_model_state_name = _fn("hs_model_state_name", _S, _P, _I)
hs_model_state_unit = _fn("hs_model_state_unit", _S, _P, _I)
hs_model_state_scale = _fn("hs_model_state_scale", _D, _P, _I)
hs_model_command_max = _fn("hs_model_command_max", _D, _P, _I)
hs_plant_deriv = _fn("hs_plant_deriv", _I, _P, _D, _DP, _DP, _DP, _P)

# studies (sweep.h, study.h): absent from a library built without the study layer
try:
    hs_study_open = _fn("hs_study_open", _I, _S, _S, _S, ctypes.POINTER(_P), _E)
    hs_study_close = _fn("hs_study_close", None, ctypes.POINTER(_P))
    hs_sweep_run = _fn("hs_sweep_run", _I, _P, ctypes.POINTER(HsSweepOptions),
                       ctypes.POINTER(HsSweepStats), _E)
    hs_optimize_run = _fn("hs_optimize_run", _I, _P, ctypes.POINTER(HsSweepOptions),
                          ctypes.POINTER(HsOptResult), _E)
    have_studies = True
except AttributeError:
    have_studies = False
