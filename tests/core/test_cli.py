"""The ``tipover`` command as a user runs it: a real process, files in and out."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pyarrow.csv as pc
import pyarrow.parquet as pq
import pytest

EXAMPLES = Path(__file__).resolve().parents[2] / "core" / "presets" / "examples"
TIPOVER = [sys.executable, "-m", "tipover.core.cli"]


def run(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([*TIPOVER, *args], capture_output=True, text=True, timeout=120)


def test_analyze_example_writes_timeline_and_summary(tmp_path):
    out, summ = tmp_path / "tl.csv", tmp_path / "s.json"
    r = run("analyze", str(EXAMPLES / "q1_quintic_T0.5.csv"), "--out", str(out), "--summary", str(summ))
    assert r.returncode == 0, r.stderr
    s = json.loads(summ.read_text())
    assert s["verdict"] == "unstable" and s["samples"] == 501 and s["duration_s"] == pytest.approx(0.5)
    assert {"min_alpha_hat", "t_min_alpha_hat", "unstable_intervals"} <= s.keys()
    assert s["verdict"] in r.stdout
    tl = pc.read_csv(out)
    expected = (
        ["t", "fx", "fy", "fz", "mx", "my", "mz"]
        + [f"M_{i}" for i in range(1, 7)]
        + [f"alpha_{i}" for i in range(1, 7)]
        + ["alpha", "alpha_hat", "critical_edge", "margin_mm"]
    )
    assert tl.column_names == expected
    assert tl.num_rows == 501
    ah = tl["alpha_hat"].to_numpy()
    assert ah[0] == pytest.approx(1.0) and ah.min() == pytest.approx(s["min_alpha_hat"])


def test_json_positions_only_and_parquet_and_stdout_summary(tmp_path):
    out = tmp_path / "tl.parquet"
    r = run(
        "analyze", str(EXAMPLES / "q1_quintic_T1.0_positions.json"), "--out", str(out), "--nominal", "max"
    )
    assert r.returncode == 0, r.stderr
    s = json.loads(r.stdout)
    assert s["derived"] == ["qd", "qdd"] and s["derivative_method"]
    assert s["nominal"] == "max"
    t = pq.read_table(out)
    assert t.num_rows == 251 and t.schema.field("fx").metadata[b"unit"] == b"N"
    assert np.nanmax(t["alpha_hat"].to_numpy()) == pytest.approx(1.0)


@pytest.mark.parametrize(
    ("files", "args", "needle"),
    [
        ({"t.csv": "t,q1,q2\n0,0,0\n0.01,0,0\n"}, [], "6 joints"),
        ({"t.csv": "t,q1,q2,q3,q4,q5,q6\n0,0,0,0,0,0,0\n0.01,0,x,0,0,0,0\n0.02,0,0,0,0,0,0\n"}, [], "line 3"),
        (
            {"t.csv": "t,q1,q2,q3,q4,q5,q6\n0,0,0,0,0,0,0\n0.01,0,0,0,0,0,0\n0.02,0,0,0,0,0,0\n"},
            ["--params", "p.json"],
            "p.json",
        ),
        (
            {"t.csv": "t,q1,q2,q3,q4,q5,q6\n0,0,0,0,0,0,0\n0.01,0,0,0,0,0,0\n0.02,0,0,0,0,0,0\n"},
            ["--system", "missing.json"],
            "file not found",
        ),
        ({}, [], "not found"),
    ],
)
def test_bad_input_exits_2_with_one_line(tmp_path, files, args, needle):
    for name, text in files.items():
        (tmp_path / name).write_text(text)
    (tmp_path / "p.json").write_text('{"format": "standard", "links": []}')
    args = [a if not a.endswith(".json") else str(tmp_path / a) for a in args]
    r = run("analyze", str(tmp_path / "t.csv"), *args)
    assert r.returncode == 2
    assert r.stderr.count("\n") == 1 and "Traceback" not in r.stderr
    assert needle in r.stderr and r.stderr.startswith("tipover: error:")


def test_bad_nominal_is_a_usage_error():
    r = run("analyze", str(EXAMPLES / "q1_quintic_T0.5.csv"), "--nominal", "-3")
    assert r.returncode == 2 and "positive" in r.stderr and "Traceback" not in r.stderr


@pytest.mark.parametrize("spreads", [False, True])
def test_analyze_adds_the_band_only_for_a_parameter_file_with_spreads(tmp_path, spreads):
    from tipover.core.model.system import load_system
    from tipover.core.parameters.parameter_set import load_parameters

    ref = load_parameters(None, load_system())
    doc = {"format": "wrench", "values": ref.grouped_dict()}
    if spreads:
        doc["std"] = {"mR": 0.3, "msxR2": 0.02}
    (tmp_path / "p.json").write_text(json.dumps(doc))
    base_args = ["analyze", str(EXAMPLES / "q1_quintic_T0.5.csv")]
    runs = {}
    for tag, extra in (("ref", []), ("file", ["--params", str(tmp_path / "p.json")])):
        out, summ = tmp_path / f"{tag}.csv", tmp_path / f"{tag}.json"
        r = run(*base_args, *extra, "--out", str(out), "--summary", str(summ))
        assert r.returncode == 0, r.stderr
        runs[tag] = (pc.read_csv(out).column_names, json.loads(summ.read_text()))
    cols, summary = runs["file"]
    ref_cols, ref_summary = runs["ref"]
    if spreads:
        assert cols == [*ref_cols, "alpha_hat_lo", "alpha_hat_hi", "p_tip"]
        assert set(summary) == {*ref_summary, "uncertainty"}
        intervals = summary["uncertainty"]["intervals"]
        assert intervals and all(0.0 <= iv["p_tip"] <= 1.0 for iv in intervals)
    else:
        assert cols == ref_cols and set(summary) == set(ref_summary)
