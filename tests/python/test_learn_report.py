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
import html
import json
import re
import shutil
import sqlite3
import subprocess

import numpy as np
import pandas as pd
import pytest

from test_provenance import tool  # the tool named by HSCARA_BIN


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


# ---------------------------------------------------------------- compare with learning

def cycle_rms(md, move, scheme):
    """The per-cycle cut RMS (mm) of compare.md's cycle-by-cycle table of move, scheme."""
    part = md.split(f"#### {move}: {scheme}, cycle by cycle")[1].split("\n\n")[1]
    rows = [r for r in part.splitlines() if re.match(r"^\| \d+ \|", r)]
    return np.array([float(r.split(" | ")[2].split(" / ")[1]) for r in rows])


def test_compare_learning_on_the_cycle_moves(tmp_path):
    (tmp_path / "m.txt").write_text("# a part 10 % heavier than the controller was designed for\n"
                                    "plant.arm.payload_mass_kg*=1.1\n")
    common = ["--moves", "paper,cycle", "--schemes", "full", "--cycles", "6",
              "--mismatch", "m.txt", "-q", "--no-figures"]
    run("compare", *common, "--set", "control.ilc.enabled=true", "-o", "ilc", cwd=tmp_path)
    run("compare", *common, "-o", "plain", cwd=tmp_path)
    md = (tmp_path / "ilc" / "compare.md").read_text()
    plain = (tmp_path / "plain" / "compare.md").read_text()
    assert "- `control.ilc.enabled=true` (known, the cycle moves only)" in md
    assert "- `plant.arm.payload_mass_kg*=1.1` (mismatch)" in md
    # the line ran (without the learning: the same row as without the key), not "failed"
    line = [r for r in md.splitlines() if r.startswith("| full | 85 |")]
    assert len(line) == 1 and line[0] in plain
    assert "failed" not in md
    assert "6 parts (--cycles)" in md
    learnt, fixed = cycle_rms(md, "cycle", "full"), cycle_rms(plain, "cycle", "full")
    assert len(learnt) == 6 and len(fixed) == 6
    assert learnt[0] == fixed[0]              # nothing learnt before the first cycle's end
    assert learnt[-1] < 0.5 * fixed[-1]        # the learning takes out what the mismatch does
    m = re.search(r"ILC: (\d+) cycles learnt; (?:converged after update (\d+)|not converged)", md)
    assert m and int(m.group(1)) == 6
    goal = [k + 1 for k in range(6) if all(learnt[j] <= 0.1 for j in range(k, 6))]
    if goal:
        assert f"Cut RMS <= 0.1 mm from cycle {goal[0]} on." in md
    else:
        assert "The last cycle's cut RMS is above 0.1 mm." in md
    assert "ILC:" not in plain


def test_compare_bad_options(tmp_path):
    (tmp_path / "opt.yaml").write_text(
        "scenario: arm-step\noptimize:\n  variables:\n    control.joint1.kp: {min: 4, max: 80}\n"
        "  objective: {minimize: rms_path_error}\n")
    cases = [
        (["--moves", "paper,lines"], "--moves paper,lines: 'lines' is not one of paper, optimal, cycle, cycle50"),
        (["--schemes", "full,fast"], "--schemes full,fast: 'fast' is not one of"),
        (["--cycles", "0"], "--cycles"),
        (["--cycles", "many"], "--cycles"),
        (["--jobs", "0", "--robustness", "x.db"], "--jobs"),
        (["studies/x.yaml"], "unexpected argument 'studies/x.yaml' (study files and databases follow --robustness)"),
        (["--robustness"], "--robustness: no study file or results database given"),
        (["--robustness", "missing.yaml"], "missing.yaml"),
        (["--robustness", "missing.db"], "missing.db"),
        (["--robustness", "opt.yaml"], "opt.yaml: an optimisation study"),
        (["--moves", "none"], "--moves none: nothing to compare"),
        (["--schemes", "none"], "--schemes none: no scheme"),
    ]
    for args, frag in cases:
        p = run("compare", *args, "-q", "--no-figures", "-o", "out", cwd=tmp_path, ok=False)
        assert p.returncode == 2, (args, p.stderr)
        assert frag in p.stderr, (args, p.stderr)
        assert not (tmp_path / "out").exists(), args  # nothing made


# ---------------------------------------------------------------- the robustness table

STUDY = """name: tiny
scenario: arm-step
set:
  solver.duration_s: 0.05
monte_carlo:
  count: 13
  seed: 7
  keys:
    plant.arm.payload_mass_kg: {dist: uniform, min: 1, max: 9}
    plant.fluid.bulk_modulus_Pa: {dist: uniform, min: 0.8e9, max: 1.4e9}
metrics: [peak_torque1, max_twist]
goals:
  peak_torque1: {max: 705}
"""


def truth_of(db, metric):
    con = sqlite3.connect(db)
    rows = con.execute(f'SELECT id, "{metric}" FROM cases WHERE status = \'ok\' ORDER BY id').fetchall()
    con.close()
    ids = np.array([r[0] for r in rows])
    v = np.array([r[1] for r in rows], dtype=float)
    return ids, v


def test_robustness_table_and_study_page(tmp_path):
    (tmp_path / "tiny.yaml").write_text(STUDY)
    run("sweep", "tiny.yaml", "-o", "tiny.db", "-j", "2", "-q", cwd=tmp_path)
    # from the database, and from the study run by compare itself: the same table
    run("compare", "--moves", "none", "--robustness", "tiny.db", "-q", "-o", "a", cwd=tmp_path)
    run("compare", "--moves", "none", "--robustness", "tiny.yaml", "-j", "2", "-q", "-o", "b",
        cwd=tmp_path)
    ids, v = truth_of(tmp_path / "tiny.db", "peak_torque1")
    assert len(v) == 13
    p5, p50, p95 = np.percentile(v, [5, 50, 95])  # numpy's default: linear (type 7)
    within = int(np.sum(v <= 705))
    assert 0 < within < 13  # the goal splits the cases
    worst = ids[np.argmax(v)]
    for d in ("a", "b"):
        md = (tmp_path / d / "compare.md").read_text()
        row = [r for r in md.splitlines() if r.startswith("| `tiny` |")]
        assert len(row) == 1, md  # one goal: one row
        c = [x.strip() for x in row[0].strip("|").split(" | ")]
        assert c[1] == "peak_torque1"
        assert c[2] == f"{p5:.3g} N m" and c[3] == f"{p50:.3g} N m" and c[4] == f"{p95:.3g} N m"
        assert c[5].startswith(f"{v.max():.3g} N m (case {worst}: plant.arm.payload_mass_kg = ")
        assert c[6] == f"{within} of 13 <= 705 N m"
        assert c[7].startswith("plant.arm.payload_mass_kg ")  # the payload sets the torque
    ids_b, v_b = truth_of(tmp_path / "b" / "tiny.db", "peak_torque1")
    assert np.array_equal(v, v_b)  # compare's own sweep ran the same cases
    # the study page: the same figures, exact, in its data
    run("report", "tiny.db", "-q", "-o", "rep", cwd=tmp_path)
    page = (tmp_path / "rep" / "index.html").read_text()
    data = json.loads(page.split('id="hs-data">', 1)[1].split("\n</script>", 1)[0])
    m = [x["name"] for x in data["metrics"]].index("peak_torque1")
    s = data["summary"]["metrics"][m]
    assert s["n"] == 13 and s["within"] == within and s["goal_max"] == 705
    assert s["goal_min"] is None
    for k, t in (("p5", p5), ("p50", p50), ("p95", p95), ("max", v.max())):
        assert s[k] == pytest.approx(t, rel=1e-14, abs=0)
    assert s["worst_id"] == worst
    other = data["summary"]["metrics"][[x["name"] for x in data["metrics"]].index("max_twist")]
    assert other["within"] is None  # no goal
    # and as the page shows it (headless Chromium, the page's test hook), where there is one
    chromium = shutil.which("chromium") or shutil.which("chromium-browser")
    if not chromium:
        print("the study page's rendering not checked: no chromium (scripts/setup.sh installs it)")
        return
    p = subprocess.run([chromium, "--headless", "--no-sandbox", "--disable-gpu", "--no-first-run",
                        "--disable-background-networking", "--disable-component-update",
                        "--disable-sync", "--disable-extensions",
                        f"--user-data-dir={tmp_path / 'chromium-profile'}",
                        "--virtual-time-budget=2000", "--dump-dom",
                        f"file://{tmp_path / 'rep' / 'index.html'}#hs-test"],
                       capture_output=True, text=True, timeout=90)
    assert p.returncode == 0, p.stderr
    shown = html.unescape(p.stdout.split('<pre id="hs-test-result">')[1].split("</pre>")[0])
    row = [r.split("\t") for r in shown.splitlines() if r.startswith("summary\tpeak_torque1\t")]
    assert len(row) == 1
    assert f"{within} of 13 <= 705 N m" in row[0]


def test_compare_update_doc_and_bad_goals(tmp_path):
    (tmp_path / "tiny.yaml").write_text(STUDY)
    run("sweep", "tiny.yaml", "-o", "tiny.db", "-q", cwd=tmp_path)
    before = "# Doc\n\ntext before\n\n<!-- begin generated: robustness -->\nold table\n" \
             "<!-- end generated: robustness -->\n\ntext after\n"
    (tmp_path / "doc.md").write_text(before)
    run("compare", "--moves", "none", "--robustness", "tiny.db", "-q", "-o", "a",
        "--update-doc", "doc.md", cwd=tmp_path)
    doc = (tmp_path / "doc.md").read_text()
    md = (tmp_path / "a" / "compare.md").read_text()
    block = md[md.index("<!-- begin generated: robustness"):]
    assert doc == "# Doc\n\ntext before\n\n" + block + "\ntext after\n"
    assert "old table" not in doc and "| `tiny` | peak_torque1 |" in doc
    # a document without the block: exit 2 before anything runs, the document untouched
    (tmp_path / "other.md").write_text("# no blocks\n")
    p = run("compare", "--moves", "none", "--robustness", "tiny.db", "-q", "-o", "b",
            "--update-doc", "other.md", cwd=tmp_path, ok=False)
    assert p.returncode == 2 and "--update-doc other.md: no block '<!-- begin generated: robustness" in p.stderr
    assert (tmp_path / "other.md").read_text() == "# no blocks\n"
    assert not (tmp_path / "b").exists()
    p = run("compare", "--robustness", "tiny.db", "-q", "-o", "b", "--update-doc", "doc.md",
            cwd=tmp_path, ok=False)  # the comparison would be generated: its block is missing
    assert p.returncode == 2 and "no block '<!-- begin generated: comparison" in p.stderr
    p = run("compare", "--cycle-tables", "cycle:nope", "-q", "-o", "b", cwd=tmp_path, ok=False)
    assert p.returncode == 2 and "--cycle-tables cycle:nope: 'cycle:nope' is not SCHEME" in p.stderr
    # a study's goals: the metric, the bound and the value checked, with the place
    for goals, frag in (("  nosuch: {max: 1}\n", "tiny.yaml:13:3: goals: unknown metric 'nosuch'"),
                        ("  max_twist: {max: abc}\n", "tiny.yaml:13"),
                        ("  max_twist: {min: 2, max: 1}\n", "goal: min 2 > max 1"),
                        ("  max_twist: {}\n", "goal: needs min or max"),
                        ("  max_twist: {below: 1}\n", "below")):
        (tmp_path / "tiny.yaml").write_text(STUDY.split("goals:")[0] + "goals:\n" + goals)
        p = run("sweep", "tiny.yaml", "-o", "bad.db", "-q", cwd=tmp_path, ok=False)
        assert p.returncode == 2 and frag in p.stderr, (goals, p.stderr)
        assert not (tmp_path / "bad.db").exists()
