"""``system_to_urdf`` / ``tipover system to-urdf``: the Roberta as a URDF, read back by our
importer and by Pinocchio, against the MDH chain of SPEC §1 (``tipover.core.frames``)."""

from __future__ import annotations

import json

import numpy as np
import pinocchio as pin
import pytest

from tipover.core.cli.main import main
from tipover.core.errors import InputError
from tipover.core.frames import homogeneous, mdh_transform
from tipover.core.model.system import load_system
from tipover.core.model.urdf import system_from_urdf
from tipover.core.model.urdf_export import system_to_urdf
from tipover.core.presets.reference_model import standard_parameters

from .urdf_cases import SHARE, TIAGO, TIAGO_CONTACTS, pinocchio_q, tree_link_poses

CONTACTS = [f"contact_{i}" for i in range(1, 7)]


def mdh_chain(system, q: np.ndarray) -> list[np.ndarray]:
    """Pose of S_1..S_n and S_e in S_b: the mount, then RotX(alpha) TransX(d) RotZ(q + theta0) TransZ(r)."""
    T = homogeneous(system.R_b_0, system.p_b_0)
    out = []
    for (alpha, d, theta0, r), qi in zip(system.dh, q, strict=True):
        T = T @ mdh_transform(alpha, d, qi + theta0, r)
        out.append(T)
    return [*out, T @ mdh_transform(*system.flange)]


@pytest.fixture(scope="module")
def roberta_urdf() -> str:
    return system_to_urdf(load_system())


def test_round_trip_gives_the_mdh_poses_and_the_polygon(roberta_urdf):
    roberta = load_system()
    back = load_system(system_from_urdf(roberta_urdf.encode(), contacts=CONTACTS, tool="flange"))
    assert back.tree.base_link == "base_link" and back.tree.coordinate_names == roberta.joint_names
    assert back.tree.body_names == tuple(f"link{i}" for i in range(1, 7))
    rng = np.random.default_rng(2)
    for _ in range(20):
        q = rng.uniform(-np.pi, np.pi, 6)
        ours = tree_link_poses(back, q)
        expected = mdh_chain(roberta, q)
        for i in range(6):
            np.testing.assert_allclose(ours[f"link{i + 1}"], expected[i], atol=1e-12)
        np.testing.assert_allclose(ours["flange"], expected[6], atol=1e-12)
    np.testing.assert_allclose(back.polygon_b, roberta.polygon_b, atol=1e-12)
    assert back.tree.body_names[back.tree.tool_body] == "link6"
    np.testing.assert_allclose(
        homogeneous(back.tree.R_tool, back.tree.p_tool), mdh_transform(*roberta.flange), atol=1e-15
    )


def test_round_trip_gives_the_reference_standard_parameters(roberta_urdf):
    """Inertials written about the COM and read back about the link frame origins: the
    reference set (core/presets/reference_model.py) again."""
    doc = system_from_urdf(roberta_urdf.encode(), contacts=CONTACTS)
    np.testing.assert_allclose(doc["parameters"]["links"], standard_parameters(), atol=1e-12)
    body = doc["platform"]["bodies"][0]
    assert body["mass"] == pytest.approx(60.0 + 20.58)  # the platform and the cabinet
    assert body["com"][2] == pytest.approx((60.0 * -0.553 + 20.58 * -0.18) / 80.58)


def test_pinocchio_reads_the_urdf_and_its_flange_follows_the_mdh_chain(roberta_urdf):
    roberta = load_system()
    model = pin.buildModelFromXML(roberta_urdf)
    data = model.createData()
    flange, base = model.getFrameId("flange"), model.getFrameId("base_link")
    rng = np.random.default_rng(5)
    for _ in range(20):
        q = rng.uniform(-np.pi, np.pi, 6)
        pin.framesForwardKinematics(
            model, data, pinocchio_q(model, dict(zip(roberta.joint_names, q, strict=True)))
        )
        T = np.linalg.inv(data.oMf[base].homogeneous) @ data.oMf[flange].homogeneous
        np.testing.assert_allclose(T, mdh_chain(roberta, q)[-1], atol=1e-12)
    for i in range(1, 7):
        Y = model.inertias[model.getJointId(f"joint{i}")]
        row = standard_parameters()[i - 1]
        assert Y.mass == pytest.approx(row[9]) and np.allclose(Y.mass * Y.lever, row[6:9], atol=1e-12)


def test_to_urdf_cli_stdout_out_and_params(tmp_path, capsys):
    system = tmp_path / "roberta.json"
    system.write_text(_builtin().read_text())
    assert main(["system", "to-urdf", str(system)]) == 0
    out = capsys.readouterr().out
    assert out.startswith("<?xml") and "<robot" in out and 'name="joint6"' in out
    params = tmp_path / "p.json"
    rows = standard_parameters()
    rows[:, 9] *= 2.0  # another (unphysical but valid) set: the masses double
    rows[:, :9] *= 2.0
    params.write_text(json.dumps({"format": "standard", "links": rows.tolist()}))
    urdf = tmp_path / "r.urdf"
    assert main(["system", "to-urdf", str(system), "--params", str(params), "--out", str(urdf)]) == 0
    doc = system_from_urdf(urdf, contacts=CONTACTS)
    np.testing.assert_allclose(doc["parameters"]["links"], rows, atol=1e-12)
    assert main(["system", "to-urdf", str(system), "--out", str(tmp_path / "r.txt")]) == 2
    assert "--out" in capsys.readouterr().err and not (tmp_path / "r.txt").exists()


def test_tree_systems_are_not_exported():
    doc = system_from_urdf(TIAGO, contacts=TIAGO_CONTACTS, package_dirs=[SHARE])
    with pytest.raises(InputError, match="kinematic tree"):
        system_to_urdf(doc)


def _builtin():
    from importlib import resources

    return resources.files("tipover.core.presets").joinpath("roberta_p80_on_lynx.json")
