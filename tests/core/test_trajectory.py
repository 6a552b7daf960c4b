"""core.motion.trajectory: finite differences, CSV / ROS 2 JSON readers, validation with located errors."""

from __future__ import annotations

import io
import json

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from tipover.core.errors import InputError
from tipover.core.motion import csv_reader
from tipover.core.motion.differentiation import differentiate
from tipover.core.motion.readers import from_arrays, read_trajectory
from tipover.core.motion.trajectory import SampleLimits, Trajectory

N_JOINTS = 3
NAMES = ("shoulder", "elbow", "wrist")


# Helpers


def random_times(rng: np.random.Generator, n: int, uniform: bool) -> np.ndarray:
    """n strictly increasing times starting at a random offset, spacing ~ 1/n s."""
    h = 1.0 / n
    steps = np.full(n - 1, h) if uniform else rng.uniform(0.4 * h, 1.6 * h, n - 1)
    return rng.uniform(-5.0, 5.0) + np.concatenate([[0.0], np.cumsum(steps)])


def quartic(rng: np.random.Generator, t: np.ndarray, n_cols: int):
    """Random degree-4 polynomials about a random centre: values and first two derivatives."""
    c = rng.uniform(-3.0, 3.0, (5, n_cols))
    x = (t - t.mean())[:, None]
    y = c[0] + c[1] * x + c[2] * x**2 + c[3] * x**3 + c[4] * x**4
    dy = c[1] + 2 * c[2] * x + 3 * c[3] * x**2 + 4 * c[4] * x**3
    ddy = 2 * c[2] + 6 * c[3] * x + 12 * c[4] * x**2
    return y, dy, ddy


def sample_arrays(n: int = 20, n_joints: int = N_JOINTS, seed: int = 0):
    """A smooth trajectory sampled every 10 ms: t (N,), q, qd, qdd (N, n)."""
    rng = np.random.default_rng(seed)
    t = 0.01 * np.arange(n)
    a, w, p = rng.uniform(0.2, 1.0, n_joints), rng.uniform(1.0, 3.0, n_joints), rng.uniform(0, 1, n_joints)
    q = a * np.sin(w * t[:, None] + p)
    qd = a * w * np.cos(w * t[:, None] + p)
    qdd = -a * w**2 * np.sin(w * t[:, None] + p)
    return t, q, qd, qdd


def csv_bytes(columns: dict[str, np.ndarray]) -> bytes:
    """CSV with the given columns in order, values written with full precision."""
    names = list(columns)
    rows = np.column_stack([columns[k] for k in names])
    out = io.StringIO()
    out.write(",".join(names) + "\n")
    for row in rows:
        out.write(",".join(repr(float(v)) for v in row) + "\n")
    return out.getvalue().encode()


def csv_text(*lines: str) -> bytes:
    return ("\n".join(lines) + "\n").encode()


GOOD_HEADER = "t,q1,q2,q3"
GOOD_ROWS = [f"{0.01 * i:.2f},{0.1 * i:.1f},0.5,-0.25" for i in range(6)]  # lines 2..7


def good_csv_lines() -> list[str]:
    return [GOOD_HEADER, *GOOD_ROWS]


def with_line(line_no: int, text: str) -> bytes:
    """The good CSV with file line ``line_no`` (1-based) replaced by ``text``."""
    lines = good_csv_lines()
    lines[line_no - 1] = text
    return csv_text(*lines)


def ros_doc(n: int = 5, names=("j1", "j2", "j3"), velocities: bool = False) -> dict:
    points = []
    for i in range(n):
        point = {
            "positions": [0.1 * i, 0.2 * i, 0.3 * i],
            "time_from_start": {"sec": i // 10, "nanosec": (i % 10) * 100_000_000},
        }
        if velocities:
            point["velocities"] = [0.1, 0.2, 0.3]
        points.append(point)
    return {"header": {"frame_id": "base"}, "joint_names": list(names), "points": points}


def json_bytes(doc) -> bytes:
    return json.dumps(doc, indent=1).encode()


# Finite differences


@pytest.mark.parametrize("uniform", [True, False], ids=["uniform", "non-uniform"])
@pytest.mark.parametrize("n", [5, 6, 7, 50, 200])
@pytest.mark.parametrize("seed", range(3))
def test_differentiate_exact_for_quartics_everywhere(n, uniform, seed):
    rng = np.random.default_rng(seed)
    t = random_times(rng, n, uniform)
    y, dy, ddy = quartic(rng, t, 4)
    for order, exact in ((1, dy), (2, ddy)):
        got = differentiate(t, y, order=order)
        assert got.shape == y.shape
        np.testing.assert_allclose(got, exact, rtol=0, atol=1e-9 * np.abs(exact).max())
        # the end samples use one-sided stencils: check them explicitly
        np.testing.assert_allclose(
            got[[0, 1, -2, -1]], exact[[0, 1, -2, -1]], atol=1e-9 * np.abs(exact).max()
        )


def test_long_inputs_equal_each_sample_on_its_own_stencil():
    """Batched (blocked, vectorised) weights equal those of each 5-sample stencil alone."""
    rng = np.random.default_rng(11)
    n = 40_000  # more than one block of stencil weights
    t = random_times(rng, n, uniform=False)
    y = rng.normal(size=(n, 2))
    d1, d2 = differentiate(t, y), differentiate(t, y, order=2)
    for i in [0, 1, 2, 777, 16383, 16384, 16385, 16386, 32769, n - 3, n - 2, n - 1]:
        s = min(max(i - 2, 0), n - 5)
        window = slice(s, s + 5)
        np.testing.assert_allclose(d1[i], differentiate(t[window], y[window])[i - s], rtol=1e-12)
        np.testing.assert_allclose(d2[i], differentiate(t[window], y[window], order=2)[i - s], rtol=1e-12)


@pytest.mark.parametrize("n, degree", [(3, 2), (4, 3)])
def test_short_trajectories_use_the_largest_stencil(n, degree):
    rng = np.random.default_rng(7)
    t = np.sort(rng.uniform(0, 1, n))
    c = rng.normal(size=degree + 1)
    p = np.polynomial.Polynomial(c)
    np.testing.assert_allclose(differentiate(t, p(t)), p.deriv()(t), atol=1e-10)
    np.testing.assert_allclose(differentiate(t, p(t), order=2), p.deriv(2)(t), atol=1e-9)


def test_differentiate_converges_at_fourth_order():
    """Halving the step divides the error by ~16 (5-point stencil, O(h^4)).

    The first derivative is O(h^4) everywhere, the second O(h^4) at centred stencils (by
    symmetry on a uniform grid) and O(h^3) at the one-sided end stencils (ratio ~8).
    """

    def errors(n):
        t = np.linspace(0.0, 1.0, n)
        y = np.sin(3.0 * t) + 0.5 * np.cos(7.0 * t)
        d1 = 3.0 * np.cos(3.0 * t) - 3.5 * np.sin(7.0 * t)
        d2 = -9.0 * np.sin(3.0 * t) - 24.5 * np.cos(7.0 * t)
        e1 = np.abs(differentiate(t, y) - d1)
        e2 = np.abs(differentiate(t, y, order=2) - d2)
        return e1.max(), e2[2:-2].max(), np.r_[e2[:2], e2[-2:]].max()

    coarse, fine = errors(101), errors(201)
    ratio_d1, ratio_d2_inner, ratio_d2_ends = np.array(coarse) / np.array(fine)
    assert ratio_d1 > 10
    assert ratio_d2_inner > 10
    assert ratio_d2_ends > 6


def test_differentiate_keeps_1d_shape_and_rejects_bad_arguments():
    t = np.linspace(0, 1, 9)
    np.testing.assert_allclose(differentiate(t, 2 * t), np.full(9, 2.0), atol=1e-12)
    with pytest.raises(ValueError, match="shape"):
        differentiate(t, np.zeros((8, 2)))
    with pytest.raises(ValueError, match="order"):
        differentiate(t, t, order=3)
    with pytest.raises(ValueError, match="at least 3"):
        differentiate(t[:2], t[:2], order=2)


# Completion of missing derivatives


def test_from_arrays_derives_qd_qdd_from_q():
    rng = np.random.default_rng(3)
    t = random_times(rng, 40, uniform=False)
    q, qd, qdd = quartic(rng, t, N_JOINTS)
    traj = from_arrays(t, q, joint_names=NAMES)
    assert isinstance(traj, Trajectory)
    assert traj.derived == ("qd", "qdd")
    assert traj.derivative_method.startswith("qd, qdd from q by 5-point Lagrange")
    assert "degree 4" in traj.derivative_method
    np.testing.assert_allclose(traj.qd, qd, atol=1e-9 * np.abs(qd).max())
    np.testing.assert_allclose(traj.qdd, qdd, atol=1e-9 * np.abs(qdd).max())
    assert (traj.n_samples, traj.n_joints, traj.joint_names) == (40, 3, NAMES)
    assert traj.duration_s == pytest.approx(t[-1] - t[0])


def test_given_qd_is_differentiated_for_qdd():
    rng = np.random.default_rng(4)
    t = random_times(rng, 30, uniform=True)
    q, qd, qdd = quartic(rng, t, 2)
    traj = from_arrays(t, q, qd)
    assert traj.derived == ("qdd",)
    assert "qdd from the given qd" in traj.derivative_method
    np.testing.assert_array_equal(traj.qd, qd)
    np.testing.assert_allclose(traj.qdd, differentiate(t, qd), rtol=0, atol=1e-12)
    np.testing.assert_allclose(traj.qdd, qdd, atol=1e-9 * np.abs(qdd).max())


def test_given_qdd_only_qd_derived():
    t, q, _, qdd = sample_arrays()
    traj = from_arrays(t, q, qdd=qdd)
    assert traj.derived == ("qd",)
    assert traj.derivative_method.startswith("qd from q")
    np.testing.assert_array_equal(traj.qdd, qdd)


def test_nothing_derived_when_all_given_and_arrays_are_frozen_copies():
    t, q, qd, qdd = sample_arrays()
    traj = from_arrays(t, q, qd, qdd)
    assert traj.derived == () and traj.derivative_method is None
    assert traj.joint_names == ("q1", "q2", "q3")
    q[0, 0] = 99.0
    assert traj.q[0, 0] != 99.0
    with pytest.raises(ValueError, match="read-only"):
        traj.q[0, 0] = 1.0


def test_three_samples_use_a_three_point_stencil():
    traj = from_arrays([0.0, 0.1, 0.3], [[0.0], [0.01], [0.09]])
    assert "3-point" in traj.derivative_method and "degree 2" in traj.derivative_method
    np.testing.assert_allclose(traj.qdd, 2.0, rtol=1e-12)  # q = t^2


# CSV


def test_csv_round_trip_in_any_column_order(tmp_path):
    t, q, qd, qdd = sample_arrays(n=50)
    columns = {"t": t}
    for name, arr in (("q", q), ("qd", qd), ("qdd", qdd)):
        columns |= {f"{name}{j + 1}": arr[:, j] for j in range(N_JOINTS)}
    order = list(columns)
    np.random.default_rng(1).shuffle(order)
    path = tmp_path / "motion.csv"
    path.write_bytes(csv_bytes({k: columns[k] for k in order}))
    traj = read_trajectory(path, n_joints=N_JOINTS, joint_names=NAMES)
    np.testing.assert_array_equal(traj.t, t)
    np.testing.assert_array_equal(traj.q, q)
    np.testing.assert_array_equal(traj.qd, qd)
    np.testing.assert_array_equal(traj.qdd, qdd)
    assert traj.source == "motion.csv" and traj.joint_names == NAMES and traj.derived == ()
    assert traj.q.flags.c_contiguous


def test_csv_deg_columns_are_converted_to_rad():
    t, q, qd, qdd = sample_arrays()
    data = csv_bytes(
        {
            "qdd1_deg": np.rad2deg(qdd[:, 0]),
            "t": t,
            "q1": q[:, 0],
            "q2": q[:, 1],
            "q3_deg": np.rad2deg(q[:, 2]),
            "qd1": qd[:, 0],
            "qd2_deg": np.rad2deg(qd[:, 1]),
            "qd3": qd[:, 2],
            "qdd2": qdd[:, 1],
            "qdd3": qdd[:, 2],
        }
    )
    traj = read_trajectory(data, n_joints=N_JOINTS)
    np.testing.assert_allclose(traj.q, q, rtol=1e-15, atol=1e-15)
    np.testing.assert_allclose(traj.qd, qd, rtol=1e-15, atol=1e-15)
    np.testing.assert_allclose(traj.qdd, qdd, rtol=1e-15, atol=1e-15)


def test_csv_positions_only_with_comments_blank_lines_crlf_bom_and_spaces():
    text = "\ufeff# exported by the controller\r\n\r\n# units: rad\r\n t , q1 ,q2, q3 \r\n"
    text += "".join(f"{0.01 * i:.2f}, {0.1 * i:.3f},0.5,{i * i * 0.01:.4f}\r\n" for i in range(10))
    traj = read_trajectory(text.encode("utf-8"), n_joints=N_JOINTS, source="controller.csv")
    assert traj.n_samples == 10 and traj.derived == ("qd", "qdd")
    np.testing.assert_allclose(traj.qd[:, 0], 10.0, rtol=1e-12)
    np.testing.assert_allclose(traj.qdd[:, 2], 200.0, rtol=1e-9)
    assert traj.source == "controller.csv"


@pytest.fixture(params=["one piece", "many pieces"])
def scan_pieces(request, monkeypatch):
    """Locate CSV errors scanning the file in one piece, or in pieces of a line or two."""
    if request.param == "many pieces":
        monkeypatch.setattr(csv_reader, "_SCAN_BLOCK", 8)


def test_csv_line_numbers_count_comments_and_blank_lines(scan_pieces):
    lines = ["# comment", "", GOOD_HEADER, "0,0,0,0", "", "0.01,0,0,0", "", "", "0.005,0,0,0"]
    with pytest.raises(InputError) as err:
        read_trajectory(csv_text(*lines), n_joints=N_JOINTS)
    assert err.value.row == 9 and err.value.column == "t"
    assert "time goes backwards" in err.value.message
    lines[-1] = "0.02,0,,0"
    with pytest.raises(InputError) as err:
        read_trajectory(csv_text(*lines), n_joints=N_JOINTS)
    assert (err.value.row, err.value.column, err.value.message) == (9, "q2", "empty cell")


def test_csv_with_many_rows_parses():
    n = 100_000
    t = np.arange(n) * 1e-3
    q = np.column_stack([np.sin(t * (j + 1)) for j in range(6)])
    data = csv_bytes({"t": t} | {f"q{j + 1}": q[:, j] for j in range(6)})
    traj = read_trajectory(data, n_joints=6)
    assert traj.n_samples == n
    np.testing.assert_array_equal(traj.q, q)
    np.testing.assert_allclose(traj.qd[:, 0], np.cos(t), atol=1e-9)
    # errors far into the file (beyond the first piece scanned) keep exact line numbers
    lines = data.split(b"\n")
    lines.insert(1000, b"")  # a blank line: the rows after it are one line further down
    spaced = b"\n".join(lines)
    last = lines[-2].split(b",")  # the last data row, on line n + 2 (the file ends with \n)
    lines[-2] = b",".join([last[0], b"abc", *last[2:]])
    for bad, expected, line in (
        (b"\n".join(lines), "'abc' is not a number", n + 2),
        (spaced + b"0,0,0,0,0,0,0\n", "time goes backwards", n + 3),
    ):
        with pytest.raises(InputError) as err:
            read_trajectory(bad, n_joints=6)
        assert expected in err.value.message and err.value.row == line


# ROS 2 JSON


def test_json_reordered_to_system_joint_order(tmp_path):
    doc = ros_doc(names=("wrist", "shoulder", "elbow"), velocities=True)
    path = tmp_path / "plan.json"
    path.write_bytes(json_bytes(doc))
    traj = read_trajectory(path, n_joints=3, joint_names=NAMES)
    assert traj.joint_names == NAMES
    file_q = np.array([p["positions"] for p in doc["points"]])
    np.testing.assert_array_equal(traj.q, file_q[:, [1, 2, 0]])
    np.testing.assert_array_equal(traj.qd[0], [0.2, 0.3, 0.1])
    np.testing.assert_allclose(traj.t, 0.1 * np.arange(5), rtol=0, atol=1e-15)
    assert traj.derived == ("qdd",) and traj.source == "plan.json"


def test_json_moveit_wrapper_bytes_and_other_names_keep_file_order():
    doc = {"joint_trajectory": ros_doc(n=12), "multi_dof_joint_trajectory": {"points": []}}
    traj = read_trajectory(b"  \n" + json_bytes(doc), n_joints=3, joint_names=NAMES)
    assert traj.joint_names == ("j1", "j2", "j3")
    np.testing.assert_allclose(traj.t[-1], 1.1)
    assert traj.derived == ("qd", "qdd")
    np.testing.assert_allclose(traj.qd, np.tile([1.0, 2.0, 3.0], (12, 1)), rtol=1e-9)


def test_json_empty_velocity_lists_mean_absent():
    doc = ros_doc()
    for point in doc["points"]:
        point["velocities"] = []
        point["accelerations"] = []
        point["effort"] = []
    traj = read_trajectory(json_bytes(doc), n_joints=3, fmt="json")
    assert traj.derived == ("qd", "qdd")


def test_json_error_is_located_in_the_file_joint_order():
    doc = ros_doc(names=("wrist", "shoulder", "elbow"))
    doc["points"][3]["positions"][0] = float("nan")  # file index 0 = system joint 3
    with pytest.raises(InputError) as err:
        read_trajectory(json_bytes(doc), n_joints=3, joint_names=NAMES)
    assert err.value.field == "points[3].positions[0]"
    assert "NaN" in err.value.message


# Malformed input: every case raises InputError naming the problem and its place


def json_with(keys: list, value, velocities: bool = False) -> bytes:
    """A good ROS 2 document with the item at ``keys`` set to ``value``."""
    doc = ros_doc(velocities=velocities)
    target = doc
    for key in keys[:-1]:
        target = target[key]
    target[keys[-1]] = value
    return json_bytes(doc)


MALFORMED = [
    # id, data, extra kwargs, substring of str(err), expected attributes
    ("empty file", b"", {}, "empty", {"row": None}),
    ("only comments", b"# nothing here\n\n", {}, "empty", {}),
    ("header only", csv_text(GOOD_HEADER), {}, "no data rows", {}),
    (
        "unknown column",
        csv_text("t,q1,q2,q3,foo", "0,0,0,0,0"),
        {},
        "unknown column 'foo'",
        {"row": 1, "column": "foo"},
    ),
    ("upper-case name", csv_text("T,q1,q2,q3", "0,0,0,0"), {}, "'t', in seconds", {"column": "T"}),
    (
        "duplicate column",
        csv_text("t,q1,q2,q3,q2", "0,0,0,0,0"),
        {},
        "duplicate column 'q2'",
        {"row": 1, "column": "q2"},
    ),
    ("missing q column", csv_text("t,q1,q3", "0,0,0"), {}, "missing column q2", {"row": 1}),
    (
        "too many joints",
        csv_text("t,q1,q2,q3,q4", "0,0,0,0,0"),
        {},
        "the system has 3 joints",
        {"column": "q4"},
    ),
    ("no time column", csv_text("q1,q2,q3", "0,0,0"), {}, "no time column", {"row": 1}),
    ("partial qd set", csv_text("t,q1,q2,q3,qd1,qd2", "0,0,0,0,0,0"), {}, "missing column qd3", {"row": 1}),
    ("partial qdd set", csv_text("t,q1,q2,q3,qdd3", "0,0,0,0,0"), {}, "missing columns qdd1, qdd2", {}),
    ("q1 and q1_deg", csv_text("t,q1,q2,q3,q1_deg", "0,0,0,0,0"), {}, "given twice", {"column": "q1_deg"}),
    ("header without name", csv_text("t,q1,q2,q3,", "0,0,0,0,"), {}, "has no name", {"row": 1}),
    (
        "non-numeric cell",
        with_line(4, "0.02,0.2,abc,-0.25"),
        {},
        "'abc' is not a number",
        {"row": 4, "column": "q2"},
    ),
    ("empty cell", with_line(5, "0.03,0.3,,-0.25"), {}, "empty cell", {"row": 5, "column": "q2"}),
    ("blank cell", with_line(5, "0.03,0.3,  ,-0.25"), {}, "empty cell", {"row": 5, "column": "q2"}),
    ("NaN cell", with_line(3, "0.01,0.1,0.5,nan"), {}, "NaN", {"row": 3, "column": "q3"}),
    ("inf cell", with_line(6, "0.04,inf,0.5,-0.25"), {}, "inf", {"row": 6, "column": "q1"}),
    ("-inf time", with_line(2, "-inf,0,0.5,-0.25"), {}, "-inf", {"row": 2, "column": "t"}),
    ("ragged row", with_line(5, "0.03,0.3,0.5"), {}, "3 fields, but the header has 4", {"row": 5}),
    ("trailing comma", with_line(3, "0.01,0.1,0.5,-0.25,"), {}, "trailing comma", {"row": 3}),
    ("comment after header", with_line(4, "# pause"), {}, "only allowed before the header", {"row": 4}),
    (
        "first bad line wins",
        csv_text(GOOD_HEADER, "0,0,0,0", "0.01,x,0,0", "0.02,0,0"),
        {},
        "'x' is not a number",
        {"row": 3, "column": "q1"},
    ),
    (
        "non-UTF-8 cell",
        with_line(4, "0.02,0.2,0.5,X").replace(b"X", b"-0.\xe9"),
        {},
        "UTF-8",
        {"row": 4, "column": "q3"},
    ),
    ("bare CR line ends", b"t,q1,q2,q3\r0,0,0,0\r0.1,0,0,0\r", {}, "LF or CRLF", {"row": 1}),
    ("quoted newline", with_line(3, '0.01,"0.1\n",0.5,-0.25'), {}, "line 3", {"row": 3}),
    ("non-UTF-8 header", b"t,q1,q2,q\xb3\n0,0,0,0\n", {}, "UTF-8", {"row": 1}),
    (
        "time goes backwards",
        with_line(5, "0.005,0.3,0.5,-0.25"),
        {},
        "t = 0.005 s follows t = 0.02 s",
        {"row": 5, "column": "t"},
    ),
    ("duplicate time", with_line(4, "0.01,0.2,0.5,-0.25"), {}, "duplicate time", {"row": 4, "column": "t"}),
    ("spacing too large", with_line(7, "2.5,0.5,0.5,-0.25"), {}, "sample spacing 2.46 s", {"row": 7}),
    ("spacing too small", with_line(3, "0.0000001,0.1,0.5,-0.25"), {}, "below the minimum", {"row": 3}),
    ("too few samples", csv_text(GOOD_HEADER, "0,0,0,0"), {}, "1 sample, at least 2 needed", {}),
    ("too few to derive", csv_text(GOOD_HEADER, "0,0,0,0", "0.1,0,0,0"), {}, "at least 3 are needed", {}),
    (
        "JSON syntax error",
        b'{"joint_names": ["a", "b", "c"],\n "points": [\n  {"positions": [1, 2,, 3]}]}',
        {},
        "invalid JSON",
        {"row": 3},
    ),
    ("JSON not an object", b"[1, 2]", {"fmt": "json"}, "expected a JSON object", {}),
    (
        "JSON wrong length",
        json_with(["points", 2, "positions"], [0.0, 0.0]),
        {},
        "2 values, expected 3",
        {"field": "points[2].positions"},
    ),
    (
        "JSON non-number",
        json_with(["points", 1, "positions", 2], "0.5"),
        {},
        "'0.5' is not a number",
        {"field": "points[1].positions[2]"},
    ),
    (
        "JSON nanosec range",
        json_with(["points", 1, "time_from_start", "nanosec"], 1_000_000_000),
        {},
        "outside [0, 1e9)",
        {"field": "points[1].time_from_start.nanosec"},
    ),
    (
        "JSON sec not int",
        json_with(["points", 1, "time_from_start", "sec"], 0.5),
        {},
        "sec must be an integer",
        {"field": "points[1].time_from_start.sec"},
    ),
    (
        "JSON ROS 1 time",
        json_with(["points", 0, "time_from_start"], {"secs": 0, "nsecs": 0}),
        {},
        "ROS 2 uses sec and nanosec",
        {"field": "points[0].time_from_start"},
    ),
    (
        "JSON joint count",
        json_with(["joint_names"], ["j1", "j2"]),
        {},
        "the system has 3 joints",
        {"field": "joint_names"},
    ),
    (
        "JSON duplicate name",
        json_with(["joint_names"], ["j1", "j2", "j1"]),
        {},
        "appears twice",
        {"field": "joint_names[2]"},
    ),
    (
        "JSON velocities in some points",
        json_with(["points", 3, "velocities"], [0.0, 0.0, 0.0]),
        {},
        "velocities given here but not in points[0]",
        {"field": "points[3].velocities"},
    ),
    (
        "JSON velocities missing later",
        json_with(["points", 2, "velocities"], [], velocities=True),
        {},
        "no velocities here",
        {"field": "points[2].velocities"},
    ),
    (
        "JSON time not increasing",
        json_with(["points", 3, "time_from_start", "nanosec"], 0),
        {},
        "time goes backwards",
        {"field": "points[3].time_from_start"},
    ),
    (
        "JSON wrapped field path",
        json_bytes(
            {
                "joint_trajectory": {
                    "joint_names": ["a", "b", "c"],
                    "points": [{"positions": [0, 0], "time_from_start": {"sec": 0, "nanosec": 0}}],
                }
            }
        ),
        {},
        "2 values",
        {"field": "joint_trajectory.points[0].positions"},
    ),
    ("JSON non-UTF-8", b'{"joint_names": ["\xff"]}', {"fmt": "json"}, "UTF-8", {"row": 1}),
    ("unknown suffix", None, {"path": "motion.txt"}, "cannot tell the format", {}),
    ("directory", None, {"path": "", "create": False, "fmt": "csv"}, "cannot read the file", {}),
    ("missing file", None, {"path": "missing/nothing.csv", "create": False}, "file not found", {}),
]


@pytest.mark.parametrize(
    ("data", "kwargs", "expected", "attrs"), [c[1:] for c in MALFORMED], ids=[c[0] for c in MALFORMED]
)
def test_malformed_input_is_located(tmp_path, scan_pieces, data, kwargs, expected, attrs):
    kwargs = dict(kwargs)
    src = data
    if "path" in kwargs:
        src = tmp_path / kwargs.pop("path")
        if kwargs.pop("create", True):
            src.write_bytes(csv_text(*good_csv_lines()))
    with pytest.raises(InputError) as err:
        read_trajectory(src, n_joints=N_JOINTS, **kwargs)
    assert expected in str(err.value)
    for name, value in attrs.items():
        assert getattr(err.value, name) == value, (name, err.value.to_dict())
    assert err.value.source


def test_unknown_column_lists_accepted_names():
    with pytest.raises(InputError) as err:
        read_trajectory(csv_text("t,q1,q2,q3,foo", "0,0,0,0,0"), n_joints=N_JOINTS)
    assert "accepted: t, q1..q3, qd1..qd3, qdd1..qdd3" in err.value.message
    assert "_deg" in err.value.message


def test_spacing_limits_are_configurable_and_hint_at_units():
    t = np.arange(10) * 5.0  # e.g. milliseconds mistaken for seconds
    with pytest.raises(InputError) as err:
        from_arrays(t, np.zeros((10, 1)))
    assert err.value.field == "t[1]" and "seconds" in err.value.hint
    traj = from_arrays(t, np.zeros((10, 1)), limits=SampleLimits(max_dt_s=10.0))
    assert traj.n_samples == 10


@pytest.mark.parametrize(
    ("args", "expected", "field"),
    [
        (([0, 1, 2], [[0], [1]]), "q has 2 rows but t has 3 samples", "q"),
        (([0, 1, 2], [0, 1, 2]), "expected (N, n)", "q"),
        (([0, 1, 2], [["a"], [1], [2]]), "not an array of numbers", "q"),
        (([0, 0.1, 0.2], [[0], [1], [2]], [[0, 0], [1, 1], [2, 2]]), "qd has shape (3, 2)", "qd"),
        (([0, 0.1, 0.2], [[0], [np.nan], [2]]), "NaN", "q[1, 0]"),
    ],
)
def test_from_arrays_errors(args, expected, field):
    with pytest.raises(InputError) as err:
        from_arrays(*args)
    assert expected in str(err.value) and err.value.field == field


def good_csv_mutations():
    base = csv_text(*good_csv_lines())
    return st.lists(
        st.tuples(st.integers(0, len(base) - 1), st.binary(min_size=0, max_size=3)), max_size=4
    ).map(lambda edits: _apply_edits(base, edits))


def _apply_edits(data: bytes, edits) -> bytes:
    for pos, replacement in edits:
        pos = min(pos, len(data))
        data = data[:pos] + replacement + data[pos + 1 :]
    return data


@settings(max_examples=300, deadline=None)
@given(st.one_of(st.binary(max_size=200), good_csv_mutations()))
def test_any_bytes_give_a_trajectory_or_an_input_error(data):
    for fmt in ("csv", "json"):
        try:
            traj = read_trajectory(data, n_joints=N_JOINTS, fmt=fmt)
        except InputError as err:
            assert err.message and err.source == "<bytes>"
        else:
            assert np.isfinite(traj.q).all() and (np.diff(traj.t) > 0).all()


def test_an_input_error_keeps_its_location_through_pickle():
    """The service parses uploads in processes of their own: the error that comes back must
    still name the file, row and column (and hint)."""
    import pickle

    bad = b"t,q1,q2,q3,q4,q5,q6\n0,0,0,0,0,0,0\n0.01,0,zz,0,0,0,0\n"
    with pytest.raises(InputError) as caught:
        read_trajectory(bad, n_joints=6, fmt="csv", source="bad.csv")
    err = pickle.loads(pickle.dumps(caught.value))
    assert type(err) is InputError and err.to_dict() == caught.value.to_dict()
    assert (err.source, err.row, err.column) == ("bad.csv", 3, "q2") and str(err) == str(caught.value)
