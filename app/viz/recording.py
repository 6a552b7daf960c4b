"""Recorded scenes: a ``.viser`` file of the animated motion, for viser's bundled client.

The file is what viser's ``StateSerializer.serialize()`` writes (viser pins the format to its
version; pyproject pins viser).  viser's own client (``viser/client/build/index.html``)
plays it from ``?playbackPath=<url of the file>`` with play/pause, speed and a time scrubber.

viser records through a live ``ViserServer`` only: the serializer taps the server's message
queue.  One server per process is created on first use and reused under a lock: recordings
run one at a time and the scene is cleared before and after each (:func:`_clear`).  A forked
child makes its own.  It listens nowhere: :func:`app.viz.relay.sealed_server` closes the TCP
port viser opens (every handshake there is refused meanwhile) and no Unix socket is opened,
so no client, of any origin, can connect to it.
"""

from __future__ import annotations

import math
import os
import threading

import numpy as np
import viser

from tipover.app.viz.relay import sealed_server
from tipover.app.viz.scene import SceneInput, build_static, camera_framing, update_frame

_lock = threading.Lock()
_server: viser.ViserServer | None = None
_server_pid = -1


def frame_samples(
    t: np.ndarray, alpha_hat: np.ndarray, fps: float, max_frames: int
) -> tuple[np.ndarray, np.ndarray]:
    """Frame times and the sample each frame shows.

    t : (N,) s, increasing; alpha_hat : (N,).  Frames are ``F = min(floor(D fps) + 1,
    max_frames)`` times evenly spaced over the duration D, ``t_j = t_0 + j D / (F - 1)``;
    longer motions thus get fewer frames per second, never a shorter playback.  Frame j shows
    the sample of lowest alpha_hat among those within half a frame interval of t_j (so no
    unstable sample between frames is hidden), or the nearest sample when there is none.

    Returns ``t_frame`` (F,) s and ``k`` (F,) int sample indices.
    """
    t = np.asarray(t, dtype=float)
    duration = float(t[-1] - t[0])
    if not (fps > 0 and max_frames >= 1):
        raise ValueError(f"need fps > 0 and max_frames >= 1, got fps={fps}, max_frames={max_frames}")
    n_frames = min(math.floor(duration * fps + 1e-9) + 1, max_frames)
    if n_frames == 1:
        return t[:1].copy(), np.zeros(1, dtype=np.int64)
    t_frame = t[0] + np.arange(n_frames) * (duration / (n_frames - 1))
    half = duration / (n_frames - 1) / 2
    lo = np.searchsorted(t, t_frame - half, side="left")
    hi = np.searchsorted(t, t_frame + half, side="left")
    hi[-1] = len(t)
    nearest = np.clip(np.searchsorted(t, t_frame), 1, len(t) - 1)
    nearest -= (t_frame - t[nearest - 1]) < (t[nearest] - t_frame)
    k = np.array(
        [a + int(np.argmin(alpha_hat[a:b])) if b > a else n for a, b, n in zip(lo, hi, nearest, strict=True)],
        dtype=np.int64,
    )
    return t_frame, k


def _recording_server() -> viser.ViserServer:
    """The process's recording server (call with ``_lock`` held)."""
    global _server, _server_pid
    if _server is None or _server_pid != os.getpid():
        _server = sealed_server("Tipover Review")
        _server_pid = os.getpid()
    return _server


def record_scene(inp: SceneInput, *, fps: float = 30.0, max_frames: int = 1500) -> bytes:
    """The ``.viser`` recording of the motion, played in real time.

    Frames as :func:`frame_samples` says: ``min(floor(duration fps) + 1, max_frames)`` frames
    (a 10 s motion at 30 fps: 301), spaced ``duration / (frames - 1)`` apart in the file's
    clock; the last frame is held for one interval before the client loops.  Thread-safe
    (recordings are serialised on one process-wide server).
    """
    t_frame, k = frame_samples(inp.t, np.asarray(inp.columns["alpha_hat"]), fps, max_frames)
    dt = float(t_frame[1] - t_frame[0]) if len(t_frame) > 1 else 0.0
    with _lock:
        server = _recording_server()
        _clear(server)
        try:
            position, look_at = camera_framing(inp)  # the polygon and the arm over the motion
            server.initial_camera.look_at = tuple(float(v) for v in look_at)
            server.initial_camera.position = tuple(float(v) for v in position)
            serializer = server.get_scene_serializer()
            handles = build_static(server.scene, inp, int(k[0]))
            for kj in k[1:]:
                serializer.insert_sleep(dt)
                update_frame(handles, inp, int(kj))
            serializer.insert_sleep(dt)
            return serializer.serialize()
        finally:
            _clear(server)


def _clear(server: viser.ViserServer) -> None:
    """Empty the scene and drop the removal tombstones ``reset()`` leaves in the server's
    replay buffer (viser's own per-connect garbage collector; no client is connected), so
    the next recording starts clean instead of replaying a "remove" for every old node."""
    server.scene.reset()
    server._run_garbage_collector(force=True)
