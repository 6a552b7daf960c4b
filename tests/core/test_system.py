"""System files: the built-in default, polygon ordering, and clear rejections."""

from __future__ import annotations

import copy

import numpy as np
import pytest

from tipover.core.errors import InputError
from tipover.core.mechanics.kinematics import forward_kinematics
from tipover.core.model.system import load_system


def test_builtin_roberta_geometry(roberta):
    """SPEC §1: at q = 0 the flange is at (-0.738, 0, -0.565) m in S_0; q = (0, pi/2, pi/2,
    0, 0, 0) stretches the arm forward with 1.118 m reach; gravity in S_0 is +z."""
    _, p = forward_kinematics(roberta, np.zeros((1, 6)))
    np.testing.assert_allclose(p[0, -1], [-0.738, 0.0, -0.565], atol=1e-12)
    _, p = forward_kinematics(roberta, np.array([[0, np.pi / 2, np.pi / 2, 0, 0, 0]]))
    assert p[0, -1, 0] == pytest.approx(1.118)
    np.testing.assert_allclose(roberta.g_0, [0, 0, 9.81])
    assert roberta.n_edges == 6 and roberta.lower_mass == pytest.approx(80.58)
    assert any("assumed" in a for a in roberta.assumptions)


def spec_dict(roberta):
    return copy.deepcopy(roberta.spec.model_dump(mode="json"))


def test_counter_clockwise_polygon_is_reordered_with_its_inertias(roberta):
    d = spec_dict(roberta)
    pts, inertia = d["platform"]["support_polygon"], d["platform"]["edge_inertia"]
    d["platform"]["support_polygon"] = [pts[0], *pts[:0:-1]]
    d["platform"]["edge_inertia"] = inertia[::-1]
    s = load_system(d)
    np.testing.assert_array_equal(s.polygon_b, roberta.polygon_b)
    np.testing.assert_array_equal(s.edge_inertia, roberta.edge_inertia)


def mutate(roberta, path, value):
    d = spec_dict(roberta)
    obj = d
    for k in path[:-1]:
        obj = obj[k]
    if value is DELETE:
        del obj[path[-1]]
    else:
        obj[path[-1]] = value
    return d


DELETE = object()
P = [[-0.2, -0.15, -0.7], [-0.2, 0.15, -0.7], [0.2, 0.15, -0.7], [0.2, -0.15, -0.7]]


@pytest.mark.parametrize(
    ("path", "value", "needle"),
    [
        (("platform", "support_polygon"), [P[0], P[2], P[1], P[3]], "not convex"),
        (("platform", "support_polygon"), [P[0], P[1], [0.0, 0.15, -0.7], P[2], P[3]], "straight line"),
        (("platform", "support_polygon"), [P[0], P[0], P[2]], "coincide"),
        (("platform", "support_polygon"), [[0, 0, -0.7], [1, 0, -0.7], [2, 0, -0.7]], "degenerate"),
        (("platform", "support_polygon"), [P[0], P[1], P[2], [0.2, -0.15, -0.5]], "horizontal plane"),
        (("platform", "support_polygon"), [P[0], P[1]], "at least 3"),
        (("platform", "edge_inertia"), [1.0] * 5, "edge_inertia has 5 values"),
        (("platform", "edge_inertia"), [1.0] * 5 + [-2.0], "greater than 0"),
        (("mount", "R_b_0"), [[1, 0, 0], [0, 1, 0], [0, 0, -1]], "rotation matrix"),
        (("gravity",), -9.81, "greater than 0"),
        (("arm", "dh"), [], "at least 1"),
        (("arm", "dh"), [[0, 0, 0]], "arm.dh[0][3]: Field required"),
        (("arm", "joint_names"), ["a", "a", "b", "c", "d", "e"], "unique"),
        (("arm", "bogus"), 1, "Extra inputs are not permitted"),
        (("name",), DELETE, "Field required"),
    ],
)
def test_bad_system_files(roberta, path, value, needle):
    d = mutate(roberta, path, value)
    if path[-1] == "support_polygon":
        d["platform"]["edge_inertia"] = [1.0] * len(value)
    with pytest.raises(InputError) as e:
        load_system(d)
    assert needle in str(e.value)
    assert e.value.field
