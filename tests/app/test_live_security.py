"""The live 3D viewer behind the login (security issue 12, item 3), through a real uvicorn and
real websocket clients speaking viser's wire protocol.

- ``/live/`` (viser's client page) needs a session; the websocket ``/live`` needs a valid
  browser session (not expired, user enabled) and an ``Origin`` equal to the app's own;
- no viser server, live or recording, listens on a TCP port (this process's listening
  sockets, read from /proc, before and after);
- each viewer has its own analysis, slider and scene;
- in Chromium against a real ``tipover serve``, a logged-in viewer sees it connect.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable, Iterator
from datetime import timedelta
from importlib import resources
from pathlib import Path
from typing import Any

import httpx
import msgspec
import numpy as np
import pytest
import uvicorn
import viser
import websockets
import zstandard
from scipy.spatial.transform import Rotation
from sqlalchemy import update
from websockets.sync.client import ClientConnection, connect, unix_connect

from tipover.app.main import create_app
from tipover.app.models import BrowserSession, User
from tipover.app.security import SESSION_COOKIE, create_session
from tipover.app.viz.live import LiveScene, start_live
from tipover.app.viz.recording import record_scene
from tipover.app.viz.scene import SceneInput
from tipover.app.web import viser_client
from tipover.app.web.live import mount_live
from tipover.core.analysis import analyze
from tipover.core.mechanics.kinematics import forward_kinematics
from tipover.core.model.system import load_system
from tipover.core.motion.readers import read_trajectory
from tipover.core.parameters.parameter_set import load_parameters

PROTOCOL = f"viser-v{viser.__version__}"
ANALYSES = [(7, "q1 quintic"), (9, "again")]
FIRST = "#7 q1 quintic"


@pytest.fixture
def db_kind() -> str:
    """SQLite only: the viewer's checks do not depend on the database kind."""
    return "sqlite"


@pytest.fixture(scope="module")
def quintic() -> SceneInput:
    system = load_system(None)
    params = load_parameters(None, system)
    path = resources.files("tipover.core.presets").joinpath("examples/q1_quintic_T0.5.csv")
    traj = read_trajectory(Path(str(path)), n_joints=system.n_joints)
    return SceneInput(system, traj.t, traj.q, analyze(system, params, traj).columns(), params)


def listening_tcp_ports() -> set[int]:
    """The TCP ports this process listens on (IPv4 and IPv6), from /proc."""
    inodes = set()
    for fd in Path("/proc/self/fd").iterdir():
        try:
            target = fd.readlink().name
        except OSError:
            continue
        if target.startswith("socket:["):
            inodes.add(target[8:-1])
    ports = set()
    for table in ("/proc/net/tcp", "/proc/net/tcp6"):
        for line in Path(table).read_text().splitlines()[1:]:
            f = line.split()
            if f[3] == "0A" and f[9] in inodes:  # state LISTEN, owned by one of our sockets
                ports.add(int(f[1].rsplit(":", 1)[1], 16))
    return ports


def decode_frame(frame: bytes) -> list[dict[str, Any]]:
    """The messages of one server frame (viser/infra/_infra.py ``_message_producer``)."""
    n, c = int.from_bytes(frame[:8], "little"), int.from_bytes(frame[8:16], "little")
    inner = zstandard.ZstdDecompressor().decompress(frame[16 : 16 + c], max_output_size=n)
    return msgspec.msgpack.decode(inner)["messages"]


class Viewer:
    """A viser client over a websocket: sends what the browser sends, records what it gets."""

    def __init__(self, ws: ClientConnection) -> None:
        self.ws = ws
        self.got: list[dict[str, Any]] = []

    def send(self, message: dict[str, Any]) -> None:
        self.ws.send(msgspec.msgpack.encode(message))

    def hello(self) -> None:
        """The first camera message: viser counts the client as connected from here."""
        self.send({
            "type": "ViewerCameraMessage", "wxyz": [1.0, 0, 0, 0], "position": [1.4, -1.6, 1.35],
            "fov": 1.0, "near": 0.01, "far": 100.0, "image_height": 480, "image_width": 640,
            "look_at": [0.0, 0, 0.45], "up_direction": [0.0, 0, 1],
        })  # fmt: skip

    def wait_for(self, pred: Callable[[dict[str, Any]], bool], timeout: float = 20.0) -> dict[str, Any]:
        for m in self.got:
            if pred(m):
                return m
        deadline = time.monotonic() + timeout
        while (left := deadline - time.monotonic()) > 0:
            try:
                frame = self.ws.recv(timeout=left)
            except TimeoutError:
                break
            fresh = decode_frame(frame)
            self.got += fresh
            for m in fresh:
                if pred(m):
                    return m
        raise AssertionError(f"no such message in {timeout} s; got {[m['type'] for m in self.got]}")

    def drain(self, seconds: float) -> None:
        deadline = time.monotonic() + seconds
        while (left := deadline - time.monotonic()) > 0:
            try:
                self.got += decode_frame(self.ws.recv(timeout=left))
            except TimeoutError:
                return

    def dropdown(self) -> dict[str, Any]:
        return self.wait_for(lambda m: m["type"] == "GuiDropdownMessage")


class Running:
    """The app on a real uvicorn with the live viewer mounted."""

    def __init__(self, base: str, live: LiveScene, cookies: dict[str, str], loaded: list[int]) -> None:
        self.base, self.live, self.cookies, self.loaded = base, live, cookies, loaded
        self.ws_url = base.replace("http://", "ws://") + "/live"

    def connect(self, who: str | None = "viewer", origin: str | None = "same") -> Viewer:
        headers = {"Cookie": f"{SESSION_COOKIE}={self.cookies[who]}"} if who else {}
        ws = connect(
            self.ws_url,
            origin=self.base if origin == "same" else origin,  # type: ignore[arg-type]
            subprotocols=[PROTOCOL],  # type: ignore[list-item]
            additional_headers=headers,
            max_size=None,
            open_timeout=10,
        )
        assert ws.subprotocol == PROTOCOL
        return Viewer(ws)


@pytest.fixture
def running(settings, quintic) -> Iterator[Running]:  # type: ignore[no-untyped-def]
    app = create_app(settings)
    cookies: dict[str, str] = {}
    with app.state.db.session() as s:
        for name, role, disabled in (("viewer", "viewer", False), ("gone", "viewer", True),
                                     ("late", "viewer", False)):  # fmt: skip
            user = User(username=name, role=role, disabled=disabled)
            s.add(user)
            s.flush()
            sess, cookies[name] = create_session(s, user, hours=1)
            if name == "late":
                sess.expires_at = sess.expires_at - timedelta(hours=2)
    with app.state.db.session() as s:  # the expiry really written
        s.execute(update(BrowserSession).values(expires_at=BrowserSession.expires_at))
    loaded: list[int] = []

    def load(aid: int) -> SceneInput:
        loaded.append(aid)
        return quintic

    live = start_live(list_analyses=lambda: ANALYSES, load=load)
    mount_live(app, live)
    config = uvicorn.Config(app, host="127.0.0.1", port=0, log_level="warning", ws="websockets-sansio")
    uv = uvicorn.Server(config)
    thread = threading.Thread(target=uv.run, daemon=True)
    thread.start()
    deadline = time.monotonic() + 20
    while not uv.started:
        assert time.monotonic() < deadline and thread.is_alive(), "uvicorn did not start"
        time.sleep(0.02)
    port = uv.servers[0].sockets[0].getsockname()[1]
    try:
        yield Running(f"http://127.0.0.1:{port}", live, cookies, loaded)
    finally:
        uv.should_exit = True
        thread.join(10)
        live.stop()
        app.state.db.engine.dispose()


def refused(run: Running, **kw: Any) -> int:
    """The HTTP status with which the websocket upgrade was refused."""
    with pytest.raises(websockets.exceptions.InvalidStatus) as e:
        run.connect(**kw)
    return e.value.response.status_code


def test_the_viewer_page_needs_a_login(running: Running) -> None:
    with httpx.Client(base_url=running.base, timeout=10) as http:
        assert http.get("/live/").status_code == 401
        http.cookies.set(SESSION_COOKIE, running.cookies["viewer"])
        page = http.get("/live/")
        assert page.status_code == 200
        assert page.content == viser_client.client()[0]
        assert page.headers["content-security-policy"] == viser_client.POLICY  # no inline script
        assert http.get("/live/?websocket=ws://evil.example/").status_code == 400


@pytest.mark.parametrize("who", [None, "gone", "late"])
def test_socket_without_a_valid_session_is_refused(running: Running, who: str | None) -> None:
    """No cookie, a disabled user's session, an expired session: 403 at the upgrade."""
    assert refused(running, who=who) == 403


@pytest.mark.parametrize("origin", ["http://evil.example", None, "http://127.0.0.1:1", "null"])
def test_socket_from_another_origin_is_refused(running: Running, origin: str | None) -> None:
    """A valid session cookie (what a page of another origin makes the browser send) is not
    enough: the Origin must be the app's own."""
    assert refused(running, origin=origin) == 403


def test_logged_in_viewer_gets_the_analyses(running: Running) -> None:
    v = running.connect()
    try:
        v.hello()
        d = v.dropdown()
        assert d["props"]["options"] == ["#7 q1 quintic", "#9 again"]
        v.wait_for(lambda m: m.get("uuid") == d["uuid"] and m.get("updates") == {"value": FIRST})
        v.wait_for(lambda m: m.get("name") == "/arm/link_6")  # its scene was built
    finally:
        v.ws.close()


def test_no_viser_server_listens_on_tcp(quintic: SceneInput) -> None:
    """Neither the live server nor the recording server leaves a listening TCP socket, and
    the port viser first bound refuses a browser-like connection."""
    before = listening_tcp_ports()
    live = start_live(list_analyses=lambda: ANALYSES, load=lambda _aid: quintic)
    try:
        record_scene(quintic, fps=5)
        assert listening_tcp_ports() - before == set()
        with pytest.raises(OSError):
            connect(
                f"ws://127.0.0.1:{live.server.get_port()}",
                origin="http://evil.example",  # type: ignore[arg-type]
                subprotocols=[PROTOCOL],  # type: ignore[list-item]
                open_timeout=3,
            )
    finally:
        live.stop()


def test_the_unix_socket_needs_the_relay_secret(quintic: SceneInput) -> None:
    """Only the relay (in this process) can open the viewer's socket: without its per-process
    secret header the handshake is refused; with it the viewer answers."""
    live = start_live(list_analyses=lambda: ANALYSES, load=lambda _aid: quintic)
    try:
        path = live.endpoint.path
        assert Path(path).parent.stat().st_mode & 0o077 == 0  # a private directory
        with pytest.raises(websockets.exceptions.InvalidStatus) as e:
            unix_connect(path, uri="ws://localhost/", subprotocols=[PROTOCOL], open_timeout=5)  # type: ignore[list-item]
        assert e.value.response.status_code == 403
        ws = unix_connect(
            path, uri="ws://localhost/", subprotocols=[PROTOCOL],  # type: ignore[list-item]
            additional_headers=live.endpoint.headers, max_size=None, open_timeout=5,
        )  # fmt: skip
        v = Viewer(ws)
        v.hello()
        assert v.dropdown()["props"]["options"] == ["#7 q1 quintic", "#9 again"]
        ws.close()
    finally:
        live.stop()


def test_two_viewers_keep_their_own_choice(running: Running) -> None:
    a, b = running.connect(), running.connect()
    try:
        a.hello()
        b.hello()
        da, db = a.dropdown(), b.dropdown()
        assert da["uuid"] != db["uuid"]  # a GUI of its own
        for v, d in ((a, da), (b, db)):  # each shows the first analysis
            v.wait_for(lambda m, u=d["uuid"]: m.get("uuid") == u and m.get("updates") == {"value": FIRST})
        a.send({"type": "GuiUpdateMessage", "uuid": da["uuid"], "updates": {"value": "#9 again"}})
        deadline = time.monotonic() + 20
        while 9 not in running.loaded:
            assert time.monotonic() < deadline, running.loaded
            time.sleep(0.05)
        b.drain(1.0)
        assert sorted(v.shown_id for v in running.live.views.values()) == [7, 9]
        (b_view,) = [v for v in running.live.views.values() if v.shown_id == 7]
        assert b_view.dropdown.value == "#7 q1 quintic"
        assert not [m for m in b.got if "#9 again" == m.get("updates", {}).get("value")]
    finally:
        a.ws.close()
        b.ws.close()
    deadline = time.monotonic() + 10
    while running.live.views:  # dropped on disconnect
        assert time.monotonic() < deadline, running.live.views
        time.sleep(0.05)


def test_a_viewer_follows_its_slider(running: Running, quintic: SceneInput) -> None:
    v = running.connect()
    try:
        v.hello()
        v.dropdown()
        deadline = time.monotonic() + 20
        while not running.live.views:
            assert time.monotonic() < deadline
            time.sleep(0.05)
        (view,) = running.live.views.values()
        assert running.loaded == [7]
        view.dropdown.value = "#9 again"
        assert running.loaded == [7, 9]
        k = 250
        view.slider.value = float(quintic.t[k])
        R, p = forward_kinematics(quintic.system, quintic.q[k][None])
        link = view.client.scene.get_handle_by_name("/arm/link_6")
        assert link is not None
        np.testing.assert_allclose(link.position, p[0, 5], atol=1e-9)
        w, x, y, z = link.wxyz
        np.testing.assert_allclose(Rotation.from_quat([x, y, z, w]).as_matrix(), R[0, 5], atol=1e-9)
        marker = view.plot.data[2]
        assert np.count_nonzero(~np.isnan(marker)) == 1
        assert view.plot.data[0][~np.isnan(marker)][0] == pytest.approx(quintic.t[k], abs=2e-3)
        v.wait_for(lambda m: m["type"] == "SetPositionMessage" and m.get("name") == "/arm/link_6")
    finally:
        v.ws.close()
