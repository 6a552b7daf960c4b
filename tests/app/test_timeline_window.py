"""Plot windows of a timeline: min/max decimation keeps every extreme, zoom reaches every
sample, critical-edge segments are the unstable runs; and the endpoint over the real API."""

from __future__ import annotations

import numpy as np
import pytest

from tipover.app.analyses.timeline import critical_segments, window

API = "/api/v1"


def _timeline(n: int, seed: int = 0) -> dict[str, np.ndarray]:
    rng = np.random.default_rng(seed)
    t = np.cumsum(rng.uniform(0.5e-3, 1.5e-3, n))  # uneven sampling
    alpha = np.sin(t * 7) + 0.3 * rng.normal(size=n)
    return {
        "t": t,
        "alpha_hat": alpha / 2,
        "alpha": alpha,
        "critical_edge": rng.integers(1, 7, n),
        "fx": rng.normal(size=n),
    }


@pytest.mark.parametrize("n, max_points", [(10_000, 400), (10_007, 1000), (999, 100)])
def test_decimation_keeps_every_bucket_extreme_in_time_order(n, max_points):
    tl = _timeline(n)
    w = window(tl, ["alpha_hat", "fx"], None, None, max_points)
    assert w["decimated"] and w["n_window"] == n
    for name in ("alpha_hat", "fx"):
        y = np.array(w["columns"][name])
        assert len(y) <= max_points
        assert y.min() == tl[name].min() and y.max() == tl[name].max()  # no extreme hidden
        # every output value is a real sample value, never an average
        assert np.isin(y, tl[name]).all()
    t = np.array(w["columns"]["t"])
    assert (np.diff(t) >= 0).all() and t[0] == tl["t"][0] and t[-1] == tl["t"][-1]


def test_a_small_window_is_returned_at_full_resolution():
    tl = _timeline(10_000)
    lo, hi = tl["t"][4000], tl["t"][4300]
    w = window(tl, ["alpha_hat"], lo, hi, 1000)
    assert not w["decimated"] and w["n_window"] == 301
    assert w["columns"]["alpha_hat"] == tl["alpha_hat"][4000:4301].tolist()


def test_segments_are_the_unstable_runs_by_edge():
    t = np.arange(10.0)
    alpha = np.array([1, -1, -1, -1, 1, -1, -1, 1, 1, -1.0])
    edge = np.array([1, 2, 2, 3, 3, 4, 4, 4, 5, 6])
    assert critical_segments(t, alpha, edge) == [
        {"t_start": 1.0, "t_end": 2.0, "edge": 2},
        {"t_start": 3.0, "t_end": 3.0, "edge": 3},
        {"t_start": 5.0, "t_end": 6.0, "edge": 4},
        {"t_start": 9.0, "t_end": 9.0, "edge": 6},
    ]


def test_window_endpoint_matches_the_stored_timeline(demo):
    from .conftest import run_worker

    run_worker(demo, 4)
    c, h = demo.client, demo.as_("viewer")
    a = c.get(f"{API}/analyses?limit=1&order=newest", headers=h).json()["items"][0]
    full = c.get(f"{API}/analyses/{a['id']}/timeline?format=json", headers=h).json()
    w = c.get(f"{API}/analyses/{a['id']}/timeline/window?columns=alpha_hat,M_1&max_points=50", headers=h)
    assert w.status_code == 200, w.text
    w = w.json()
    assert w["n_total"] == len(full["t"]) and w["decimated"]
    assert min(w["columns"]["alpha_hat"]) == min(full["alpha_hat"])
    assert max(w["columns"]["M_1"]) == max(full["M_1"])
    t = full["t"]
    z = c.get(
        f"{API}/analyses/{a['id']}/timeline/window?columns=alpha_hat&t_min={t[10]}&t_max={t[20]}", headers=h
    ).json()
    assert z["columns"]["alpha_hat"] == full["alpha_hat"][10:21]
    bad = c.get(f"{API}/analyses/{a['id']}/timeline/window?columns=nope", headers=h)
    assert bad.status_code == 422 and "nope" in bad.json()["detail"]
