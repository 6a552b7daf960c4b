"""Log files, data-quality checks, the parameter document, the report and the CLI process."""

from __future__ import annotations

import json
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

from tipover.core.errors import InputError
from tipover.core.identification import synthetic
from tipover.core.identification.logs import read_log, read_offset
from tipover.core.identification.pipeline import IdentifyOptions, identify
from tipover.core.identification.processing import ProcessingOptions
from tipover.core.identification.report import report_dict, report_html
from tipover.core.identification.result import params_document
from tipover.core.identification.sensor import SensorSpec
from tipover.core.parameters.parameter_set import parameters_from_dict

PERIOD = 5.0
TIPOVER = [sys.executable, "-m", "tipover.app.cli"]
EXAMPLE = Path(__file__).resolve().parents[2] / "core" / "presets" / "examples" / "q1_quintic_T0.5.csv"


@pytest.fixture(scope="module")
def files(tmp_path_factory, roberta, reference):
    d = tmp_path_factory.mktemp("ft")
    p_true = reference.p_std * 1.1  # a known set other than the prior
    exc = synthetic.excitation(roberta, seed=0, period_s=PERIOD, speed_rad_s=2.0, amplitude_rad=1.0)
    log = synthetic.synthesize(roberta, p_true, exc, periods=4)
    other = synthetic.synthesize(
        roberta, p_true, synthetic.excitation(roberta, seed=4, period_s=PERIOD), periods=2
    )
    return {
        "dir": d,
        "log": log.write_csv(d / "log.csv"),
        "other": other.write_csv(d / "other.csv"),
        "offset": synthetic.write_offset_csv(d / "offset.csv", synthetic.synthesize_offset()),
        "synthetic": log,
    }


def write_rows(path: Path, header: str, rows: list[str]) -> Path:
    path.write_text("\n".join([header, *rows]) + "\n")
    return path


@pytest.mark.parametrize(
    ("header", "rows", "where"),
    [
        ("t,fx,fy,fz,mx,my", ["0,1,2,3,4,5"], "line 1: missing column mz"),
        ("t,fx,fy,fz,mx,my,mz,extra", ["0,1,2,3,4,5,6,7"], "column 'extra'"),
        ("t,fx,fy,fz,mx,my,mz", ["0,1,2,3,4,5,6", "0.1,1,x,3,4,5,6"], "line 3, column 'fy'"),
        (
            "t,fx,fy,fz,mx,my,mz",
            ["0,1,2,3,4,5,6", "0.2,1,2,3,4,5,6", "0.1,1,2,3,4,5,6"],
            "line 4, column 't'",
        ),
        ("t,fx,fy,fz,mx,my,mz", ["0,1,2,3,4,5,6", "0.1,1,2,nan,4,5,6"], "line 3, column 'fz'"),
    ],
)
def test_offset_file_errors_are_located(tmp_path, header, rows, where):
    with pytest.raises(InputError) as err:
        read_offset(write_rows(tmp_path / "o.csv", header, rows))
    assert where in str(err.value), str(err.value)


def test_offset_too_short_and_log_columns(tmp_path, files):
    with pytest.raises(InputError, match="offset samples"):
        read_offset(write_rows(tmp_path / "o.csv", "t,fx,fy,fz,mx,my,mz", ["0,1,2,3,4,5,6"]))
    with pytest.raises(InputError, match="missing column q6"):
        read_log(write_rows(tmp_path / "l.csv", "t,q1,q2,q3,q4,q5,fx,fy,fz,mx,my,mz", ["0" + ",0" * 11]), 6)
    log = read_log(files["log"], 6)
    assert log.q.shape == (files["synthetic"].t.size, 6) and len(log.sha256) == 64


def test_log_joint_columns_may_carry_the_systems_joint_names(tmp_path, files):
    """As a trajectory CSV may: the same numbers under the joint names, in another order."""
    names = tuple(f"arm_{j}_joint" for j in range(1, 7))
    by_number = read_log(files["log"], 6)
    lines = Path(files["log"]).read_text().splitlines()
    header = lines[0].split(",")
    renamed = [names[int(h[1:]) - 1] if h.startswith("q") else h for h in header]
    order = [0, *range(6, 0, -1), *range(7, len(header))]  # t, q6..q1, fx..mz
    rows = [",".join(renamed[i] for i in order)]
    rows += [",".join(line.split(",")[i] for i in order) for line in lines[1:]]
    path = tmp_path / "named.csv"
    path.write_text("\n".join(rows) + "\n")
    by_name = read_log(path, 6, joint_names=names)
    np.testing.assert_array_equal(by_name.q, by_number.q)
    np.testing.assert_array_equal(by_name.f_raw_s, by_number.f_raw_s)
    with pytest.raises(InputError, match="unknown column 'arm_6_joint'"):
        read_log(path, 6)  # without the system's names they are unknown


def test_dropped_samples_detected_masked_and_reported(files, roberta, reference, tmp_path):
    lines = files["log"].read_text().splitlines()
    drop = range(1001, 1031)  # 30 data rows (file lines 1002..1031)
    kept = [ln for i, ln in enumerate(lines) if i not in drop]
    path = tmp_path / "gappy.csv"
    path.write_text("\n".join(kept) + "\n")
    res = identify(
        roberta,
        reference,
        read_offset(files["offset"]),
        [read_log(path, 6)],
        IdentifyOptions(processing=ProcessingOptions(period_s=PERIOD)),
    )
    d = res.logs[0].processed.info["dropped"]
    assert d["samples"] == 30 and d["gaps"] == 1 and d["first"][0]["line_after"] == 1002
    assert any("30 dropped sample(s)" in w for w in res.warnings)
    np.testing.assert_allclose(list(res.logs[0].rmse["after"].values()), synthetic.THESIS_NOISE, rtol=0.05)


def test_saturation_detected_and_masked(files, roberta, reference):
    log = read_log(files["log"], 6)
    raw_fz = np.abs(log.f_raw_s[:, 2])
    limit = float(np.quantile(raw_fz, 0.9))  # a sensor whose f_z range the arm exceeds 10 % of the time
    sensor = SensorSpec(range_s=np.array([2500.0, 2500.0, limit, 400.0, 400.0, 400.0]))
    res = identify(roberta, reference, read_offset(files["offset"]), [log], IdentifyOptions(sensor=sensor))
    s = res.logs[0].processed.info["saturated"]
    assert s["samples"] == int((raw_fz >= 0.999 * limit).sum()) and s["per_component"]["fz"] == s["samples"]
    assert s["first"]["components"] == ["fz"]
    assert not (res.logs[0].processed.index[raw_fz >= 0.999 * limit] >= 0).any()  # masked, not clipped
    assert any("saturated sample(s)" in w for w in res.warnings)
    # averaged over periods, the phase of the peak load is saturated in every period: refused
    with pytest.raises(InputError, match="no usable sample in any period"):
        identify(
            roberta,
            reference,
            read_offset(files["offset"]),
            [log],
            IdentifyOptions(sensor=sensor, processing=ProcessingOptions(period_s=PERIOD)),
        )


def test_parameter_document_is_valid_and_consistent(files, roberta, reference):
    res = identify(
        roberta,
        reference,
        read_offset(files["offset"]),
        [read_log(files["log"], 6)],
        IdentifyOptions(model="ext", processing=ProcessingOptions(period_s=PERIOD)),
    )
    doc = params_document(res)
    json.dumps(doc)
    assert doc["format"] == "wrench" and len(doc["values"]) == 41
    names = doc["covariance"]["names"]
    assert set(names) == {"JxzR1", "JyzR1", "JzzR1", "msxR1", "msR", "mR", "JzzR2"} == set(doc["std"])
    C = np.array(doc["covariance"]["matrix"])
    np.testing.assert_allclose(np.sqrt(np.diag(C)), [doc["std"][n] for n in names])
    # JzzR1 = kappa_JzzR1 - J_d1: its variance is J_d1's
    assert doc["std"]["JzzR1"] == pytest.approx(res.estimate.std[0])
    prov = doc["provenance"]
    assert [lg["role"] for lg in prov["logs"]] == ["offset", "identification"]
    assert all(len(lg["sha256"]) == 64 for lg in prov["logs"]) and prov["tool"]["version"]
    assert prov["settings"]["cutoff_hz"] == pytest.approx(synthetic.RATE_HZ / 40)
    # everything but the duplicated sigmas loads today (provenance, covariance, values)
    p = parameters_from_dict({k: v for k, v in doc.items() if k != "std"}, roberta, source="PARAMS.json")
    np.testing.assert_allclose(p.p_grouped, res.kappa)
    assert p.uncertainty is not None and p.provenance["model"] == "ext"


def test_report_is_self_contained(files, roberta, reference):
    res = identify(
        roberta,
        reference,
        read_offset(files["offset"]),
        [read_log(files["log"], 6), read_log(files["other"], 6)],
        IdentifyOptions(processing=ProcessingOptions(period_s=PERIOD)),
    )
    html = report_html(res)
    body = html.replace('xmlns="http://www.w3.org/2000/svg"', "")
    assert "http" not in body and "<script" not in body and "src=" not in body
    svgs = [s + "</svg>" for s in html.split("</svg>")[:-1]]
    assert len(svgs) == 2 * 6 * 2  # measured-vs-simulated and residual per component, two logs
    for s in svgs:
        ET.fromstring(s[s.index("<svg") :])
    rep = report_dict(res)
    json.dumps(rep)
    assert [lg["role"] for lg in rep["logs"]] == ["identification", "validation"]
    assert rep["logs"][0]["rmse"]["M"] == rep["logs"][0]["rmse"]["N"] - len(rep["parameters"])
    assert rep["logs"][0]["processing"]["cutoff_rule"] == "default fs / 40"


def run(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([*TIPOVER, *args], capture_output=True, text=True, timeout=300)


def test_cli_identify_writes_params_and_report(files):
    d = files["dir"]
    out, rep = d / "PARAMS.json", d / "REPORT.html"
    r = run(
        "identify",
        "--offset",
        str(files["offset"]),
        str(files["log"]),
        str(files["other"]),
        "--period",
        str(PERIOD),
        "--model",
        "ext",
        "--out",
        str(out),
        "--report",
        str(rep),
    )
    assert r.returncode == 0, r.stderr
    summary = json.loads(r.stdout)
    assert summary["model"] == "ext" and [x["role"] for x in summary["rmse"]] == [
        "identification",
        "validation",
    ]
    assert json.loads(out.read_text())["format"] == "wrench"
    assert rep.read_text().startswith("<!DOCTYPE html>")


def test_cli_params_load_in_analyze(files):
    d = files["dir"]
    out = d / "PARAMS_analyze.json"
    r = run(
        "identify",
        "--offset",
        str(files["offset"]),
        str(files["log"]),
        "--period",
        str(PERIOD),
        "--out",
        str(out),
    )
    assert r.returncode == 0, r.stderr
    a = run("analyze", str(EXAMPLE), "--params", str(out))
    assert a.returncode == 0, a.stderr


@pytest.mark.parametrize(
    ("make", "needle"),
    [
        (lambda d, f: ["--offset", str(f["log"]), str(f["log"])], "unknown column 'q1'"),
        (lambda d, f: ["--offset", str(f["offset"]), str(d / "missing.csv")], "file not found"),
        (
            lambda d, f: ["--offset", str(f["offset"]), str(f["log"]), "--period", "0.0031"],
            "whole number of samples",
        ),
        (lambda d, f: ["--offset", str(f["offset"]), str(f["log"]), "--period", "-1"], "positive number"),
    ],
)
def test_cli_bad_input_exits_2_with_one_line(files, make, needle):
    r = run("identify", *make(files["dir"], files))
    assert r.returncode == 2 and "Traceback" not in r.stderr
    last = r.stderr.strip().splitlines()[-1]  # argparse prints its usage line(s) first
    assert needle in last, r.stderr
    if not last.startswith("tipover identify: error: argument"):
        assert len(r.stderr.strip().splitlines()) == 1, r.stderr


def test_cli_refuses_a_still_log_naming_parameters(files, roberta, reference, tmp_path):
    still = synthetic.synthesize(
        roberta,
        reference.p_std,
        synthetic.excitation(roberta, seed=0, period_s=PERIOD, still=(1,)),
        periods=2,
    )
    r = run(
        "identify",
        "--offset",
        str(files["offset"]),
        str(still.write_csv(tmp_path / "still.csv")),
        "--period",
        str(PERIOD),
        "--model",
        "ext",
    )
    assert r.returncode == 2
    line = r.stderr.strip()
    assert (
        "\n" not in line and "rank-deficient" in line and "Jd1" in line and "joint(s) 1 stand still" in line
    )
