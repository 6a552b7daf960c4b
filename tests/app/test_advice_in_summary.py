"""The advisor's answer computed with a flagged analysis (issue 13), on SQLite and PostgreSQL:
``summary.advice`` for every role, and ``GET /analyses/{id}/retimed.csv`` checked against the
time-scaling identity (SPEC §2: t' = t0 + s (t - t0), qd' = qd/s, qdd' = qdd/s^2; so the four
§5.4 demo motions, one path at T = 0.1 ... 1 s, share one safe duration, near the SPEC's
T* = 1.003 s), and a re-analysis of the download that no longer tips."""

from __future__ import annotations

import numpy as np
import pytest

from tipover.app.disposition import content_disposition
from tipover.core.motion.readers import read_trajectory

from .conftest import run_worker

API = "/api/v1"
T_STAR = 1.003  # s, SPEC §2 "Time scaling": the shortest safe duration of the §5.4 motion
# (with the SPEC's parameters; "exact numbers depend on the reference parameters", SPEC §6)


def read_csv(data: bytes, name: str):  # type: ignore[no-untyped-def]
    return read_trajectory(data, n_joints=6, fmt="csv", source=name)


def test_flagged_analyses_carry_the_advice_and_the_retimed_motion(demo):  # type: ignore[no-untyped-def]
    assert run_worker(demo, jobs=4) == 4
    c, viewer = demo.client, demo.as_("viewer")
    items = c.get(f"{API}/analyses?limit=10", headers=viewer).json()["items"]
    assert len(items) == 4 and all(a["verdict"] == "unstable" and a["flagged"] for a in items)
    for a in items:
        adv = a["summary"]["advice"]  # read by a viewer: no advice permission needed
        assert adv["margin"] == {"kind": "alpha_hat", "value": 0.0, "unit": "1"}
        speed, retimed = adv["speed"], adv["retimed"]
        T = a["summary"]["duration_s"]
        assert speed["duration_s"] == pytest.approx(T)
        assert speed["safe_duration_s"] == pytest.approx(T_STAR, abs=0.03)
        assert retimed["time_scale"] == pytest.approx(speed["min_time_scale"] * (1 + 1e-9), rel=1e-15)
        assert retimed["duration_s"] == pytest.approx(retimed["time_scale"] * T, rel=1e-12)
        payload = adv["payload"]
        assert payload["com_e_m"] == [0.0, 0.0, 0.0] and "max_payload_kg" in payload

        traj = c.get(f"{API}/trajectories/{a['trajectory_id']}", headers=viewer).json()
        original = read_csv(c.get(f"{API}/trajectories/{traj['id']}/original", headers=viewer).content, "o")
        r = c.get(f"{API}/analyses/{a['id']}/retimed.csv", headers=viewer)
        assert r.status_code == 200, r.text
        assert r.headers["content-type"].startswith("text/csv")
        s = retimed["time_scale"]
        stem = traj["name"].removesuffix(".csv")
        assert r.headers["content-disposition"] == content_disposition(f"{stem}_retimed_x{s:.4g}.csv")
        got = read_csv(r.content, "retimed")
        t0 = original.t[0]
        np.testing.assert_allclose(got.t, t0 + s * (original.t - t0), rtol=1e-15, atol=1e-15)
        np.testing.assert_array_equal(got.q, original.q)
        np.testing.assert_allclose(got.qd, original.qd / s, rtol=1e-15, atol=1e-300)
        np.testing.assert_allclose(got.qdd, original.qdd / s**2, rtol=1e-15, atol=1e-300)
        assert got.duration_s == pytest.approx(retimed["duration_s"], rel=1e-12)

    # one path at four speeds: one safe duration (M(s) = S + D/s^2 makes s* T independent of T),
    # up to where the 1 kHz samples fall on the path (101 samples at T = 0.1 s, 1001 at 1 s)
    safe = [a["summary"]["advice"]["speed"]["safe_duration_s"] for a in items]
    assert max(safe) == pytest.approx(min(safe), rel=1e-4), safe

    # the advisor's promise: the retimed motion, analysed again, does not tip
    fastest = min(items, key=lambda a: a["summary"]["duration_s"])
    csv = c.get(f"{API}/analyses/{fastest['id']}/retimed.csv", headers=viewer).content
    ed = demo.as_("editor")
    up = c.post(f"{API}/trajectories", files={"file": ("retimed.csv", csv, "text/csv")}, headers=ed)
    assert up.status_code == 201, up.text
    r = c.post(f"{API}/analyses", json={"trajectory_id": up.json()["id"]}, headers=ed)
    assert r.status_code == 202, r.text
    assert run_worker(demo, jobs=1) == 1
    again = c.get(f"{API}/analyses/{r.json()['id']}", headers=viewer).json()
    assert again["verdict"] == "stable", again["summary"]["unstable_intervals"]
    assert again["min_alpha_hat"] >= -1e-9 and again["min_alpha_hat"] < 1e-3  # at the limit, not far above


def test_an_unflagged_analysis_has_no_advice_and_no_retimed_file(demo):  # type: ignore[no-untyped-def]
    c, ed, viewer = demo.client, demo.as_("editor"), demo.as_("viewer")
    rows = ["t," + ",".join(f"q{j}" for j in range(1, 7))]
    rows += [f"{0.01 * k!r},0,0,0,0,0,0" for k in range(101)]  # the arm held still at q = 0
    up = c.post(
        f"{API}/trajectories",
        files={"file": ("still.csv", ("\n".join(rows) + "\n").encode(), "text/csv")},
        headers=ed,
    )
    assert up.status_code == 201, up.text
    a = c.post(f"{API}/analyses", json={"trajectory_id": up.json()["id"]}, headers=ed).json()
    assert run_worker(demo, jobs=5) == 5
    done = c.get(f"{API}/analyses/{a['id']}", headers=viewer).json()
    assert done["verdict"] == "stable" and not done["flagged"], done
    assert "advice" not in done["summary"]
    r = c.get(f"{API}/analyses/{a['id']}/retimed.csv", headers=viewer)
    assert r.status_code == 409 and "not flagged" in r.json()["detail"], r.text
    assert c.get(f"{API}/analyses/99999/retimed.csv", headers=viewer).status_code == 404
    assert c.get(f"{API}/analyses/{a['id']}/retimed.csv").status_code == 401
