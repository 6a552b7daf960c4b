"""Systems from robot description packages (URDF + meshes in a .zip / .tar.gz): stored once as a
blob, analysed end to end by a real worker; hostile packages refused with a 422 naming the
member or URDF element, and nothing stored."""

from __future__ import annotations

import hashlib
import io
import tarfile
import zipfile

import numpy as np
import pytest
from sqlalchemy import func, select

from tests.core.urdf_cases import SHARE
from tests.core.urdf_cases import TIAGO_CONTACTS as URDF_TIAGO_CONTACTS
from tipover.app.models import Blob, System, SystemRevision

from .conftest import run_worker

API = "/api/v1"
ERD = "example-robot-data"
TIAGO_CONTACTS = ",".join(URDF_TIAGO_CONTACTS)


@pytest.fixture(scope="module")
def tiago_package() -> bytes:
    """tiago_description as a user packs it: package:// paths resolve inside the archive."""
    root = SHARE / ERD / "robots" / "tiago_description"
    buf = io.BytesIO()
    with tarfile.open(fileobj=buf, mode="w:gz") as tar:
        tar.add(root, arcname=f"{ERD}/robots/tiago_description")
    return buf.getvalue()


def _counts(service) -> tuple[int, int, int]:  # type: ignore[no-untyped-def]
    with service.db.session() as s:
        return tuple(s.scalar(select(func.count()).select_from(t)) for t in (System, SystemRevision, Blob))  # type: ignore[return-value]


def _post(service, data: bytes, role: str = "admin", name: str = "tiago.tar.gz", **fields):  # type: ignore[no-untyped-def]
    form = {"contacts": TIAGO_CONTACTS, "urdf": f"{ERD}/robots/tiago_description/robots/tiago_no_hand.urdf"}
    form |= {k: v for k, v in fields.items() if v is not None}
    form = {k: v for k, v in form.items() if v != ""}
    return service.client.post(
        f"{API}/systems/package",
        files={"file": (name, data, "application/gzip")},
        data=form,
        headers=service.as_(role),
    )


def test_a_tiago_package_becomes_a_system_and_its_analysis_runs(service, tiago_package):  # type: ignore[no-untyped-def]
    before = _counts(service)
    r = _post(service, tiago_package, comment="from tiago_description")
    assert r.status_code == 201, r.text
    latest = r.json()["latest"]
    assert latest["package_key"] == hashlib.sha256(tiago_package).hexdigest()
    doc = latest["document"]
    bodies = doc["arm"]["tree"]["bodies"]
    joints = [b["joint"] for b in bodies if not b.get("mimic")]
    assert joints[0] == "torso_lift_joint" and {f"arm_{i}_joint" for i in range(1, 8)} <= set(joints)
    assert doc["source"]["urdf"].endswith("tiago_no_hand.urdf")
    assert not any(d.startswith("/") for d in doc["source"]["package_dirs"])  # no server paths leak
    assert _counts(service)[0] == before[0] + 1

    # a trajectory with the URDF's joint names as columns, analysed by the real worker
    t = np.linspace(0.0, 1.0, 201)
    cols = {"t": t} | {j: 0.2 + 0.1 * np.sin(2 * np.pi * (k + 1) * t / 3) for k, j in enumerate(joints)}
    csv = (
        ",".join(cols) + "\n" + "\n".join(",".join(f"{cols[c][i]:.9g}" for c in cols) for i in range(len(t)))
    )
    ed = service.as_("editor")
    sid = r.json()["id"]
    up = service.client.post(
        f"{API}/trajectories?system_id={sid}",
        files={"file": ("tiago.csv", csv.encode(), "text/csv")},
        headers=ed,
    )
    assert up.status_code == 201, up.text
    # the system got its URDF's inertials as its parameter set: an analysis needs nothing else
    sets = service.client.get(f"{API}/parameter-sets?system_id={sid}", headers=ed).json()["items"]
    assert [x["name"] for x in sets] == ["tiago URDF inertials (system revision 1)"]
    a = service.client.post(
        f"{API}/analyses",
        json={"trajectory_id": up.json()["id"], "system_id": sid},
        headers=ed,
    )
    assert a.status_code == 202, a.text
    assert run_worker(service, jobs=1) == 1
    done = service.client.get(f"{API}/analyses/{a.json()['id']}", headers=ed).json()
    assert done["status"] == "done", done
    assert done["summary"]["wrench_frame"] == "base_footprint"
    assert done["summary"]["samples"] == 201


def _tar(members: dict[str, bytes], link: tuple[str, str] | None = None) -> bytes:
    buf = io.BytesIO()
    with tarfile.open(fileobj=buf, mode="w:gz") as tar:
        for name, data in members.items():
            info = tarfile.TarInfo(name)
            info.size = len(data)
            tar.addfile(info, io.BytesIO(data))
        if link:
            info = tarfile.TarInfo(link[0])
            info.type, info.linkname = tarfile.SYMTYPE, link[1]
            tar.addfile(info)
    return buf.getvalue()


def _zip(members: dict[str, bytes]) -> bytes:
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", zipfile.ZIP_DEFLATED) as z:
        for name, data in members.items():
            z.writestr(name, data)
    return buf.getvalue()


def _corrupt_zip() -> bytes:
    """A zip whose deflated member is damaged after its header (zlib or CRC error on reading)."""
    data = bytearray(_zip({"r.urdf": URDF * 50}))
    start = data.index(b"r.urdf") + len(b"r.urdf")
    for k in range(start + 10, start + 40):
        data[k] ^= 0x5A
    return bytes(data)


URDF = b"""<robot name="r"><link name="base"><inertial><mass value="1"/>
<inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial></link></robot>"""


@pytest.mark.parametrize(
    ("package", "fields", "expected"),
    [
        (_tar({"../evil.urdf": URDF}), {"urdf": ""}, "outside the package"),
        (_tar({"/etc/evil.urdf": URDF}), {"urdf": ""}, "outside the package"),
        (_zip({"a/../../evil.urdf": URDF}), {"urdf": ""}, "outside the package"),
        (_tar({"r.urdf": URDF}, link=("meshes", "/etc")), {"urdf": ""}, "link or a device"),
        (b"this is not an archive at all", {"urdf": ""}, "not a readable"),
        (_tar({"readme.txt": b"hi"}), {"urdf": ""}, "no .urdf"),
        (_tar({"a.urdf": URDF, "b.urdf": URDF}), {"urdf": ""}, "2 URDFs"),
        (_tar({"r.urdf": URDF}), {"urdf": "other.urdf"}, "no file 'other.urdf'"),
        (
            _tar({"r.urdf": b"<robot name='r'><link name='base'/>"}),
            {"urdf": "", "contacts": "base"},
            "r.urdf",
        ),
        (_tar({"r.urdf": URDF}), {"urdf": "", "contacts": "nope"}, "nope"),
        (_tar({"r.urdf": URDF}), {"urdf": "", "hold": "nonsense"}, "JOINT=VALUE"),
        (_tar({"a": b"x", "a/r.urdf": URDF}), {"urdf": ""}, "'a/r.urdf' clashes"),  # a file as a folder
        (_tar({"r.urdf": URDF, "./r.urdf": URDF}), {"urdf": ""}, "'./r.urdf' clashes"),
    ],
)
def test_hostile_or_broken_packages_are_refused_and_nothing_is_stored(service, package, fields, expected):  # type: ignore[no-untyped-def]
    before = _counts(service)
    r = _post(service, package, **fields)
    assert r.status_code == 422, r.text
    assert expected in r.text
    assert "/tmp" not in r.text and "tipover-package" not in r.text, r.text  # no server paths
    assert _counts(service) == before


def test_a_damaged_archive_is_a_422_not_a_500(service):  # type: ignore[no-untyped-def]
    before = _counts(service)
    r = _post(service, _corrupt_zip(), urdf="")
    assert r.status_code == 422 and "not a readable" in r.text, r.text
    assert _counts(service) == before


def test_an_option_error_names_its_form_field_and_no_server_path(service, tiago_package):  # type: ignore[no-untyped-def]
    r = _post(service, tiago_package, contacts="wheel_right_link,nope")
    assert r.status_code == 422
    errors = r.json()["errors"]
    assert [e["field"] for e in errors] == ["contacts"] and "'nope'" in r.json()["detail"]
    arm = (
        b'<link name="arm"><inertial><mass value="2"/>'
        b'<inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial></link>'
        b'<joint name="j1" type="revolute"><parent link="base"/><child link="arm"/>'
        b'<axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint>'
    )
    wheel = (
        b'<link name="w"><collision><geometry><mesh filename="m/w.stl"/></geometry></collision></link>'
        b'<joint name="jw" type="fixed"><parent link="base"/><child link="w"/></joint>'
    )
    missing = _tar({"r.urdf": URDF.replace(b"</robot>", arm + wheel + b"</robot>")})
    r = _post(service, missing, urdf="", contacts="w")
    assert r.status_code == 422 and "w.stl" in r.text, r.text
    assert "/tmp" not in r.text and "tipover-package" not in r.text, r.text


def test_a_package_that_unpacks_too_large_stops_at_the_limit(service, monkeypatch):  # type: ignore[no-untyped-def]
    from tipover.app.systems import package

    monkeypatch.setattr(package, "MAX_BYTES", 1000)
    before = _counts(service)
    bomb = _zip({"r.urdf": URDF, "meshes/big.stl": b"\0" * 50_000})  # 50 kB of zeros deflate to ~100 B
    assert len(bomb) < 1000
    r = _post(service, bomb, urdf="")
    assert r.status_code == 422 and "unpacks to more than" in r.text
    assert _counts(service) == before


@pytest.mark.parametrize(("role", "status"), [(None, 401), ("editor", 403), ("operator", 403)])
def test_only_an_admin_adds_a_package_and_the_body_is_not_read_before(service, role, status):  # type: ignore[no-untyped-def]
    headers = {} if role is None else service.as_(role)
    r = service.client.post(
        f"{API}/systems/package", files={"file": ("x.zip", b"PK\x03\x04", "application/zip")}, headers=headers
    )
    assert r.status_code == status


def test_the_scene_of_a_package_system_carries_its_meshes_posed_by_the_analysis(service, tiago_package):  # type: ignore[no-untyped-def]
    """The recorded scene has the URDF's links under /robot with their meshes, and the frame
    poses the links at the analysed joint values (yourdfpy's FK against ours)."""
    from tipover.app.models import Analysis
    from tipover.app.viz.robot_meshes import RobotMeshes
    from tipover.app.viz.stored import record, scene_input
    from tipover.core.mechanics.kinematics import forward_kinematics

    r = _post(service, tiago_package)
    assert r.status_code == 201, r.text
    sid = r.json()["id"]
    joints = [b["joint"] for b in r.json()["latest"]["document"]["arm"]["tree"]["bodies"]]
    t = np.linspace(0.0, 0.5, 51)
    cols = {"t": t} | {j: 0.1 + 0.05 * np.sin(4 * t + k) for k, j in enumerate(joints)}
    csv = (
        ",".join(cols) + "\n" + "\n".join(",".join(f"{cols[c][i]:.9g}" for c in cols) for i in range(len(t)))
    )
    ed = service.as_("editor")
    up = service.client.post(
        f"{API}/trajectories?system_id={sid}", files={"file": ("t.csv", csv.encode(), "text/csv")}, headers=ed
    )
    a = service.client.post(
        f"{API}/analyses", json={"trajectory_id": up.json()["id"], "system_id": sid}, headers=ed
    )
    assert run_worker(service, jobs=1) == 1
    with service.db.session() as s:
        inp = scene_input(s, s.get(Analysis, a.json()["id"]))
    meshes = inp.meshes
    assert isinstance(meshes, RobotMeshes)
    # yourdfpy's pose of the arm's last link at sample 10 equals our body pose (base link frame)
    k = 10
    meshes.urdf.update_cfg(meshes.cfg_of(inp.system, inp.q[k]))
    T_root_link = meshes.urdf.get_transform("arm_7_link", meshes.urdf.base_link)
    T_b_link = meshes.T_b_root() @ T_root_link
    R, p = forward_kinematics(inp.system, inp.q[k][None])
    i = inp.system.tree.body_index("arm_7_link")
    np.testing.assert_allclose(T_b_link[:3, :3], R[0, i], atol=1e-9)
    np.testing.assert_allclose(T_b_link[:3, 3], p[0, i], atol=1e-9)
    blob = record(service.db, a.json()["id"])
    assert blob is not None
    from .test_viz import decode, replay

    nodes = replay(decode(blob), until=1e9)
    drawn = {n: v for n, v in nodes.items() if n.startswith("/robot/") and v["type"] != "FrameMessage"}
    carried = {n for n, v in drawn.items() if v["type"] == "GlbMessage"}  # in their own materials
    platform = {n for n, v in drawn.items() if v["type"] == "MeshMessage"}  # see-through
    assert len(carried) >= 10 and len(platform) >= 10, sorted(drawn)  # TIAGo's 33 visual meshes
    assert all(n.split("/")[-2] in inp.system.tree.link_bodies for n in carried)
    assert not any(n.split("/")[-2] in inp.system.tree.link_bodies for n in platform)
    assert all(0 < drawn[n]["props"]["opacity"] < 1 for n in platform)
    assert "/polygon/e6" in nodes and "/polygon/e7" not in nodes  # the 6-point polygon
    assert not any(n.startswith("/arm/link_1/bone") for n in nodes)  # meshes, not the skeleton


def _form_fields(extra: list[str]) -> dict[str, str]:
    """``tipover system from-urdf`` options as the package form's fields."""
    from tests.core.test_urdf_import_errors import CONTACTS

    fields = {"urdf": "", "contacts": CONTACTS}
    holds = []
    for option, value in zip(extra[::2], extra[1::2], strict=True):
        if option == "--hold":
            holds.append(value)
        elif option != "--package-dir":  # a package resolves package:// inside itself
            fields[option.removeprefix("--").replace("-", "_")] = value
    if holds:
        fields["hold"] = ",".join(holds)
    return fields


def _malformed() -> list:  # type: ignore[type-arg]
    from tests.core.test_urdf_import_errors import MALFORMED

    return [pytest.param(text, extra, needle, id=name) for name, text, extra, needle in MALFORMED]


@pytest.mark.parametrize("db_kind", ["sqlite"], indirect=True)
@pytest.mark.parametrize(("text", "extra", "needle"), _malformed())
def test_every_malformed_urdf_is_a_422_naming_the_element_and_nothing_is_stored(service, text, extra, needle):  # type: ignore[no-untyped-def]
    """The CLI's malformed-URDF cases (tests/core/test_urdf_import_errors.py) through the API."""
    before = _counts(service)
    package = _tar({"robot.urdf": text if isinstance(text, bytes) else text.encode()})
    r = _post(service, package, **_form_fields(extra))
    assert r.status_code == 422, r.text
    assert (needle if needle != "JOINT=VALUE" else "hold.j1: expected a number") in r.text, r.text
    assert _counts(service) == before
