"""alpha_hat = alpha / alpha_nom when the motion already tips at its first sample (SPEC §4).

The construction: the reference arm stretched horizontally forward, q = (0, π/2, π/2, 0, 0, 0)
(SPEC §1: the flange 0.380 + 0.420 + 0.318 = 1.118 m ahead of the mount, at the height of the
mount), standing still, with a point payload m at the flange.  For a static pose the moment
about the front edge e4 (x_b = 0.20317 m, along y_b) is linear in m: the payload's weight
m g acts 1.118 − 0.20317 m beyond the edge, so M_4(m) = M_4(0) − m g (1.118 − 0.20317).  With
m = 30 kg that is negative: alpha = min_i I_i^β M_i < 0 from the first sample on, a physically
valid input that is unstable, never a failed analysis.
"""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from tipover.core.analysis import AnalysisOptions, analyze
from tipover.core.errors import InputError
from tipover.core.model.payload import make_payload
from tipover.core.motion.readers import from_arrays

STRETCHED = (0.0, np.pi / 2, np.pi / 2, 0.0, 0.0, 0.0)
REACH = 0.380 + 0.420 + 0.318  # m, flange ahead of S_b's origin (SPEC §1)
X_E4 = 0.20317  # m, the front edge p4-p5 (SPEC §4, Table 5.2)


def still(n: int = 201, T: float = 2.0):  # type: ignore[no-untyped-def]
    t = np.linspace(0.0, T, n)
    q = np.tile(STRETCHED, (n, 1))
    z = np.zeros_like(q)
    return from_arrays(t, q, z, z)


def run(roberta, reference, nominal, payloads=()):  # type: ignore[no-untyped-def]
    return analyze(roberta, reference, still(), AnalysisOptions(nominal, payloads=tuple(payloads)))


def test_the_construction_tips_from_the_first_sample(roberta, reference):
    """The closed form of M_4 (not the engine's own output) says the pose tips over e4."""
    m = 30.0
    bare = run(roberta, reference, 1.0)
    held = run(roberta, reference, 1.0, [make_payload(m, [0, 0, 0], None, 0.0)])
    expected_m4 = bare.M[0, 3] - m * roberta.gravity * (REACH - X_E4)
    assert held.M[0, 3] == pytest.approx(expected_m4, rel=1e-9)
    assert expected_m4 < 0 and bare.M[0, 3] > 0  # the payload puts the COM beyond e4
    assert (held.alpha < 0).all() and held.critical_edge[0] == 4


@pytest.mark.parametrize("nominal", ["first", "max"])
def test_tipping_everywhere_is_unstable_not_an_error(roberta, reference, nominal):
    """Every alpha < 0: neither the first nor the most stable sample is a positive scale, so
    alpha_nom = max |alpha| (the worst sample is alpha_hat = -1); the summary says so."""
    r = run(roberta, reference, nominal, [make_payload(30.0, [0, 0, 0], None, 0.0)])
    s = r.summary
    assert s["verdict"] == "unstable" and s["unstable_at_start"] is True
    assert s["unstable_intervals"][0]["t_start"] == r.t[0]
    assert s["unstable_intervals"][-1]["t_end"] == r.t[-1]
    assert r.alpha_nom == pytest.approx(np.abs(r.alpha).max(), rel=1e-12) and r.alpha_nom > 0
    np.testing.assert_allclose(r.alpha_hat, r.alpha / np.abs(r.alpha).max(), rtol=1e-12)
    assert s["min_alpha_hat"] == pytest.approx(-1.0)
    assert np.sign(r.alpha_hat).tolist() == np.sign(r.alpha).tolist()  # the sign is alpha's
    assert s["nominal"] == nominal and s["nominal_used"] == "max_abs"
    assert "max |alpha|" in s["nominal_note"] and s["nominal_note"] in s["warnings"]


def test_tipping_at_the_start_then_released_normalises_by_the_most_stable_sample(roberta, reference):
    """The payload is let go at t = 1 s: unstable from the start, stable after the release;
    "first" has no positive value, so alpha_nom = max alpha (> 0), the most stable sample."""
    drop = make_payload(30.0, [0, 0, 0], None, 0.0, 1.0)
    r = run(roberta, reference, "first", [drop])
    s = r.summary
    before, after = r.t < 1.0, r.t >= 1.0
    assert (r.alpha[before] < 0).all() and (r.alpha[after] > 0).all()
    assert r.alpha_nom == pytest.approx(r.alpha.max(), rel=1e-12)
    np.testing.assert_allclose(r.alpha_hat, r.alpha / r.alpha.max(), rtol=1e-12)
    assert r.alpha_hat.max() == pytest.approx(1.0)
    assert s["verdict"] == "unstable" and s["nominal_used"] == "max"
    assert s["unstable_intervals"][0]["t_start"] == r.t[0]
    assert s["unstable_intervals"][0]["t_end"] == pytest.approx(r.t[before][-1])
    assert "first sample" in s["nominal_note"]


def test_a_stable_start_still_uses_the_first_sample(roberta, reference):
    r = run(roberta, reference, "first", [make_payload(2.0, [0, 0, 0], None, 0.0)])
    assert r.summary["nominal_used"] == "first" and r.summary.get("nominal_note") is None
    assert r.summary["unstable_at_start"] is False
    assert r.alpha_nom == r.alpha[0] and r.alpha_hat[0] == pytest.approx(1.0)


def test_an_explicit_value_is_used_as_given_even_when_tipping(roberta, reference):
    r = run(roberta, reference, 5.0, [make_payload(30.0, [0, 0, 0], None, 0.0)])
    assert r.alpha_nom == 5.0 and r.summary["nominal_used"] == "value"
    np.testing.assert_allclose(r.alpha_hat, r.alpha / 5.0, rtol=1e-15)
    with pytest.raises(InputError, match="must be > 0"):
        run(roberta, reference, -1.0)


@pytest.mark.parametrize("extra", [[], ["--nominal", "max"], ["--nominal", "7.5"]])
def test_cli_analyses_a_start_that_tips(tmp_path, extra):
    """`tipover analyze` with the default and with an explicit --nominal: exit 0, unstable."""
    f = tmp_path / "stretched.csv"
    rows = [",".join(map(str, (k * 0.01, *STRETCHED))) for k in range(101)]
    f.write_text("t,q1,q2,q3,q4,q5,q6\n" + "\n".join(rows) + "\n")
    out = tmp_path / "summary.json"
    r = subprocess.run(
        [
            sys.executable,
            "-m",
            "tipover.core.cli",
            "analyze",
            str(f),
            "--payload",
            "30,0,0,0,0",
            "--summary",
            str(out),
            *extra,
        ],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert r.returncode == 0, r.stderr
    s = json.loads(out.read_text())
    assert s["verdict"] == "unstable" and s["unstable_intervals"][0]["t_start"] == 0.0
    if extra[-1:] == ["7.5"]:
        assert s["alpha_nom"] == 7.5 and s["nominal_used"] == "value"
    else:
        assert s["nominal_used"] == "max_abs" and s["min_alpha_hat"] == pytest.approx(-1.0)
