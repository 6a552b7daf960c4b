"""The live 3D scene: viser with, for each viewer, its own analysis dropdown, time slider,
play/pause, and the alpha_hat(t) timeline with a marker at the slider's time.

Independent of the database: the caller passes ``list_analyses() -> [(id, label), ...]`` and
``load(id) -> SceneInput``.  The viser server listens on no TCP port: it is reachable only
through its private Unix socket (:mod:`app.viz.relay`), which the app's ``/live`` websocket
relays to behind the login (app/web/live.py).  Every connected client gets a
:class:`ClientView` of its own, built with ``client.gui`` / ``client.scene`` when it connects
and dropped when it leaves: one viewer's choice never reaches another.  The share button
(viser's public tunnel) is hidden, and its requests are not handled.
"""

from __future__ import annotations

import itertools
import logging
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
import viser
from viser import _messages

from tipover.app.viz.relay import UnixEndpoint, open_unix, sealed_server
from tipover.app.viz.scene import SceneHandles, SceneInput, build_static, update_frame

log = logging.getLogger(__name__)

PLOT_BUCKETS = 1000
"""The timeline plot shows the min and the max of alpha_hat in each of this many buckets."""
SLIDER_STEPS = 10_000
"""Most positions of the time slider (fewer for short analyses: one per sample)."""
PLAY_FPS = 30.0
NO_ANALYSES = "(no analyses)"


def decimate_minmax(t: np.ndarray, y: np.ndarray, buckets: int) -> tuple[np.ndarray, np.ndarray]:
    """At most ``2 buckets`` points of (t, y) (N,) keeping each bucket's min and max, in time
    order, so no extreme is hidden; the input itself when it is short enough."""
    if len(t) <= 2 * buckets:
        return np.asarray(t, dtype=float), np.asarray(y, dtype=float)
    edges = np.linspace(0, len(t), buckets + 1).astype(np.int64)
    idx = []
    for a, b in itertools.pairwise(edges):
        i, j = a + int(np.argmin(y[a:b])), a + int(np.argmax(y[a:b]))
        idx += sorted({i, j})
    k = np.array(idx)
    return np.asarray(t, dtype=float)[k], np.asarray(y, dtype=float)[k]


def plot_scales(t: np.ndarray, alpha_hat: np.ndarray) -> dict[str, dict[str, object]]:
    """uPlot scales of the alpha_hat(t) plot, both fixed: x the motion's time span (s), y the
    range of alpha_hat with 5 % padding.  Without a fixed x range viser's uPlot kept the
    range of the placeholder data it was created with (all-zero x: uPlot widens a zero span
    to 0..100), so the first analysis showed 0..100 s for a 1 s motion."""
    t0, t1 = float(t[0]), float(t[-1])
    y = np.asarray(alpha_hat, dtype=float)
    pad = 0.05 * max(float(np.ptp(y)), 1e-3)
    return {
        "x": {"time": False, "auto": False, "range": (t0, max(t1, t0 + 1e-6))},
        "y": {"auto": False, "range": (float(y.min()) - pad, float(y.max()) + pad)},
    }


@dataclass
class _Shown:
    """The analysis on screen: its input, scene handles and decimated timeline."""

    inp: SceneInput
    handles: SceneHandles
    t_plot: np.ndarray
    y_plot: np.ndarray


class ClientView:
    """One viewer's GUI and scene (``client.gui``, ``client.scene``), and what it shows."""

    def __init__(
        self,
        client: viser.ClientHandle,
        list_analyses: Callable[[], Sequence[tuple[int, str]]],
        load: Callable[[int], SceneInput],
    ) -> None:
        self.client = client
        self._list, self._load = list_analyses, load
        self.lock = threading.RLock()
        self.shown: _Shown | None = None
        self.shown_id: int | None = None
        self._ids: dict[str, int] = {}
        self.playing = False
        gui = client.gui
        with self.lock:
            self.dropdown = gui.add_dropdown("Analysis", options=(NO_ANALYSES,))
            self.refresh = gui.add_button("Refresh list")
            self.slider = gui.add_slider(
                "t (s)", min=0.0, max=1.0, step=0.001, initial_value=0.0, disabled=True
            )
            self.play = gui.add_button("Play", disabled=True)
            self.status = gui.add_markdown("Choose an analysis.")
            self.plot = gui.add_uplot(
                data=(np.array([0.0, 1.0]), np.zeros(2), np.full(2, np.nan)),
                series=(
                    {"label": "t (s)"},
                    {"label": "α̂", "stroke": "#2563eb", "width": 1.5},
                    {"label": "now", "stroke": "#dc2626", "width": 0, "points": {"show": True, "size": 9}},
                ),
                title="α̂(t)",
                aspect=1.6,
                scales={"x": {"time": False}},
            )
            self.dropdown.on_update(lambda _: self._select())
            self.refresh.on_click(lambda _: self.refresh_list())
            self.slider.on_update(lambda _: self._seek())
            self.play.on_click(lambda _: self._toggle_play())
            self.refresh_list()

    def refresh_list(self) -> None:
        """Re-read the analyses for the dropdown (keeps the current choice when it is listed)."""
        with self.lock:
            self._ids = {f"#{aid} {label}": int(aid) for aid, label in self._list()}
            # viser keeps the value when it is still an option, else takes the first; a
            # choice the viewer made meanwhile is thus kept
            self.dropdown.options = tuple(self._ids) or (NO_ANALYSES,)
            self._select()

    def _select(self) -> None:
        with self.lock:
            aid = self._ids.get(self.dropdown.value)
            if aid is None or aid == self.shown_id:
                return
            self.playing = False
            self.play.label = "Play"
            inp = self._load(aid)
            scene = self.client.scene
            scene.reset()
            handles = build_static(scene, inp)
            y = np.asarray(inp.columns["alpha_hat"], dtype=float)
            t_plot, y_plot = decimate_minmax(np.asarray(inp.t, dtype=float), y, PLOT_BUCKETS)
            self.shown = _Shown(inp, handles, t_plot, y_plot)
            self.shown_id = aid
            t0, t1 = float(inp.t[0]), float(inp.t[-1])
            step = max((t1 - t0) / min(max(len(inp.t) - 1, 1), SLIDER_STEPS), 1e-6)
            self.plot.scales = plot_scales(inp.t, y)
            self.slider.min, self.slider.max, self.slider.step = t0, max(t1, t0 + step), step
            self.slider.disabled = self.play.disabled = False
            self.slider.value = t0
            self._seek()

    def _seek(self) -> None:
        with self.lock:
            shown = self.shown
            if shown is None:
                return
            inp = shown.inp
            k = int(np.clip(np.searchsorted(inp.t, self.slider.value), 0, len(inp.t) - 1))
            if k > 0 and self.slider.value - inp.t[k - 1] < inp.t[k] - self.slider.value:
                k -= 1
            update_frame(shown.handles, inp, k)
            marker = np.full(len(shown.t_plot), np.nan)
            j = int(np.argmin(np.abs(shown.t_plot - inp.t[k])))
            marker[j] = shown.y_plot[j]
            self.plot.data = (shown.t_plot, shown.y_plot, marker)
            c = inp.columns
            self.status.content = (
                f"t = {inp.t[k]:.3f} s · α̂ = {c['alpha_hat'][k]:.3f} · critical edge "
                f"e{int(c['critical_edge'][k])} · margin {c['margin_mm'][k]:.0f} mm"
            )

    def _toggle_play(self) -> None:
        with self.lock:
            if self.shown is None:
                return
            self.playing = not self.playing
            if self.playing and self.slider.value >= self.slider.max:
                self.slider.value = self.slider.min
            self.play.label = "Pause" if self.playing else "Play"

    def advance(self, dt: float) -> None:
        """Move a playing slider on by ``dt`` seconds (stops at the end)."""
        with self.lock:
            if not self.playing:
                return
            value = min(self.slider.value + dt, self.slider.max)
            self.slider.value = value
            if value >= self.slider.max:
                self.playing = False
                self.play.label = "Play"


class LiveScene:
    """A running live server; :meth:`stop` ends it.  ``endpoint`` is its Unix socket (for the
    relay), ``views`` the connected clients' :class:`ClientView` by client id."""

    def __init__(
        self,
        list_analyses: Callable[[], Sequence[tuple[int, str]]],
        load: Callable[[int], SceneInput],
    ) -> None:
        self._list, self._load = list_analyses, load
        self._lock = threading.Lock()
        self.views: dict[int, ClientView] = {}
        self._stop = threading.Event()
        self.server = sealed_server("Tipover Review")
        # no public tunnel, whatever a client asks (the share button is hidden as well)
        for kind in (_messages.ShareUrlRequest, _messages.ShareUrlDisconnect):
            self.server._websock_server.unregister_handler(kind)
        self.server.gui.configure_theme(show_share_button=False, control_width="large")
        self.server.initial_camera.look_at = (0.0, 0.0, 0.45)
        self.server.initial_camera.position = (1.4, -1.6, 1.35)
        self.server.on_client_connect(self._connected)
        self.server.on_client_disconnect(self._disconnected)
        self.endpoint: UnixEndpoint = open_unix(self.server)
        self._player = threading.Thread(target=self._run_player, name="viz-live-player", daemon=True)
        self._player.start()

    def _connected(self, client: viser.ClientHandle) -> None:
        view = ClientView(client, self._list, self._load)
        with self._lock:
            if client.client_id in self.server.get_clients():  # not gone while it was built
                self.views[client.client_id] = view

    def _disconnected(self, client: viser.ClientHandle) -> None:
        with self._lock:
            self.views.pop(client.client_id, None)

    def _run_player(self) -> None:
        last = time.monotonic()
        while not self._stop.wait(1.0 / PLAY_FPS):
            now = time.monotonic()
            with self._lock:
                views = list(self.views.values())
            for view in views:
                view.advance(now - last)
            last = now

    def stop(self) -> None:
        """Stop the player thread, the Unix socket and the server (idempotent)."""
        if self._stop.is_set():
            return
        self._stop.set()
        self._player.join(timeout=2.0)
        self.endpoint.close()
        with self._lock:
            self.views.clear()
        self.server.stop()


def start_live(
    *,
    list_analyses: Callable[[], Sequence[tuple[int, str]]],
    load: Callable[[int], SceneInput],
) -> LiveScene:
    """Start the live scene server (no TCP port; see :class:`LiveScene`)."""
    return LiveScene(list_analyses, load)
