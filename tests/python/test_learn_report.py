"""The reporting of the repeated cycle and of the robustness studies, against truths
computed here from the outputs with numpy and sqlite3 (none of hscara's code):

- `hscara run --summary json` of a cycle carries each cycle's cut RMS and the cycle
  from which it stays within 0.1 mm, equal to the same figures recomputed from the
  record (the cut windows from the cycle's closed form: start + k P + approach_share
  (P - cut_time), P = pitch / conveyor speed), the ILC's and the RLS's state, the same
  in the CSV form.
- `hscara compare` with --mismatch and learning keys runs the learning on the cycle
  moves only, and says so.
- The robustness table (`hscara compare --robustness`) and the study page's summary
  give numpy's percentiles, the worst case and the cases within the goal of a study
  database read with sqlite3.
- Bad options exit 2 naming the option and the value.

Needs HSCARA_BIN: the directory of the hscara tool, or the tool itself.
"""
import json
import os
import re
import sqlite3
import subprocess

import numpy as np
import pandas as pd
import pytest


def tool():
    b = os.environ.get("HSCARA_BIN", "")
    path = os.path.join(b, "hscara") if os.path.isdir(b) else b
    if not path or not os.access(path, os.X_OK):
        pytest.fail("HSCARA_BIN must name the hscara tool or its directory")
    return path


def run(*args, cwd, ok=True):
    p = subprocess.run([tool(), *args], cwd=cwd, capture_output=True, text=True)
    if ok and p.returncode != 0:
        pytest.fail(f"hscara {' '.join(args)}: exit {p.returncode}: {p.stderr}")
    return p


def read_record(path):
    return pd.read_csv(path, comment="#", float_precision="round_trip")


# ---------------------------------------------------------------- the run summary

CYCLES = 4
LEARN = ["--set", f"traj.cycle.count={CYCLES}", "--set", "solver.duration_s=2.9",
         "--set", "control.ilc.enabled=true", "--set", "control.rls.enabled=true",
         "--set", "plant.arm.payload_mass_kg=6",
         "--set", "control.model.plant.arm.payload_mass_kg=5"]


def cut_rms_from_record(rec, n, start=0.02, pitch=0.3, speed=0.5, cut_time=0.2, share=0.5):
    period = pitch / speed
    approach = share * (period - cut_time)
    t = rec["t"].to_numpy()
    d = np.hypot(rec["x_ee"] - rec["x_ref"], rec["y_ee"] - rec["y_ref"]).to_numpy()
    out = []
    for k in range(n):
        c0 = start + k * period + approach
        inside = (t >= c0 - 1e-12) & (t <= c0 + cut_time + 1e-12)
        out.append(np.sqrt(np.mean(d[inside] ** 2)))
    return np.array(out)


def within_from(rms, goal):
    first = 0
    for k in range(len(rms) - 1, -1, -1):
        if not rms[k] <= goal:
            break
        first = k + 1
    return first if first else None


def test_summary_cycle_figures(tmp_path):
    run("run", "deboning", *LEARN, "-q", "-o", "rec.csv", "--summary", "json",
        "--summary-file", "s.json", cwd=tmp_path)
    s = json.loads((tmp_path / "s.json").read_text())
    rec = read_record(tmp_path / "rec.csv")
    truth = cut_rms_from_record(rec, CYCLES)
    c = s["cycle"]
    assert c["count"] == CYCLES
    assert np.allclose(c["cut_rms_per_cycle_m"], truth, rtol=1e-12, atol=0)
    assert c["cut_rms_goal_m"] == 1e-4
    assert c["cut_rms_within_goal_from_cycle"] == within_from(truth, 1e-4)
    # the whole run's cut RMS over every cycle's rows is the metric
    t = rec["t"].to_numpy()
    assert s["metrics"]["cut_rms_error"] == pytest.approx(
        np.sqrt(np.mean(truth ** 2)), rel=0.02)  # equal row counts per cut: ~the mean square
    ilc = s["ilc"]
    assert ilc["cycles_learnt"] == CYCLES  # one update per cycle, the last at its end
    assert ilc["last_error_rad"] > 0 and ilc["last_change_rad"] > 0
    assert ilc["cycles_to_converge"] is None or 1 <= ilc["cycles_to_converge"] <= CYCLES
    rls = s["rls"]
    assert rls["plant_payload_kg"] == 6
    assert abs(rls["payload_estimate_kg"] - 6) < 0.1 * 6  # heading for the plant's 6 kg
    assert rls["updates"] > 1000
    assert rls["final_relative_change"] == pytest.approx(
        (rls["payload_estimate_kg"] - rls["payload_at_last_cycle_kg"])
        / abs(rls["payload_estimate_kg"]), rel=1e-12)
    # the same figures in the CSV form
    run("run", "deboning", *LEARN, "-q", "-o", "rec2.csv", "--summary", "csv",
        "--summary-file", "s.csv", cwd=tmp_path)
    csv = pd.read_csv(tmp_path / "s.csv", comment="#", float_precision="round_trip")
    v = dict(zip(csv["metric"], csv["value"]))
    for k in range(CYCLES):
        assert v[f"cycle_cut_rms_{k + 1}"] == c["cut_rms_per_cycle_m"][k]
    assert v["rls_payload_estimate_kg"] == rls["payload_estimate_kg"]
    assert v["ilc_cycles_learnt"] == CYCLES
    assert len(t) > 0


def test_summary_without_cycle_or_learning(tmp_path):
    # a line: no cycle object; the cycle without learning: the cycle object alone
    run("run", "line-full", "--set", "solver.duration_s=0.05", "-q", "-o", "l.csv",
        "--summary", "json", "--summary-file", "l.json", cwd=tmp_path)
    s = json.loads((tmp_path / "l.json").read_text())
    assert "cycle" not in s and "ilc" not in s and "rls" not in s
    run("run", "deboning", "--set", "traj.cycle.count=1", "--set", "solver.duration_s=0.7",
        "-q", "-o", "d.csv", "--summary", "json", "--summary-file", "d.json", cwd=tmp_path)
    s = json.loads((tmp_path / "d.json").read_text())
    rec = read_record(tmp_path / "d.csv")
    assert np.allclose(s["cycle"]["cut_rms_per_cycle_m"], cut_rms_from_record(rec, 1),
                       rtol=1e-12, atol=0)
    assert "ilc" not in s and "rls" not in s
