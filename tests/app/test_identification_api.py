"""``/api/v1/identifications`` on SQLite and PostgreSQL: synthetic force-torque logs in, a new
parameter-set revision out, equal to what the engine makes of the same inputs.

Expected values come from the engine run here on the same files and documents (never copied
from the service's output).  The helpers below also give test_access and test_schemathesis a
valid request.
"""

from __future__ import annotations

import hashlib
import re
import tempfile
import time
from functools import cache
from pathlib import Path
from typing import Any

from sqlalchemy import select

from tipover.app.models import AuditEntry
from tipover.core.identification import synthetic
from tipover.core.identification.logs import read_log, read_offset
from tipover.core.identification.pipeline import IdentifyOptions, identify
from tipover.core.identification.processing import ProcessingOptions
from tipover.core.identification.report import report_dict
from tipover.core.identification.result import params_document
from tipover.core.model.system import load_system
from tipover.core.parameters.parameter_set import load_parameters, parameters_from_dict

from .conftest import Service

API = "/api/v1"
PERIOD_S = 5.0
"""Excitation period of the identification log, s (three periods are logged)."""


@cache
def synthetic_files() -> dict[str, bytes]:
    """offset.csv (1 s), ident.csv (3 periods of a 5 s Fourier excitation) and val.csv (one
    period of another), simulated at 500 Hz with the thesis's noise from the reference arm."""
    system = load_system()
    p_std = load_parameters(None, system).p_std
    with tempfile.TemporaryDirectory() as tmp:
        d = Path(tmp)
        synthetic.write_offset_csv(d / "offset.csv", synthetic.synthesize_offset(500))
        fast = synthetic.excitation(system, seed=0, period_s=PERIOD_S, speed_rad_s=2.0)
        synthetic.synthesize(system, p_std, fast, periods=3).write_csv(d / "ident.csv")
        other = synthetic.excitation(system, seed=4, period_s=PERIOD_S)
        synthetic.synthesize(system, p_std, other, periods=1, seed=7).write_csv(d / "val.csv")
        return {p.name: p.read_bytes() for p in d.iterdir()}


def identification_request(
    logs: tuple[str, ...] = ("ident.csv", "val.csv"), files: dict[str, bytes] | None = None, **fields: Any
) -> dict[str, Any]:
    """Keyword arguments of ``client.post`` for a multipart identification request."""
    files = files or synthetic_files()
    parts = [("offset", ("offset.csv", files["offset.csv"], "text/csv"))]
    parts += [("logs", (name, files[name], "text/csv")) for name in logs]
    return {"files": parts, "data": {"period_s": str(PERIOD_S)} | {k: str(v) for k, v in fields.items()}}


def post_identification(svc: Service, **fields: Any) -> dict[str, Any]:
    """A successful run as the admin (the demo data's parameter set by default)."""
    r = svc.client.post(
        f"{API}/identifications", headers=svc.as_("admin"), **identification_request(**fields)
    )
    assert r.status_code == 201, r.text
    return r.json()


def engine_run(system_doc: dict[str, Any], prior_doc: dict[str, Any], **options: Any) -> Any:
    """The engine on the same files, as the CLI runs it."""
    system = load_system(system_doc)
    prior = parameters_from_dict(prior_doc, system, source="prior")
    with tempfile.TemporaryDirectory() as tmp:
        paths = {}
        for name, data in synthetic_files().items():
            paths[name] = Path(tmp) / name
            paths[name].write_bytes(data)
        return identify(
            system,
            prior,
            read_offset(paths["offset.csv"]),
            [read_log(paths[n], system.n_joints) for n in ("ident.csv", "val.csv")],
            IdentifyOptions(
                model=options.get("model", "auto"),
                physical=options.get("physical", False),
                processing=ProcessingOptions(period_s=PERIOD_S),
            ),
        )


def undated(doc: dict[str, Any]) -> dict[str, Any]:
    """The document without the run's timestamp (the only field two runs may differ in)."""
    return doc | {"provenance": {k: v for k, v in doc["provenance"].items() if k != "date"}}


def latest(svc: Service, parameter_set_id: int) -> dict[str, Any]:
    return svc.client.get(f"{API}/parameter-sets/{parameter_set_id}", headers=svc.as_("viewer")).json()


# ---------------------------------------------------------------------------------------------


def test_run_stores_the_engines_document_as_a_new_revision(demo):
    c, viewer = demo.client, demo.as_("viewer")
    ps_id = c.get(f"{API}/parameter-sets", headers=viewer).json()["items"][0]["id"]
    before = latest(demo, ps_id)
    system_doc = c.get(f"{API}/systems/{before['system_id']}", headers=viewer).json()["latest"]["document"]

    run = post_identification(demo, model="ext", comment="after the new cabling")
    res = engine_run(system_doc, before["latest"]["document"], model="ext")
    expected = params_document(res)

    after = latest(demo, ps_id)
    assert after["latest"]["revision"] == before["latest"]["revision"] + 1
    assert after["latest"]["id"] == run["parameter_set_revision_id"]
    assert (run["parameter_set_id"], run["revision"]) == (ps_id, after["latest"]["revision"])
    assert run["prior_revision_id"] == before["latest"]["id"]
    assert after["latest"]["comment"] == "after the new cabling"
    assert after["latest"]["form"] == expected["format"]
    doc = after["latest"]["document"]
    assert undated(doc) == undated(expected)  # engine and service agree, std and covariance included
    assert doc["std"] and doc["covariance"]["names"] == list(doc["std"])

    # provenance: which logs (by content) and which settings
    files = synthetic_files()
    assert [(lg["name"], lg["role"], lg["sha256"], lg["n_samples"]) for lg in run["logs"]] == [
        (name, role, hashlib.sha256(files[name]).hexdigest(), files[name].count(b"\n") - 1)
        for name, role in (
            ("offset.csv", "offset"),
            ("ident.csv", "identification"),
            ("val.csv", "validation"),
        )
    ]
    assert run["options"] == {"model": "ext", "period_s": PERIOD_S, "cutoff_hz": None, "physical": False}
    rep = report_dict(res)
    assert run["report"]["parameters"] == rep["parameters"]
    assert [lg["rmse"] for lg in run["report"]["logs"]] == [lg["rmse"] for lg in rep["logs"]]
    assert run["summary"]["model"] == "ext" and run["summary"]["warnings"] == res.warnings
    assert run["compute_s"] > 0 and run["analysis_ids"] == []

    # the run is listed and readable by any reader; the revision's parameter file loads
    page = c.get(f"{API}/identifications", headers=viewer).json()
    assert page["total"] == 1 and page["items"][0]["id"] == run["id"]
    assert c.get(f"{API}/identifications?parameter_set_id={ps_id + 1}", headers=viewer).json()["total"] == 0
    one = c.get(f"{API}/identifications/{run['id']}", headers=viewer).json()
    assert one == run
    parameters_from_dict(doc, load_system(system_doc), source="stored revision")
    with demo.db.session() as s:
        entry = s.scalar(select(AuditEntry).where(AuditEntry.action == "identify"))
        assert (entry.target_type, entry.target_id) == ("identification", run["id"])
        assert entry.details["revision"] == run["revision"]


def test_report_is_self_contained_html(demo):
    run = post_identification(demo)
    c, viewer = demo.client, demo.as_("viewer")
    r = c.get(f"{API}/identifications/{run['id']}/report.html", headers=viewer)
    assert r.status_code == 200 and r.headers["content-type"].startswith("text/html")
    assert "content-disposition" not in r.headers
    assert "default-src 'none'" in r.headers["content-security-policy"]
    html = r.text
    assert html.startswith("<!DOCTYPE html>") and "<svg" in html and "ident.csv" in html
    # nothing to fetch: no script, stylesheet, image or link; the only URL is the SVG namespace
    assert not re.search(r"<script|<link|<img|<iframe|\b(?:src|href)\s*=|url\(|@import", html, re.IGNORECASE)
    assert set(re.findall(r"https?://[^\s\"'<>]+", html)) <= {"http://www.w3.org/2000/svg"}
    d = c.get(f"{API}/identifications/{run['id']}/report.html?download=1", headers=viewer)
    assert d.headers["content-disposition"] == f'attachment; filename="identification-{run["id"]}.html"'
    assert d.content == r.content


def test_bad_csv_is_422_naming_file_line_and_column_and_stores_nothing(demo):
    files = dict(synthetic_files())
    lines = files["ident.csv"].decode().splitlines()
    header = lines[0].split(",")
    cells = lines[7].split(",")
    cells[header.index("q2")] = "abc"  # line 8 of the file
    lines[7] = ",".join(cells)
    files["broken.csv"] = ("\n".join(lines) + "\n").encode()
    ps_id = demo.client.get(f"{API}/parameter-sets", headers=demo.as_("viewer")).json()["items"][0]["id"]
    revisions = len(latest(demo, ps_id)["revisions"])

    r = demo.client.post(
        f"{API}/identifications",
        headers=demo.as_("admin"),
        **identification_request(logs=("broken.csv",), files=files),
    )
    assert r.status_code == 422, r.text
    err = r.json()["errors"][0]
    assert (err["source"], err["row"], err["column"]) == ("broken.csv", 8, "q2"), err
    assert "broken.csv" in r.json()["detail"] and "line 8" in r.json()["detail"]
    assert demo.client.get(f"{API}/identifications", headers=demo.as_("viewer")).json()["total"] == 0
    assert len(latest(demo, ps_id)["revisions"]) == revisions


def test_form_problems_are_422_naming_the_field(demo):
    c, admin = demo.client, demo.as_("admin")
    url = f"{API}/identifications"
    good = identification_request()
    no_offset = {"files": [p for p in good["files"] if p[0] != "offset"], "data": good["data"]}
    no_logs = {"files": [p for p in good["files"] if p[0] != "logs"], "data": good["data"]}
    cases = {
        "offset": no_offset,
        "logs": no_logs,
        "model": identification_request(model="linear"),
        "period_s": identification_request(period_s="-5"),
        "cutoff_hz": identification_request(cutoff_hz="fast"),
        "physical": identification_request(physical="maybe"),
        "parameter_set_id": identification_request(parameter_set_id="0"),
        "reanalyze_trajectory_ids": identification_request(reanalyze_trajectory_ids="1, two"),
        "period": identification_request(period="5"),  # a typo of period_s: unknown field
    }
    for name, kw in cases.items():
        r = c.post(url, headers=admin, **kw)
        assert r.status_code == 422, (name, r.text)
        assert r.json()["errors"][0]["field"] == name, (name, r.text)
    r = c.post(url, headers=admin | {"content-type": "text/csv"}, content=b"t,fx\n")
    assert r.status_code == 422 and r.json()["errors"][0]["field"] == "content-type"
    r = c.post(url, headers=admin, **identification_request(parameter_set_id="999999"))
    assert r.status_code == 404 and "999999" in r.json()["detail"]
    assert c.get(url, headers=admin).json()["total"] == 0


def test_only_admins_identify_and_readers_read(demo):
    c, url = demo.client, f"{API}/identifications"
    assert c.post(url, **identification_request()).status_code == 401
    for role in ("viewer", "operator", "editor"):
        r = c.post(url, headers=demo.as_(role), **identification_request())
        assert r.status_code == 403 and r.json()["status"] == 403, (role, r.text)
    run = post_identification(demo)
    for path in ("", f"/{run['id']}", f"/{run['id']}/report.html"):
        assert c.get(url + path).status_code == 401
        assert c.get(url + path, headers=demo.as_("viewer")).status_code == 200
    assert c.get(f"{url}/{run['id'] + 1}", headers=demo.as_("viewer")).status_code == 404


def test_reanalysis_ids_queue_analyses_with_the_new_revision(demo):
    c, viewer = demo.client, demo.as_("viewer")
    trajectories = [t["id"] for t in c.get(f"{API}/trajectories", headers=viewer).json()["items"][:2]]
    run = post_identification(demo, reanalyze_trajectory_ids=f"{trajectories[0]}, {trajectories[1]}")
    assert len(run["analysis_ids"]) == 2
    for aid, tid in zip(run["analysis_ids"], trajectories, strict=True):
        a = c.get(f"{API}/analyses/{aid}", headers=viewer).json()
        assert a["trajectory_id"] == tid and a["status"] == "queued"
        assert a["parameter_set_revision_id"] == run["parameter_set_revision_id"]
    # an unknown trajectory: 404, and the whole transaction (revision, run) is rolled back
    ps_id = run["parameter_set_id"]
    revisions = len(latest(demo, ps_id)["revisions"])
    r = c.post(
        f"{API}/identifications",
        headers=demo.as_("admin"),
        **identification_request(reanalyze_trajectory_ids="999999"),
    )
    assert r.status_code == 404, r.text
    assert len(latest(demo, ps_id)["revisions"]) == revisions
    assert c.get(f"{API}/identifications", headers=viewer).json()["total"] == 1


def test_identification_runs_outside_the_api_process(demo):
    """The engine runs in a worker process, so the API's interpreter lock stays free: the CPU
    time this process (client and API together) spends on the requests is less than the worker
    reports computing (run in here, it would be more: the compute plus everything else)."""
    post_identification(demo)  # the worker process is started and warm
    cpu, compute = 0.0, 0.0
    for _ in range(3):
        c0 = time.process_time()
        run = post_identification(demo, logs=("ident.csv", "val.csv", "val.csv"))
        cpu += time.process_time() - c0
        compute += run["compute_s"]
    assert cpu < compute, (cpu, compute)
