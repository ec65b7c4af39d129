"""Provenance of hscara's outputs, read with the tools users read them with.

- The CSV record loads with pandas.read_csv(comment='#'); its header names the version,
  commit, command, date, scenario and a unit per column; the embedded scenario hashes
  (hashlib, the independent SHA-256) to the header's scenario_sha256, and `hscara run`
  on it gives byte-identical data rows.
- The MAT record loads with scipy.io.loadmat, its columns equal the CSV's exactly (both
  writers are exact), and its `scenario` variable reproduces the run as well.
- The machine summary (--summary json|csv) loads with json and pandas, both forms agree,
  and it bounds what the record shows.
- PNG figures carry tEXt chunks with correct CRCs (zlib.crc32, the independent CRC-32).

The CSV is read with float_precision="round_trip": pandas' default parser may miss the
last bit of a 17-digit number, and the record's numbers are exact.
Needs HSCARA_BIN: the directory of the hscara tool, or the tool itself.
"""
import hashlib
import json
import os
import struct
import subprocess
import zlib

import numpy as np
import pandas as pd
import pytest
import scipy.io


def tool():
    b = os.environ.get("HSCARA_BIN", "")
    path = os.path.join(b, "hscara") if os.path.isdir(b) else b
    if not path or not os.access(path, os.X_OK):
        pytest.fail("HSCARA_BIN must name the hscara tool or its directory")
    return path


def run(*args, cwd):
    return subprocess.run([tool(), *args], cwd=cwd, capture_output=True, text=True, check=True)


SETS = ["--set", "solver.duration_s=0.05", "--set", "control.joint1.kp=8"]


def header_and_data(path):
    with open(path, encoding="utf-8") as f:
        lines = f.read().splitlines(keepends=True)
    head = [ln for ln in lines if ln.startswith("#")]
    data = [ln for ln in lines if not ln.startswith("#")]
    assert lines[: len(head)] == head, "provenance lines come first"
    return head, "".join(data)


def fields(head):
    out = {}
    for ln in head:
        if ln.startswith("# ") and ": " in ln and not ln.startswith("#   "):
            k, v = ln[2:].rstrip("\n").split(": ", 1)
            out[k] = v
    return out


def embedded_scenario(head):
    start = head.index("# scenario:\n") + 1
    body = [ln[4:] for ln in head[start:] if ln.startswith("#   ")]
    assert len(body) == len(head) - start, "every line after '# scenario:' is scenario text"
    return "".join(body)


@pytest.fixture(scope="module")
def work(tmp_path_factory):
    d = tmp_path_factory.mktemp("prov")
    run("run", "rig-p2", *SETS, "-q", "-o", "rec", cwd=d)
    run("run", "rig-p2", *SETS, "-q", "-o", "rec", "--format", "mat", cwd=d)
    return d


def test_csv_loads_with_pandas_and_names_its_provenance(work):
    path = work / "rec" / "rig-p2.csv"
    df = pd.read_csv(path, comment="#", float_precision="round_trip")
    cols = run("run", "--columns", cwd=work).stdout.splitlines()[1:]
    names = [c.split()[0] for c in cols]
    assert list(df.columns) == names
    assert len(df) == round(0.05 / 1e-4) + 1  # rig-p2 records every 0.1 ms, both ends
    assert df["t"].iloc[-1] == pytest.approx(0.05, abs=1e-15)
    head, _ = header_and_data(path)
    assert head[0] == "# hscara-record 1\n"
    f = fields(head)
    version = run("--version", cwd=work).stdout.split()[-1]
    assert f["version"] == version
    assert f["commit"] == "unknown" or len(f["commit"].split("-")[0]) >= 7
    assert f["command"] == "hscara run rig-p2 " + " ".join(SETS) + " -q -o rec"
    assert f["scenario_name"] == "rig-p2"
    assert len(f["date_utc"]) == 20 and f["date_utc"].endswith("Z")
    # one NAME=UNIT per column, in order, units as --columns gives them (space -> _)
    units = dict(tok.split("=", 1) for tok in f["units"].split())
    assert list(units) == names
    for c in cols:
        name, unit = c.split()[0], c[13:22].strip()
        assert units[name] == unit.replace(" ", "_")


def test_embedded_scenario_hashes_and_reproduces_the_run(work):
    path = work / "rec" / "rig-p2.csv"
    head, data = header_and_data(path)
    text = embedded_scenario(head)
    assert hashlib.sha256(text.encode()).hexdigest() == fields(head)["scenario_sha256"]
    # the overrides are in the effective scenario
    assert "kp: 8 " in text
    (work / "again.yaml").write_text(text)
    run("run", "again.yaml", "-q", "-o", "again", cwd=work)
    _, data2 = header_and_data(work / "again" / "again.csv")
    assert data2 == data
    assert data.startswith("t,theta1,")


def test_mat_loads_with_scipy_and_matches_the_csv(work):
    m = scipy.io.loadmat(str(work / "rec" / "rig-p2.mat"))
    df = pd.read_csv(work / "rec" / "rig-p2.csv", comment="#", float_precision="round_trip")
    for name in df.columns:
        col = m[name].ravel()
        assert np.array_equal(col, df[name].to_numpy()), name  # exact, bit for bit
    assert str(m["hscara_version"][0]) == fields(header_and_data(work / "rec" / "rig-p2.csv")[0])[
        "version"]
    assert str(m["scenario_name"][0]) == "rig-p2"
    assert str(m["command"][0]).startswith("hscara run rig-p2 --set solver.duration_s=0.05")
    assert str(m["date_utc"][0]).endswith("Z")
    assert str(m["units"]["theta1"][0, 0][0]) == "rad"
    text = str(m["scenario"][0])
    (work / "from_mat.yaml").write_text(text)
    run("run", "from_mat.yaml", "-q", "-o", "again", cwd=work)
    _, data = header_and_data(work / "rec" / "rig-p2.csv")
    _, data2 = header_and_data(work / "again" / "from_mat.csv")
    assert data2 == data


def test_machine_summary_json_and_csv(work):
    out = run("run", "rig-p2", *SETS, "-q", "--summary", "json", "-o", "sum", cwd=work).stdout
    js = json.loads(out)
    assert js["format"] == "hscara-summary 1"
    assert js["scenario_name"] == "rig-p2"
    run("run", "rig-p2", *SETS, "-q", "--summary", "csv", "--summary-file", "sum/s.csv",
        "-o", "sum", cwd=work)
    sc = pd.read_csv(work / "sum" / "s.csv", comment="#", float_precision="round_trip")
    assert list(sc["metric"]) == list(js["metrics"])
    assert list(sc["unit"]) == [js["units"][k] for k in sc["metric"]]
    for name, v in zip(sc["metric"], sc["value"]):
        if name in ("wall_time", "realtime_factor"):
            continue  # machine-dependent: differs between the two runs
        j = js["metrics"][name]
        if j is None:
            assert not np.isfinite(v)
            assert (name in js["never"]) == (v == np.inf)
        else:
            assert j == v, name
    # the record is a subset of the samples the summary follows
    rec = pd.read_csv(work / "sum" / "rig-p2.csv", comment="#", float_precision="round_trip")
    m = js["metrics"]
    assert m["sim_time"] == pytest.approx(0.05, rel=1e-12)
    assert rec["v_ee"].abs().max() <= m["peak_ee_speed"] * (1 + 1e-12)
    assert rec["torque1"].abs().max() <= m["peak_torque1"] * (1 + 1e-12)
    dev = np.hypot(rec["x_ee"] - rec["x_ref"], rec["y_ee"] - rec["y_ref"]).max()
    assert dev <= m["max_path_dev"] * (1 + 1e-12)


def png_chunks(path):
    b = open(path, "rb").read()
    assert b[:8] == b"\x89PNG\r\n\x1a\n"
    pos, out = 8, []
    while pos < len(b):
        (n,) = struct.unpack(">I", b[pos : pos + 4])
        kind, data = b[pos + 4 : pos + 8], b[pos + 8 : pos + 8 + n]
        (crc,) = struct.unpack(">I", b[pos + 8 + n : pos + 12 + n])
        assert crc == zlib.crc32(kind + data), kind
        out.append((kind, data))
        pos += 12 + n
    assert out[0][0] == b"IHDR" and out[-1][0] == b"IEND"
    return out


def test_png_figure_has_text_chunks(work):
    run("plot", "rec/rig-p2.csv", "theta1", "-o", "fig.png", cwd=work)
    text = dict(d.split(b"\0", 1) for k, d in png_chunks(work / "fig.png") if k == b"tEXt")
    version = run("--version", cwd=work).stdout.split()[-1]
    assert text[b"hscara_version"].decode() == version
    assert text[b"Software"].decode() == "hscara " + version
    assert text[b"command"].decode() == "hscara plot rec/rig-p2.csv theta1 -o fig.png"
    assert text[b"date_utc"].decode().endswith("Z")
    assert b"hscara_commit" in text
